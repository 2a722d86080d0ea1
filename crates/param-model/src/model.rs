//! Training, evaluation, prediction and the model file.

use crate::data::{slot_name, slot_side, Example, TrainingSet, FRAME_S, OUTPUTS};
use crate::error::{ModelError, Result};
use crate::net::{init_param, param_shapes, BatchBuf, BnMode, Net};
use candle_core::{Device, Tensor};
use ggflow_model_file::ModelFile;
use ggflow_motion::params::PARAM_NAMES;
use ggflow_nn::{init, keep_mask, optim, Rng};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

/// Which examples are held out for the report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Split {
    /// A seeded random fraction of the examples (thesis: 5 %). At least one example is held
    /// out when the fraction is positive and at least two remain for training.
    Random { fraction: f64 },
    /// Every example of these takes (unseen speech, the stricter test).
    Takes(Vec<usize>),
}

impl Default for Split {
    fn default() -> Self {
        Split::Random { fraction: 0.05 }
    }
}

/// Training configuration (stored with the model).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TrainConfig {
    /// Size of the linear dense layer (thesis: 64).
    pub dense: usize,
    /// LSTM size per direction (thesis: 64).
    pub hidden: usize,
    /// Dropout on the LSTM input (thesis: 25 %).
    pub input_dropout: f32,
    /// Dropout after the batch norm that follows the LSTM (thesis: 25 %).
    pub dropout: f32,
    /// Thesis: 70 (velocity, acceleration) to 140 (the others) with one model per parameter.
    pub epochs: usize,
    pub batch_size: usize,
    /// Adam step size (Keras' default 1e-3).
    pub learning_rate: f64,
    /// Decoupled weight decay (AdamW); 0 = plain Adam.
    pub weight_decay: f64,
    /// Average this many consecutive 10 ms frames into one LSTM step (1 = the thesis' 10 ms
    /// steps). Training cost is proportional to the steps, so 2–5 buys speed on small CPUs.
    pub frame_pool: usize,
    /// Append an input channel holding each step's position in the window (step / the
    /// longest window's steps). The thesis' LSTM ran over the zero padding, which told it the
    /// segment length; this LSTM stops at each example's last frame (cheaper, and the result
    /// does not depend on padding), so the position channel gives that length back. `false`
    /// = Fig. 6.1's inputs exactly.
    pub position_channel: bool,
    pub split: Split,
    pub seed: u64,
    /// Fraction of the training split set aside to pick the epoch: the weights of the epoch
    /// with the lowest validation loss are kept (Keras' save-best checkpointing). With a few
    /// hundred strokes a 12-output network otherwise memorises the parameters speech does
    /// not predict. 0 = keep the last epoch. No validation set is made from fewer than 10
    /// training examples.
    pub validation_fraction: f64,
    /// Print the loss per epoch to stderr.
    pub verbose: bool,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            dense: 64,
            hidden: 64,
            input_dropout: 0.25,
            dropout: 0.25,
            epochs: 70,
            batch_size: 32,
            learning_rate: 1e-3,
            weight_decay: 0.0,
            frame_pool: 5,
            position_channel: true,
            split: Split::default(),
            seed: 1,
            validation_fraction: 0.1,
            verbose: false,
        }
    }
}

/// Held-out figures of one parameter of one hand. Errors are absolute differences in the
/// normalised 0–1 units the model predicts; `range` converts them to the parameter's units
/// (× (max − min)). `None` where undefined (no held-out value, zero baseline error).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParamReport {
    /// [`PARAM_NAMES`] entry.
    pub param: String,
    /// `left` or `right`.
    pub hand: String,
    /// Training / held-out examples that have this value.
    pub train: usize,
    pub heldout: usize,
    /// Mean absolute error of the model.
    pub model_mae: Option<f64>,
    /// Median absolute error of the model.
    pub model_median_ae: Option<f64>,
    /// Expected mean absolute error of predicting a training value drawn at random: for each
    /// held-out example, the mean of |v − y| over every training value v (exact, no draw).
    pub random_mae: Option<f64>,
    /// Mean absolute error of a least-squares line of the target on stroke duration, fit on
    /// the training split (the thesis' speech-length control, ch. 6.3.2.2).
    pub length_mae: Option<f64>,
    /// Table 6.2's measure: 100 · (1 − model / random).
    pub reduction_vs_random_pct: Option<f64>,
    /// 100 · (1 − model / length-only).
    pub reduction_vs_length_pct: Option<f64>,
    /// Mean absolute error of always predicting the training median. Random sampling is a
    /// weak baseline: a constant beats it by 25 % (uniform targets) to 29 % (Gaussian), about
    /// Table 6.2's reductions, so this is the baseline that shows whether speech helps.
    pub constant_mae: Option<f64>,
    /// 100 · (1 − model / constant).
    pub reduction_vs_constant_pct: Option<f64>,
    /// Normalisation range (min, max) of the database, in the parameter's units.
    pub range: Option<(f64, f64)>,
    /// `model_mae` in the parameter's units.
    pub model_mae_units: Option<f64>,
}

/// What training did and how the model does on the held-out split.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainReport {
    /// Examples the weights were fit on.
    pub train_examples: usize,
    /// Examples of the training split that picked the epoch (see
    /// [`TrainConfig::validation_fraction`]); the baselines are fit on train + validation.
    pub validation_examples: usize,
    pub heldout_examples: usize,
    pub epochs: usize,
    /// Optimiser steps (batches).
    pub steps: usize,
    /// Wall time of training (including the held-out evaluation).
    pub seconds: f64,
    /// Mean masked MSE of the training batches, per epoch.
    pub epoch_loss: Vec<f32>,
    /// Masked MSE on the validation examples, per epoch (empty without validation).
    pub validation_loss: Vec<f32>,
    /// The epoch (1-based) whose weights were kept.
    pub best_epoch: usize,
    /// Masked MSE on the held-out split (`None` without held-out examples).
    pub heldout_mse: Option<f64>,
    /// Twelve entries: left hand then right hand, [`PARAM_NAMES`] order.
    pub params: Vec<ParamReport>,
}

/// The summary line and the held-out table (thesis Table 6.2's columns plus the constant
/// baseline), as `ggflow train` prints them.
impl std::fmt::Display for TrainReport {
    fn fmt(&self, out: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            out,
            "{} strokes for training, {} for choosing the epoch, {} held out; {} epochs ({} steps) in {:.1} s (best {})",
            self.train_examples,
            self.validation_examples,
            self.heldout_examples,
            self.epochs,
            self.steps,
            self.seconds,
            self.best_epoch
        )?;
        writeln!(out, "held-out mean absolute error (0–1 units) and its reduction (thesis Table 6.2):")?;
        writeln!(
            out,
            "{:<6}{:<22}{:>4} {:>7} {:>7} {:>7} {:>7} {:>9} {:>9} {:>9}",
            "hand", "parameter", "n", "model", "random", "length", "const", "vs rand", "vs len", "vs const"
        )?;
        let f = |v: Option<f64>| v.map_or_else(|| "-".to_string(), |v| format!("{v:.3}"));
        let pct = |v: Option<f64>| v.map_or_else(|| "-".to_string(), |v| format!("{v:.1} %"));
        for p in &self.params {
            writeln!(
                out,
                "{:<6}{:<22}{:>4} {:>7} {:>7} {:>7} {:>7} {:>9} {:>9} {:>9}",
                p.hand,
                p.param,
                p.heldout,
                f(p.model_mae),
                f(p.random_mae),
                f(p.length_mae),
                f(p.constant_mae),
                pct(p.reduction_vs_random_pct),
                pct(p.reduction_vs_length_pct),
                pct(p.reduction_vs_constant_pct)
            )?;
        }
        Ok(())
    }
}

impl TrainReport {
    /// The entry of `param` ([`PARAM_NAMES`]) and `hand` (`left` / `right`).
    pub fn get(&self, param: &str, hand: &str) -> Option<&ParamReport> {
        self.params.iter().find(|p| p.param == param && p.hand == hand)
    }
}

/// What is stored in the metadata besides the columns and ranges.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct StoredConfig {
    train: TrainConfig,
    max_frames: usize,
}

/// A tensor ready for safetensors: name, shape, little-endian F32 bytes.
const FORMAT: &str = "ggflow-param-model";
/// 2: the checksum of [`ggflow_model_file`] (version 1 had its own).
const VERSION: u32 = 2;
/// How to make a current file from an old one.
const REBUILD: &str = "train it again with `ggflow train TAKES --db DB -o MODEL`";

/// A trained gesture-parameter predictor.
#[derive(Debug, Clone)]
pub struct ParamModel {
    config: StoredConfig,
    columns: Vec<String>,
    ranges: [Option<(f64, f64)>; OUTPUTS],
    /// Trainable weights and `bn.mean`, `bn.var`.
    params: BTreeMap<String, Tensor>,
    mean: Vec<f32>,
    std: Vec<f32>,
}

// ------------------------------------------------------------------ preparation

/// An example ready for the network: standardised, cropped and pooled.
struct Prepared {
    x: Vec<f32>,
    len: usize,
}

/// Column-wise mean and standard deviation over every frame of `examples`.
fn feature_stats(examples: &[&Example], f: usize, max_frames: usize) -> (Vec<f32>, Vec<f32>) {
    let mut n = 0f64;
    let mut m = vec![0f64; f];
    let mut s = vec![0f64; f];
    for ex in examples {
        for row in ex.frames.chunks_exact(f).take(max_frames) {
            n += 1.0;
            for k in 0..f {
                m[k] += row[k] as f64;
            }
        }
    }
    let n = n.max(1.0);
    m.iter_mut().for_each(|x| *x /= n);
    for ex in examples {
        for row in ex.frames.chunks_exact(f).take(max_frames) {
            for k in 0..f {
                s[k] += (row[k] as f64 - m[k]).powi(2);
            }
        }
    }
    let sd = s
        .iter()
        .zip(&m)
        .map(|(&v, &mk)| {
            let sd = (v / n).sqrt();
            // A constant column (e.g. jitter on a corpus without voicing) carries nothing;
            // dividing by ~0 would turn any later deviation into a huge input.
            if sd > 1e-6 * mk.abs().max(1.0) {
                sd as f32
            } else {
                1.0
            }
        })
        .collect();
    (m.iter().map(|&x| x as f32).collect(), sd)
}

/// How raw frames become network steps.
#[derive(Clone, Copy)]
struct Layout<'a> {
    /// LLD columns.
    f: usize,
    mean: &'a [f32],
    std: &'a [f32],
    pool: usize,
    /// Steps of the longest window, when the position channel is on.
    position: Option<usize>,
}

impl Layout<'_> {
    /// Network input width.
    fn width(&self) -> usize {
        self.f + self.position.is_some() as usize
    }

    /// Standardise `t` frames (in model column order) into `out`, averaging `pool` frames
    /// per step, plus the position channel. Returns the number of steps.
    fn prepare_into(&self, frames: &[f32], t: usize, out: &mut Vec<f32>) -> usize {
        let (f, w) = (self.f, self.width());
        let steps = t.div_ceil(self.pool);
        out.clear();
        out.resize(steps * w, 0.0);
        for s in 0..steps {
            let (a, b) = (s * self.pool, ((s + 1) * self.pool).min(t));
            let dst = &mut out[s * w..(s + 1) * w];
            for r in a..b {
                let row = &frames[r * f..(r + 1) * f];
                for k in 0..f {
                    dst[k] += (row[k] - self.mean[k]) / self.std[k];
                }
            }
            let inv = 1.0 / (b - a) as f32;
            dst[..f].iter_mut().for_each(|v| *v *= inv);
            if let Some(n) = self.position {
                dst[f] = (s + 1) as f32 / n.max(1) as f32;
            }
        }
        steps
    }
}

fn check_config(cfg: &TrainConfig) -> Result<()> {
    if cfg.dense == 0 || cfg.hidden == 0 || cfg.batch_size < 2 || cfg.frame_pool == 0 {
        return Err(ModelError::Invalid(format!(
            "train: dense ({}), hidden ({}) and frame_pool ({}) must be positive and batch_size ({}) at least 2 (batch norm needs two examples)",
            cfg.dense, cfg.hidden, cfg.frame_pool, cfg.batch_size
        )));
    }
    if !(0.0..1.0).contains(&cfg.dropout) || !(0.0..1.0).contains(&cfg.input_dropout) {
        return Err(ModelError::Invalid(format!(
            "train: dropouts {} / {} must be in [0, 1)",
            cfg.input_dropout, cfg.dropout
        )));
    }
    let rates_ok = cfg.learning_rate.is_finite()
        && cfg.learning_rate > 0.0
        && cfg.weight_decay.is_finite()
        && cfg.weight_decay >= 0.0;
    if !rates_ok {
        return Err(ModelError::Invalid(format!(
            "train: learning rate {} / weight decay {}",
            cfg.learning_rate, cfg.weight_decay
        )));
    }
    if !(0.0..0.5).contains(&cfg.validation_fraction) {
        return Err(ModelError::Invalid(format!(
            "train: validation fraction {} must be in [0, 0.5)",
            cfg.validation_fraction
        )));
    }
    if let Split::Random { fraction } = cfg.split {
        if !(0.0..1.0).contains(&fraction) {
            return Err(ModelError::Invalid(format!("train: held-out fraction {fraction} must be in [0, 1)")));
        }
    }
    Ok(())
}

/// Indices of (training, held-out) examples.
fn split(set: &TrainingSet, cfg: &TrainConfig) -> Result<(Vec<usize>, Vec<usize>)> {
    let n = set.len();
    let (train, held): (Vec<usize>, Vec<usize>) = match &cfg.split {
        Split::Random { fraction } => {
            // A separate stream, so the split does not move when the network size changes.
            let mut rng = Rng::seeded(cfg.seed ^ 0x5EED_5EED);
            let mut order: Vec<usize> = (0..n).collect();
            rng.shuffle(&mut order);
            let mut k = (fraction * n as f64).round() as usize;
            if *fraction > 0.0 {
                k = k.max(1);
            }
            let k = k.min(n.saturating_sub(2));
            let mut held = order[..k].to_vec();
            let mut train = order[k..].to_vec();
            held.sort_unstable();
            train.sort_unstable();
            (train, held)
        }
        Split::Takes(takes) => (0..n).partition(|&i| !takes.contains(&set.examples[i].take)),
    };
    if train.len() < 2 {
        return Err(ModelError::Invalid(format!(
            "train: {} training examples after the split ({} held out); need at least 2",
            train.len(),
            held.len()
        )));
    }
    Ok((train, held))
}

// ------------------------------------------------------------------ training

/// Trains the multi-output model on `set` and evaluates it on the held-out split.
pub fn train(set: &TrainingSet, cfg: &TrainConfig) -> Result<(ParamModel, TrainReport)> {
    let start = Instant::now();
    check_config(cfg)?;
    set.validate()?;
    if set.is_empty() {
        return Err(ModelError::Invalid("train: empty training set".into()));
    }
    let f = set.columns.len();
    let (train_ids, held_ids) = split(set, cfg)?;
    let (fit_ids, val_ids) = {
        let mut ids = train_ids.clone();
        let k = (cfg.validation_fraction * ids.len() as f64).round() as usize;
        if ids.len() >= 10 && k > 0 {
            // Another stream again: the validation pick must not change the held-out split.
            Rng::seeded(cfg.seed ^ 0x0A11_DA7E).shuffle(&mut ids);
            let mut val = ids.split_off(ids.len() - k);
            ids.sort_unstable();
            val.sort_unstable();
            (ids, val)
        } else {
            (ids, Vec::new())
        }
    };
    let train_ex: Vec<&Example> = fit_ids.iter().map(|&i| &set.examples[i]).collect();
    let (mean, std) = feature_stats(&train_ex, f, set.max_frames);
    let layout = Layout {
        f,
        mean: &mean,
        std: &std,
        pool: cfg.frame_pool,
        position: cfg.position_channel.then(|| set.max_frames.div_ceil(cfg.frame_pool)),
    };
    let prepare = |ex: &Example| {
        let t = ex.num_frames(f).min(set.max_frames);
        let mut x = Vec::new();
        let len = layout.prepare_into(&ex.frames, t, &mut x);
        Prepared { x, len }
    };
    let prepared: Vec<Prepared> = set.examples.iter().map(prepare).collect();
    let fw = layout.width();

    let dev = Device::Cpu;
    let mut rng = Rng::seeded(cfg.seed);
    let (d, h) = (cfg.dense, cfg.hidden);
    let (params, vars) =
        init::init_vars(param_shapes(fw, d, h), &dev, |name, shape| init_param(name, shape, h, &mut rng))?;
    let mut opt = optim::adamw(vars, cfg.learning_rate, cfg.weight_decay)?;
    let net = Net { p: &params, hidden: h };
    let mut buf = BatchBuf::default();
    let (mut yb, mut wb) = (Vec::new(), Vec::new());
    let mut epoch_loss = Vec::with_capacity(cfg.epochs);
    let mut steps = 0;
    let mut order = fit_ids.clone();
    // Running batch-norm statistics, only to score the validation examples during training.
    let mut run_stats: Option<(Tensor, Tensor)> = None;
    let mut validation_loss = Vec::new();
    let mut best: Option<(f32, usize, BTreeMap<String, Tensor>)> = None;
    for epoch in 0..cfg.epochs {
        rng.shuffle(&mut order);
        let (mut sum, mut nb) = (0f64, 0usize);
        for chunk in batches(&order, cfg.batch_size) {
            let b = chunk.len();
            let (x, mask) = buf.pack(chunk.iter().map(|&i| (prepared[i].x.as_slice(), prepared[i].len)), fw, &dev)?;
            yb.clear();
            wb.clear();
            for &i in chunk {
                for &t in &set.examples[i].targets {
                    // Missing values get weight 0: their slot neither helps nor hurts.
                    yb.push(if t.is_nan() { 0.0 } else { t });
                    wb.push(if t.is_nan() { 0.0 } else { 1.0 });
                }
            }
            let denom: f32 = wb.iter().sum();
            if denom == 0.0 {
                continue;
            }
            let drop_in = (cfg.input_dropout > 0.0)
                .then(|| Tensor::from_vec(keep_mask(&mut rng, b * d, cfg.input_dropout), (1, b, d), &dev))
                .transpose()?;
            let drop = (cfg.dropout > 0.0)
                .then(|| Tensor::from_vec(keep_mask(&mut rng, b * 2 * h, cfg.dropout), (b, 2 * h), &dev))
                .transpose()?;
            let z = net.encode(&x, &mask, drop_in.as_ref())?;
            if !val_ids.is_empty() {
                let zd = z.detach();
                let m = zd.mean_keepdim(0)?;
                let v = zd.broadcast_sub(&m)?.sqr()?.mean_keepdim(0)?;
                run_stats = Some(match run_stats.take() {
                    None => (m, v),
                    Some((rm, rv)) => (((rm * 0.8)? + (m * 0.2)?)?, ((rv * 0.8)? + (v * 0.2)?)?),
                });
            }
            let pred = net.head(&z, BnMode::Batch, drop.as_ref())?;
            let y = Tensor::from_slice(&yb, (b, OUTPUTS), &dev)?;
            let w = Tensor::from_slice(&wb, (b, OUTPUTS), &dev)?;
            let loss = (pred.sub(&y)?.sqr()?.mul(&w)?.sum_all()? / denom as f64)?;
            let lv = optim::step(&mut opt, &loss)?;
            if !lv.is_finite() {
                return Err(ModelError::Invalid(format!("train: loss became {lv} at epoch {}", epoch + 1)));
            }
            sum += lv as f64;
            nb += 1;
            steps += 1;
        }
        let el = (sum / nb.max(1) as f64) as f32;
        let vl = match &run_stats {
            Some((rm, rv)) if !val_ids.is_empty() => {
                let mut se = 0f64;
                let mut n = 0usize;
                for chunk in val_ids.chunks(64) {
                    let (x, mask) =
                        buf.pack(chunk.iter().map(|&i| (prepared[i].x.as_slice(), prepared[i].len)), fw, &dev)?;
                    let p = net.head(&net.encode(&x, &mask, None)?, BnMode::Stats(rm, rv), None)?.to_vec2::<f32>()?;
                    for (row, &i) in p.iter().zip(chunk) {
                        for (pv, &t) in row.iter().zip(&set.examples[i].targets) {
                            if !t.is_nan() {
                                se += ((pv - t) as f64).powi(2);
                                n += 1;
                            }
                        }
                    }
                }
                (n > 0).then(|| (se / n as f64) as f32)
            }
            _ => None,
        };
        if cfg.verbose {
            eprintln!(
                "epoch {:>3}: loss {el:.5}{} ({:.1} s)",
                epoch + 1,
                vl.map(|v| format!(", validation {v:.5}")).unwrap_or_default(),
                start.elapsed().as_secs_f64()
            );
        }
        epoch_loss.push(el);
        if let Some(v) = vl {
            validation_loss.push(v);
            let better = match &best {
                Some(b) => v < b.0,
                None => true,
            };
            if better {
                let snapshot = params.iter().map(|(k, t)| Ok((k.clone(), t.copy()?))).collect::<Result<_>>()?;
                best = Some((v, epoch + 1, snapshot));
            }
        }
    }
    let (best_epoch, params) = match best {
        Some((_, e, snap)) => (e, snap),
        None => (cfg.epochs, params),
    };
    let mut params: BTreeMap<String, Tensor> = params.into_iter().map(|(k, v)| (k, v.detach())).collect();
    // Population statistics for the batch norm, computed exactly over the training split
    // after training: an exponential running average over a few hundred small-data steps
    // (Keras' momentum 0.99) would still remember the untrained network.
    let (bm, bv) = {
        let net = Net { p: &params, hidden: h };
        let z = encode_all(&net, &prepared, &fit_ids, fw, &mut buf)?;
        let m = z.mean_keepdim(0)?;
        let v = z.broadcast_sub(&m)?.sqr()?.mean_keepdim(0)?;
        (m.squeeze(0)?, v.squeeze(0)?)
    };
    params.insert("bn.mean".into(), bm);
    params.insert("bn.var".into(), bv);
    let model = ParamModel {
        config: StoredConfig { train: cfg.clone(), max_frames: set.max_frames },
        columns: set.columns.clone(),
        ranges: set.ranges,
        params,
        mean,
        std,
    };
    let held_pred = model.predict_prepared(&prepared, &held_ids, &mut buf)?;
    let (params_report, heldout_mse) = evaluate(set, &train_ids, &held_ids, &held_pred);
    let report = TrainReport {
        train_examples: fit_ids.len(),
        validation_examples: val_ids.len(),
        heldout_examples: held_ids.len(),
        epochs: cfg.epochs,
        steps,
        seconds: start.elapsed().as_secs_f64(),
        epoch_loss,
        validation_loss,
        best_epoch,
        heldout_mse,
        params: params_report,
    };
    Ok((model, report))
}

/// Batches of the shuffled `order`; a last batch of one joins the previous one (batch norm
/// needs two). Not bucketed by length: in a batch of equal-length windows the batch norm
/// would subtract the length out, and the length is what path length depends on most.
fn batches(order: &[usize], bsz: usize) -> Vec<&[usize]> {
    let mut out: Vec<&[usize]> = Vec::with_capacity(order.len() / bsz + 1);
    let mut i = 0;
    while i < order.len() {
        let mut j = (i + bsz).min(order.len());
        if order.len() - j == 1 {
            j = order.len();
        }
        out.push(&order[i..j]);
        i = j;
    }
    out
}

/// LSTM outputs (N, 2H) of `ids`, in order, without dropout.
fn encode_all(net: &Net, prepared: &[Prepared], ids: &[usize], f: usize, buf: &mut BatchBuf) -> Result<Tensor> {
    let mut parts = Vec::with_capacity(ids.len() / 64 + 1);
    for chunk in ids.chunks(64) {
        let (x, mask) =
            buf.pack(chunk.iter().map(|&i| (prepared[i].x.as_slice(), prepared[i].len)), f, &Device::Cpu)?;
        parts.push(net.encode(&x, &mask, None)?);
    }
    Ok(Tensor::cat(&parts, 0)?)
}

fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

fn median(v: &mut [f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) })
}

fn reduction(model: Option<f64>, base: Option<f64>) -> Option<f64> {
    match (model, base) {
        // A (near) exact baseline makes the ratio meaningless rather than hugely negative.
        (Some(m), Some(b)) if b > 1e-9 => Some(100.0 * (1.0 - m / b)),
        _ => None,
    }
}

/// Per-slot figures of the held-out predictions against the two baselines.
fn evaluate(
    set: &TrainingSet,
    train_ids: &[usize],
    held_ids: &[usize],
    pred: &[[f32; OUTPUTS]],
) -> (Vec<ParamReport>, Option<f64>) {
    let mut out = Vec::with_capacity(OUTPUTS);
    let (mut se, mut sn) = (0f64, 0usize);
    for k in 0..OUTPUTS {
        let tr: Vec<(f64, f64)> = train_ids
            .iter()
            .map(|&i| &set.examples[i])
            .filter(|e| !e.targets[k].is_nan())
            .map(|e| (e.duration_s, e.targets[k] as f64))
            .collect();
        // Least-squares line y = a + b·duration on the training split.
        let (a, b) = if tr.is_empty() {
            (f64::NAN, 0.0)
        } else {
            let n = tr.len() as f64;
            let (md, my) = (tr.iter().map(|p| p.0).sum::<f64>() / n, tr.iter().map(|p| p.1).sum::<f64>() / n);
            let sxx: f64 = tr.iter().map(|p| (p.0 - md).powi(2)).sum();
            let sxy: f64 = tr.iter().map(|p| (p.0 - md) * (p.1 - my)).sum();
            let b = if sxx > 1e-12 { sxy / sxx } else { 0.0 };
            (my - b * md, b)
        };
        let med = median(&mut tr.iter().map(|p| p.1).collect::<Vec<_>>());
        let (mut em, mut er, mut el, mut ec) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for (j, &i) in held_ids.iter().enumerate() {
            let ex = &set.examples[i];
            let y = ex.targets[k] as f64;
            if y.is_nan() {
                continue;
            }
            let p = pred[j][k] as f64;
            em.push((p - y).abs());
            se += (p - y).powi(2);
            sn += 1;
            if !tr.is_empty() {
                er.push(tr.iter().map(|v| (v.1 - y).abs()).sum::<f64>() / tr.len() as f64);
                el.push(((a + b * ex.duration_s).clamp(0.0, 1.0) - y).abs());
            }
            if let Some(m) = med {
                ec.push((m - y).abs());
            }
        }
        let (model_mae, random_mae, length_mae, constant_mae) = (mean(&em), mean(&er), mean(&el), mean(&ec));
        let (side, p) = slot_side(k);
        let range = set.ranges[k];
        out.push(ParamReport {
            param: PARAM_NAMES[p].to_string(),
            hand: match side {
                ggflow_motion::params::Side::Left => "left".into(),
                ggflow_motion::params::Side::Right => "right".into(),
            },
            train: tr.len(),
            heldout: em.len(),
            model_mae,
            model_median_ae: median(&mut em),
            random_mae,
            length_mae,
            reduction_vs_random_pct: reduction(model_mae, random_mae),
            reduction_vs_length_pct: reduction(model_mae, length_mae),
            constant_mae,
            reduction_vs_constant_pct: reduction(model_mae, constant_mae),
            range,
            model_mae_units: model_mae.zip(range).map(|(m, (lo, hi))| m * (hi - lo)),
        });
    }
    (out, (sn > 0).then(|| se / sn as f64))
}

// ------------------------------------------------------------------ model

impl ParamModel {
    /// The LLD columns the model reads, in its order.
    pub fn columns(&self) -> &[String] {
        &self.columns
    }
    pub fn config(&self) -> &TrainConfig {
        &self.config.train
    }
    /// Longest window in 10 ms frames (longer inputs keep their first frames).
    pub fn max_frames(&self) -> usize {
        self.config.max_frames
    }
    /// Normalisation ranges (min, max) of the training database per output slot.
    pub fn ranges(&self) -> &[Option<(f64, f64)>; OUTPUTS] {
        &self.ranges
    }
    /// Output `k` of [`ParamModel::predict`] in the parameter's units (`None` when the
    /// training database had no value for the slot).
    pub fn denormalize(&self, k: usize, v: f32) -> Option<f64> {
        let (lo, hi) = self.ranges.get(k).copied().flatten()?;
        Some(lo + v as f64 * (hi - lo))
    }

    /// Predicts the twelve normalised parameters (left hand then right hand, in
    /// [`PARAM_NAMES`] order) of one stroke. `frames` is row-major `T × columns.len()`, the
    /// 10 ms LLD frames over the stroke ±1 s; the model's columns are picked by name (extra
    /// columns are ignored) and the window is cropped to 5.5 s; shorter windows need no
    /// padding (the LSTM stops at the last frame, exactly as if zero-padded and masked).
    /// `stroke_duration_s` is checked against the window: the network, as in the thesis,
    /// sees the duration only through the window length.
    pub fn predict(&self, columns: &[String], frames: &[f32], stroke_duration_s: f64) -> Result<[f32; OUTPUTS]> {
        let pick = self.column_indices(columns)?;
        let nc = columns.len();
        if frames.is_empty() || frames.len().checked_rem(nc) != Some(0) {
            return Err(ModelError::Invalid(format!(
                "predict: {} values are not a positive multiple of {nc} columns",
                frames.len()
            )));
        }
        let t = frames.len() / nc;
        if !(stroke_duration_s.is_finite() && stroke_duration_s > 0.0) {
            return Err(ModelError::Invalid(format!("predict: stroke duration {stroke_duration_s} s")));
        }
        // One frame of slack for rounding the stroke bounds to the 10 ms grid.
        if (t + 1) as f64 * FRAME_S < stroke_duration_s {
            return Err(ModelError::Invalid(format!(
                "predict: the window ({t} frames = {:.2} s) is shorter than the stroke ({stroke_duration_s:.2} s); pass the frames over the stroke ±1 s",
                t as f64 * FRAME_S
            )));
        }
        let t = t.min(self.config.max_frames);
        let f = self.columns.len();
        let mut sel = Vec::with_capacity(t * f);
        for r in 0..t {
            let row = &frames[r * nc..(r + 1) * nc];
            for &c in &pick {
                let v = row[c];
                if !v.is_finite() {
                    return Err(ModelError::Invalid(format!(
                        "predict: non-finite value in frame {r}, column {}",
                        columns[c]
                    )));
                }
                sel.push(v);
            }
        }
        let mut x = Vec::new();
        let len = self.layout().prepare_into(&sel, t, &mut x);
        let mut buf = BatchBuf::default();
        let out = self.predict_prepared(&[Prepared { x, len }], &[0], &mut buf)?;
        out.into_iter().next().ok_or_else(|| ModelError::Invalid("predict: no output".into()))
    }

    fn layout(&self) -> Layout<'_> {
        let tc = &self.config.train;
        Layout {
            f: self.columns.len(),
            mean: &self.mean,
            std: &self.std,
            pool: tc.frame_pool,
            position: tc.position_channel.then(|| self.config.max_frames.div_ceil(tc.frame_pool)),
        }
    }

    fn column_indices(&self, columns: &[String]) -> Result<Vec<usize>> {
        self.columns
            .iter()
            .map(|c| {
                columns.iter().position(|g| g == c).ok_or_else(|| ModelError::MissingColumn {
                    column: c.clone(),
                    expected: self.columns.clone(),
                    given: columns.to_vec(),
                })
            })
            .collect()
    }

    fn predict_prepared(
        &self,
        prepared: &[Prepared],
        ids: &[usize],
        buf: &mut BatchBuf,
    ) -> Result<Vec<[f32; OUTPUTS]>> {
        let net = Net { p: &self.params, hidden: self.config.train.hidden };
        let get = |k: &str| self.params.get(k).ok_or_else(|| ModelError::Invalid(format!("model lacks {k}")));
        let (bm, bv) = (get("bn.mean")?, get("bn.var")?);
        let mut out = Vec::with_capacity(ids.len());
        for chunk in ids.chunks(64) {
            let (x, mask) = buf.pack(
                chunk.iter().map(|&i| (prepared[i].x.as_slice(), prepared[i].len)),
                self.layout().width(),
                &Device::Cpu,
            )?;
            let z = net.encode(&x, &mask, None)?;
            let p = net.head(&z, BnMode::Stats(bm, bv), None)?.to_vec2::<f32>()?;
            for row in p {
                let mut a = [0f32; OUTPUTS];
                for (d, s) in a.iter_mut().zip(row) {
                    *d = s;
                }
                out.push(a);
            }
        }
        Ok(out)
    }

    // -------------------------------------------------------------- file

    /// The model as a [`ModelFile`]: F32 tensors (weights, `bn.mean`/`bn.var`,
    /// `norm.mean`/`norm.std`) and metadata `columns`, `ranges` and `config` (JSON).
    fn model_file(&self) -> Result<ModelFile> {
        let merr = |m: String| ModelError::ModelFile { file: "<memory>".into(), msg: m };
        let mut file = ModelFile::new(FORMAT, VERSION);
        for (k, t) in &self.params {
            file.add_f32(k, t.dims().to_vec(), &t.flatten_all()?.to_vec1::<f32>()?);
        }
        file.add_f32("norm.mean", vec![self.mean.len()], &self.mean);
        file.add_f32("norm.std", vec![self.std.len()], &self.std);
        file.set_metadata("columns", serde_json::to_string(&self.columns).map_err(|e| merr(e.to_string()))?);
        file.set_metadata("ranges", serde_json::to_string(&self.ranges).map_err(|e| merr(e.to_string()))?);
        file.set_metadata("config", serde_json::to_string(&self.config).map_err(|e| merr(e.to_string()))?);
        Ok(file)
    }

    /// The model as safetensors bytes (format `ggflow-param-model`, see [`ggflow_model_file`]).
    pub fn to_bytes(&self) -> Result<Vec<u8>> {
        Ok(self.model_file()?.to_bytes()?)
    }

    /// Writes the model to `path`, atomically.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<()> {
        Ok(self.model_file()?.write(path)?)
    }

    /// Reads a model written by [`ParamModel::save`].
    pub fn load(path: impl AsRef<Path>) -> Result<ParamModel> {
        let path = path.as_ref();
        let bytes =
            std::fs::read(path).map_err(|source| ModelError::Io { file: path.display().to_string(), source })?;
        ParamModel::from_bytes(&bytes, &path.display().to_string())
    }

    /// [`ParamModel::load`] from bytes; `source` names the input in errors.
    pub fn from_bytes(bytes: &[u8], source: &str) -> Result<ParamModel> {
        let merr = |m: String| ModelError::ModelFile { file: source.to_string(), msg: m };
        let file = ModelFile::from_bytes(bytes, source, FORMAT, VERSION, Some(REBUILD))?;
        let columns: Vec<String> =
            serde_json::from_str(file.metadata("columns")?).map_err(|e| merr(format!("columns: {e}")))?;
        let ranges: [Option<(f64, f64)>; OUTPUTS] =
            serde_json::from_str(file.metadata("ranges")?).map_err(|e| merr(format!("ranges: {e}")))?;
        let config: StoredConfig =
            serde_json::from_str(file.metadata("config")?).map_err(|e| merr(format!("config: {e}")))?;
        let tc = &config.train;
        if columns.is_empty() || tc.dense == 0 || tc.hidden == 0 || tc.frame_pool == 0 || config.max_frames == 0 {
            return Err(merr("config: empty column list or zero layer size".into()));
        }
        let (f, h) = (columns.len(), tc.hidden);
        let mut params = BTreeMap::new();
        let mut shapes = param_shapes(f + tc.position_channel as usize, tc.dense, h);
        shapes.push(("bn.mean", vec![2 * h]));
        shapes.push(("bn.var", vec![2 * h]));
        for (name, shape) in shapes {
            let v = file.f32_values(name, &shape)?;
            params.insert(name.to_string(), Tensor::from_vec(v, shape, &Device::Cpu)?);
        }
        let mean = file.f32_values("norm.mean", &[f])?;
        let std = file.f32_values("norm.std", &[f])?;
        if std.iter().any(|s| *s <= 0.0) {
            return Err(merr("norm.std holds non-positive values".into()));
        }
        Ok(ParamModel { config, columns, ranges, params, mean, std })
    }
}

/// Names of the twelve outputs, in order (`left.velocity` … `right.hand_opening`).
pub fn output_names() -> Vec<String> {
    (0..OUTPUTS).map(slot_name).collect()
}
