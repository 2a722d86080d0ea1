//! Per-frame input features at the model rate ([`crate::FeatureConfig`] and the feature fields of
//! [`crate::Experimental`]): velocities, positions, speeds, accelerations, rest-pose-relative and
//! hand-swap-invariant features, and the per-sequence (or per-group) standardisation.

use crate::config::TrainConfig;
use crate::sequence::Sequence;

/// Per-feature mean and standard deviation used by the per-sequence standardisation
/// ([`crate::FeatureConfig::per_sequence`]) of the standardised block (the first `f0` columns).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct SeqNorm {
    mean: Vec<f32>,
    std: Vec<f32>,
}

/// Per-frame features of a sequence already at the model rate: `(data [T×F], F)`,
/// standardised per sequence over `norm` when given (a group of takes, e.g. one user's),
/// else over the sequence itself.
pub(crate) fn raw_features(seq: &Sequence, cfg: &TrainConfig, norm: Option<&SeqNorm>) -> (Vec<f32>, usize) {
    let (mut out, f, f0) = unstandardised_features(seq, cfg);
    if cfg.features.per_sequence && seq.num_frames() > 1 && f0 > 0 {
        let own;
        let nm = match norm {
            Some(nm) => nm,
            None => {
                own = seq_norm(std::iter::once(out.as_slice()), f);
                &own
            }
        };
        standardise(&mut out, f, f0, nm);
    }
    (out, f)
}

/// Standardises the first `f0` columns of every `f`-wide row of `out` by `nm`.
pub(crate) fn standardise(out: &mut [f32], f: usize, f0: usize, nm: &SeqNorm) {
    for row in out.chunks_mut(f) {
        for k in 0..f0 {
            row[k] = (row[k] - nm.mean[k]) / nm.std[k];
        }
    }
}

/// Mean and standard deviation of every feature over the rows of several `f`-wide feature
/// blocks (one per take of a group).
pub(crate) fn seq_norm<'a>(blocks: impl Iterator<Item = &'a [f32]>, f: usize) -> SeqNorm {
    let all: Vec<f32> = blocks.flat_map(|b| b.iter().copied()).collect();
    let (mean, std) = mean_std(&all, f);
    SeqNorm { mean, std }
}

/// The per-sequence standardisation statistics over a group of sequences (resampled to the
/// model rate; at least 2 frames each to count, as in the per-take standardisation).
pub(crate) fn group_norm<'a>(seqs: impl Iterator<Item = &'a Sequence>, cfg: &TrainConfig) -> Option<SeqNorm> {
    let mut f = 0;
    let feats: Vec<Vec<f32>> = seqs
        .map(|s| s.resample(cfg.fps))
        .filter(|r| r.num_frames() > 1)
        .map(|r| {
            let (v, ff, _) = unstandardised_features(&r, cfg);
            f = ff;
            v
        })
        .collect();
    (!feats.is_empty() && f > 0).then(|| seq_norm(feats.iter().map(Vec::as_slice), f))
}

/// Per-frame features of a sequence already at the model rate before the per-sequence
/// standardisation: `(data [T×F], F, F0)`, the first `F0` columns being the ones it applies
/// to (the rest-pose columns after them are kept as they are).
pub(crate) fn unstandardised_features(seq: &Sequence, cfg: &TrainConfig) -> (Vec<f32>, usize, usize) {
    let (fc, ex, fps) = (&cfg.features, &cfg.experimental, cfg.fps);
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
    let f0 = nj
        * (3 * fc.velocities as usize + 3 * fc.positions as usize + fc.speeds as usize + 3 * fc.accelerations as usize);
    let fr = if ex.rest_relative { 5 * nj } else { 0 };
    let f = f0 + fr;
    let mut out = Vec::with_capacity(n * f);
    let fps = fps as f32;
    for t in 0..n {
        let (a, b) = if t == 0 { (0, 1.min(n - 1)) } else { (t - 1, t) };
        let vel = |j: usize| {
            let (p, q) = (seq.get(a, j), seq.get(b, j));
            [(q[0] - p[0]) * fps, (q[1] - p[1]) * fps, (q[2] - p[2]) * fps]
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
            let (p0, p1, p2) = (t.saturating_sub(2).min(n - 1), t.saturating_sub(1).min(n - 1), t);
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
        out.extend(std::iter::repeat_n(0.0, fr));
    }
    if fr > 0 && n > 0 {
        rest_features(seq, ex.rest_quantile, fps, &mut out, f0, f);
    }
    if ex.hand_invariant {
        let lat = Some(ex.lateral_axis);
        let mut blocks = Vec::new();
        for (on, w, l) in [
            (fc.velocities, 3, lat),
            (fc.positions, 3, lat),
            (fc.accelerations, 3, lat),
            (fc.speeds, 1, None),
            (ex.rest_relative, 5, lat),
        ] {
            if on {
                blocks.push((w, l));
            }
        }
        hand_invariant(&mut out, f, &seq.joint_names, &blocks);
    }
    (out, f, f0)
}

/// The take's rest pose: per joint and coordinate, the median position over the
/// `quantile` slowest frames (summed joint speed).
fn rest_pose(seq: &Sequence, quantile: f32) -> Vec<[f32; 3]> {
    let n = seq.num_frames();
    let nj = seq.num_joints();
    let speed: Vec<f32> = (0..n)
        .map(|t| {
            let (a, b) = if t == 0 { (0, 1.min(n - 1)) } else { (t - 1, t) };
            (0..nj)
                .map(|j| {
                    let (p, q) = (seq.get(a, j), seq.get(b, j));
                    ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) + (q[2] - p[2]).powi(2)).sqrt()
                })
                .sum()
        })
        .collect();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| speed[a].total_cmp(&speed[b]).then(a.cmp(&b)));
    let k = ((n as f32 * quantile.clamp(0.0, 1.0)).round() as usize).clamp(1, n);
    let slow = &order[..k];
    (0..nj)
        .map(|j| {
            let mut r = [0f32; 3];
            for (ax, v) in r.iter_mut().enumerate() {
                let mut xs: Vec<f32> = slow.iter().map(|&t| seq.get(t, j)[ax]).collect();
                xs.sort_by(|a, b| a.total_cmp(b));
                *v = xs[xs.len() / 2];
            }
            r
        })
        .collect()
}

/// Fills columns `f0..f` of every row of `out` (`f` wide): per joint, position minus the rest
/// pose (3), distance from it (1) and the distance's rate of change (1, units/s).
fn rest_features(seq: &Sequence, quantile: f32, fps: f32, out: &mut [f32], f0: usize, f: usize) {
    let n = seq.num_frames();
    let nj = seq.num_joints();
    let rest = rest_pose(seq, quantile);
    let dist = |t: usize, j: usize| {
        let p = seq.get(t, j);
        let r = rest[j];
        ((p[0] - r[0]).powi(2) + (p[1] - r[1]).powi(2) + (p[2] - r[2]).powi(2)).sqrt()
    };
    for t in 0..n {
        let row = &mut out[t * f + f0..(t + 1) * f];
        let (a, b) = if t == 0 { (0, 1.min(n - 1)) } else { (t - 1, t) };
        for j in 0..nj {
            let p = seq.get(t, j);
            let r = rest[j];
            row[5 * j] = p[0] - r[0];
            row[5 * j + 1] = p[1] - r[1];
            row[5 * j + 2] = p[2] - r[2];
            row[5 * j + 3] = dist(t, j);
            row[5 * j + 4] = (dist(b, j) - dist(a, j)) * fps;
        }
    }
}

/// Per-column mean and standard deviation (floored at 1e-6) of `f`-wide rows.
pub(crate) fn mean_std(data: &[f32], f: usize) -> (Vec<f32>, Vec<f32>) {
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
    let s = s.iter().map(|x| ((x / n).sqrt().max(1e-6)) as f32).collect();
    (m.iter().map(|&x| x as f32).collect(), s)
}

/// For every joint the index of its left/right partner (`left_X` ↔ `right_X`), or its own
/// index where there is none.
pub(crate) fn partners(names: &[String]) -> Vec<usize> {
    names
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
        .collect()
}

/// [`crate::Experimental::hand_invariant`] on the rows of `out` (`f` wide, the per-joint blocks of
/// [`unstandardised_features`] in order: `(per-joint width, lateral component)` each).
fn hand_invariant(out: &mut [f32], f: usize, names: &[String], blocks: &[(usize, Option<usize>)]) {
    let partner = partners(names);
    let nj = names.len();
    // (left, right) index pairs, each once
    let pairs: Vec<(usize, usize)> =
        (0..nj).filter(|&j| partner[j] != j && names[j].starts_with("left_")).map(|j| (j, partner[j])).collect();
    let single: Vec<usize> = (0..nj).filter(|&j| partner[j] == j).collect();
    for row in out.chunks_mut(f) {
        let mut off = 0;
        for &(w, lateral) in blocks {
            // unpaired joints: the mirror image negates their lateral coordinate
            if let Some(c) = lateral {
                for &j in &single {
                    if let Some(v) = row.get_mut(off + j * w + c) {
                        *v = v.abs();
                    }
                }
            }
            for &(l, r) in &pairs {
                for c in 0..w {
                    let (il, ir) = (off + l * w + c, off + r * w + c);
                    if ir >= row.len() || il >= row.len() {
                        continue;
                    }
                    let (a, b) = (row[il], row[ir]);
                    let sum = a + b;
                    row[il] = if lateral == Some(c) { sum.abs() } else { sum };
                    row[ir] = (a - b).abs();
                }
            }
            off += w * nj;
        }
    }
}
