//! The optimiser: candle-nn's AdamW (β₁ 0.9, β₂ 0.999, ε 1e-8), one step per batch.

use candle_core::{Result, Tensor, Var};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};

/// AdamW over `vars` with step size `lr` and decoupled weight decay `weight_decay` (0 =
/// plain Adam), candle-nn's other defaults.
pub fn adamw(vars: Vec<Var>, lr: f64, weight_decay: f64) -> Result<AdamW> {
    AdamW::new(vars, ParamsAdamW { lr, weight_decay, ..ParamsAdamW::default() })
}

/// One optimiser step on the scalar `loss` (back-propagation and the update); returns the
/// loss value, which the caller checks for finiteness (its error names its epoch).
pub fn step(opt: &mut AdamW, loss: &Tensor) -> Result<f32> {
    opt.backward_step(loss)?;
    loss.to_scalar::<f32>()
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;

    #[test]
    fn minimises_a_quadratic() {
        let v = Var::from_tensor(&Tensor::new(&[3.0f32], &Device::Cpu).expect("t")).expect("var");
        let mut opt = adamw(vec![v.clone()], 0.1, 0.0).expect("opt");
        let mut last = f32::MAX;
        for _ in 0..100 {
            last = step(&mut opt, &v.as_tensor().sqr().expect("sq").sum_all().expect("sum")).expect("step");
        }
        assert!(last < 0.1, "{last}");
    }
}
