//! Configuration of the phase classifier, stored with every model: the task ([`Task`]), the
//! input features ([`FeatureConfig`]), the decoder ([`Decode`]) and training ([`TrainConfig`]).
//! The variants that `docs/phases.md` measured and that lost are kept apart, in
//! [`TrainConfig::experimental`] ([`Experimental`]).

use crate::phase::Phase;
use serde::{Deserialize, Serialize};

/// Which classifier.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Task {
    /// 1-class stroke detector (sigmoid): labels `stroke` / `no_stroke`.
    Stroke,
    /// 4 classes (softmax): `preparation`, `stroke`, `hold`, `other` (retract, partial
    /// retract, none/rest).
    FourClass,
}

impl Task {
    /// Class names, in output order.
    pub fn classes(self) -> &'static [&'static str] {
        match self {
            Task::Stroke => &["stroke", "no_stroke"],
            Task::FourClass => &["preparation", "stroke", "hold", "other"],
        }
    }
    /// Class index of a phase.
    pub fn class_of(self, p: Phase) -> usize {
        match (self, p) {
            (Task::Stroke, Phase::Stroke) => 0,
            (Task::Stroke, _) => 1,
            (Task::FourClass, Phase::Preparation) => 0,
            (Task::FourClass, Phase::Stroke) => 1,
            (Task::FourClass, Phase::Hold) => 2,
            (Task::FourClass, _) => 3,
        }
    }
    /// Class name of a phase.
    pub fn label(self, p: Phase) -> &'static str {
        self.classes()[self.class_of(p)]
    }
    /// Class names of per-frame phases (ground truth for [`crate::FScores`]).
    pub fn labels(self, phases: &[Phase]) -> Vec<String> {
        phases.iter().map(|&p| self.label(p).to_string()).collect()
    }
    /// Network outputs: 1 (sigmoid) for the stroke model, one per class (softmax) otherwise.
    pub(crate) fn outputs(self) -> usize {
        match self {
            Task::Stroke => 1,
            Task::FourClass => 4,
        }
    }
}

/// Per-frame input features, computed at the model rate from joint positions (the
/// experimental ones, rest-pose-relative and hand-swap-invariant features, are in
/// [`Experimental`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct FeatureConfig {
    /// xyz velocities of every joint (units/s) — the thesis input.
    pub velocities: bool,
    /// xyz positions of every joint (body-relative) — helps hold vs rest.
    pub positions: bool,
    /// Speed (velocity magnitude) of every joint.
    pub speeds: bool,
    /// Half-width (frames at the model rate) of a moving average applied to positions before
    /// features are taken; 0 = none (thesis).
    pub smooth: usize,
    /// xyz accelerations of every joint (difference of velocities).
    pub accelerations: bool,
    /// Standardise each feature per sequence (mean 0, std 1 over the sequence) before the
    /// model's stored normalisation: removes speaker/body-size scale differences.
    pub per_sequence: bool,
}

impl Default for FeatureConfig {
    /// Velocities + body-relative positions, standardised per sequence: the best of the
    /// variants tried on the UCI cross-user experiment (see the `uci_experiment` example).
    fn default() -> Self {
        FeatureConfig {
            velocities: true,
            positions: true,
            speeds: false,
            smooth: 0,
            accelerations: false,
            per_sequence: true,
        }
    }
}

impl FeatureConfig {
    /// The thesis input: xyz velocities only.
    pub fn thesis() -> FeatureConfig {
        FeatureConfig {
            velocities: true,
            positions: false,
            speeds: false,
            smooth: 0,
            accelerations: false,
            per_sequence: false,
        }
    }
}

/// Variants measured in `docs/phases.md` that lost; kept to reproduce those tables (the
/// `uci_experiment` example's `--rest`, `--rest-q`, `--hand-invariant`, `--conv`, `--layers`,
/// `--scale-augment`, `--noise` and `--tta`). All are off by default, and the defaults are
/// what files written before each field existed were trained and predicted with. Files of
/// format `ggflow-phases/1` held these fields at the top level of the configuration (the
/// feature ones under `features`); they are moved here when such a file is read.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Experimental {
    /// Also the positions relative to the take's rest pose (per joint, the median position
    /// over the take's slowest frames, see `rest_quantile`), the distance from it and that
    /// distance's rate of change (away from / back to rest), per joint. Not standardised per
    /// take (positions are body-scale normalised by the readers), so the extent of a
    /// movement is kept.
    pub rest_relative: bool,
    /// Fraction of the take's frames, slowest first (summed joint speed), whose median
    /// position is the rest pose (`rest_relative`).
    pub rest_quantile: f32,
    /// Hand-swap-invariant features: for every pair of joints named `left_X` / `right_X`,
    /// each per-joint feature (velocity, position, acceleration and rest-pose coordinates,
    /// speed, rest distance and its rate) is replaced by the pair's sum (in the `left_X`
    /// column) and absolute difference (in the `right_X` column); on the `lateral_axis`
    /// coordinate of the 3-vectors the sum's absolute value is taken as well. Per
    /// coordinate, (sum, |difference|) is the pair's (max, min) up to a linear map, i.e. all
    /// that is left of the two values once their order is forgotten. The features are then
    /// exactly the same when the two hands' tracks are swapped, and when the take is
    /// mirrored (swapped and the lateral coordinate negated: a left-handed speaker as the
    /// mirror image of a right-handed one). Joints without a partner keep their features,
    /// except that their lateral coordinates become absolute values (which the mirror image
    /// negates). Files written before this field existed read as `false`.
    pub hand_invariant: bool,
    /// Lateral (left–right) coordinate for `hand_invariant` (0 = x, as in Kinect/UCI data).
    pub lateral_axis: usize,
    /// Width (model-rate steps, odd) of the input layer as a temporal convolution: each
    /// step's first layer sees the features of `conv_kernel` neighbouring steps (zero-padded
    /// at window edges); 1 = a per-step dense layer (files written before this field existed).
    pub conv_kernel: usize,
    /// Stacked bidirectional LSTM layers (files written before this field existed: 1).
    pub lstm_layers: usize,
    /// Random per-window feature scaling in [1-a, 1+a] (speaker variation); 0 = off.
    pub scale_augment: f32,
    /// Standard deviation of Gaussian noise added to the normalised training inputs; 0 = off.
    pub input_noise: f32,
    /// Test-time tempo augmentation `a`: prediction also runs the model on the sequence
    /// played `1 - a` and `1 + a` times as fast (the time scaling of
    /// [`TrainConfig::tempo_augment`]), maps those model-rate probabilities back onto the
    /// original model-rate steps by time (linear interpolation) and averages the three before
    /// decoding; 0 = off (files written before this field existed). Prediction only; must be
    /// in [0, 1). Also settable on a trained model ([`crate::PhaseModel::set_test_tempo`]).
    pub test_tempo: f32,
}

impl Default for Experimental {
    /// Everything off: rest-pose features and hand invariance off, a per-step input layer,
    /// one biLSTM layer, no scaling or noise augmentation, no test-time tempo augmentation.
    fn default() -> Self {
        Experimental {
            rest_relative: false,
            rest_quantile: 0.25,
            hand_invariant: false,
            lateral_axis: 0,
            conv_kernel: 1,
            lstm_layers: 1,
            scale_augment: 0.0,
            input_noise: 0.0,
            test_tempo: 0.0,
        }
    }
}

/// Training configuration (stored with the model).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TrainConfig {
    pub task: Task,
    /// Model rate, frames per second (thesis: 20).
    pub fps: f64,
    /// Window length in steps (thesis: 100 = 5 s).
    pub window: usize,
    /// Step between training window starts.
    pub train_hop: usize,
    pub features: FeatureConfig,
    /// Dense input layer size.
    pub dense: usize,
    /// LSTM hidden size per direction.
    pub hidden: usize,
    /// Dropout after the dense layer and after the LSTM.
    pub dropout: f32,
    pub epochs: usize,
    pub batch_size: usize,
    pub learning_rate: f64,
    pub weight_decay: f64,
    /// Weight the loss by inverse square-root class frequency.
    pub class_weighting: bool,
    /// Also train on left/right mirrored copies: joints named `left_*` / `right_*` swap and
    /// the `mirror_axis` coordinate is negated.
    pub mirror_augment: bool,
    /// Lateral axis for `mirror_augment` (0 = x, as in Kinect/UCI data).
    pub mirror_axis: usize,
    /// Also train on copies played `1 - a` and `1 + a` times as fast (speaker tempo); 0 = off.
    pub tempo_augment: f32,
    /// Label smoothing ε: training targets `(1 - ε)·one-hot + ε / classes`; 0 = off. The
    /// default, 0.1, won the leave-one-take-out comparison in `docs/phases.md`. Training only:
    /// files written before this field existed read as 0.
    #[serde(default)]
    pub label_smoothing: f32,
    /// Viterbi decoding only: every segment after the first lasts at least this many
    /// model-rate steps (an explicit minimum duration on top of the HMM's geometric
    /// durations); 0 or 1 = none.
    #[serde(default)]
    pub min_duration: usize,
    pub seed: u64,
    /// How per-frame labels are read off the class probabilities. Files written before this
    /// field existed read as [`Decode::Argmax`] (they hold no label statistics).
    #[serde(default)]
    pub decode: Decode,
    /// Hybrid-HMM emission scores are `log p(c|x) - prior_power · log p(c)` (the training
    /// prior): 1 turns posteriors into scaled likelihoods, 0 keeps the posteriors.
    #[serde(default = "one")]
    pub prior_power: f32,
    /// Print the loss per epoch to stderr.
    pub verbose: bool,
    /// Variants measured in `docs/phases.md` that lost; kept to reproduce those tables (all
    /// off by default).
    pub experimental: Experimental,
}

fn one() -> f32 {
    1.0
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            task: Task::FourClass,
            fps: 20.0,
            window: 100,
            train_hop: 10,
            features: FeatureConfig::default(),
            dense: 16,
            hidden: 16,
            dropout: 0.2,
            epochs: 10,
            batch_size: 16,
            learning_rate: 3e-3,
            weight_decay: 1e-2,
            class_weighting: false,
            mirror_augment: false,
            mirror_axis: 0,
            tempo_augment: 0.2,
            label_smoothing: 0.1,
            min_duration: 0,
            seed: 1,
            decode: Decode::Viterbi,
            prior_power: 1.0,
            verbose: false,
            experimental: Experimental::default(),
        }
    }
}

impl TrainConfig {
    pub fn new(task: Task) -> TrainConfig {
        TrainConfig { task, ..TrainConfig::default() }
    }

    /// Checks the network shape fields (for training and for configurations read from model
    /// files): positive sizes, an odd `conv_kernel`, at least one LSTM layer, a lateral axis
    /// of 0–2 and a test tempo in [0, 1).
    pub fn check_architecture(&self) -> std::result::Result<(), String> {
        let ex = &self.experimental;
        if self.hidden == 0 || self.dense == 0 {
            return Err("hidden and dense must be positive".into());
        }
        if ex.conv_kernel.is_multiple_of(2) {
            return Err(format!("experimental.conv_kernel {} is not odd", ex.conv_kernel));
        }
        if ex.lstm_layers == 0 {
            return Err("experimental.lstm_layers must be at least 1".into());
        }
        if ex.lateral_axis > 2 {
            return Err(format!("experimental.lateral_axis {} is not 0, 1 or 2", ex.lateral_axis));
        }
        if !(0.0..1.0).contains(&ex.test_tempo) {
            return Err(format!("experimental.test_tempo {} is not in [0, 1)", ex.test_tempo));
        }
        Ok(())
    }

    /// Whether `other` computes the same input features ([`TrainConfig::features`] and the
    /// feature fields of [`TrainConfig::experimental`]).
    pub(crate) fn same_features(&self, other: &TrainConfig) -> bool {
        let (a, b) = (&self.experimental, &other.experimental);
        self.features == other.features
            && (a.rest_relative, a.rest_quantile, a.hand_invariant, a.lateral_axis)
                == (b.rest_relative, b.rest_quantile, b.hand_invariant, b.lateral_axis)
    }
}

/// Decoding of per-frame class probabilities into labels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Decode {
    /// Most probable class per frame.
    #[default]
    Argmax,
    /// Most probable label sequence under an HMM whose transition matrix and class prior were
    /// counted on the training labels at the model rate (stored with the model; see
    /// [`crate::decode`]).
    Viterbi,
    /// Most probable label sequence under a hidden semi-Markov model: the HMM's class prior
    /// and class-to-class transitions (self-transitions removed) with explicit per-class
    /// segment-duration distributions counted on the training labels (stored with the model
    /// as `hsmm.dur`; see [`crate::hsmm`]). `min_duration` does not apply.
    Hsmm,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn task_labels() {
        assert_eq!(Task::FourClass.label(Phase::Retract), "other");
        assert_eq!(Task::FourClass.label(Phase::None), "other");
        assert_eq!(Task::Stroke.label(Phase::Hold), "no_stroke");
    }

    #[test]
    fn old_config_json_decodes_by_argmax() {
        // model files written before `decode` existed hold no label statistics: they must read
        // as argmax decoding, not as the current default (Viterbi)
        let mut v = serde_json::to_value(TrainConfig::default()).expect("json");
        let o = v.as_object_mut().expect("object");
        o.remove("decode");
        o.remove("prior_power");
        let c: TrainConfig = serde_json::from_value(v).expect("config");
        assert_eq!(c.decode, Decode::Argmax);
        assert_eq!(c.prior_power, 1.0);
    }

    #[test]
    fn old_config_json_keeps_architecture() {
        // files written before the convolution / layer / smoothing / duration fields existed
        // read as the architecture they were trained with
        let mut v = serde_json::to_value(TrainConfig::default()).expect("json");
        let o = v.as_object_mut().expect("object");
        for k in ["label_smoothing", "min_duration"] {
            o.remove(k);
        }
        let ex = o.get_mut("experimental").and_then(|e| e.as_object_mut()).expect("experimental");
        for k in ["conv_kernel", "lstm_layers"] {
            ex.remove(k);
        }
        let c: TrainConfig = serde_json::from_value(v).expect("config");
        assert_eq!((c.experimental.conv_kernel, c.experimental.lstm_layers), (1, 1));
        assert_eq!((c.label_smoothing, c.min_duration), (0.0, 0));
        // ... and without the experimental section at all, everything in it is off
        let mut v = serde_json::to_value(TrainConfig::default()).expect("json");
        v.as_object_mut().expect("object").remove("experimental");
        let c: TrainConfig = serde_json::from_value(v).expect("config");
        assert_eq!(c.experimental, Experimental::default());
    }
}
