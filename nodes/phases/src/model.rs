//! The learned phase classifier (thesis ch. 5.3): per-frame xyz joint velocities at 20 fps,
//! 5 s windows (100 steps) → dense (relu) → bidirectional LSTM → per-frame output: a 1-class
//! stroke model (sigmoid) or a 4-class model (preparation, stroke, hold, other; softmax).
//! Trained with AdamW; seeded (own RNG for init, dropout, shuffling), so runs reproduce.
//! By default training adds 0.8×/1.2× tempo copies of every take and smooths the targets
//! (label smoothing 0.1), and labels are read off by Viterbi decoding over a transition
//! matrix and class prior counted on the training labels.
//! Weights, feature normalisation, label statistics (transition matrix, class prior and the
//! segment-duration distributions of [`crate::hsmm`]) and configuration are stored in one
//! safetensors file.

use crate::error::{PhasesError, Result};
use crate::hsmm::DurationStats;
use crate::labels::Phase;
use crate::sequence::{LabelledSequence, Sequence};
use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use ggflow_core::rng::SplitMix64 as Rng;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashMap};
use std::path::Path;
use std::time::Instant;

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
    fn outputs(self) -> usize {
        match self {
            Task::Stroke => 1,
            Task::FourClass => 4,
        }
    }
}

/// Per-frame input features, computed at the model rate from joint positions.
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
    /// Also the positions relative to the take's rest pose (per joint, the median position
    /// over the take's slowest frames, see `rest_quantile`), the distance from it and that
    /// distance's rate of change (away from / back to rest), per joint. Not standardised per
    /// take (positions are body-scale normalised by the readers), so the extent of a
    /// movement is kept.
    pub rest_relative: bool,
    /// Fraction of the take's frames, slowest first (summed joint speed), whose median
    /// position is the rest pose.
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
            rest_relative: false,
            rest_quantile: 0.25,
            hand_invariant: false,
            lateral_axis: 0,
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
            rest_relative: false,
            rest_quantile: 0.25,
            hand_invariant: false,
            lateral_axis: 0,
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
    /// Random per-window feature scaling in [1-a, 1+a] (speaker variation); 0 = off.
    pub scale_augment: f32,
    /// Also train on left/right mirrored copies: joints named `left_*` / `right_*` swap and
    /// the `mirror_axis` coordinate is negated.
    pub mirror_augment: bool,
    /// Lateral axis for `mirror_augment` (0 = x, as in Kinect/UCI data).
    pub mirror_axis: usize,
    /// Also train on copies played `1 - a` and `1 + a` times as fast (speaker tempo); 0 = off.
    pub tempo_augment: f32,
    /// Standard deviation of Gaussian noise added to the normalised training inputs; 0 = off.
    pub input_noise: f32,
    /// Width (model-rate steps, odd) of the input layer as a temporal convolution: each
    /// step's first layer sees the features of `conv_kernel` neighbouring steps (zero-padded
    /// at window edges); 1 = a per-step dense layer (files written before this field existed).
    #[serde(default = "one_usize")]
    pub conv_kernel: usize,
    /// Stacked bidirectional LSTM layers (files written before this field existed: 1).
    #[serde(default = "one_usize")]
    pub lstm_layers: usize,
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
    /// Test-time tempo augmentation `a`: prediction also runs the model on the sequence
    /// played `1 - a` and `1 + a` times as fast (the time scaling of `tempo_augment`), maps
    /// those model-rate probabilities back onto the original model-rate steps by time (linear
    /// interpolation) and averages the three before decoding; 0 = off (files written before
    /// this field existed). Prediction only; must be in [0, 1).
    #[serde(default)]
    pub test_tempo: f32,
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
}

fn one() -> f32 {
    1.0
}

fn one_usize() -> usize {
    1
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
            scale_augment: 0.0,
            mirror_augment: false,
            mirror_axis: 0,
            tempo_augment: 0.2,
            input_noise: 0.0,
            conv_kernel: 1,
            lstm_layers: 1,
            label_smoothing: 0.1,
            min_duration: 0,
            test_tempo: 0.0,
            seed: 1,
            decode: Decode::Viterbi,
            prior_power: 1.0,
            verbose: false,
        }
    }
}

impl TrainConfig {
    pub fn new(task: Task) -> TrainConfig {
        TrainConfig { task, ..TrainConfig::default() }
    }

    /// Checks the network shape fields (for training and for configurations read from model
    /// files): positive sizes, an odd `conv_kernel`, at least one LSTM layer.
    pub fn check_architecture(&self) -> std::result::Result<(), String> {
        if self.hidden == 0 || self.dense == 0 {
            return Err("hidden and dense must be positive".into());
        }
        if self.conv_kernel.is_multiple_of(2) {
            return Err(format!("conv_kernel {} is not odd", self.conv_kernel));
        }
        if self.lstm_layers == 0 {
            return Err("lstm_layers must be at least 1".into());
        }
        if self.features.lateral_axis > 2 {
            return Err(format!("features.lateral_axis {} is not 0, 1 or 2", self.features.lateral_axis));
        }
        if !(0.0..1.0).contains(&self.test_tempo) {
            return Err(format!("test_tempo {} is not in [0, 1)", self.test_tempo));
        }
        Ok(())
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
    /// counted on the training labels at the model rate (stored with the model).
    Viterbi,
    /// Most probable label sequence under a hidden semi-Markov model: the HMM's class prior
    /// and class-to-class transitions (self-transitions removed) with explicit per-class
    /// segment-duration distributions counted on the training labels (stored with the model
    /// as `hsmm.dur`; see [`crate::hsmm`]). `min_duration` does not apply.
    Hsmm,
}

/// Checks a probability distribution read from a file: finite, non-negative entries summing
/// to 1 (to 1e-3); the error names it as `name`.
pub(crate) fn check_distribution(name: &str, row: &[f32]) -> std::result::Result<(), String> {
    if row.iter().any(|p| !p.is_finite() || *p < 0.0) {
        return Err(format!("{name} holds a negative or non-finite value"));
    }
    let z: f64 = row.iter().map(|&p| f64::from(p)).sum();
    if (z - 1.0).abs() > 1e-3 {
        return Err(format!("{name} sums to {z}, not 1"));
    }
    Ok(())
}

/// Label statistics of the training data at the model rate, for [`Decode::Viterbi`].
#[derive(Debug, Clone, PartialEq)]
pub struct LabelStats {
    /// `trans[i][j]` = P(class j at step t+1 | class i at step t) (rows sum to 1).
    pub trans: Vec<Vec<f32>>,
    /// Class frequencies (sum to 1).
    pub prior: Vec<f32>,
}

impl LabelStats {
    /// Counts transitions and frequencies of class sequences (one per take), with add-½
    /// smoothing of the counts so that no transition is impossible.
    pub fn count(seqs: &[Vec<usize>], nclass: usize) -> LabelStats {
        let mut t = vec![vec![0.5f64; nclass]; nclass];
        let mut p = vec![0.5f64; nclass];
        for s in seqs {
            for w in s.windows(2) {
                t[w[0]][w[1]] += 1.0;
            }
            for &c in s {
                p[c] += 1.0;
            }
        }
        let norm = |v: &[f64]| -> Vec<f32> {
            let z: f64 = v.iter().sum();
            v.iter().map(|x| (x / z) as f32).collect()
        };
        LabelStats { trans: t.iter().map(|r| norm(r)).collect(), prior: norm(&p) }
    }

    /// Checks stats read from a file: an `nclass` × `nclass` transition matrix and `nclass`
    /// prior entries, finite and non-negative, the prior and every row summing to 1.
    pub fn check(&self, nclass: usize) -> std::result::Result<(), String> {
        if self.prior.len() != nclass || self.trans.len() != nclass || self.trans.iter().any(|r| r.len() != nclass) {
            return Err(format!("hmm.trans / hmm.prior do not match {nclass} classes"));
        }
        check_distribution("hmm.prior", &self.prior)?;
        self.trans.iter().try_for_each(|r| check_distribution("hmm.trans row", r))
    }

    /// Log transition matrix and log prior (floored at 1e-12 so that unseen moves stay finite).
    fn log_probs(&self) -> (Vec<Vec<f32>>, Vec<f32>) {
        let lt = self.trans.iter().map(|r| r.iter().map(|x| x.max(1e-12).ln()).collect()).collect();
        let lp = self.prior.iter().map(|x| x.max(1e-12).ln()).collect();
        (lt, lp)
    }

    /// The most probable class sequence given per-step posteriors `probs` (rows over classes):
    /// emissions `log p(c|x) - prior_power · log prior(c)`.
    pub fn viterbi(&self, probs: &[Vec<f32>], prior_power: f32) -> Vec<usize> {
        let n = probs.len();
        let c = self.prior.len();
        if n == 0 || c == 0 {
            return vec![];
        }
        let (lt, lp) = self.log_probs();
        let em = |t: usize, k: usize| probs[t].get(k).copied().unwrap_or(0.0).max(1e-9).ln() - prior_power * lp[k];
        let mut score: Vec<f32> = (0..c).map(|k| lp[k] + em(0, k)).collect();
        let mut back = vec![0usize; n * c];
        let mut next = vec![0f32; c];
        for t in 1..n {
            for j in 0..c {
                let (mut best, mut arg) = (f32::NEG_INFINITY, 0);
                for i in 0..c {
                    let v = score[i] + lt[i][j];
                    if v > best {
                        best = v;
                        arg = i;
                    }
                }
                next[j] = best + em(t, j);
                back[t * c + j] = arg;
            }
            std::mem::swap(&mut score, &mut next);
        }
        let mut k = (0..c).fold(0, |b, i| if score[i] > score[b] { i } else { b });
        let mut out = vec![0usize; n];
        for t in (0..n).rev() {
            out[t] = k;
            k = back[t * c + k];
        }
        out
    }

    /// [`LabelStats::viterbi`] with an explicit minimum duration: every segment except the
    /// first (which may have begun before the sequence) and the last lasts at least
    /// `min_duration` steps. Each class becomes a chain of `min_duration` states: the first
    /// `min_duration - 1` advance with certainty, the last loops with the counted
    /// self-transition and leaves with the counted transitions. `min_duration` ≤ 1 is the
    /// plain decoder.
    pub fn viterbi_min_duration(&self, probs: &[Vec<f32>], prior_power: f32, min_duration: usize) -> Vec<usize> {
        let d = min_duration;
        let n = probs.len();
        let c = self.prior.len();
        if d <= 1 || n == 0 || c == 0 {
            return self.viterbi(probs, prior_power);
        }
        let (lt, lp) = self.log_probs();
        let em = |t: usize, k: usize| probs[t].get(k).copied().unwrap_or(0.0).max(1e-9).ln() - prior_power * lp[k];
        // state (class j, steps so far k) = j * d + k; k = d - 1 means "at least d"
        let s_n = c * d;
        let last = |j: usize| j * d + d - 1;
        let mut score = vec![f32::NEG_INFINITY; s_n];
        for j in 0..c {
            score[last(j)] = lp[j] + em(0, j);
        }
        let mut back = vec![0usize; n * s_n];
        let mut next = vec![f32::NEG_INFINITY; s_n];
        for t in 1..n {
            for j in 0..c {
                let e = em(t, j);
                // entering class j from the end of another class's chain
                let (mut best, mut arg) = (f32::NEG_INFINITY, last(j));
                for i in (0..c).filter(|&i| i != j) {
                    let v = score[last(i)] + lt[i][j];
                    if v > best {
                        best = v;
                        arg = last(i);
                    }
                }
                next[j * d] = best + e;
                back[t * s_n + j * d] = arg;
                for k in 1..d {
                    let s = j * d + k;
                    let (mut best, mut arg) = (score[s - 1], s - 1);
                    if k == d - 1 {
                        let stay = score[s] + lt[j][j];
                        if stay > best {
                            best = stay;
                            arg = s;
                        }
                    }
                    next[s] = best + e;
                    back[t * s_n + s] = arg;
                }
            }
            std::mem::swap(&mut score, &mut next);
        }
        let mut s = (0..s_n).fold(0, |b, i| if score[i] > score[b] { i } else { b });
        let mut out = vec![0usize; n];
        for t in (0..n).rev() {
            out[t] = s / d;
            s = back[t * s_n + s];
        }
        out
    }
}

/// What training did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainReport {
    /// Mean training loss per epoch.
    pub epoch_loss: Vec<f32>,
    pub windows: usize,
    pub steps: usize,
    pub seconds: f64,
}

/// What is stored with the weights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct ModelMeta {
    format: String,
    config: TrainConfig,
    joint_names: Vec<String>,
    feature_dim: usize,
}

const FORMAT: &str = "ggflow-phases/1";
const META_KEY: &str = "ggflow_phases";
/// Metadata key of an ensemble file: the members' metadata as a JSON list.
pub(crate) const ENSEMBLE_KEY: &str = "ggflow_phases_ensemble";

/// A [`PhasesError::ModelFile`] naming `path`.
pub(crate) fn model_file_err(path: &Path, e: impl std::fmt::Display) -> PhasesError {
    PhasesError::ModelFile { file: path.display().to_string(), msg: e.to_string() }
}

/// A tensor to write: name, shape, little-endian F32 bytes.
pub(crate) type TensorBlob = (String, Vec<usize>, Vec<u8>);

/// Writes F32 tensors and one metadata entry as safetensors, atomically.
pub(crate) fn write_safetensors(path: &Path, blobs: Vec<TensorBlob>, key: &str, meta: String) -> Result<()> {
    let mut views = Vec::with_capacity(blobs.len());
    for (k, shape, bytes) in &blobs {
        let view = safetensors::tensor::TensorView::new(safetensors::Dtype::F32, shape.clone(), bytes)
            .map_err(|e| model_file_err(path, e))?;
        views.push((k.clone(), view));
    }
    let md = HashMap::from([(key.to_string(), meta)]);
    let bytes = safetensors::serialize(views, Some(md)).map_err(|e| model_file_err(path, e))?;
    let mut file = ggflow_core::AtomicFile::create(path).map_err(|e| model_file_err(path, e))?;
    std::io::Write::write_all(file.writer(), &bytes).map_err(|e| crate::error::io_err(path, e))?;
    file.commit().map_err(|e| model_file_err(path, e))
}
/// Tensor of the duration distributions ([`DurationStats::pmf`], classes × max steps).
const DUR_KEY: &str = "hsmm.dur";
/// Largest duration table accepted from a file (steps; 10 s at 1 kHz): bounds the decoder's
/// work and memory for a corrupt file.
const MAX_DUR_STEPS: usize = 10_000;

/// A trained phase classifier.
#[derive(Debug, Clone)]
pub struct PhaseModel {
    meta: ModelMeta,
    params: BTreeMap<String, Tensor>,
    mean: Vec<f32>,
    std: Vec<f32>,
    /// Training label statistics (absent in models written before they were stored).
    stats: Option<LabelStats>,
    /// Training segment-duration distributions for [`Decode::Hsmm`] (absent in models
    /// written before they were stored).
    durations: Option<DurationStats>,
    /// Present on a freshly trained model.
    pub train_report: Option<TrainReport>,
}

// ------------------------------------------------------------------ features

/// Per-feature mean and standard deviation used by the per-sequence standardisation
/// ([`FeatureConfig::per_sequence`]) of the standardised block (the first `f0` columns).
#[derive(Debug, Clone, PartialEq)]
struct SeqNorm {
    mean: Vec<f32>,
    std: Vec<f32>,
}

/// Per-frame features of a sequence already at the model rate: `(data [T×F], F)`,
/// standardised per sequence over `norm` when given (a group of takes, e.g. one user's),
/// else over the sequence itself.
fn raw_features(seq: &Sequence, fc: &FeatureConfig, fps: f64, norm: Option<&SeqNorm>) -> (Vec<f32>, usize) {
    let (mut out, f, f0) = unstandardised_features(seq, fc, fps);
    if fc.per_sequence && seq.num_frames() > 1 && f0 > 0 {
        let own;
        let nm = match norm {
            Some(nm) => nm,
            None => {
                own = seq_norm(std::iter::once(out.as_slice()), f);
                &own
            }
        };
        standardise(&mut out, f, f0, nm);
    }
    (out, f)
}

/// Standardises the first `f0` columns of every `f`-wide row of `out` by `nm`.
fn standardise(out: &mut [f32], f: usize, f0: usize, nm: &SeqNorm) {
    for row in out.chunks_mut(f) {
        for k in 0..f0 {
            row[k] = (row[k] - nm.mean[k]) / nm.std[k];
        }
    }
}

/// Mean and standard deviation of every feature over the rows of several `f`-wide feature
/// blocks (one per take of a group).
fn seq_norm<'a>(blocks: impl Iterator<Item = &'a [f32]>, f: usize) -> SeqNorm {
    let all: Vec<f32> = blocks.flat_map(|b| b.iter().copied()).collect();
    let (mean, std) = mean_std(&all, f);
    SeqNorm { mean, std }
}

/// The per-sequence standardisation statistics over a group of sequences (resampled to the
/// model rate; at least 2 frames each to count, as in the per-take standardisation).
fn group_norm<'a>(seqs: impl Iterator<Item = &'a Sequence>, cfg: &TrainConfig) -> Option<SeqNorm> {
    let mut f = 0;
    let feats: Vec<Vec<f32>> = seqs
        .map(|s| s.resample(cfg.fps))
        .filter(|r| r.num_frames() > 1)
        .map(|r| {
            let (v, ff, _) = unstandardised_features(&r, &cfg.features, cfg.fps);
            f = ff;
            v
        })
        .collect();
    (!feats.is_empty() && f > 0).then(|| seq_norm(feats.iter().map(Vec::as_slice), f))
}

/// Per-frame features of a sequence already at the model rate before the per-sequence
/// standardisation: `(data [T×F], F, F0)`, the first `F0` columns being the ones it applies
/// to (the rest-pose columns after them are kept as they are).
fn unstandardised_features(seq: &Sequence, fc: &FeatureConfig, fps: f64) -> (Vec<f32>, usize, usize) {
    let n = seq.num_frames();
    let nj = seq.num_joints();
    let smoothed;
    let seq = if fc.smooth > 0 && n > 0 {
        let k = fc.smooth;
        let mut out = seq.clone();
        for t in 0..n {
            let (a, b) = (t.saturating_sub(k), (t + k).min(n - 1));
            for j in 0..nj {
                let mut acc = [0f32; 3];
                for u in a..=b {
                    let p = seq.get(u, j);
                    acc[0] += p[0];
                    acc[1] += p[1];
                    acc[2] += p[2];
                }
                let m = (b - a + 1) as f32;
                out.positions[t * nj + j] = [acc[0] / m, acc[1] / m, acc[2] / m];
            }
        }
        smoothed = out;
        &smoothed
    } else {
        seq
    };
    let f0 = nj
        * (3 * fc.velocities as usize + 3 * fc.positions as usize + fc.speeds as usize + 3 * fc.accelerations as usize);
    let fr = if fc.rest_relative { 5 * nj } else { 0 };
    let f = f0 + fr;
    let mut out = Vec::with_capacity(n * f);
    let fps = fps as f32;
    for t in 0..n {
        let (a, b) = if t == 0 { (0, 1.min(n - 1)) } else { (t - 1, t) };
        let vel = |j: usize| {
            let (p, q) = (seq.get(a, j), seq.get(b, j));
            [(q[0] - p[0]) * fps, (q[1] - p[1]) * fps, (q[2] - p[2]) * fps]
        };
        if fc.velocities {
            for j in 0..nj {
                out.extend_from_slice(&vel(j));
            }
        }
        if fc.positions {
            for j in 0..nj {
                out.extend_from_slice(&seq.get(t, j));
            }
        }
        if fc.accelerations {
            // v_t - v_{t-1} = x_t - 2 x_{t-1} + x_{t-2}
            let (p0, p1, p2) = (t.saturating_sub(2).min(n - 1), t.saturating_sub(1).min(n - 1), t);
            for j in 0..nj {
                let (a0, a1, a2) = (seq.get(p0, j), seq.get(p1, j), seq.get(p2, j));
                let ff = fps * fps;
                out.extend_from_slice(&[
                    (a2[0] - 2.0 * a1[0] + a0[0]) * ff,
                    (a2[1] - 2.0 * a1[1] + a0[1]) * ff,
                    (a2[2] - 2.0 * a1[2] + a0[2]) * ff,
                ]);
            }
        }
        if fc.speeds {
            for j in 0..nj {
                let v = vel(j);
                out.push((v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt());
            }
        }
        out.extend(std::iter::repeat_n(0.0, fr));
    }
    if fr > 0 && n > 0 {
        rest_features(seq, fc.rest_quantile, fps, &mut out, f0, f);
    }
    if fc.hand_invariant {
        let lat = Some(fc.lateral_axis);
        let mut blocks = Vec::new();
        for (on, w, l) in [
            (fc.velocities, 3, lat),
            (fc.positions, 3, lat),
            (fc.accelerations, 3, lat),
            (fc.speeds, 1, None),
            (fc.rest_relative, 5, lat),
        ] {
            if on {
                blocks.push((w, l));
            }
        }
        hand_invariant(&mut out, f, &seq.joint_names, &blocks);
    }
    (out, f, f0)
}

/// The take's rest pose: per joint and coordinate, the median position over the
/// `quantile` slowest frames (summed joint speed).
fn rest_pose(seq: &Sequence, quantile: f32) -> Vec<[f32; 3]> {
    let n = seq.num_frames();
    let nj = seq.num_joints();
    let speed: Vec<f32> = (0..n)
        .map(|t| {
            let (a, b) = if t == 0 { (0, 1.min(n - 1)) } else { (t - 1, t) };
            (0..nj)
                .map(|j| {
                    let (p, q) = (seq.get(a, j), seq.get(b, j));
                    ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) + (q[2] - p[2]).powi(2)).sqrt()
                })
                .sum()
        })
        .collect();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| speed[a].total_cmp(&speed[b]).then(a.cmp(&b)));
    let k = ((n as f32 * quantile.clamp(0.0, 1.0)).round() as usize).clamp(1, n);
    let slow = &order[..k];
    (0..nj)
        .map(|j| {
            let mut r = [0f32; 3];
            for (ax, v) in r.iter_mut().enumerate() {
                let mut xs: Vec<f32> = slow.iter().map(|&t| seq.get(t, j)[ax]).collect();
                xs.sort_by(|a, b| a.total_cmp(b));
                *v = xs[xs.len() / 2];
            }
            r
        })
        .collect()
}

/// Fills columns `f0..f` of every row of `out` (`f` wide): per joint, position minus the rest
/// pose (3), distance from it (1) and the distance's rate of change (1, units/s).
fn rest_features(seq: &Sequence, quantile: f32, fps: f32, out: &mut [f32], f0: usize, f: usize) {
    let n = seq.num_frames();
    let nj = seq.num_joints();
    let rest = rest_pose(seq, quantile);
    let dist = |t: usize, j: usize| {
        let p = seq.get(t, j);
        let r = rest[j];
        ((p[0] - r[0]).powi(2) + (p[1] - r[1]).powi(2) + (p[2] - r[2]).powi(2)).sqrt()
    };
    for t in 0..n {
        let row = &mut out[t * f + f0..(t + 1) * f];
        let (a, b) = if t == 0 { (0, 1.min(n - 1)) } else { (t - 1, t) };
        for j in 0..nj {
            let p = seq.get(t, j);
            let r = rest[j];
            row[5 * j] = p[0] - r[0];
            row[5 * j + 1] = p[1] - r[1];
            row[5 * j + 2] = p[2] - r[2];
            row[5 * j + 3] = dist(t, j);
            row[5 * j + 4] = (dist(b, j) - dist(a, j)) * fps;
        }
    }
}

/// A standard normal draw (Box–Muller).
fn gauss(rng: &mut Rng) -> f32 {
    let u = rng.uniform_f32().max(1e-7);
    let v = rng.uniform_f32();
    (-2.0 * u.ln()).sqrt() * (std::f32::consts::TAU * v).cos()
}

fn mean_std(data: &[f32], f: usize) -> (Vec<f32>, Vec<f32>) {
    let n = (data.len() / f.max(1)).max(1) as f64;
    let mut m = vec![0f64; f];
    let mut s = vec![0f64; f];
    for row in data.chunks(f) {
        for k in 0..f {
            m[k] += row[k] as f64;
        }
    }
    m.iter_mut().for_each(|x| *x /= n);
    for row in data.chunks(f) {
        for k in 0..f {
            s[k] += (row[k] as f64 - m[k]).powi(2);
        }
    }
    let s = s.iter().map(|x| ((x / n).sqrt().max(1e-6)) as f32).collect();
    (m.iter().map(|&x| x as f32).collect(), s)
}

/// For every joint the index of its left/right partner (`left_X` ↔ `right_X`), or its own
/// index where there is none.
fn partners(names: &[String]) -> Vec<usize> {
    names
        .iter()
        .enumerate()
        .map(|(j, n)| {
            let other = if let Some(r) = n.strip_prefix("left_") {
                format!("right_{r}")
            } else if let Some(r) = n.strip_prefix("right_") {
                format!("left_{r}")
            } else {
                n.clone()
            };
            names.iter().position(|m| *m == other).unwrap_or(j)
        })
        .collect()
}

/// [`FeatureConfig::hand_invariant`] on the rows of `out` (`f` wide, the per-joint blocks of
/// [`unstandardised_features`] in order: `(per-joint width, lateral component)` each).
fn hand_invariant(out: &mut [f32], f: usize, names: &[String], blocks: &[(usize, Option<usize>)]) {
    let partner = partners(names);
    let nj = names.len();
    // (left, right) index pairs, each once
    let pairs: Vec<(usize, usize)> =
        (0..nj).filter(|&j| partner[j] != j && names[j].starts_with("left_")).map(|j| (j, partner[j])).collect();
    let single: Vec<usize> = (0..nj).filter(|&j| partner[j] == j).collect();
    for row in out.chunks_mut(f) {
        let mut off = 0;
        for &(w, lateral) in blocks {
            // unpaired joints: the mirror image negates their lateral coordinate
            if let Some(c) = lateral {
                for &j in &single {
                    if let Some(v) = row.get_mut(off + j * w + c) {
                        *v = v.abs();
                    }
                }
            }
            for &(l, r) in &pairs {
                for c in 0..w {
                    let (il, ir) = (off + l * w + c, off + r * w + c);
                    if ir >= row.len() || il >= row.len() {
                        continue;
                    }
                    let (a, b) = (row[il], row[ir]);
                    let sum = a + b;
                    row[il] = if lateral == Some(c) { sum.abs() } else { sum };
                    row[ir] = (a - b).abs();
                }
            }
            off += w * nj;
        }
    }
}

/// Left/right mirror: `left_*` and `right_*` joints swap, the `axis` coordinate is negated.
fn mirror(ls: &LabelledSequence, axis: usize) -> Result<LabelledSequence> {
    if axis > 2 {
        return Err(PhasesError::Invalid(format!("mirror_axis {axis} is not 0, 1 or 2")));
    }
    ls.seq.validate()?;
    let nj = ls.seq.joint_names.len();
    let partner = partners(&ls.seq.joint_names);
    let mut seq = ls.seq.clone();
    for f in 0..seq.num_frames() {
        for j in 0..nj {
            let mut p = ls.seq.positions[f * nj + partner[j]];
            p[axis] = -p[axis];
            seq.positions[f * nj + j] = p;
        }
    }
    seq.name = format!("{}-mirrored", seq.name);
    Ok(LabelledSequence { seq, labels: ls.labels.clone() })
}

// ------------------------------------------------------------------ network

/// Parameter-name prefixes of the forward and backward LSTM of layer `l` (0-based): `fw` /
/// `bw` for the first (the names of single-layer files), `fw2` / `bw2`, ... above it.
fn lstm_prefixes(l: usize) -> (String, String) {
    if l == 0 {
        ("fw".into(), "bw".into())
    } else {
        (format!("fw{}", l + 1), format!("bw{}", l + 1))
    }
}

/// Parameter names and shapes for `f` input features, in initialisation order.
fn param_shapes(f: usize, cfg: &TrainConfig) -> Vec<(String, Vec<usize>)> {
    let (d, h, c) = (cfg.dense, cfg.hidden, cfg.task.outputs());
    let mut v = vec![("in.w".to_string(), vec![cfg.conv_kernel.max(1) * f, d]), ("in.b".to_string(), vec![d])];
    for l in 0..cfg.lstm_layers.max(1) {
        let input = if l == 0 { d } else { 2 * h };
        let (fw, bw) = lstm_prefixes(l);
        for pre in [fw, bw] {
            v.push((format!("{pre}.w_ih"), vec![input, 4 * h]));
            v.push((format!("{pre}.w_hh"), vec![h, 4 * h]));
            v.push((format!("{pre}.b"), vec![4 * h]));
        }
    }
    v.push(("out.w".to_string(), vec![2 * h, c]));
    v.push(("out.b".to_string(), vec![c]));
    v
}

fn init_param(name: &str, shape: &[usize], h: usize, rng: &mut Rng) -> Vec<f32> {
    let n: usize = shape.iter().product();
    let lstm = name.starts_with("fw") || name.starts_with("bw");
    if name == "in.b" || name == "out.b" {
        vec![0.0; n]
    } else if lstm && name.ends_with(".b") {
        // forget-gate bias 1
        (0..n).map(|i| if i >= h && i < 2 * h { 1.0 } else { 0.0 }).collect()
    } else if lstm {
        let k = 1.0 / (h as f32).sqrt();
        (0..n).map(|_| rng.range_f32(-k, k)).collect()
    } else {
        let k = (6.0 / (shape[0] + shape[1]) as f32).sqrt();
        (0..n).map(|_| rng.range_f32(-k, k)).collect()
    }
}

struct Net<'a> {
    p: &'a BTreeMap<String, Tensor>,
    hidden: usize,
    /// Temporal width of the input layer (odd; 1 = per-step dense).
    kernel: usize,
    layers: usize,
}

impl<'a> Net<'a> {
    fn new(p: &'a BTreeMap<String, Tensor>, cfg: &TrainConfig) -> Net<'a> {
        Net { p, hidden: cfg.hidden, kernel: cfg.conv_kernel.max(1), layers: cfg.lstm_layers.max(1) }
    }

    fn get(&self, k: &str) -> Result<&Tensor> {
        self.p.get(k).ok_or_else(|| PhasesError::Invalid(format!("model lacks parameter {k}")))
    }

    /// `x`: (T, B, F) normalised features. Returns per-step logits (B, C), T entries.
    fn forward(&self, x: &Tensor, mut dropout: Option<(&mut Rng, f32)>) -> Result<Vec<Tensor>> {
        let (t_len, b, _) = x.dims3()?;
        let h = self.hidden;
        let dev = x.device();
        let drop = |t: Tensor, rng: &mut Option<(&mut Rng, f32)>| -> Result<Tensor> {
            match rng {
                Some((r, p)) if *p > 0.0 => {
                    let shape = t.dims().to_vec();
                    let n: usize = shape.iter().product();
                    let keep = 1.0 / (1.0 - *p);
                    let mask: Vec<f32> = (0..n).map(|_| if r.uniform_f32() < *p { 0.0 } else { keep }).collect();
                    Ok(t.mul(&Tensor::from_vec(mask, shape, dev)?)?)
                }
                _ => Ok(t),
            }
        };
        let (w_in, b_in) = (self.get("in.w")?, self.get("in.b")?);
        let steps: Vec<Tensor> = (0..t_len).map(|t| x.get(t)).collect::<candle_core::Result<_>>()?;
        let r = self.kernel / 2;
        let zero = if r > 0 { Some(Tensor::zeros(x.get(0)?.dims(), DType::F32, dev)?) } else { None };
        let mut layer_in = Vec::with_capacity(t_len);
        for t in 0..t_len {
            let inp = match &zero {
                None => steps[t].clone(),
                // temporal convolution: the features of steps t-r..=t+r side by side
                Some(z) => {
                    let parts: Vec<&Tensor> = (0..2 * r + 1)
                        .map(|k| (t + k).checked_sub(r).and_then(|u| steps.get(u)).unwrap_or(z))
                        .collect();
                    Tensor::cat(&parts, 1)?
                }
            };
            let d = inp.matmul(w_in)?.broadcast_add(b_in)?.relu()?;
            layer_in.push(drop(d, &mut dropout)?);
        }
        for l in 0..self.layers.max(1) {
            let (fw, bw) = lstm_prefixes(l);
            let fw = self.lstm(&fw, false, &layer_in, b, h)?;
            let bw = self.lstm(&bw, true, &layer_in, b, h)?;
            layer_in = fw
                .iter()
                .zip(&bw)
                .map(|(a, bb)| drop(Tensor::cat(&[a, bb], 1)?, &mut dropout))
                .collect::<Result<_>>()?;
        }
        let (w_out, b_out) = (self.get("out.w")?, self.get("out.b")?);
        layer_in.iter().map(|hcat| Ok(hcat.matmul(w_out)?.broadcast_add(b_out)?)).collect()
    }

    /// One direction of an LSTM layer over `input` (T entries of (B, in)): T outputs (B, h).
    fn lstm(&self, pre: &str, reverse: bool, input: &[Tensor], b: usize, h: usize) -> Result<Vec<Tensor>> {
        let (w_ih, w_hh, bias) =
            (self.get(&format!("{pre}.w_ih"))?, self.get(&format!("{pre}.w_hh"))?, self.get(&format!("{pre}.b"))?);
        let t_len = input.len();
        let dev = w_ih.device();
        let mut hs: Vec<Option<Tensor>> = vec![None; t_len];
        let mut hcur = Tensor::zeros((b, h), DType::F32, dev)?;
        let mut ccur = Tensor::zeros((b, h), DType::F32, dev)?;
        for k in 0..t_len {
            let t = if reverse { t_len - 1 - k } else { k };
            let g = input[t].matmul(w_ih)?.add(&hcur.matmul(w_hh)?)?.broadcast_add(bias)?;
            let i = candle_nn::ops::sigmoid(&g.narrow(1, 0, h)?)?;
            let f = candle_nn::ops::sigmoid(&g.narrow(1, h, h)?)?;
            let gg = g.narrow(1, 2 * h, h)?.tanh()?;
            let o = candle_nn::ops::sigmoid(&g.narrow(1, 3 * h, h)?)?;
            ccur = f.mul(&ccur)?.add(&i.mul(&gg)?)?;
            hcur = o.mul(&ccur.tanh()?)?;
            hs[t] = Some(hcur.clone());
        }
        Ok(hs.into_iter().flatten().collect())
    }
}

// ------------------------------------------------------------------ training

struct Prepared {
    feats: Vec<f32>,
    targets: Vec<usize>,
    frames: usize,
}

/// The per-sequence standardisation of training copies: the copies with equal keys are
/// standardised over all their frames together.
fn standardise_groups(prepared: &mut [Prepared], keys: &[(usize, usize)], f: usize, f0: usize) {
    let mut distinct: Vec<(usize, usize)> = keys.to_vec();
    distinct.sort_unstable();
    distinct.dedup();
    for key in distinct {
        let members = || prepared.iter().zip(keys).filter(|(_, k)| **k == key);
        let nm = seq_norm(members().map(|(p, _)| p.feats.as_slice()), f);
        for (p, _) in prepared.iter_mut().zip(keys).filter(|(_, k)| **k == key) {
            standardise(&mut p.feats, f, f0, &nm);
        }
    }
}

/// Trains a phase classifier on labelled sequences (any frame rate; resampled to
/// `config.fps`). All sequences must have the same joints. Each take is standardised on its
/// own ([`FeatureConfig::per_sequence`]).
pub fn train(data: &[LabelledSequence], config: &TrainConfig) -> Result<PhaseModel> {
    let groups: Vec<usize> = (0..data.len()).collect();
    train_grouped(data, &groups, config)
}

/// [`train`] with the per-sequence standardisation taken over groups of takes instead of
/// each take: takes with equal `groups` entries (one per take; e.g. a user's id) are
/// standardised together, over all their frames (per-user standardisation; it needs all of
/// a group's takes at once). Augmented copies form groups of their own per kind (mirrored,
/// each tempo), as each take's copies are standardised on their own in [`train`]. The
/// stored model does not record the grouping: apply it to a group of takes with
/// [`PhaseModel::predict_ensemble_grouped`]. With one group per take this is [`train`].
pub fn train_grouped(data: &[LabelledSequence], groups: &[usize], config: &TrainConfig) -> Result<PhaseModel> {
    let start = Instant::now();
    let Some(first) = data.first() else {
        return Err(PhasesError::Invalid("train: no sequences".into()));
    };
    if groups.len() != data.len() {
        return Err(PhasesError::Invalid(format!(
            "train: {} group entries for {} sequences",
            groups.len(),
            data.len()
        )));
    }
    let joint_names = first.seq.joint_names.clone();
    if config.window == 0 || config.batch_size == 0 || config.hidden == 0 || config.dense == 0 || config.fps <= 0.0 {
        return Err(PhasesError::Invalid("train: window, batch_size, hidden, dense and fps must be positive".into()));
    }
    if !(0.0..1.0).contains(&config.dropout) {
        return Err(PhasesError::Invalid("train: dropout must be in [0, 1)".into()));
    }
    if !(0.0..1.0).contains(&config.label_smoothing) {
        return Err(PhasesError::Invalid("train: label_smoothing must be in [0, 1)".into()));
    }
    config.check_architecture().map_err(|e| PhasesError::Invalid(format!("train: {e}")))?;
    let mirrored: Vec<LabelledSequence> = if config.mirror_augment {
        data.iter().map(|ls| mirror(ls, config.mirror_axis)).collect::<Result<_>>()?
    } else {
        vec![]
    };
    // standardisation group of every copy: (group of its take, kind of copy)
    let n = data.len();
    let mut keys: Vec<(usize, usize)> = (0..n).map(|i| (groups[i], 0)).collect();
    keys.extend((0..mirrored.len()).map(|i| (groups[i], 1)));
    let mut tempo: Vec<LabelledSequence> = Vec::new();
    if config.tempo_augment > 0.0 {
        for (si, ls) in data.iter().chain(&mirrored).enumerate() {
            for (ki, k) in [1.0 - config.tempo_augment, 1.0 + config.tempo_augment].into_iter().enumerate() {
                if k > 0.0 {
                    // played k times as fast: every time divided by k
                    let mut c = ls.clone();
                    c.seq.times.iter_mut().for_each(|t| *t /= k as f64);
                    tempo.push(c);
                    keys.push((groups[si % n], 2 + 2 * (si / n) + ki));
                }
            }
        }
    }
    let mut prepared = Vec::new();
    let mut prepared_keys = Vec::new();
    let (mut feature_dim, mut standardised) = (0, 0);
    for (ls, &key) in data.iter().chain(&mirrored).chain(&tempo).zip(&keys) {
        if ls.seq.joint_names != joint_names {
            return Err(PhasesError::Invalid(format!(
                "train: sequence {} has joints {:?}, the first has {:?}",
                ls.seq.name, ls.seq.joint_names, joint_names
            )));
        }
        ls.seq.validate()?;
        if ls.labels.len() != ls.seq.num_frames() {
            return Err(PhasesError::Invalid(format!(
                "train: sequence {} has {} labels for {} frames",
                ls.seq.name,
                ls.labels.len(),
                ls.seq.num_frames()
            )));
        }
        let r = ls.resample(config.fps);
        if r.seq.num_frames() < 2 {
            continue;
        }
        let (feats, f, f0) = unstandardised_features(&r.seq, &config.features, config.fps);
        (feature_dim, standardised) = (f, f0);
        let targets = r.labels.iter().map(|&p| config.task.class_of(p)).collect();
        prepared.push(Prepared { feats, targets, frames: r.seq.num_frames() });
        prepared_keys.push(key);
    }
    if prepared.is_empty() || feature_dim == 0 {
        return Err(PhasesError::Invalid("train: no usable frames (or no features selected)".into()));
    }
    if config.features.per_sequence && standardised > 0 {
        standardise_groups(&mut prepared, &prepared_keys, feature_dim, standardised);
    }
    let all: Vec<f32> = prepared.iter().flat_map(|p| p.feats.iter().copied()).collect();
    let (mean, std) = mean_std(&all, feature_dim);
    for p in &mut prepared {
        for row in p.feats.chunks_mut(feature_dim) {
            for k in 0..feature_dim {
                row[k] = (row[k] - mean[k]) / std[k];
            }
        }
    }
    // class weights (on the task's classes: for Stroke, 0 = stroke, 1 = no stroke)
    let nclass = config.task.classes().len();
    let mut counts = vec![0usize; nclass];
    for p in &prepared {
        for &t in &p.targets {
            counts[t] += 1;
        }
    }
    let total: usize = counts.iter().sum();
    let cw: Vec<f32> =
        counts
            .iter()
            .map(|&c| {
                if config.class_weighting && c > 0 {
                    ((total as f32) / (nclass as f32 * c as f32)).sqrt()
                } else {
                    1.0
                }
            })
            .collect();
    // windows
    let w = config.window;
    let mut windows: Vec<(usize, usize)> = Vec::new();
    for (si, p) in prepared.iter().enumerate() {
        if p.frames <= w {
            windows.push((si, 0));
            continue;
        }
        let mut s = 0;
        while s + w <= p.frames {
            windows.push((si, s));
            s += config.train_hop.max(1);
        }
        if s - config.train_hop.max(1) + w < p.frames {
            windows.push((si, p.frames - w));
        }
    }
    // parameters
    let dev = Device::Cpu;
    let mut rng = Rng::seeded(config.seed);
    let mut params = BTreeMap::new();
    let mut vars = Vec::new();
    for (name, shape) in param_shapes(feature_dim, config) {
        let v = init_param(&name, &shape, config.hidden, &mut rng);
        let var = Var::from_tensor(&Tensor::from_vec(v, shape, &dev)?)?;
        params.insert(name, var.as_tensor().clone());
        vars.push(var);
    }
    let mut opt = AdamW::new(
        vars,
        ParamsAdamW { lr: config.learning_rate, weight_decay: config.weight_decay, ..ParamsAdamW::default() },
    )?;
    let net = Net::new(&params, config);
    let mut epoch_loss = Vec::new();
    let mut steps = 0;
    let bsz = config.batch_size;
    for epoch in 0..config.epochs {
        let mut order: Vec<usize> = (0..windows.len()).collect();
        rng.shuffle(&mut order);
        let (mut sum, mut nb) = (0f32, 0usize);
        for chunk in order.chunks(bsz) {
            let b = chunk.len();
            let mut x = vec![0f32; w * b * feature_dim];
            let mut tw = vec![0f32; w * b * nclass.max(1)];
            let mut yb = vec![0f32; w * b];
            let mut wb = vec![0f32; w * b];
            for (bi, &wi) in chunk.iter().enumerate() {
                let (si, s0) = windows[wi];
                let p = &prepared[si];
                let scale = if config.scale_augment > 0.0 {
                    rng.range_f32(1.0 - config.scale_augment, 1.0 + config.scale_augment)
                } else {
                    1.0
                };
                for t in 0..w {
                    let fr = s0 + t;
                    if fr >= p.frames {
                        break;
                    }
                    let src = &p.feats[fr * feature_dim..(fr + 1) * feature_dim];
                    let dst = &mut x[(t * b + bi) * feature_dim..(t * b + bi + 1) * feature_dim];
                    for (d, s) in dst.iter_mut().zip(src) {
                        *d = s * scale;
                    }
                    if config.input_noise > 0.0 {
                        for d in dst.iter_mut() {
                            *d += config.input_noise * gauss(&mut rng);
                        }
                    }
                    let cls = p.targets[fr];
                    let wt = cw[cls];
                    // smoothed target: (1 - ε)·one-hot + ε / classes
                    let eps = config.label_smoothing;
                    let (on, off) = (1.0 - eps + eps / nclass as f32, eps / nclass as f32);
                    match config.task {
                        Task::Stroke => {
                            yb[t * b + bi] = if cls == 0 { on } else { off };
                        }
                        Task::FourClass => {
                            for c in 0..nclass {
                                let y = if c == cls { on } else { off };
                                tw[(t * b + bi) * nclass + c] = wt * y;
                            }
                        }
                    }
                    wb[t * b + bi] = wt;
                }
            }
            let xt = Tensor::from_vec(x, (w, b, feature_dim), &dev)?;
            let logits = net.forward(&xt, Some((&mut rng, config.dropout)))?;
            let mut losses = Vec::with_capacity(w);
            for (t, lg) in logits.iter().enumerate() {
                let l = match config.task {
                    Task::Stroke => {
                        let y = Tensor::from_vec(yb[t * b..(t + 1) * b].to_vec(), (b, 1), &dev)?;
                        let wt = Tensor::from_vec(wb[t * b..(t + 1) * b].to_vec(), (b, 1), &dev)?;
                        // stable BCE with logits: max(x,0) - x*y + log(1 + exp(-|x|))
                        let bce = lg.relu()?.sub(&lg.mul(&y)?)?.add(&(lg.abs()?.neg()?.exp()? + 1.0)?.log()?)?;
                        bce.mul(&wt)?.sum_all()?
                    }
                    Task::FourClass => {
                        let tgt =
                            Tensor::from_vec(tw[t * b * nclass..(t + 1) * b * nclass].to_vec(), (b, nclass), &dev)?;
                        candle_nn::ops::log_softmax(lg, 1)?.mul(&tgt)?.sum_all()?.neg()?
                    }
                };
                losses.push(l.unsqueeze(0)?);
            }
            let denom: f32 = wb.iter().sum::<f32>().max(1e-6);
            let loss = (Tensor::cat(&losses, 0)?.sum_all()? / denom as f64)?;
            opt.backward_step(&loss)?;
            let lv = loss.to_scalar::<f32>()?;
            if !lv.is_finite() {
                return Err(PhasesError::Invalid(format!("train: loss became {lv} at epoch {epoch}")));
            }
            sum += lv;
            nb += 1;
            steps += 1;
        }
        let el = sum / nb.max(1) as f32;
        if config.verbose {
            eprintln!("epoch {:>3}: loss {el:.4} ({:.1} s)", epoch + 1, start.elapsed().as_secs_f64());
        }
        epoch_loss.push(el);
    }
    // label statistics of the original takes (not the augmented copies)
    let original: Vec<Vec<usize>> = prepared.iter().take(data.len()).map(|p| p.targets.clone()).collect();
    let stats = LabelStats::count(&original, nclass);
    let durations = DurationStats::count(&original, nclass, DurationStats::max_steps(config.fps), &stats);
    // detach parameters from the optimiser's variables
    let params = params.into_iter().map(|(k, v)| Ok((k, v.detach()))).collect::<Result<BTreeMap<_, _>>>()?;
    Ok(PhaseModel {
        meta: ModelMeta { format: FORMAT.into(), config: config.clone(), joint_names, feature_dim },
        params,
        mean,
        std,
        stats: Some(stats),
        durations: Some(durations),
        train_report: Some(TrainReport {
            epoch_loss,
            windows: windows.len(),
            steps,
            seconds: start.elapsed().as_secs_f64(),
        }),
    })
}

// ------------------------------------------------------------------ model

/// The first member of an ensemble, or the error for an empty one.
fn ensemble_first(models: &[PhaseModel]) -> Result<&PhaseModel> {
    models.first().ok_or_else(|| PhasesError::Invalid("an ensemble of no models".into()))
}

/// Model-rate rows `p` of a sequence played `k` times as fast, mapped back onto the `n`
/// model-rate steps of the original by time: original step `i` (time `i / fps` after the
/// start) lies at step `i / k` of the copy; rows are interpolated linearly between the two
/// nearest steps (the last one beyond the copy's end). Empty for an empty `p`.
pub(crate) fn tempo_steps_back(p: &[Vec<f32>], n: usize, k: f64) -> Vec<Vec<f32>> {
    let Some(last) = p.len().checked_sub(1) else {
        return vec![];
    };
    (0..n)
        .map(|i| {
            let x = i as f64 / k;
            let j0 = (x.floor().max(0.0) as usize).min(last);
            let j1 = (j0 + 1).min(last);
            let w = (x - j0 as f64).clamp(0.0, 1.0) as f32;
            p[j0].iter().zip(&p[j1]).map(|(a, b)| (1.0 - w) * a + w * b).collect()
        })
        .collect()
}

/// `seq` played `k` times as fast (every time divided by `k`, as the training tempo copies);
/// `k = 1` is `seq` itself.
fn time_scaled(seq: &Sequence, k: f64) -> Sequence {
    let mut s = seq.clone();
    if k != 1.0 {
        s.times.iter_mut().for_each(|t| *t /= k);
    }
    s
}

fn argmax(r: &[f32]) -> usize {
    r.iter().enumerate().fold((0, f32::MIN), |b, (i, &v)| if v > b.1 { (i, v) } else { b }).0
}

impl PhaseModel {
    pub(crate) fn meta(&self) -> &ModelMeta {
        &self.meta
    }
    pub fn config(&self) -> &TrainConfig {
        &self.meta.config
    }
    pub fn task(&self) -> Task {
        self.meta.config.task
    }
    /// Class names in output order.
    pub fn classes(&self) -> &'static [&'static str] {
        self.meta.config.task.classes()
    }
    /// The joints the model expects, in order.
    pub fn joint_names(&self) -> &[String] {
        &self.meta.joint_names
    }

    /// Per-frame class probabilities for the frames of `seq` (each row sums to 1; for the
    /// stroke model `[p(stroke), 1 - p(stroke)]`). Windows of `window` steps with 50 %
    /// overlap, averaged with a tapered weight.
    pub fn predict_proba(&self, seq: &Sequence) -> Result<Vec<Vec<f32>>> {
        let (probs, at) = self.step_proba(seq)?;
        let nclass = self.classes().len();
        Ok(at.iter().map(|&i| probs.get(i).cloned().unwrap_or_else(|| vec![1.0 / nclass as f32; nclass])).collect())
    }

    /// Class probabilities at the model rate (`fps` of the configuration) over the span of
    /// `seq`, and for each frame of `seq` the index of its model-rate step. With
    /// [`TrainConfig::test_tempo`] they are the mean over the tempos of
    /// [`PhaseModel::prediction_tempos`].
    pub fn step_proba(&self, seq: &Sequence) -> Result<(Vec<Vec<f32>>, Vec<usize>)> {
        let tempos = self.prediction_tempos();
        self.step_proba_tta(seq, &tempos, &vec![None; tempos.len()])
    }

    /// The tempos prediction runs at: 1, then (with [`TrainConfig::test_tempo`] `a` > 0)
    /// `1 - a` and `1 + a`.
    pub fn prediction_tempos(&self) -> Vec<f64> {
        // in f32 first, as the training copies' factors
        let a = self.meta.config.test_tempo;
        if a > 0.0 && a < 1.0 {
            vec![1.0, (1.0 - a) as f64, (1.0 + a) as f64]
        } else {
            vec![1.0]
        }
    }

    /// Sets the test-time tempo augmentation ([`TrainConfig::test_tempo`]; a prediction
    /// setting, so it can be changed on a trained or loaded model).
    pub fn set_test_tempo(&mut self, a: f32) -> Result<()> {
        if !(0.0..1.0).contains(&a) {
            return Err(PhasesError::Invalid(format!("test_tempo {a} is not in [0, 1)")));
        }
        self.meta.config.test_tempo = a;
        Ok(())
    }

    /// Model-rate probabilities of `seq` averaged over `tempos` (the first must be 1): the
    /// sequence played `k` times as fast is predicted (standardised over `norms[i]` when
    /// given) and its steps are mapped back by time, original step `i` lying at step `i / k`
    /// (linear interpolation between the two nearest steps).
    fn step_proba_tta(
        &self,
        seq: &Sequence,
        tempos: &[f64],
        norms: &[Option<SeqNorm>],
    ) -> Result<(Vec<Vec<f32>>, Vec<usize>)> {
        let norm = |i: usize| norms.get(i).and_then(Option::as_ref);
        let (mut acc, at) = self.step_proba_with(seq, norm(0))?;
        if tempos.len() < 2 || acc.is_empty() {
            return Ok((acc, at));
        }
        for (ti, &k) in tempos.iter().enumerate().skip(1) {
            let (p, _) = self.step_proba_with(&time_scaled(seq, k), norm(ti))?;
            if p.is_empty() {
                continue;
            }
            let back = tempo_steps_back(&p, acc.len(), k);
            for (r, q) in acc.iter_mut().zip(&back) {
                r.iter_mut().zip(q).for_each(|(x, y)| *x += y);
            }
        }
        let k = tempos.len() as f32;
        acc.iter_mut().for_each(|r| r.iter_mut().for_each(|x| *x /= k));
        Ok((acc, at))
    }

    /// One pass of the network over `seq` ([`PhaseModel::step_proba`] without test-time
    /// tempo augmentation), with the per-sequence standardisation over `norm` (a group's
    /// statistics) instead of `seq`'s own.
    fn step_proba_with(&self, seq: &Sequence, norm: Option<&SeqNorm>) -> Result<(Vec<Vec<f32>>, Vec<usize>)> {
        seq.validate()?;
        if seq.joint_names != self.meta.joint_names {
            return Err(PhasesError::Invalid(format!(
                "sequence {} has joints {:?}; the model expects {:?}",
                seq.name, seq.joint_names, self.meta.joint_names
            )));
        }
        let cfg = &self.meta.config;
        let nclass = cfg.task.classes().len();
        if seq.num_frames() == 0 {
            return Ok((vec![], vec![]));
        }
        let r = seq.resample(cfg.fps);
        let n = r.num_frames();
        let probs20: Vec<Vec<f32>> = if n < 2 {
            vec![vec![1.0 / nclass as f32; nclass]; n]
        } else {
            let (mut feats, f) = raw_features(&r, &cfg.features, cfg.fps, norm);
            if f != self.meta.feature_dim {
                return Err(PhasesError::Invalid("feature size differs from the model's".into()));
            }
            for row in feats.chunks_mut(f) {
                for k in 0..f {
                    row[k] = (row[k] - self.mean[k]) / self.std[k];
                }
            }
            let w = cfg.window.min(n);
            let hop = (w / 2).max(1);
            let mut starts: Vec<usize> = (0..).map(|i| i * hop).take_while(|s| s + w <= n).collect();
            if starts.last().map(|s| s + w < n).unwrap_or(true) {
                starts.push(n - w);
            }
            let taper: Vec<f32> =
                (0..w).map(|t| (std::f32::consts::PI * (t as f32 + 0.5) / w as f32).sin() + 0.05).collect();
            let mut acc = vec![0f32; n * nclass];
            let mut wsum = vec![0f32; n];
            let net = Net::new(&self.params, cfg);
            for batch in starts.chunks(64) {
                let b = batch.len();
                let mut x = vec![0f32; w * b * f];
                for (bi, &s0) in batch.iter().enumerate() {
                    for t in 0..w {
                        let src = &feats[(s0 + t) * f..(s0 + t + 1) * f];
                        x[(t * b + bi) * f..(t * b + bi + 1) * f].copy_from_slice(src);
                    }
                }
                let xt = Tensor::from_vec(x, (w, b, f), &Device::Cpu)?;
                let logits = net.forward(&xt, None)?;
                for (t, lg) in logits.iter().enumerate() {
                    let p: Vec<Vec<f32>> = match cfg.task {
                        Task::Stroke => candle_nn::ops::sigmoid(lg)?.to_vec2::<f32>()?,
                        Task::FourClass => candle_nn::ops::softmax(lg, 1)?.to_vec2::<f32>()?,
                    };
                    for (bi, &s0) in batch.iter().enumerate() {
                        let fr = s0 + t;
                        let row = &p[bi];
                        match cfg.task {
                            Task::Stroke => {
                                let ps = row.first().copied().unwrap_or(0.5);
                                acc[fr * nclass] += taper[t] * ps;
                                acc[fr * nclass + 1] += taper[t] * (1.0 - ps);
                            }
                            Task::FourClass => {
                                for c in 0..nclass {
                                    acc[fr * nclass + c] += taper[t] * row.get(c).copied().unwrap_or(0.0);
                                }
                            }
                        }
                        wsum[fr] += taper[t];
                    }
                }
            }
            (0..n).map(|i| (0..nclass).map(|c| acc[i * nclass + c] / wsum[i].max(1e-9)).collect()).collect()
        };
        let t0 = r.times.first().copied().unwrap_or(0.0);
        let at = seq
            .times
            .iter()
            .map(|&t| (((t - t0) * cfg.fps).round().max(0.0) as usize).min(probs20.len().saturating_sub(1)))
            .collect();
        Ok((probs20, at))
    }

    /// The training label statistics stored with the model (`None` for older files).
    pub fn label_stats(&self) -> Option<&LabelStats> {
        self.stats.as_ref()
    }

    /// The training segment-duration distributions stored with the model (`None` for files
    /// written before they were stored).
    pub fn duration_stats(&self) -> Option<&DurationStats> {
        self.durations.as_ref()
    }

    /// Labels (class indices) of model-rate probabilities by the configured [`Decode`].
    pub fn decode(&self, probs: &[Vec<f32>]) -> Vec<usize> {
        let cfg = &self.meta.config;
        match (cfg.decode, &self.stats, &self.durations) {
            (Decode::Hsmm, Some(st), Some(du)) => du.decode(st, probs, cfg.prior_power),
            // (Hsmm without durations cannot be loaded; a model built in memory has both)
            (Decode::Viterbi | Decode::Hsmm, Some(st), _) => {
                st.viterbi_min_duration(probs, cfg.prior_power, cfg.min_duration)
            }
            _ => probs.iter().map(|r| argmax(r)).collect(),
        }
    }

    /// Per-frame class indices for the frames of `seq`: the model-rate probabilities decoded
    /// by the configured [`Decode`] (argmax: for the stroke model `p(stroke) > 0.5` → 0).
    pub fn predict_indices(&self, seq: &Sequence) -> Result<Vec<usize>> {
        PhaseModel::predict_ensemble(std::slice::from_ref(self), seq)
    }

    /// Per-frame class indices of an ensemble: the model-rate probabilities of `models` (same
    /// task and rate) averaged, then decoded as the first model's configuration says.
    pub fn predict_ensemble(models: &[PhaseModel], seq: &Sequence) -> Result<Vec<usize>> {
        let first = ensemble_first(models)?;
        if models.iter().any(|m| m.task() != first.task() || m.config().fps != first.config().fps) {
            return Err(PhasesError::Invalid("ensemble members differ in task or rate".into()));
        }
        let tempos = first.prediction_tempos();
        PhaseModel::ensemble_labels(models, seq, &tempos, &vec![None; tempos.len()])
    }

    /// The ensemble's decoded per-frame labels of `seq` (members checked by the caller) at
    /// the first member's prediction tempos, standardised per sequence over `norms[i]` (the
    /// group's statistics at tempo `i`) when given.
    fn ensemble_labels(
        models: &[PhaseModel],
        seq: &Sequence,
        tempos: &[f64],
        norms: &[Option<SeqNorm>],
    ) -> Result<Vec<usize>> {
        let first = ensemble_first(models)?;
        let (mut acc, at) = first.step_proba_tta(seq, tempos, norms)?;
        for m in &models[1..] {
            let (p, _) = m.step_proba_tta(seq, tempos, norms)?;
            for (r, q) in acc.iter_mut().zip(&p) {
                r.iter_mut().zip(q).for_each(|(x, y)| *x += y);
            }
        }
        let k = models.len() as f32;
        acc.iter_mut().for_each(|r| r.iter_mut().for_each(|x| *x /= k));
        let lab = first.decode(&acc);
        Ok(at.iter().map(|&i| lab.get(i).copied().unwrap_or(0)).collect())
    }

    /// Per-frame class indices of an ensemble for each of the takes `seqs`, which are
    /// standardised together over all their frames (per-user standardisation: for a model
    /// trained by [`train_grouped`] on users' takes, `seqs` are all takes of the user to
    /// label). Otherwise as [`PhaseModel::predict_ensemble`]; members must share the task,
    /// rate and features. With test-time tempo augmentation each tempo's copies of the takes
    /// are standardised together.
    pub fn predict_ensemble_grouped(models: &[PhaseModel], seqs: &[Sequence]) -> Result<Vec<Vec<usize>>> {
        let cfg = ensemble_first(models)?.config();
        let differs =
            |m: &PhaseModel| m.task() != cfg.task || m.config().fps != cfg.fps || m.config().features != cfg.features;
        if models.iter().any(differs) {
            return Err(PhasesError::Invalid("ensemble members differ in task, rate or features".into()));
        }
        for s in seqs {
            s.validate()?;
            if s.joint_names != *models[0].joint_names() {
                return Err(PhasesError::Invalid(format!(
                    "sequence {} has joints {:?}; the model expects {:?}",
                    s.name,
                    s.joint_names,
                    models[0].joint_names()
                )));
            }
        }
        // the group's statistics (none if no take has 2 model-rate frames: each then
        // standardises itself, as it would alone)
        let tempos = models[0].prediction_tempos();
        let norms: Vec<Option<SeqNorm>> = tempos
            .iter()
            .map(|&k| {
                let scaled: Vec<Sequence> = seqs.iter().map(|s| time_scaled(s, k)).collect();
                group_norm(scaled.iter(), cfg)
            })
            .collect();
        seqs.iter().map(|s| PhaseModel::ensemble_labels(models, s, &tempos, &norms)).collect()
    }

    /// Per-frame class names (see [`Task::classes`]) for the frames of `seq`.
    pub fn predict(&self, seq: &Sequence) -> Result<Vec<String>> {
        let cl = self.classes();
        Ok(self.predict_indices(seq)?.into_iter().map(|i| cl[i].to_string()).collect())
    }

    /// Writes weights, normalisation (`norm.mean`, `norm.std`) and configuration (JSON in the
    /// safetensors metadata under `ggflow_phases`). The file appears under its name only when
    /// complete.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        let meta = serde_json::to_string(&self.meta).map_err(|e| model_file_err(path, e))?;
        write_safetensors(path, self.tensor_blobs("")?, META_KEY, meta)
    }

    /// This model's tensors (little-endian F32), named with `prefix`.
    pub(crate) fn tensor_blobs(&self, prefix: &str) -> Result<Vec<TensorBlob>> {
        let f32_bytes = |v: &mut dyn Iterator<Item = f32>| v.flat_map(f32::to_le_bytes).collect::<Vec<u8>>();
        let mut blobs: Vec<TensorBlob> = Vec::new();
        for (k, t) in &self.params {
            let v = t.flatten_all()?.to_vec1::<f32>()?;
            blobs.push((format!("{prefix}{k}"), t.dims().to_vec(), f32_bytes(&mut v.into_iter())));
        }
        if let Some(st) = &self.stats {
            let nc = st.prior.len();
            let trans = f32_bytes(&mut st.trans.iter().flatten().copied());
            blobs.push((format!("{prefix}hmm.trans"), vec![nc, nc], trans));
            blobs.push((format!("{prefix}hmm.prior"), vec![nc], f32_bytes(&mut st.prior.iter().copied())));
        }
        if let Some(du) = &self.durations {
            let pmf = f32_bytes(&mut du.pmf.iter().flatten().copied());
            blobs.push((format!("{prefix}{DUR_KEY}"), vec![du.pmf.len(), du.max()], pmf));
        }
        for (k, v) in [("norm.mean", &self.mean), ("norm.std", &self.std)] {
            blobs.push((format!("{prefix}{k}"), vec![v.len()], f32_bytes(&mut v.iter().copied())));
        }
        Ok(blobs)
    }

    /// Reads a model written by [`PhaseModel::save`].
    pub fn load(path: impl AsRef<Path>) -> Result<PhaseModel> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|e| crate::error::io_err(path, e))?;
        PhaseModel::from_bytes(&bytes, &path.display().to_string())
    }

    /// [`PhaseModel::load`] from bytes; `source` names the input in errors. An ensemble file
    /// (from [`PhaseEnsemble::save`]) is an error here: read it with [`PhaseEnsemble::from_bytes`].
    pub fn from_bytes(bytes: &[u8], source: &str) -> Result<PhaseModel> {
        let merr = |m: String| PhasesError::ModelFile { file: source.to_string(), msg: m };
        let st = safetensors::SafeTensors::deserialize(bytes).map_err(|e| merr(e.to_string()))?;
        let (_, md) = safetensors::SafeTensors::read_metadata(bytes).map_err(|e| merr(e.to_string()))?;
        let md = md.metadata().as_ref();
        if md.is_some_and(|m| m.contains_key(ENSEMBLE_KEY)) {
            return Err(merr("an ensemble of phase models: read it as an ensemble".into()));
        }
        let meta_json = md
            .and_then(|m| m.get(META_KEY))
            .ok_or_else(|| merr(format!("no `{META_KEY}` metadata: not a ggflow phase model")))?;
        let meta: ModelMeta = serde_json::from_str(meta_json).map_err(|e| merr(format!("metadata: {e}")))?;
        PhaseModel::from_tensors(&st, meta, "", source)
    }

    /// The model stored under `prefix` in `st`, described by `meta`.
    pub(crate) fn from_tensors(
        st: &safetensors::SafeTensors,
        meta: ModelMeta,
        prefix: &str,
        source: &str,
    ) -> Result<PhaseModel> {
        let merr = |m: String| PhasesError::ModelFile { file: source.to_string(), msg: m };
        if meta.format != FORMAT {
            return Err(merr(format!("format {:?}, expected {FORMAT:?}", meta.format)));
        }
        let read = |k: &str, shape: &[usize]| -> Result<Vec<f32>> {
            let k = format!("{prefix}{k}");
            let v = st.tensor(&k).map_err(|e| merr(format!("{k}: {e}")))?;
            if v.dtype() != safetensors::Dtype::F32 || v.shape() != shape {
                return Err(merr(format!("{k}: {:?} {:?}, expected F32 {shape:?}", v.dtype(), v.shape())));
            }
            Ok(v.data().chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect())
        };
        let has = |k: &str| st.tensor(&format!("{prefix}{k}"));
        let cfg = &meta.config;
        cfg.check_architecture().map_err(|e| merr(format!("configuration: {e}")))?;
        let mut params = BTreeMap::new();
        for (name, shape) in param_shapes(meta.feature_dim, cfg) {
            let v = read(&name, &shape)?;
            params.insert(name, Tensor::from_vec(v, shape, &Device::Cpu)?);
        }
        let nc = cfg.task.classes().len();
        let stats = match (has("hmm.trans"), has("hmm.prior")) {
            (Ok(_), Ok(_)) => {
                let t = read("hmm.trans", &[nc, nc])?;
                Some(LabelStats { trans: t.chunks(nc).map(|r| r.to_vec()).collect(), prior: read("hmm.prior", &[nc])? })
            }
            _ => None,
        };
        if let Some(s) = &stats {
            s.check(nc).map_err(&merr)?;
        }
        let durations = match has(DUR_KEY) {
            Ok(v) => {
                let shape = v.shape().to_vec();
                if shape.len() != 2 || shape[0] != nc || shape[1] == 0 || shape[1] > MAX_DUR_STEPS {
                    return Err(merr(format!("{DUR_KEY}: shape {shape:?}, expected [{nc}, 1..={MAX_DUR_STEPS}]")));
                }
                let flat = read(DUR_KEY, &shape)?;
                let du = DurationStats { pmf: flat.chunks(shape[1]).map(<[f32]>::to_vec).collect() };
                du.check(nc).map_err(|e| merr(format!("{DUR_KEY}: {e}")))?;
                Some(du)
            }
            Err(_) => None,
        };
        if matches!(cfg.decode, Decode::Viterbi | Decode::Hsmm) && stats.is_none() {
            return Err(merr(format!(
                "the configuration asks for {:?} decoding but the file holds no \
                 `hmm.trans` / `hmm.prior`",
                cfg.decode
            )));
        }
        if cfg.decode == Decode::Hsmm && durations.is_none() {
            return Err(merr(format!("the configuration asks for HSMM decoding but the file holds no `{DUR_KEY}`")));
        }
        let mean = read("norm.mean", &[meta.feature_dim])?;
        let std = read("norm.std", &[meta.feature_dim])?;
        if std.iter().any(|s| !s.is_finite() || *s <= 0.0) {
            return Err(merr("norm.std holds non-positive values".into()));
        }
        Ok(PhaseModel { meta, params, mean, std, stats, durations, train_report: None })
    }
}
