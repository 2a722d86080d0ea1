//! Training-data augmentation: left/right mirrored copies of the takes
//! ([`TrainConfig::mirror_augment`]), tempo copies ([`TrainConfig::tempo_augment`]; the same
//! time scaling serves test-time tempo augmentation), and the per-window draws of the
//! experimental feature scaling and input noise ([`crate::Experimental`]).

use crate::config::TrainConfig;
use crate::error::{PhasesError, Result};
use crate::features::partners;
use crate::sequence::{LabelledSequence, Sequence};
use ggflow_core::rng::SplitMix64 as Rng;

/// Standardisation key of a training take or copy: (group of its take, kind of copy).
pub(crate) type StandardisationKey = (usize, usize);

/// The augmented training copies of `data` (takes of standardisation groups `groups`), in
/// order: with `mirror_augment` every take mirrored, then with `tempo_augment` a > 0 every
/// take and then every mirrored copy played `1 - a` and `1 + a` times as fast. Returned with
/// the standardisation key of every take and copy, the takes first, then the copies: (group of
/// the take, kind of copy: 0 the take itself, 1 mirrored, 2 + 2·m + i the i-th tempo of the
/// take (m = 0) or of its mirrored copy (m = 1)).
pub(crate) fn training_copies(
    data: &[LabelledSequence],
    groups: &[usize],
    config: &TrainConfig,
) -> Result<(Vec<LabelledSequence>, Vec<StandardisationKey>)> {
    let mut copies: Vec<LabelledSequence> = if config.mirror_augment {
        data.iter().map(|ls| mirror(ls, config.mirror_axis)).collect::<Result<_>>()?
    } else {
        vec![]
    };
    let n = data.len();
    let mut keys: Vec<StandardisationKey> = (0..n).map(|i| (groups[i], 0)).collect();
    keys.extend((0..copies.len()).map(|i| (groups[i], 1)));
    let mut tempo: Vec<LabelledSequence> = Vec::new();
    if config.tempo_augment > 0.0 {
        for (si, ls) in data.iter().chain(&copies).enumerate() {
            for (ki, k) in [1.0 - config.tempo_augment, 1.0 + config.tempo_augment].into_iter().enumerate() {
                if k > 0.0 {
                    // played k times as fast: every time divided by k
                    tempo.push(LabelledSequence { seq: time_scaled(&ls.seq, k as f64), labels: ls.labels.clone() });
                    keys.push((groups[si % n], 2 + 2 * (si / n) + ki));
                }
            }
        }
    }
    copies.extend(tempo);
    Ok((copies, keys))
}

/// Left/right mirror: `left_*` and `right_*` joints swap, the `axis` coordinate is negated.
pub(crate) fn mirror(ls: &LabelledSequence, axis: usize) -> Result<LabelledSequence> {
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

/// `seq` played `k` times as fast (every time divided by `k`, as the training tempo copies);
/// `k = 1` is `seq` itself.
pub(crate) fn time_scaled(seq: &Sequence, k: f64) -> Sequence {
    let mut s = seq.clone();
    if k != 1.0 {
        s.times.iter_mut().for_each(|t| *t /= k);
    }
    s
}

/// The feature scale of one training window under `scale_augment` `a`: uniform in
/// [1 - a, 1 + a] (one draw), or 1 without a draw when `a` is 0.
pub(crate) fn window_scale(rng: &mut Rng, a: f32) -> f32 {
    if a > 0.0 {
        rng.range_f32(1.0 - a, 1.0 + a)
    } else {
        1.0
    }
}

/// Adds Gaussian noise of standard deviation `sigma` (`input_noise`) to every value of `row`
/// (one normal draw each), nothing when `sigma` is 0.
pub(crate) fn add_noise(row: &mut [f32], sigma: f32, rng: &mut Rng) {
    if sigma > 0.0 {
        for d in row.iter_mut() {
            *d += sigma * gauss(rng);
        }
    }
}

/// A standard normal draw (Box–Muller).
fn gauss(rng: &mut Rng) -> f32 {
    let u = rng.uniform_f32().max(1e-7);
    let v = rng.uniform_f32();
    (-2.0 * u.ln()).sqrt() * (std::f32::consts::TAU * v).cos()
}
