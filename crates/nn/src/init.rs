//! Parameter initialisation. Every draw is one `range_f32` of the caller's [`Rng`], in the
//! order of the tensors and, within a tensor, of its row-major elements.

use crate::Rng;
use candle_core::{Device, Result, Tensor, Var};
use std::collections::BTreeMap;

/// `n` draws uniform in [−k, k).
pub fn uniform(n: usize, k: f32, rng: &mut Rng) -> Vec<f32> {
    (0..n).map(|_| rng.range_f32(-k, k)).collect()
}

/// LSTM weights (input and recurrent): uniform ±1/√`h`, `h` the hidden size.
pub fn lstm_uniform(n: usize, h: usize, rng: &mut Rng) -> Vec<f32> {
    uniform(n, 1.0 / (h as f32).sqrt(), rng)
}

/// Dense weights: Glorot (Xavier) uniform, ±√(6 / (fan_in + fan_out)).
pub fn glorot_uniform(n: usize, fan_in: usize, fan_out: usize, rng: &mut Rng) -> Vec<f32> {
    uniform(n, (6.0 / (fan_in + fan_out) as f32).sqrt(), rng)
}

/// LSTM bias of `n` entries (one or more directions' `4h` gate blocks, gate order i, f, g,
/// o): 1 on the forget gate (Jozefowicz et al.; Keras' `unit_forget_bias`), 0 elsewhere. No
/// draws.
pub fn forget_gate_bias(n: usize, h: usize) -> Vec<f32> {
    (0..n).map(|i| if i % (4 * h) >= h && i % (4 * h) < 2 * h { 1.0 } else { 0.0 }).collect()
}

/// Fresh trainable parameters: for each `(name, shape)` in order, `init(name, shape)` gives
/// its row-major values. Returns the map the network reads (the variables' tensors, by name)
/// and the variables for the optimiser, in `shapes` order.
pub fn init_vars<N: Into<String>>(
    shapes: impl IntoIterator<Item = (N, Vec<usize>)>,
    dev: &Device,
    mut init: impl FnMut(&str, &[usize]) -> Vec<f32>,
) -> Result<(BTreeMap<String, Tensor>, Vec<Var>)> {
    let mut params = BTreeMap::new();
    let mut vars = Vec::new();
    for (name, shape) in shapes {
        let name = name.into();
        let v = init(&name, &shape);
        let var = Var::from_tensor(&Tensor::from_vec(v, shape, dev)?)?;
        params.insert(name, var.as_tensor().clone());
        vars.push(var);
    }
    Ok((params, vars))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn forget_bias_per_direction() {
        let b = forget_gate_bias(16, 2);
        assert_eq!(b, [0., 0., 1., 1., 0., 0., 0., 0., 0., 0., 1., 1., 0., 0., 0., 0.]);
    }

    #[test]
    fn vars_in_order_and_ranges() {
        let mut rng = Rng::seeded(1);
        let (p, vars) = init_vars([("w", vec![3, 4]), ("b", vec![4])], &Device::Cpu, |name, shape| match name {
            "w" => glorot_uniform(12, shape[0], shape[1], &mut rng),
            _ => vec![0.0; shape[0]],
        })
        .expect("init");
        assert_eq!(vars.len(), 2);
        assert_eq!(vars[0].as_tensor().dims(), [3, 4]);
        let w = p["w"].flatten_all().and_then(|t| t.to_vec1::<f32>()).expect("w");
        let k = (6.0f32 / 7.0).sqrt();
        assert!(w.iter().all(|v| v.abs() <= k));
        let mut again = Rng::seeded(1);
        assert_eq!(w, glorot_uniform(12, 3, 4, &mut again));
    }
}
