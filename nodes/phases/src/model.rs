//! The learned phase classifier (thesis ch. 5.3): per-frame xyz joint velocities at 20 fps,
//! 5 s windows (100 steps) → dense (relu) → bidirectional LSTM → per-frame output: a 1-class
//! stroke model (sigmoid) or a 4-class model (preparation, stroke, hold, other; softmax).
//! Trained with AdamW; seeded (own RNG for init, dropout, shuffling), so runs reproduce.
//! Weights, feature normalisation and configuration are stored in one safetensors file.

#![allow(clippy::needless_range_loop)]

use crate::error::{PhasesError, Result};
use crate::labels::Phase;
use ggflow_core::rng::SplitMix64 as Rng;
use crate::sequence::{LabelledSequence, Sequence};
use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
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
    pub seed: u64,
    /// Print the loss per epoch to stderr.
    pub verbose: bool,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            task: Task::FourClass,
            fps: 20.0,
            window: 100,
            train_hop: 10,
            features: FeatureConfig::default(),
            dense: 32,
            hidden: 32,
            dropout: 0.2,
            epochs: 10,
            batch_size: 16,
            learning_rate: 3e-3,
            weight_decay: 1e-2,
            class_weighting: false,
            scale_augment: 0.0,
            mirror_augment: false,
            mirror_axis: 0,
            seed: 1,
            verbose: false,
        }
    }
}

impl TrainConfig {
    pub fn new(task: Task) -> TrainConfig {
        TrainConfig {
            task,
            ..TrainConfig::default()
        }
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
struct ModelMeta {
    format: String,
    config: TrainConfig,
    joint_names: Vec<String>,
    feature_dim: usize,
}

const FORMAT: &str = "ggflow-phases/1";
const META_KEY: &str = "ggflow_phases";

/// A trained phase classifier.
#[derive(Debug, Clone)]
pub struct PhaseModel {
    meta: ModelMeta,
    params: BTreeMap<String, Tensor>,
    mean: Vec<f32>,
    std: Vec<f32>,
    /// Present on a freshly trained model.
    pub train_report: Option<TrainReport>,
}

// ------------------------------------------------------------------ features

/// Per-frame features of a sequence already at the model rate: `(data [T×F], F)`.
fn raw_features(seq: &Sequence, fc: &FeatureConfig, fps: f64) -> (Vec<f32>, usize) {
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
    let f = nj
        * (3 * fc.velocities as usize
            + 3 * fc.positions as usize
            + fc.speeds as usize
            + 3 * fc.accelerations as usize);
    let mut out = Vec::with_capacity(n * f);
    let fps = fps as f32;
    for t in 0..n {
        let (a, b) = if t == 0 {
            (0, 1.min(n - 1))
        } else {
            (t - 1, t)
        };
        let vel = |j: usize| {
            let (p, q) = (seq.get(a, j), seq.get(b, j));
            [
                (q[0] - p[0]) * fps,
                (q[1] - p[1]) * fps,
                (q[2] - p[2]) * fps,
            ]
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
            let (p0, p1, p2) = (
                t.saturating_sub(2).min(n - 1),
                t.saturating_sub(1).min(n - 1),
                t,
            );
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
    }
    if fc.per_sequence && n > 1 && f > 0 {
        let (m, s) = mean_std(&out, f);
        for row in out.chunks_mut(f) {
            for k in 0..f {
                row[k] = (row[k] - m[k]) / s[k];
            }
        }
    }
    (out, f)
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
    let s = s
        .iter()
        .map(|x| ((x / n).sqrt().max(1e-6)) as f32)
        .collect();
    (m.iter().map(|&x| x as f32).collect(), s)
}

/// Left/right mirror: `left_*` and `right_*` joints swap, the `axis` coordinate is negated.
fn mirror(ls: &LabelledSequence, axis: usize) -> Result<LabelledSequence> {
    if axis > 2 {
        return Err(PhasesError::Invalid(format!(
            "mirror_axis {axis} is not 0, 1 or 2"
        )));
    }
    ls.seq.validate()?;
    let names = &ls.seq.joint_names;
    let nj = names.len();
    let partner: Vec<usize> = names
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
        .collect();
    let mut seq = ls.seq.clone();
    for f in 0..seq.num_frames() {
        for j in 0..nj {
            let mut p = ls.seq.positions[f * nj + partner[j]];
            p[axis] = -p[axis];
            seq.positions[f * nj + j] = p;
        }
    }
    seq.name = format!("{}-mirrored", seq.name);
    Ok(LabelledSequence {
        seq,
        labels: ls.labels.clone(),
    })
}

// ------------------------------------------------------------------ network

fn param_shapes(f: usize, d: usize, h: usize, c: usize) -> Vec<(&'static str, Vec<usize>)> {
    vec![
        ("in.w", vec![f, d]),
        ("in.b", vec![d]),
        ("fw.w_ih", vec![d, 4 * h]),
        ("fw.w_hh", vec![h, 4 * h]),
        ("fw.b", vec![4 * h]),
        ("bw.w_ih", vec![d, 4 * h]),
        ("bw.w_hh", vec![h, 4 * h]),
        ("bw.b", vec![4 * h]),
        ("out.w", vec![2 * h, c]),
        ("out.b", vec![c]),
    ]
}

fn init_param(name: &str, shape: &[usize], h: usize, rng: &mut Rng) -> Vec<f32> {
    let n: usize = shape.iter().product();
    match name {
        "in.b" | "out.b" => vec![0.0; n],
        "fw.b" | "bw.b" => (0..n)
            .map(|i| if i >= h && i < 2 * h { 1.0 } else { 0.0 })
            .collect(),
        "fw.w_ih" | "fw.w_hh" | "bw.w_ih" | "bw.w_hh" => {
            let k = 1.0 / (h as f32).sqrt();
            (0..n).map(|_| rng.range_f32(-k, k)).collect()
        }
        _ => {
            let k = (6.0 / (shape[0] + shape[1]) as f32).sqrt();
            (0..n).map(|_| rng.range_f32(-k, k)).collect()
        }
    }
}

struct Net<'a> {
    p: &'a BTreeMap<String, Tensor>,
    hidden: usize,
}

impl Net<'_> {
    fn get(&self, k: &str) -> Result<&Tensor> {
        self.p
            .get(k)
            .ok_or_else(|| PhasesError::Invalid(format!("model lacks parameter {k}")))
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
                    let mask: Vec<f32> = (0..n)
                        .map(|_| if r.uniform_f32() < *p { 0.0 } else { keep })
                        .collect();
                    Ok(t.mul(&Tensor::from_vec(mask, shape, dev)?)?)
                }
                _ => Ok(t),
            }
        };
        let (w_in, b_in) = (self.get("in.w")?, self.get("in.b")?);
        let mut dense = Vec::with_capacity(t_len);
        for t in 0..t_len {
            let d = x.get(t)?.matmul(w_in)?.broadcast_add(b_in)?.relu()?;
            dense.push(drop(d, &mut dropout)?);
        }
        let run = |pre: &str, reverse: bool| -> Result<Vec<Tensor>> {
            let (w_ih, w_hh, bias) = (
                self.get(&format!("{pre}.w_ih"))?,
                self.get(&format!("{pre}.w_hh"))?,
                self.get(&format!("{pre}.b"))?,
            );
            let mut hs: Vec<Option<Tensor>> = vec![None; t_len];
            let mut hcur = Tensor::zeros((b, h), DType::F32, dev)?;
            let mut ccur = Tensor::zeros((b, h), DType::F32, dev)?;
            for k in 0..t_len {
                let t = if reverse { t_len - 1 - k } else { k };
                let g = dense[t]
                    .matmul(w_ih)?
                    .add(&hcur.matmul(w_hh)?)?
                    .broadcast_add(bias)?;
                let i = candle_nn::ops::sigmoid(&g.narrow(1, 0, h)?)?;
                let f = candle_nn::ops::sigmoid(&g.narrow(1, h, h)?)?;
                let gg = g.narrow(1, 2 * h, h)?.tanh()?;
                let o = candle_nn::ops::sigmoid(&g.narrow(1, 3 * h, h)?)?;
                ccur = f.mul(&ccur)?.add(&i.mul(&gg)?)?;
                hcur = o.mul(&ccur.tanh()?)?;
                hs[t] = Some(hcur.clone());
            }
            Ok(hs.into_iter().flatten().collect())
        };
        let fw = run("fw", false)?;
        let bw = run("bw", true)?;
        let (w_out, b_out) = (self.get("out.w")?, self.get("out.b")?);
        let mut out = Vec::with_capacity(t_len);
        for (a, bb) in fw.iter().zip(&bw) {
            let hcat = drop(Tensor::cat(&[a, bb], 1)?, &mut dropout)?;
            out.push(hcat.matmul(w_out)?.broadcast_add(b_out)?);
        }
        Ok(out)
    }
}

// ------------------------------------------------------------------ training

struct Prepared {
    feats: Vec<f32>,
    targets: Vec<usize>,
    frames: usize,
}

/// Trains a phase classifier on labelled sequences (any frame rate; resampled to
/// `config.fps`). All sequences must have the same joints.
pub fn train(data: &[LabelledSequence], config: &TrainConfig) -> Result<PhaseModel> {
    let start = Instant::now();
    let Some(first) = data.first() else {
        return Err(PhasesError::Invalid("train: no sequences".into()));
    };
    let joint_names = first.seq.joint_names.clone();
    if config.window == 0
        || config.batch_size == 0
        || config.hidden == 0
        || config.dense == 0
        || config.fps <= 0.0
    {
        return Err(PhasesError::Invalid(
            "train: window, batch_size, hidden, dense and fps must be positive".into(),
        ));
    }
    if !(0.0..1.0).contains(&config.dropout) {
        return Err(PhasesError::Invalid(
            "train: dropout must be in [0, 1)".into(),
        ));
    }
    let mut prepared = Vec::new();
    let mut feature_dim = 0;
    let mirrored: Vec<LabelledSequence> = if config.mirror_augment {
        data.iter()
            .map(|ls| mirror(ls, config.mirror_axis))
            .collect::<Result<_>>()?
    } else {
        vec![]
    };
    for ls in data.iter().chain(&mirrored) {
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
        let (feats, f) = raw_features(&r.seq, &config.features, config.fps);
        feature_dim = f;
        let targets = r.labels.iter().map(|&p| config.task.class_of(p)).collect();
        prepared.push(Prepared {
            feats,
            targets,
            frames: r.seq.num_frames(),
        });
    }
    if prepared.is_empty() || feature_dim == 0 {
        return Err(PhasesError::Invalid(
            "train: no usable frames (or no features selected)".into(),
        ));
    }
    let all: Vec<f32> = prepared
        .iter()
        .flat_map(|p| p.feats.iter().copied())
        .collect();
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
    let cw: Vec<f32> = counts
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
    let c_out = config.task.outputs();
    let mut params = BTreeMap::new();
    let mut vars = Vec::new();
    for (name, shape) in param_shapes(feature_dim, config.dense, config.hidden, c_out) {
        let v = init_param(name, &shape, config.hidden, &mut rng);
        let var = Var::from_tensor(&Tensor::from_vec(v, shape, &dev)?)?;
        params.insert(name.to_string(), var.as_tensor().clone());
        vars.push(var);
    }
    let mut opt = AdamW::new(
        vars,
        ParamsAdamW {
            lr: config.learning_rate,
            weight_decay: config.weight_decay,
            ..ParamsAdamW::default()
        },
    )?;
    let net = Net {
        p: &params,
        hidden: config.hidden,
    };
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
                    let cls = p.targets[fr];
                    let wt = cw[cls];
                    match config.task {
                        Task::Stroke => {
                            yb[t * b + bi] = if cls == 0 { 1.0 } else { 0.0 };
                            wb[t * b + bi] = wt;
                        }
                        Task::FourClass => tw[(t * b + bi) * nclass + cls] = wt,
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
                        let bce = lg
                            .relu()?
                            .sub(&lg.mul(&y)?)?
                            .add(&(lg.abs()?.neg()?.exp()? + 1.0)?.log()?)?;
                        bce.mul(&wt)?.sum_all()?
                    }
                    Task::FourClass => {
                        let tgt = Tensor::from_vec(
                            tw[t * b * nclass..(t + 1) * b * nclass].to_vec(),
                            (b, nclass),
                            &dev,
                        )?;
                        candle_nn::ops::log_softmax(lg, 1)?
                            .mul(&tgt)?
                            .sum_all()?
                            .neg()?
                    }
                };
                losses.push(l.unsqueeze(0)?);
            }
            let denom: f32 = wb.iter().sum::<f32>().max(1e-6);
            let loss = (Tensor::cat(&losses, 0)?.sum_all()? / denom as f64)?;
            opt.backward_step(&loss)?;
            let lv = loss.to_scalar::<f32>()?;
            if !lv.is_finite() {
                return Err(PhasesError::Invalid(format!(
                    "train: loss became {lv} at epoch {epoch}"
                )));
            }
            sum += lv;
            nb += 1;
            steps += 1;
        }
        let el = sum / nb.max(1) as f32;
        if config.verbose {
            eprintln!(
                "epoch {:>3}: loss {el:.4} ({:.1} s)",
                epoch + 1,
                start.elapsed().as_secs_f64()
            );
        }
        epoch_loss.push(el);
    }
    // detach parameters from the optimiser's variables
    let params = params
        .into_iter()
        .map(|(k, v)| Ok((k, v.detach())))
        .collect::<Result<BTreeMap<_, _>>>()?;
    Ok(PhaseModel {
        meta: ModelMeta {
            format: FORMAT.into(),
            config: config.clone(),
            joint_names,
            feature_dim,
        },
        params,
        mean,
        std,
        train_report: Some(TrainReport {
            epoch_loss,
            windows: windows.len(),
            steps,
            seconds: start.elapsed().as_secs_f64(),
        }),
    })
}

// ------------------------------------------------------------------ model

impl PhaseModel {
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
            return Ok(vec![]);
        }
        let r = seq.resample(cfg.fps);
        let n = r.num_frames();
        let probs20: Vec<Vec<f32>> = if n < 2 {
            vec![vec![1.0 / nclass as f32; nclass]; n]
        } else {
            let (mut feats, f) = raw_features(&r, &cfg.features, cfg.fps);
            if f != self.meta.feature_dim {
                return Err(PhasesError::Invalid(
                    "feature size differs from the model's".into(),
                ));
            }
            for row in feats.chunks_mut(f) {
                for k in 0..f {
                    row[k] = (row[k] - self.mean[k]) / self.std[k];
                }
            }
            let w = cfg.window.min(n);
            let hop = (w / 2).max(1);
            let mut starts: Vec<usize> =
                (0..).map(|i| i * hop).take_while(|s| s + w <= n).collect();
            if starts.last().map(|s| s + w < n).unwrap_or(true) {
                starts.push(n - w);
            }
            let taper: Vec<f32> = (0..w)
                .map(|t| (std::f32::consts::PI * (t as f32 + 0.5) / w as f32).sin() + 0.05)
                .collect();
            let mut acc = vec![0f32; n * nclass];
            let mut wsum = vec![0f32; n];
            let net = Net {
                p: &self.params,
                hidden: cfg.hidden,
            };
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
                                    acc[fr * nclass + c] +=
                                        taper[t] * row.get(c).copied().unwrap_or(0.0);
                                }
                            }
                        }
                        wsum[fr] += taper[t];
                    }
                }
            }
            (0..n)
                .map(|i| {
                    (0..nclass)
                        .map(|c| acc[i * nclass + c] / wsum[i].max(1e-9))
                        .collect()
                })
                .collect()
        };
        let t0 = r.times.first().copied().unwrap_or(0.0);
        Ok(seq
            .times
            .iter()
            .map(|&t| {
                let i = (((t - t0) * cfg.fps).round().max(0.0) as usize)
                    .min(probs20.len().saturating_sub(1));
                probs20
                    .get(i)
                    .cloned()
                    .unwrap_or_else(|| vec![1.0 / nclass as f32; nclass])
            })
            .collect())
    }

    /// Per-frame class indices for the frames of `seq` (argmax; for the stroke model
    /// `p(stroke) >= 0.5` → 0).
    pub fn predict_indices(&self, seq: &Sequence) -> Result<Vec<usize>> {
        Ok(self
            .predict_proba(seq)?
            .iter()
            .map(|row| {
                row.iter()
                    .enumerate()
                    .fold((0, f32::MIN), |b, (i, &v)| if v > b.1 { (i, v) } else { b })
                    .0
            })
            .collect())
    }

    /// Per-frame class names (see [`Task::classes`]) for the frames of `seq`.
    pub fn predict(&self, seq: &Sequence) -> Result<Vec<String>> {
        let cl = self.classes();
        Ok(self
            .predict_indices(seq)?
            .into_iter()
            .map(|i| cl[i].to_string())
            .collect())
    }

    /// Writes weights, normalisation (`norm.mean`, `norm.std`) and configuration (JSON in the
    /// safetensors metadata under `ggflow_phases`).
    pub fn save(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        let file = path.display().to_string();
        let merr = |m: String| PhasesError::ModelFile {
            file: file.clone(),
            msg: m,
        };
        let mut blobs: Vec<(String, Vec<usize>, Vec<u8>)> = Vec::new();
        for (k, t) in &self.params {
            let v = t.flatten_all()?.to_vec1::<f32>()?;
            blobs.push((
                k.clone(),
                t.dims().to_vec(),
                v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            ));
        }
        for (k, v) in [("norm.mean", &self.mean), ("norm.std", &self.std)] {
            blobs.push((
                k.to_string(),
                vec![v.len()],
                v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            ));
        }
        let mut views = Vec::new();
        for (k, shape, bytes) in &blobs {
            let view =
                safetensors::tensor::TensorView::new(safetensors::Dtype::F32, shape.clone(), bytes)
                    .map_err(|e| merr(e.to_string()))?;
            views.push((k.clone(), view));
        }
        let meta = serde_json::to_string(&self.meta).map_err(|e| merr(e.to_string()))?;
        let mut md = HashMap::new();
        md.insert(META_KEY.to_string(), meta);
        safetensors::serialize_to_file(views, Some(md), path).map_err(|e| merr(e.to_string()))
    }

    /// Reads a model written by [`PhaseModel::save`].
    pub fn load(path: impl AsRef<Path>) -> Result<PhaseModel> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|e| crate::error::io_err(path, e))?;
        PhaseModel::from_bytes(&bytes, &path.display().to_string())
    }

    /// [`PhaseModel::load`] from bytes; `source` names the input in errors.
    pub fn from_bytes(bytes: &[u8], source: &str) -> Result<PhaseModel> {
        let merr = |m: String| PhasesError::ModelFile {
            file: source.to_string(),
            msg: m,
        };
        let st = safetensors::SafeTensors::deserialize(bytes).map_err(|e| merr(e.to_string()))?;
        let (_, md) =
            safetensors::SafeTensors::read_metadata(bytes).map_err(|e| merr(e.to_string()))?;
        let meta_json = md
            .metadata()
            .as_ref()
            .and_then(|m| m.get(META_KEY))
            .ok_or_else(|| {
                merr(format!(
                    "no `{META_KEY}` metadata: not a ggflow phase model"
                ))
            })?;
        let meta: ModelMeta =
            serde_json::from_str(meta_json).map_err(|e| merr(format!("metadata: {e}")))?;
        if meta.format != FORMAT {
            return Err(merr(format!(
                "format {:?}, expected {FORMAT:?}",
                meta.format
            )));
        }
        let read = |k: &str, shape: &[usize]| -> Result<Vec<f32>> {
            let v = st.tensor(k).map_err(|e| merr(format!("{k}: {e}")))?;
            if v.dtype() != safetensors::Dtype::F32 || v.shape() != shape {
                return Err(merr(format!(
                    "{k}: {:?} {:?}, expected F32 {shape:?}",
                    v.dtype(),
                    v.shape()
                )));
            }
            Ok(v.data()
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect())
        };
        let cfg = &meta.config;
        let mut params = BTreeMap::new();
        for (name, shape) in
            param_shapes(meta.feature_dim, cfg.dense, cfg.hidden, cfg.task.outputs())
        {
            let v = read(name, &shape)?;
            params.insert(name.to_string(), Tensor::from_vec(v, shape, &Device::Cpu)?);
        }
        let mean = read("norm.mean", &[meta.feature_dim])?;
        let std = read("norm.std", &[meta.feature_dim])?;
        if std.iter().any(|s| !s.is_finite() || *s <= 0.0) {
            return Err(merr("norm.std holds non-positive values".into()));
        }
        Ok(PhaseModel {
            meta,
            params,
            mean,
            std,
            train_report: None,
        })
    }
}
