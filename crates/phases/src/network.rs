//! The network (thesis ch. 5.3), in candle on the CPU: per-step input layer (dense + relu, or
//! with [`crate::Experimental::conv_kernel`] a temporal convolution over neighbouring steps) →
//! bidirectional LSTM (stacked with [`crate::Experimental::lstm_layers`]) → per-step logits.
//! Dropout (training only) after the input layer and after every LSTM layer, one mask entry per
//! step and unit. Parameter names and shapes ([`param_shapes`]) are those of the model file;
//! the initialisation, dropout masks and the LSTM cell and recurrence are `ggflow-nn`'s. Each
//! direction has its own weights, and a step's gate pre-activations are `x·W_ih + h·W_hh`,
//! then `+ b` (the parameter model's order differs; see `ggflow-nn`).

use crate::config::TrainConfig;
use crate::error::{PhasesError, Result};
use candle_core::{DType, Device, Tensor, Var};
use ggflow_nn::{init, keep_mask, lstm, Rng};
use std::collections::BTreeMap;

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
pub(crate) fn param_shapes(f: usize, cfg: &TrainConfig) -> Vec<(String, Vec<usize>)> {
    let (d, h, c) = (cfg.dense, cfg.hidden, cfg.task.outputs());
    let ex = &cfg.experimental;
    let mut v = vec![("in.w".to_string(), vec![ex.conv_kernel.max(1) * f, d]), ("in.b".to_string(), vec![d])];
    for l in 0..ex.lstm_layers.max(1) {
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
        init::forget_gate_bias(n, h)
    } else if lstm {
        init::lstm_uniform(n, h, rng)
    } else {
        init::glorot_uniform(n, shape[0], shape[1], rng)
    }
}

/// Fresh parameters for `f` input features: every tensor of [`param_shapes`] initialised in
/// that order from `rng` (the map the network reads, and the optimiser's variables).
pub(crate) fn init_params(f: usize, cfg: &TrainConfig, rng: &mut Rng) -> Result<(BTreeMap<String, Tensor>, Vec<Var>)> {
    Ok(init::init_vars(param_shapes(f, cfg), &Device::Cpu, |name, shape| init_param(name, shape, cfg.hidden, rng))?)
}

/// The network over a parameter map: input layer (dense, or a temporal convolution), stacked
/// bidirectional LSTM layers, per-step output layer.
pub(crate) struct Net<'a> {
    p: &'a BTreeMap<String, Tensor>,
    hidden: usize,
    /// Temporal width of the input layer (odd; 1 = per-step dense).
    kernel: usize,
    layers: usize,
}

impl<'a> Net<'a> {
    pub(crate) fn new(p: &'a BTreeMap<String, Tensor>, cfg: &TrainConfig) -> Net<'a> {
        let ex = &cfg.experimental;
        Net { p, hidden: cfg.hidden, kernel: ex.conv_kernel.max(1), layers: ex.lstm_layers.max(1) }
    }

    fn get(&self, k: &str) -> Result<&Tensor> {
        self.p.get(k).ok_or_else(|| PhasesError::Invalid(format!("model lacks parameter {k}")))
    }

    /// `x`: (T, B, F) normalised features. Returns per-step logits (B, C), T entries.
    pub(crate) fn forward(&self, x: &Tensor, mut dropout: Option<(&mut Rng, f32)>) -> Result<Vec<Tensor>> {
        let (t_len, b, _) = x.dims3()?;
        let h = self.hidden;
        let dev = x.device();
        let drop = |t: Tensor, rng: &mut Option<(&mut Rng, f32)>| -> Result<Tensor> {
            match rng {
                Some((r, p)) if *p > 0.0 => {
                    let shape = t.dims().to_vec();
                    let mask = keep_mask(r, shape.iter().product(), *p);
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
        let time = |k: usize| if reverse { t_len - 1 - k } else { k };
        let mut hs: Vec<Option<Tensor>> = vec![None; t_len];
        lstm::recurrence(
            t_len,
            (b, h),
            w_ih.device(),
            |k, hcur| input[time(k)].matmul(w_ih)?.add(&hcur.matmul(w_hh)?)?.broadcast_add(bias),
            None,
            |k, hcur| hs[time(k)] = Some(hcur.clone()),
        )?;
        Ok(hs.into_iter().flatten().collect())
    }
}
