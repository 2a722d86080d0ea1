//! The network of Fig. 6.1 on candle tensors, with a masked bidirectional LSTM.
//!
//! Layout of the parameters (gate order i, f, g, o):
//! * `in.w [F, D]`, `in.b [D]`: the linear dense layer (D = 64).
//! * `lstm.w_ih [D, 8H]`, `lstm.b [8H]`: input projections, forward direction in columns
//!   `0..4H`, backward in `4H..8H`; `lstm.w_hh [2, H, 4H]`: both directions' recurrent
//!   weights, so one batched matmul per step serves both directions.
//! * `bn.gamma`, `bn.beta [2H]` (trainable) and `bn.mean`, `bn.var [2H]` (population
//!   statistics) of the batch norm after the LSTM.
//! * `out.w [2H, 12]`, `out.b [12]`: the sigmoid output layer.
//!
//! The initialisation and the LSTM cell and masked recurrence are `ggflow-nn`'s; the gate
//! pre-activations are `(x·W_ih + b)` of all steps at once, then `+ h·W_hh` per step (the
//! phase model's order differs; see `ggflow-nn`).

use crate::data::OUTPUTS;
use crate::error::{ModelError, Result};
use candle_core::{Device, Tensor};
use ggflow_nn::{init, lstm, Rng};
use std::collections::BTreeMap;

pub(crate) const BN_EPS: f64 = 1e-3;

/// Trainable parameters and their shapes.
pub(crate) fn param_shapes(f: usize, d: usize, h: usize) -> Vec<(&'static str, Vec<usize>)> {
    vec![
        ("in.w", vec![f, d]),
        ("in.b", vec![d]),
        ("lstm.w_ih", vec![d, 8 * h]),
        ("lstm.w_hh", vec![2, h, 4 * h]),
        ("lstm.b", vec![8 * h]),
        ("bn.gamma", vec![2 * h]),
        ("bn.beta", vec![2 * h]),
        ("out.w", vec![2 * h, OUTPUTS]),
        ("out.b", vec![OUTPUTS]),
    ]
}

pub(crate) fn init_param(name: &str, shape: &[usize], h: usize, rng: &mut Rng) -> Vec<f32> {
    let n: usize = shape.iter().product();
    match name {
        "in.b" | "out.b" | "bn.beta" => vec![0.0; n],
        "bn.gamma" => vec![1.0; n],
        // forget-gate bias 1 (Jozefowicz et al.; Keras' unit_forget_bias): remembers early on
        "lstm.b" => init::forget_gate_bias(n, h),
        "lstm.w_ih" | "lstm.w_hh" => init::lstm_uniform(n, h, rng),
        _ => init::glorot_uniform(n, shape[0], shape[shape.len() - 1], rng),
    }
}

/// How the batch norm after the LSTM normalises.
pub(crate) enum BnMode<'a> {
    /// Training: statistics of the batch.
    Batch,
    /// Inference: stored population mean and variance.
    Stats(&'a Tensor, &'a Tensor),
}

pub(crate) struct Net<'a> {
    pub p: &'a BTreeMap<String, Tensor>,
    pub hidden: usize,
}

impl Net<'_> {
    fn get(&self, k: &str) -> Result<&Tensor> {
        self.p.get(k).ok_or_else(|| ModelError::Invalid(format!("model lacks parameter {k}")))
    }

    /// `x`: (T, B, F) standardised frames, zero past each example's end; `mask`: (T, 2, B, 1)
    /// with `mask[t, 0, b] = t < len_b` (forward) and `mask[t, 1, b] = T-1-t < len_b`
    /// (backward, time reversed); `drop_in`: (1, B, D) scaled keep-mask on the LSTM input,
    /// one per sequence as Keras' LSTM `dropout` does. Returns the final states of both
    /// directions, (B, 2H).
    ///
    /// Masked steps leave the state untouched, so an example's result does not depend on the
    /// padding: the forward state is the one after its last real frame and the backward
    /// direction starts at its last real frame. That lets a batch run only to its longest
    /// example instead of always 550 steps.
    pub fn encode(&self, x: &Tensor, mask: &Tensor, drop_in: Option<&Tensor>) -> Result<Tensor> {
        let (t_len, b, f) = x.dims3()?;
        let h = self.hidden;
        let dev = x.device();
        let d = self.get("in.w")?.dim(1)?;
        let dense = x.reshape((t_len * b, f))?.matmul(self.get("in.w")?)?.broadcast_add(self.get("in.b")?)?;
        let dense = match drop_in {
            Some(m) => dense.reshape((t_len, b, d))?.broadcast_mul(m)?.reshape((t_len * b, d))?,
            None => dense,
        };
        // Input projections of all steps at once: one large matmul instead of T small ones.
        let xp =
            dense.matmul(self.get("lstm.w_ih")?)?.broadcast_add(self.get("lstm.b")?)?.reshape((t_len, b, 8 * h))?;
        let rev: Vec<u32> = (0..t_len as u32).rev().collect();
        let rev = Tensor::from_vec(rev, t_len, dev)?;
        let fw = xp.narrow(2, 0, 4 * h)?;
        let bw = xp.narrow(2, 4 * h, 4 * h)?.contiguous()?.index_select(&rev, 0)?;
        let xs = Tensor::stack(&[fw, bw], 1)?; // (T, 2, B, 4H)
        let whh = self.get("lstm.w_hh")?;
        let state =
            lstm::recurrence(t_len, (2, b, h), dev, |t, hc| xs.get(t)?.add(&hc.matmul(whh)?), Some(mask), |_, _| ())?;
        Ok(Tensor::cat(&[state.h.get(0)?, state.h.get(1)?], 1)?)
    }

    /// Batch norm → dropout (`drop`: (B, 2H) scaled keep-mask) → dense → sigmoid: (B, 12).
    pub fn head(&self, z: &Tensor, bn: BnMode, drop: Option<&Tensor>) -> Result<Tensor> {
        let zn = match bn {
            BnMode::Batch => {
                let mean = z.mean_keepdim(0)?;
                let dz = z.broadcast_sub(&mean)?;
                let var = dz.sqr()?.mean_keepdim(0)?;
                dz.broadcast_div(&(var + BN_EPS)?.sqrt()?)?
            }
            BnMode::Stats(mean, var) => z.broadcast_sub(mean)?.broadcast_div(&(var + BN_EPS)?.sqrt()?)?,
        };
        let y = zn.broadcast_mul(self.get("bn.gamma")?)?.broadcast_add(self.get("bn.beta")?)?;
        let y = match drop {
            Some(m) => y.mul(m)?,
            None => y,
        };
        let logits = y.matmul(self.get("out.w")?)?.broadcast_add(self.get("out.b")?)?;
        Ok(candle_nn::ops::sigmoid(&logits)?)
    }
}

/// Reusable host buffers for one batch (cleared, not reallocated, between batches).
#[derive(Default)]
pub(crate) struct BatchBuf {
    pub x: Vec<f32>,
    pub mask: Vec<f32>,
}

impl BatchBuf {
    /// Packs `items` (each `(frames [len × f], len)`, already standardised and pooled) into
    /// the (T, B, F) input and (T, 2, B, 1) mask tensors, T = the longest item.
    pub fn pack<'a>(
        &mut self,
        items: impl ExactSizeIterator<Item = (&'a [f32], usize)> + Clone,
        f: usize,
        dev: &Device,
    ) -> Result<(Tensor, Tensor)> {
        let b = items.len();
        let t_len = items.clone().map(|(_, l)| l).max().unwrap_or(0).max(1);
        self.x.clear();
        self.x.resize(t_len * b * f, 0.0);
        self.mask.clear();
        self.mask.resize(t_len * 2 * b, 0.0);
        for (bi, (frames, len)) in items.enumerate() {
            for t in 0..len.min(t_len) {
                self.x[(t * b + bi) * f..(t * b + bi + 1) * f].copy_from_slice(&frames[t * f..(t + 1) * f]);
            }
            for t in 0..t_len {
                if t < len {
                    self.mask[t * 2 * b + bi] = 1.0;
                }
                if t_len - 1 - t < len {
                    self.mask[t * 2 * b + b + bi] = 1.0;
                }
            }
        }
        Ok((Tensor::from_slice(&self.x, (t_len, b, f), dev)?, Tensor::from_slice(&self.mask, (t_len, 2, b, 1), dev)?))
    }
}
