//! The LSTM: its cell and the recurrence over the steps of a sequence.
//!
//! Gate order i, f, g, o along the last axis of the pre-activations (`4H` wide): weights are
//! stored `[in, 4H]` / `[H, 4H]` and applied as `x·W`. The callers own the weights (their
//! names, and whether the two directions of a bidirectional layer are separate tensors or
//! fused) and compute the pre-activations; the recurrence runs the cell over them.

use candle_core::{DType, Device, Result, Shape, Tensor};

/// One LSTM step over gate pre-activations `g` (`[.., 4H]`, gate order i, f, g, o) and the
/// cell state `c` (`[.., H]`): returns the new `(h, c)`, `c' = f·c + i·g̃`, `h' = o·tanh(c')`.
pub fn cell(g: &Tensor, c: &Tensor, h: usize) -> Result<(Tensor, Tensor)> {
    let ax = g.rank() - 1;
    let s = candle_nn::ops::sigmoid(g)?;
    let i = s.narrow(ax, 0, h)?;
    let f = s.narrow(ax, h, h)?;
    let o = s.narrow(ax, 3 * h, h)?;
    let gg = g.narrow(ax, 2 * h, h)?.tanh()?;
    let c_new = f.mul(c)?.add(&i.mul(&gg)?)?;
    let h_new = o.mul(&c_new.tanh()?)?;
    Ok((h_new, c_new))
}

/// The state after the last step.
pub struct State {
    pub h: Tensor,
    pub c: Tensor,
}

/// Runs the cell over `steps` steps from a zero state of `shape` (`[.., H]`; e.g. `(B, H)`,
/// or `(2, B, H)` for both directions at once). `gates(k, h)` gives step `k`'s pre-activations
/// from the previous output `h` (the caller maps `k` to its time index: a backward direction
/// reads its input reversed). With `mask` (`(steps, ..)`, 1 = real step, 0 = padding,
/// broadcast over the state's shape), a masked step leaves the state untouched
/// (`s ← s + (s' − s)·m`), so a padded example ends with the state of its last real step and a
/// time-reversed direction starts at it. `each(k, h)` sees every step's output. Returns the
/// final state.
pub fn recurrence(
    steps: usize,
    shape: impl Into<Shape>,
    dev: &Device,
    mut gates: impl FnMut(usize, &Tensor) -> Result<Tensor>,
    mask: Option<&Tensor>,
    mut each: impl FnMut(usize, &Tensor),
) -> Result<State> {
    let shape: Shape = shape.into();
    let h = *shape.dims().last().unwrap_or(&0);
    let mut hc = Tensor::zeros(&shape, DType::F32, dev)?;
    let mut cc = Tensor::zeros(&shape, DType::F32, dev)?;
    for k in 0..steps {
        let g = gates(k, &hc)?;
        let (h_new, c_new) = cell(&g, &cc, h)?;
        match mask {
            Some(mask) => {
                let m = mask.get(k)?;
                cc = cc.add(&c_new.sub(&cc)?.broadcast_mul(&m)?)?;
                hc = hc.add(&h_new.sub(&hc)?.broadcast_mul(&m)?)?;
            }
            None => {
                cc = c_new;
                hc = h_new;
            }
        }
        each(k, &hc);
    }
    Ok(State { h: hc, c: cc })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(v: &[f32], shape: &[usize]) -> Tensor {
        Tensor::from_slice(v, shape, &Device::Cpu).expect("tensor")
    }

    #[test]
    fn cell_matches_the_equations() {
        let g = t(&[0.5, -1.0, 0.3, 2.0], &[1, 4]);
        let c = t(&[0.7], &[1, 1]);
        let (h, c2) = cell(&g, &c, 1).expect("cell");
        let sig = |x: f32| 1.0 / (1.0 + (-x).exp());
        let want_c = sig(-1.0) * 0.7 + sig(0.5) * 0.3f32.tanh();
        let want_h = sig(2.0) * want_c.tanh();
        let (h, c2) = (h.to_vec2::<f32>().expect("h")[0][0], c2.to_vec2::<f32>().expect("c")[0][0]);
        assert!((c2 - want_c).abs() < 1e-6 && (h - want_h).abs() < 1e-6, "{h} {c2}");
    }

    #[test]
    fn masked_steps_keep_the_state() {
        let dev = Device::Cpu;
        let w = t(&[0.3, -0.2, 0.5, 0.1], &[1, 4]);
        let x = [1.0f32, -0.5, 0.25];
        let gates = |k: usize, h: &Tensor| h.matmul(&w)?.broadcast_add(&t(&[x[k]; 4], &[4]));
        // batch of 2 (one column each): the second example is one step long
        let mask = t(&[1., 1., 1., 0., 1., 0.], &[3, 2, 1]);
        let full = recurrence(3, (2, 1), &dev, gates, Some(&mask), |_, _| ()).expect("masked");
        let mut outs = Vec::new();
        let one = recurrence(1, (2, 1), &dev, gates, None, |_, h| outs.push(h.clone())).expect("one");
        let (a, b) = (full.h.to_vec2::<f32>().expect("h"), one.h.to_vec2::<f32>().expect("h"));
        assert_eq!(a[1], b[1]);
        assert_ne!(a[0], b[0]);
        assert_eq!(outs.len(), 1);
    }
}
