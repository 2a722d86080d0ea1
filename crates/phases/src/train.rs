//! Training (thesis ch. 5.3): the takes and their augmented copies resampled to the model rate,
//! per-frame features standardised per take (or per group of takes) and normalised over the
//! training set, overlapping windows, AdamW on the (optionally class-weighted, label-smoothed)
//! per-step loss. Seeded: one RNG draws, in order, the initial weights, then per epoch the
//! window order and per batch the experimental scale/noise draws and the dropout masks, so runs
//! reproduce. The label statistics of the original takes are stored for decoding.

use crate::augment::{add_noise, training_copies, window_scale, StandardisationKey};
use crate::config::{Task, TrainConfig};
use crate::decode::LabelStats;
use crate::error::{PhasesError, Result};
use crate::features::{mean_std, seq_norm, standardise, unstandardised_features};
use crate::hsmm::DurationStats;
use crate::model::{ModelMeta, PhaseModel, TrainReport};
use crate::network::{init_params, Net};
use crate::sequence::LabelledSequence;
use candle_core::{Device, Tensor};
use candle_nn::AdamW;
use ggflow_nn::{optim, Rng};
use std::collections::BTreeMap;
use std::time::Instant;

/// A take (or augmented copy) at the model rate, ready for training: features (frames ×
/// feature size, row-major) and per-frame class targets.
struct Prepared {
    feats: Vec<f32>,
    targets: Vec<usize>,
    frames: usize,
}

/// Trains a phase classifier on labelled sequences (any frame rate; resampled to
/// `config.fps`). All sequences must have the same joints. Each take is standardised on its
/// own ([`crate::FeatureConfig::per_sequence`]).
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
    let joint_names = check_request(data, groups, config)?;
    let (copies, keys) = training_copies(data, groups, config)?;
    let (mut prepared, feature_dim) = prepare(data.iter().chain(&copies), &keys, &joint_names, config)?;
    let (mean, std) = normalise(&mut prepared, feature_dim);
    let nclass = config.task.classes().len();
    let set = TrainingSet {
        class_weights: class_weights(&prepared, nclass, config.class_weighting),
        windows: windows(&prepared, config.window, config.train_hop),
        prepared,
        feature_dim,
        nclass,
    };
    let mut rng = Rng::seeded(config.seed);
    let (params, vars) = init_params(feature_dim, config, &mut rng)?;
    let mut opt = optim::adamw(vars, config.learning_rate, config.weight_decay)?;
    let net = Net::new(&params, config);
    let mut epoch_loss = Vec::new();
    let mut steps = 0;
    for epoch in 0..config.epochs {
        let (el, batches) = set.epoch(&net, &mut opt, &mut rng, config, epoch)?;
        steps += batches;
        if config.verbose {
            eprintln!("epoch {:>3}: loss {el:.4} ({:.1} s)", epoch + 1, start.elapsed().as_secs_f64());
        }
        epoch_loss.push(el);
    }
    // label statistics of the original takes (not the augmented copies)
    let original: Vec<Vec<usize>> = set.prepared.iter().take(data.len()).map(|p| p.targets.clone()).collect();
    let stats = LabelStats::count(&original, nclass);
    let durations = DurationStats::count(&original, nclass, DurationStats::max_steps(config.fps), &stats);
    // detach parameters from the optimiser's variables
    let params = params.into_iter().map(|(k, v)| Ok((k, v.detach()))).collect::<Result<BTreeMap<_, _>>>()?;
    Ok(PhaseModel {
        meta: ModelMeta::new(config.clone(), joint_names, feature_dim),
        params,
        mean,
        std,
        stats: Some(stats),
        durations: Some(durations),
        train_report: Some(TrainReport {
            epoch_loss,
            windows: set.windows.len(),
            steps,
            seconds: start.elapsed().as_secs_f64(),
        }),
    })
}

/// Checks what training is asked to do (sequences present, one group entry per take, sizes and
/// rates positive, dropout and label smoothing in [0, 1), a valid architecture); returns the
/// joint names of the first take, which all takes must share.
fn check_request(data: &[LabelledSequence], groups: &[usize], config: &TrainConfig) -> Result<Vec<String>> {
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
    Ok(first.seq.joint_names.clone())
}

/// The takes and copies `seqs` (standardisation keys `keys`, in the same order) checked,
/// resampled to the model rate, their features computed and, with
/// [`crate::FeatureConfig::per_sequence`], standardised per key ([`standardise_groups`]).
/// Takes of fewer than 2 model-rate frames are left out. Returns them with the feature size.
fn prepare<'a>(
    seqs: impl Iterator<Item = &'a LabelledSequence>,
    keys: &[StandardisationKey],
    joint_names: &[String],
    config: &TrainConfig,
) -> Result<(Vec<Prepared>, usize)> {
    let mut prepared = Vec::new();
    let mut prepared_keys = Vec::new();
    let (mut feature_dim, mut standardised) = (0, 0);
    for (ls, &key) in seqs.zip(keys) {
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
        let (feats, f, f0) = unstandardised_features(&r.seq, config);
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
    Ok((prepared, feature_dim))
}

/// The per-sequence standardisation of training copies: the copies with equal keys are
/// standardised over all their frames together.
fn standardise_groups(prepared: &mut [Prepared], keys: &[StandardisationKey], f: usize, f0: usize) {
    let mut distinct: Vec<StandardisationKey> = keys.to_vec();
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

/// The model's feature normalisation: mean and standard deviation of every feature over all
/// frames of `prepared`, which are normalised by them. Returns `(mean, std)`.
fn normalise(prepared: &mut [Prepared], feature_dim: usize) -> (Vec<f32>, Vec<f32>) {
    let all: Vec<f32> = prepared.iter().flat_map(|p| p.feats.iter().copied()).collect();
    let (mean, std) = mean_std(&all, feature_dim);
    for p in prepared {
        for row in p.feats.chunks_mut(feature_dim) {
            for k in 0..feature_dim {
                row[k] = (row[k] - mean[k]) / std[k];
            }
        }
    }
    (mean, std)
}

/// Loss weight of every class (on the task's classes: for Stroke, 0 = stroke, 1 = no stroke):
/// with `weighting` the inverse square root of its frequency relative to uniform, else 1.
fn class_weights(prepared: &[Prepared], nclass: usize, weighting: bool) -> Vec<f32> {
    let mut counts = vec![0usize; nclass];
    for p in prepared {
        for &t in &p.targets {
            counts[t] += 1;
        }
    }
    let total: usize = counts.iter().sum();
    counts
        .iter()
        .map(|&c| if weighting && c > 0 { ((total as f32) / (nclass as f32 * c as f32)).sqrt() } else { 1.0 })
        .collect()
}

/// Training windows `(take, first step)`: every `hop` steps, plus one ending at the take's
/// last step where the hops miss it; a take no longer than `w` is one window from step 0.
fn windows(prepared: &[Prepared], w: usize, hop: usize) -> Vec<(usize, usize)> {
    let mut windows: Vec<(usize, usize)> = Vec::new();
    for (si, p) in prepared.iter().enumerate() {
        if p.frames <= w {
            windows.push((si, 0));
            continue;
        }
        let mut s = 0;
        while s + w <= p.frames {
            windows.push((si, s));
            s += hop.max(1);
        }
        if s - hop.max(1) + w < p.frames {
            windows.push((si, p.frames - w));
        }
    }
    windows
}

/// What the epochs run over.
struct TrainingSet {
    prepared: Vec<Prepared>,
    windows: Vec<(usize, usize)>,
    class_weights: Vec<f32>,
    feature_dim: usize,
    nclass: usize,
}

/// One batch of windows, time-major (step `t`, window `bi` at `t * b + bi`).
struct Batch {
    /// Windows in the batch.
    b: usize,
    /// Inputs, `window × b × feature_dim` (taken by the forward pass).
    x: Vec<f32>,
    /// 4-class: weighted smoothed targets, `window × b × classes`.
    tw: Vec<f32>,
    /// Stroke model: smoothed targets, `window × b`.
    yb: Vec<f32>,
    /// Loss weight of every step (its class's weight; 0 past a take's end).
    wb: Vec<f32>,
}

impl TrainingSet {
    /// One epoch: the windows shuffled, then one optimiser step per batch. Returns the mean
    /// batch loss and the number of batches.
    fn epoch(
        &self,
        net: &Net,
        opt: &mut AdamW,
        rng: &mut Rng,
        config: &TrainConfig,
        epoch: usize,
    ) -> Result<(f32, usize)> {
        let dev = Device::Cpu;
        let w = config.window;
        let mut order: Vec<usize> = (0..self.windows.len()).collect();
        rng.shuffle(&mut order);
        let (mut sum, mut nb) = (0f32, 0usize);
        for chunk in order.chunks(config.batch_size) {
            let mut batch = self.batch(chunk, rng, config);
            let xt = Tensor::from_vec(std::mem::take(&mut batch.x), (w, batch.b, self.feature_dim), &dev)?;
            let logits = net.forward(&xt, Some((&mut *rng, config.dropout)))?;
            let loss = batch.loss(&logits, config.task, self.nclass, &dev)?;
            let lv = optim::step(opt, &loss)?;
            if !lv.is_finite() {
                return Err(PhasesError::Invalid(format!("train: loss became {lv} at epoch {epoch}")));
            }
            sum += lv;
            nb += 1;
        }
        Ok((sum / nb.max(1) as f32, nb))
    }

    /// The batch of the windows `chunk` (indices into `windows`): inputs (scaled and noised by
    /// the experimental augmentations, drawing from `rng`), smoothed targets and weights.
    fn batch(&self, chunk: &[usize], rng: &mut Rng, config: &TrainConfig) -> Batch {
        let (w, b, f, nclass) = (config.window, chunk.len(), self.feature_dim, self.nclass);
        let ex = &config.experimental;
        let mut x = vec![0f32; w * b * f];
        let mut tw = vec![0f32; w * b * nclass.max(1)];
        let mut yb = vec![0f32; w * b];
        let mut wb = vec![0f32; w * b];
        for (bi, &wi) in chunk.iter().enumerate() {
            let (si, s0) = self.windows[wi];
            let p = &self.prepared[si];
            let scale = window_scale(rng, ex.scale_augment);
            for t in 0..w {
                let fr = s0 + t;
                if fr >= p.frames {
                    break;
                }
                let src = &p.feats[fr * f..(fr + 1) * f];
                let dst = &mut x[(t * b + bi) * f..(t * b + bi + 1) * f];
                for (d, s) in dst.iter_mut().zip(src) {
                    *d = s * scale;
                }
                add_noise(dst, ex.input_noise, rng);
                let cls = p.targets[fr];
                let wt = self.class_weights[cls];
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
        Batch { b, x, tw, yb, wb }
    }
}

impl Batch {
    /// The batch loss of per-step `logits` (one (b, outputs) tensor per step): weighted binary
    /// cross-entropy (stroke model) or cross-entropy against the weighted smoothed targets
    /// (4-class), summed over steps and windows and divided by the summed weights.
    fn loss(&self, logits: &[Tensor], task: Task, nclass: usize, dev: &Device) -> Result<Tensor> {
        let b = self.b;
        let mut losses = Vec::with_capacity(logits.len());
        for (t, lg) in logits.iter().enumerate() {
            let l = match task {
                Task::Stroke => {
                    let y = Tensor::from_vec(self.yb[t * b..(t + 1) * b].to_vec(), (b, 1), dev)?;
                    let wt = Tensor::from_vec(self.wb[t * b..(t + 1) * b].to_vec(), (b, 1), dev)?;
                    // stable BCE with logits: max(x,0) - x*y + log(1 + exp(-|x|))
                    let bce = lg.relu()?.sub(&lg.mul(&y)?)?.add(&(lg.abs()?.neg()?.exp()? + 1.0)?.log()?)?;
                    bce.mul(&wt)?.sum_all()?
                }
                Task::FourClass => {
                    let tgt =
                        Tensor::from_vec(self.tw[t * b * nclass..(t + 1) * b * nclass].to_vec(), (b, nclass), dev)?;
                    candle_nn::ops::log_softmax(lg, 1)?.mul(&tgt)?.sum_all()?.neg()?
                }
            };
            losses.push(l.unsqueeze(0)?);
        }
        let denom: f32 = self.wb.iter().sum::<f32>().max(1e-6);
        Ok((Tensor::cat(&losses, 0)?.sum_all()? / denom as f64)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Decode, Experimental};
    use crate::error::PhasesError;
    use crate::fscore::FScores;
    use crate::sequence::Sequence;
    use crate::test_support::{saved_in_temp, synthetic, tiny};

    #[test]
    fn stroke_model_learns_velocity() {
        let train_set = vec![synthetic(1, 60.0)];
        let test = synthetic(2, 30.0);
        let model = train(&train_set, &tiny(Task::Stroke)).expect("train");
        let rep = model.train_report.clone().expect("report");
        assert!(rep.epoch_loss.last() < rep.epoch_loss.first(), "{:?}", rep.epoch_loss);
        let pred = model.predict(&test.seq).expect("predict");
        assert_eq!(pred.len(), test.seq.num_frames());
        let f = FScores::compute(&Task::Stroke.labels(&test.labels), &pred).expect("f");
        eprintln!("synthetic stroke: {}", serde_json::to_string(&f).unwrap_or_default());
        assert!(f.f_scores["stroke"] > 0.9, "{f:?}");

        // save / load round trip gives identical probabilities
        let (dir, path) = saved_in_temp(&model, "test", "stroke");
        let back = PhaseModel::load(&path).expect("load");
        assert_eq!(back.config(), model.config());
        assert_eq!(back.predict_proba(&test.seq).expect("p"), model.predict_proba(&test.seq).expect("p"));
        assert_eq!(model.config().decode, Decode::Viterbi);
        assert!(model.label_stats().is_some());
        assert_eq!(back.label_stats(), model.label_stats());
        assert_eq!(back.predict(&test.seq).expect("p"), model.predict(&test.seq).expect("p"));
        // not a model
        std::fs::write(dir.join("junk.safetensors"), b"junk").expect("write");
        assert!(matches!(PhaseModel::load(dir.join("junk.safetensors")), Err(PhasesError::ModelFile { .. })));
        let _ = std::fs::remove_dir_all(&dir);

        // wrong joints
        let mut other = test.seq.clone();
        other.joint_names = vec!["x".into(), "y".into()];
        assert!(model.predict(&other).is_err());
    }

    #[test]
    fn four_class_deterministic() {
        let train_set = vec![synthetic(3, 40.0)];
        let test = synthetic(4, 20.0);
        let mut cfg = tiny(Task::FourClass);
        cfg.epochs = 3;
        cfg.dropout = 0.1;
        cfg.features.positions = true;
        let m1 = train(&train_set, &cfg).expect("train");
        let m2 = train(&train_set, &cfg).expect("train");
        let p1 = m1.predict_proba(&test.seq).expect("p");
        assert_eq!(p1, m2.predict_proba(&test.seq).expect("p"));
        assert!(p1.iter().all(|r| r.len() == 4 && (r.iter().sum::<f32>() - 1.0).abs() < 1e-4));
        let labels = m1.predict(&test.seq).expect("predict");
        assert!(labels.iter().all(|l| Task::FourClass.classes().contains(&l.as_str())));
        // a short sequence (shorter than a window) still predicts
        let short = Sequence {
            times: test.seq.times[..20].to_vec(),
            positions: test.seq.positions[..40].to_vec(),
            ..test.seq.clone()
        };
        assert_eq!(m1.predict(&short).expect("short").len(), 20);
    }

    #[test]
    fn train_rejects_mixed_joints() {
        let a = synthetic(1, 5.0);
        let mut b = synthetic(2, 5.0);
        b.seq.joint_names = vec!["x".into(), "y".into()];
        assert!(train(&[a, b], &tiny(Task::Stroke)).is_err());
        assert!(train(&[], &tiny(Task::Stroke)).is_err());
    }

    #[test]
    fn conv_front_and_stacked_lstm_round_trip() {
        let train_set = vec![synthetic(5, 20.0)];
        let test = synthetic(6, 10.0);
        let mut cfg = tiny(Task::FourClass);
        cfg.epochs = 2;
        cfg.experimental.conv_kernel = 5;
        cfg.experimental.lstm_layers = 2;
        cfg.label_smoothing = 0.1;
        cfg.min_duration = 3;
        let model = train(&train_set, &cfg).expect("train");
        let (dir, path) = saved_in_temp(&model, "conv", "conv");
        let back = PhaseModel::load(&path).expect("load");
        let _ = std::fs::remove_dir_all(&dir);
        assert_eq!(back.config(), model.config());
        assert_eq!(back.predict_proba(&test.seq).expect("p"), model.predict_proba(&test.seq).expect("p"));
        assert_eq!(model.predict(&test.seq).expect("p").len(), test.seq.num_frames());
        // invalid shapes are typed errors
        for bad in [
            TrainConfig { experimental: Experimental { conv_kernel: 4, ..cfg.experimental }, ..cfg.clone() },
            TrainConfig { experimental: Experimental { lstm_layers: 0, ..cfg.experimental }, ..cfg.clone() },
            TrainConfig { label_smoothing: 1.0, ..cfg.clone() },
        ] {
            assert!(matches!(train(&train_set, &bad), Err(PhasesError::Invalid(_))));
        }
    }

    #[test]
    fn grouped_standardisation() {
        let takes = vec![synthetic(10, 12.0), synthetic(11, 12.0)];
        let mut cfg = tiny(Task::Stroke);
        cfg.epochs = 1;
        // one group per take is the per-take standardisation of `train`
        let per_take = train(&takes, &cfg).expect("train");
        let same = train_grouped(&takes, &[0, 1], &cfg).expect("train");
        let test = synthetic(12, 8.0);
        assert_eq!(same.predict_proba(&test.seq).expect("p"), per_take.predict_proba(&test.seq).expect("p"));
        // a group of one take is that take standardised on its own
        let one =
            PhaseModel::predict_ensemble_grouped(std::slice::from_ref(&per_take), std::slice::from_ref(&test.seq))
                .expect("grouped");
        assert_eq!(one, vec![per_take.predict_indices(&test.seq).expect("p")]);
        // standardising the two takes together changes the model
        let user = train_grouped(&takes, &[0, 0], &cfg).expect("train");
        assert_ne!(user.predict_proba(&test.seq).expect("p"), per_take.predict_proba(&test.seq).expect("p"));
        // a takes' group: one label sequence per take, of its length
        let mut quiet = synthetic(13, 8.0);
        quiet.seq.positions.iter_mut().for_each(|p| p.iter_mut().for_each(|x| *x *= 0.2));
        let seqs = vec![test.seq.clone(), quiet.seq.clone()];
        let both = PhaseModel::predict_ensemble_grouped(std::slice::from_ref(&user), &seqs).expect("grouped");
        assert_eq!(both.len(), 2);
        assert!(both.iter().zip(&seqs).all(|(l, s)| l.len() == s.num_frames()));
        // errors: wrong group count, no models, wrong joints
        assert!(matches!(train_grouped(&takes, &[0], &cfg), Err(PhasesError::Invalid(_))));
        assert!(PhaseModel::predict_ensemble_grouped(&[], &seqs).is_err());
        let mut other = test.seq.clone();
        other.joint_names = vec!["x".into(), "y".into()];
        assert!(PhaseModel::predict_ensemble_grouped(std::slice::from_ref(&user), &[other]).is_err());
    }

    /// `ls` with joints named as two hands and an unpaired joint (the hands' tracks of
    /// [`synthetic`], a head that drifts).
    fn two_handed(ls: &LabelledSequence) -> LabelledSequence {
        let mut pos = Vec::new();
        for (f, p) in ls.seq.positions.chunks(2).enumerate() {
            pos.extend_from_slice(p);
            pos.push([0.01 * (f as f32 * 0.1).sin(), 0.5, 0.02]);
        }
        let seq = Sequence {
            joint_names: vec!["left_hand".into(), "right_hand".into(), "head".into()],
            positions: pos,
            ..ls.seq.clone()
        };
        LabelledSequence::new(seq, ls.labels.clone()).expect("labelled")
    }

    /// `seq` with its left/right tracks swapped (joint names kept), the lateral x negated too
    /// when `mirror`.
    fn swapped(seq: &Sequence, mirror: bool) -> Sequence {
        let mut s = seq.clone();
        for row in s.positions.chunks_mut(3) {
            row.swap(0, 1);
            if mirror {
                row.iter_mut().for_each(|p| p[0] = -p[0]);
            }
        }
        s
    }

    #[test]
    fn hand_invariant_features_ignore_which_hand() {
        let train_set = vec![two_handed(&synthetic(16, 20.0))];
        let test = two_handed(&synthetic(17, 12.0)).seq;
        let mut cfg = tiny(Task::FourClass);
        cfg.epochs = 1;
        cfg.features.speeds = true;
        cfg.features.accelerations = true;
        let plain = train(&train_set, &cfg).expect("train");
        cfg.experimental.hand_invariant = true;
        let inv = train(&train_set, &cfg).expect("train");
        let p = inv.predict_proba(&test).expect("p");
        // exactly the same when the hands' tracks swap, and for the mirror image
        assert_eq!(inv.predict_proba(&swapped(&test, false)).expect("p"), p);
        assert_eq!(inv.predict_proba(&swapped(&test, true)).expect("p"), p);
        assert_eq!(inv.predict(&swapped(&test, true)).expect("p"), inv.predict(&test).expect("p"));
        // training on the swapped take gives the same model
        let sw =
            LabelledSequence::new(swapped(&train_set[0].seq, false), train_set[0].labels.clone()).expect("labelled");
        let inv_sw = train(&[sw], &cfg).expect("train");
        assert_eq!(inv_sw.predict_proba(&test).expect("p"), p);
        // ... which the per-hand features are not
        assert_ne!(plain.predict_proba(&swapped(&test, false)).expect("p"), plain.predict_proba(&test).expect("p"));
        // the setting is stored; without pairs (other joint names) only the lateral coordinates
        // become absolute values: nothing changes where they are never negative (z here)
        let (dir, path) = saved_in_temp(&inv, "hand", "inv");
        let back = PhaseModel::load(&path).expect("load");
        assert!(back.config().experimental.hand_invariant);
        assert_eq!(back.predict_proba(&test).expect("p"), p);
        let unpaired = vec![synthetic(16, 20.0)];
        let mut c2 = tiny(Task::FourClass);
        c2.epochs = 1;
        let a = train(&unpaired, &c2).expect("train");
        c2.experimental.hand_invariant = true;
        c2.experimental.lateral_axis = 2;
        let b = train(&unpaired, &c2).expect("train");
        let t = synthetic(17, 12.0).seq;
        assert_eq!(a.predict_proba(&t).expect("p"), b.predict_proba(&t).expect("p"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
