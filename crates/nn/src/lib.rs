//! The neural-network pieces the learned models share (`ggflow-phases`' phase classifier and
//! `ggflow-param-model`'s parameter predictor), on candle tensors on the CPU. Each model keeps
//! its own architecture around them (features, input layers, heads, batch norm, losses, epoch
//! loops, parameter names and file layouts); what is here is the part that is the same:
//!
//! - [`init`]: the initialisation distributions (uniform ±1/√H LSTM weights, Glorot-uniform
//!   dense weights, the forget-gate bias 1) and the `(name, shape)` → variables loop, drawing
//!   from one [`Rng`] in shape order;
//! - [`keep_mask`]: inverted-dropout keep-masks;
//! - [`lstm`]: the LSTM cell (gate order i, f, g, o) and the recurrence over the steps, with
//!   an optional per-step mask that leaves the state of padded steps untouched;
//! - [`optim`]: the AdamW optimiser and its step.
//!
//! Why not candle-nn's `rnn::LSTM`: it stores `w_ih` / `w_hh` as `[4H, in]` (PyTorch layout,
//! applied transposed) with two biases (`b_ih`, `b_hh`) added in its own order, runs one
//! direction without masking, and so neither reproduces the trained models bit for bit nor
//! reads their model files. The recurrence here takes the gate pre-activations from the
//! caller, because the two models compute them in a different (and, in floating point,
//! not interchangeable) order: the phase model per step as `x·W_ih + h·W_hh`, then `+ b`; the
//! parameter model with `x·W_ih + b` of all steps and both directions hoisted into one matmul,
//! then `+ h·W_hh` batched over the two directions.

pub mod init;
pub mod lstm;
pub mod optim;

pub use ggflow_core::rng::SplitMix64 as Rng;

/// Inverted-dropout keep-mask of `n` entries: 0 with probability `p` (one `uniform_f32` draw
/// per entry, in order), else `1 / (1 − p)`.
pub fn keep_mask(rng: &mut Rng, n: usize, p: f32) -> Vec<f32> {
    let keep = 1.0 / (1.0 - p);
    (0..n).map(|_| if rng.uniform_f32() < p { 0.0 } else { keep }).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keep_mask_scales_kept_entries() {
        let mut rng = Rng::seeded(3);
        let m = keep_mask(&mut rng, 1000, 0.25);
        assert!(m.iter().all(|&v| v == 0.0 || (v - 4.0 / 3.0).abs() < 1e-6));
        let dropped = m.iter().filter(|&&v| v == 0.0).count();
        assert!((150..350).contains(&dropped), "{dropped}");
        // p = 0 keeps everything (and still draws, so the stream stays aligned)
        assert!(keep_mask(&mut rng, 10, 0.0).iter().all(|&v| v == 1.0));
    }
}
