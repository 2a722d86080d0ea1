//! The five gesture parameters of a stroke, per hand (thesis §6.2.2, Eq. 6.1–6.5).
//!
//! All positions are metres (see [`crate::skeleton::RolePositions`]); a stroke covering
//! frames `s..e` has `e − s` positions and `e − s − 1` frame-to-frame speeds
//! `v_i = ‖p_{i+1} − p_i‖ · fps`.
//!
//! * **velocity** (m/s, Eq. 6.1): `max_i v_i`. The norm is [`SpeedNorm`]: by default the
//!   thesis' **L1 speed** `(|Δx|+|Δy|+|Δz|)/Δt` (Eq. 6.1 / Eq. 5.6); `Euclidean` is the
//!   physical speed (for a straight diagonal move L1 reads up to √3 × higher).
//! * **initial acceleration** (Eq. 6.2): `mean(v[0 .. peaks[0]])` where `peaks` are the
//!   local maxima of `v` thinned to a minimum peak distance of `len(v)/3` samples
//!   (`scipy.signal.find_peaks(v, distance=…)` semantics: highest peaks kept first). As in the
//!   thesis this is **a mean velocity in m/s**, not an acceleration; we keep the thesis
//!   definition. With no interior local maximum the first peak is `argmax v`; when that is
//!   sample 0 the value is `v[0]`.
//! * **path length** (m, Eq. 6.3.1): `Σ ‖Δp‖` with the same norm as velocity (so it is the
//!   integral of the reported speed).
//! * **major axis length** (m, Eq. 6.3.2): Euclidean distance between `p_max = argmax(x+y+z)`
//!   and `p_min = argmin(x+y+z)` over the stroke.
//! * **arm swivel** (degrees, Eq. 6.4): per frame, the (acute, 0–90°) angle between the
//!   plane through shoulder, elbow and wrist and the vertical plane through shoulder and
//!   wrist; 0 = elbow in the vertical plane (straight below or above the shoulder–wrist
//!   line). The sign is positive when the elbow lies *outwards* of the vertical plane (away
//!   from the body; the body's lateral direction is taken from the left and right shoulders
//!   in the same frame), and the right arm's value is negated, so left outwards is positive
//!   and right outwards negative (Table 6.1). Range −90..90. The stroke value is the mean over frames. **Ill-conditioned frames** are
//!   left out of the mean: those whose shoulder→wrist line is within
//!   [`ParamConfig::swivel_min_angle_deg`] (default 15°) of vertical (arm hanging: the
//!   vertical plane is undefined) and those with an almost straight arm (elbow within 1° of
//!   the shoulder–wrist line: the arm plane is undefined). A stroke with no well-conditioned
//!   frame has `arm_swivel = None`.
//! * **hand opening** (cm, Eq. 6.5): mean over frames of the mean distance of the four
//!   fingertips (index, middle, ring, pinky; no thumb) from the hand base. `None` unless all
//!   four fingertips and the hand base are mapped.
//!
//! A parameter whose roles are missing is `None`; nothing is guessed.

use crate::math::{cross, dot, norm, perp, scale, sub};
use crate::skeleton::ArmTracks;
use serde::{Deserialize, Serialize};
use std::ops::Range;

/// Which norm turns a displacement into a speed / path increment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum SpeedNorm {
    /// `|Δx| + |Δy| + |Δz|` (thesis Eq. 6.1, Eq. 5.6).
    #[default]
    L1,
    /// `sqrt(Δx² + Δy² + Δz²)`.
    Euclidean,
}

impl SpeedNorm {
    #[inline]
    pub fn norm(self, a: [f64; 3], b: [f64; 3]) -> f64 {
        let d = sub(b, a);
        match self {
            SpeedNorm::L1 => d[0].abs() + d[1].abs() + d[2].abs(),
            SpeedNorm::Euclidean => norm(d),
        }
    }
}

/// Tunables of the parameter computation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ParamConfig {
    pub speed: SpeedNorm,
    /// Frames whose shoulder→wrist line is closer than this to vertical are left out of the
    /// swivel mean (degrees).
    pub swivel_min_angle_deg: f64,
    /// Minimum peak distance for Eq. 6.2 as a fraction of the stroke's speed samples.
    pub peak_distance_fraction: f64,
    /// Measure wrist motion relative to the hips position (removes walking and body sway
    /// from velocity, acceleration and size; swivel and hand opening are unaffected).
    /// Off by default: the thesis measures in world space.
    pub relative_to_hips: bool,
}

impl Default for ParamConfig {
    fn default() -> Self {
        ParamConfig {
            speed: SpeedNorm::L1,
            swivel_min_angle_deg: 15.0,
            peak_distance_fraction: 1.0 / 3.0,
            relative_to_hips: false,
        }
    }
}

/// The five parameters of one hand over one stroke (six numbers: size has two).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct GestureParams {
    /// m/s
    pub velocity: Option<f64>,
    /// m/s (a mean velocity, thesis Eq. 6.2)
    pub initial_acceleration: Option<f64>,
    /// m
    pub path_length: Option<f64>,
    /// m
    pub major_axis_length: Option<f64>,
    /// degrees, left positive outwards, right negative outwards
    pub arm_swivel: Option<f64>,
    /// cm
    pub hand_opening: Option<f64>,
}

/// Names of the six values, in [`GestureParams::to_array`] order.
pub const PARAM_NAMES: [&str; 6] =
    ["velocity", "initial_acceleration", "path_length", "major_axis_length", "arm_swivel", "hand_opening"];

impl GestureParams {
    pub fn to_array(&self) -> [Option<f64>; 6] {
        [
            self.velocity,
            self.initial_acceleration,
            self.path_length,
            self.major_axis_length,
            self.arm_swivel,
            self.hand_opening,
        ]
    }
    pub fn from_array(a: [Option<f64>; 6]) -> Self {
        GestureParams {
            velocity: a[0],
            initial_acceleration: a[1],
            path_length: a[2],
            major_axis_length: a[3],
            arm_swivel: a[4],
            hand_opening: a[5],
        }
    }
}

/// A per-frame point trajectory.
pub type Track = Vec<[f64; 3]>;

/// Body side.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Side {
    Left,
    Right,
}

/// Reusable buffers so that per-stroke computation allocates nothing once warmed up.
#[derive(Debug, Default, Clone)]
pub struct Scratch {
    speeds: Vec<f64>,
    peaks: Vec<usize>,
    order: Vec<usize>,
    keep: Vec<bool>,
}

/// Frame-to-frame speeds of `track[range]` into `out` (cleared first).
pub fn speeds_into(track: &[[f64; 3]], range: Range<usize>, fps: f64, norm: SpeedNorm, out: &mut Vec<f64>) {
    out.clear();
    let r = range.start.min(track.len())..range.end.min(track.len());
    if r.len() < 2 {
        return;
    }
    for i in r.start..r.end - 1 {
        out.push(norm.norm(track[i], track[i + 1]) * fps);
    }
}

/// Local maxima of `x` (plateaus give their middle sample, edges never count), thinned so
/// that no two are closer than `distance` samples, keeping higher ones first (scipy
/// `find_peaks(x, distance=...)`). Result in increasing index order, in `peaks`.
pub fn find_peaks_distance(
    x: &[f64],
    distance: usize,
    scratch_order: &mut Vec<usize>,
    keep: &mut Vec<bool>,
    peaks: &mut Vec<usize>,
) {
    peaks.clear();
    let n = x.len();
    if n < 3 {
        return;
    }
    let mut i = 1;
    while i < n - 1 {
        if x[i - 1] < x[i] {
            let mut ahead = i + 1;
            while ahead < n - 1 && x[ahead] == x[i] {
                ahead += 1;
            }
            if x[ahead] < x[i] {
                peaks.push((i + ahead - 1) / 2);
                i = ahead;
            }
        }
        i += 1;
    }
    if distance <= 1 || peaks.len() < 2 {
        return;
    }
    scratch_order.clear();
    scratch_order.extend(0..peaks.len());
    scratch_order.sort_by(|&a, &b| x[peaks[b]].total_cmp(&x[peaks[a]]).then(b.cmp(&a)));
    keep.clear();
    keep.resize(peaks.len(), true);
    for &k in scratch_order.iter() {
        if !keep[k] {
            continue;
        }
        let mut j = k;
        while j > 0 && peaks[k] - peaks[j - 1] < distance {
            keep[j - 1] = false;
            j -= 1;
        }
        let mut j = k + 1;
        while j < peaks.len() && peaks[j] - peaks[k] < distance {
            keep[j] = false;
            j += 1;
        }
    }
    let mut w = 0;
    for r in 0..peaks.len() {
        if keep[r] {
            peaks[w] = peaks[r];
            w += 1;
        }
    }
    peaks.truncate(w);
}

/// Swivel of one frame (degrees, sign convention of the module docs) or `None` when the
/// frame is ill-conditioned. `out` is the outward lateral direction of this arm (for the
/// left arm: right shoulder → left shoulder).
pub fn swivel_frame(
    shoulder: [f64; 3],
    elbow: [f64; 3],
    wrist: [f64; 3],
    up: [f64; 3],
    out: [f64; 3],
    side: Side,
    min_angle_deg: f64,
) -> Option<f64> {
    let a = sub(wrist, shoulder);
    let la = norm(a);
    if la < 1e-9 {
        return None;
    }
    let a = scale(a, 1.0 / la);
    if norm(cross(a, up)) < min_angle_deg.to_radians().sin() {
        return None;
    }
    // In-plane downward direction of the vertical plane (perpendicular to the axis) and the
    // vertical plane's normal, oriented outwards.
    let d = perp(scale(up, -1.0), a);
    let d = scale(d, 1.0 / norm(d));
    let mut nv = cross(a, up);
    let lnv = norm(nv);
    nv = scale(nv, 1.0 / lnv);
    if dot(nv, out) < 0.0 {
        nv = scale(nv, -1.0);
    }
    let e = sub(elbow, shoulder);
    let ep = perp(e, a);
    let le = norm(e);
    if le < 1e-9 || norm(ep) < le * 1f64.to_radians().sin() {
        return None;
    }
    // Angle between the two planes (acute, 0..90), signed by the elbow's side of the
    // vertical plane: + when the elbow is outwards.
    let v = dot(ep, nv).atan2(dot(ep, d).abs()).to_degrees();
    Some(match side {
        Side::Left => v,
        Side::Right => -v,
    })
}

/// The parameters of one hand over frames `range` of a take.
///
/// `out_dir`: per-frame outward lateral direction of this arm (needed for the swivel sign;
/// `None` → swivel `None`). Returns all-`None` for a stroke shorter than 2 frames.
#[allow(clippy::too_many_arguments)]
pub fn hand_params(
    arm: &ArmTracks,
    up: [f64; 3],
    out_dir: Option<&[[f64; 3]]>,
    side: Side,
    range: Range<usize>,
    fps: f64,
    cfg: &ParamConfig,
    scratch: &mut Scratch,
) -> GestureParams {
    let mut p = GestureParams::default();
    let Some(wrist) = arm.wrist.as_deref() else {
        return p;
    };
    let range = range.start.min(wrist.len())..range.end.min(wrist.len());
    if range.len() < 2 {
        return p;
    }
    let Scratch { speeds, peaks, order, keep } = scratch;
    speeds_into(wrist, range.clone(), fps, cfg.speed, speeds);
    let vmax = speeds.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    p.velocity = Some(vmax);
    let dist = ((speeds.len() as f64 * cfg.peak_distance_fraction).round() as usize).max(1);
    find_peaks_distance(speeds, dist, order, keep, peaks);
    let first = match peaks.first() {
        Some(&k) => k,
        None => speeds.iter().enumerate().fold(0, |b, (i, &v)| if v > speeds[b] { i } else { b }),
    };
    p.initial_acceleration =
        Some(if first == 0 { speeds[0] } else { speeds[..first].iter().sum::<f64>() / first as f64 });
    p.path_length = Some(speeds.iter().sum::<f64>() / fps);
    let (mut imin, mut imax) = (range.start, range.start);
    let key = |q: [f64; 3]| q[0] + q[1] + q[2];
    for i in range.clone() {
        if key(wrist[i]) < key(wrist[imin]) {
            imin = i;
        }
        if key(wrist[i]) > key(wrist[imax]) {
            imax = i;
        }
    }
    p.major_axis_length = Some(norm(sub(wrist[imax], wrist[imin])));

    if let (Some(sh), Some(el), Some(out)) = (arm.shoulder.as_deref(), arm.elbow.as_deref(), out_dir) {
        let (mut sum, mut n) = (0.0, 0usize);
        for i in range.clone() {
            if i >= sh.len() || i >= el.len() || i >= out.len() {
                break;
            }
            if let Some(v) = swivel_frame(sh[i], el[i], wrist[i], up, out[i], side, cfg.swivel_min_angle_deg) {
                sum += v;
                n += 1;
            }
        }
        if n > 0 {
            p.arm_swivel = Some(sum / n as f64);
        }
    }
    if let (Some(base), Some(tips)) = (arm.hand_base.as_deref(), arm.fingertips.as_ref()) {
        let (mut sum, mut n) = (0.0, 0usize);
        for i in range.clone() {
            if i >= base.len() || tips.iter().any(|t| i >= t.len()) {
                break;
            }
            let m: f64 = tips.iter().map(|t| norm(sub(t[i], base[i]))).sum::<f64>() / 4.0;
            sum += m;
            n += 1;
        }
        if n > 0 {
            p.hand_opening = Some(sum / n as f64 * 100.0);
        }
    }
    p
}

/// Outward lateral directions per frame for (left arm, right arm), from the two shoulders
/// (`None` if either is missing).
pub fn outward_dirs(left: &ArmTracks, right: &ArmTracks) -> Option<(Track, Track)> {
    let (l, r) = (left.shoulder.as_deref()?, right.shoulder.as_deref()?);
    let lo: Vec<[f64; 3]> = l.iter().zip(r).map(|(a, b)| sub(*a, *b)).collect();
    let ro = lo.iter().map(|v| scale(*v, -1.0)).collect();
    Some((lo, ro))
}

#[cfg(test)]
mod tests {
    use super::*;

    const FPS: f64 = 100.0;

    fn arm_with_wrist(w: Vec<[f64; 3]>) -> ArmTracks {
        ArmTracks { wrist: Some(w), ..Default::default() }
    }

    #[test]
    fn straight_line_constant_speed() {
        // 0.5 m/s along (1,1,0)/sqrt2 for 1 s.
        let s = std::f64::consts::FRAC_1_SQRT_2;
        let w: Vec<[f64; 3]> = (0..=100)
            .map(|i| {
                let d = 0.5 * i as f64 / FPS;
                [d * s, 1.0 + d * s, 0.0]
            })
            .collect();
        let arm = arm_with_wrist(w);
        let mut sc = Scratch::default();
        let e = hand_params(
            &arm,
            [0.0, 1.0, 0.0],
            None,
            Side::Left,
            0..101,
            FPS,
            &ParamConfig { speed: SpeedNorm::Euclidean, ..Default::default() },
            &mut sc,
        );
        assert!((e.velocity.unwrap() - 0.5).abs() < 1e-9);
        assert!((e.path_length.unwrap() - 0.5).abs() < 1e-9);
        assert!((e.major_axis_length.unwrap() - 0.5).abs() < 1e-9);
        // constant speed: no interior peak -> argmax = 0 -> v[0]
        assert!((e.initial_acceleration.unwrap() - 0.5).abs() < 1e-9);
        assert_eq!(e.arm_swivel, None);
        assert_eq!(e.hand_opening, None);
        let l1 = hand_params(&arm, [0.0, 1.0, 0.0], None, Side::Left, 0..101, FPS, &ParamConfig::default(), &mut sc);
        assert!((l1.velocity.unwrap() - 0.5 * 2.0 * s).abs() < 1e-9);
        assert!((l1.path_length.unwrap() - 0.5 * 2.0 * s).abs() < 1e-9);
        assert!((l1.major_axis_length.unwrap() - 0.5).abs() < 1e-9);
    }

    #[test]
    fn triangular_speed_profile() {
        // speed ramps 0 -> 1 m/s over 30 samples, then back down over 30 samples, along x.
        let mut v = Vec::new();
        for i in 0..30 {
            v.push((i + 1) as f64 / 30.0);
        }
        for i in 0..30 {
            v.push((29 - i) as f64 / 30.0);
        }
        let mut w = vec![[0.0, 0.0, 0.0]];
        for s in &v {
            let l = *w.last().unwrap();
            w.push([l[0] + s / FPS, 0.0, 0.0]);
        }
        let n = w.len();
        let arm = arm_with_wrist(w);
        let p = hand_params(
            &arm,
            [0.0, 1.0, 0.0],
            None,
            Side::Right,
            0..n,
            FPS,
            &ParamConfig::default(),
            &mut Scratch::default(),
        );
        assert!((p.velocity.unwrap() - 1.0).abs() < 1e-9);
        // peak at sample 29: mean(v[0..29]) = mean((1..=29)/30) = 15/30
        assert!((p.initial_acceleration.unwrap() - 0.5).abs() < 1e-9, "{:?}", p.initial_acceleration);
        let total: f64 = v.iter().sum::<f64>() / FPS;
        assert!((p.path_length.unwrap() - total).abs() < 1e-9);
    }

    #[test]
    fn first_major_peak_with_distance() {
        // small early bump, then the main peak: bump within len/3 of the main peak is dropped.
        let x = [0.0, 0.2, 0.1, 0.3, 0.5, 1.0, 0.6, 0.3, 0.2, 0.1, 0.0, 0.0];
        let (mut o, mut k, mut p) = (Vec::new(), Vec::new(), Vec::new());
        find_peaks_distance(&x, 5, &mut o, &mut k, &mut p);
        assert_eq!(p, vec![5]);
        find_peaks_distance(&x, 4, &mut o, &mut k, &mut p);
        assert_eq!(p, vec![1, 5]);
        find_peaks_distance(&x, 1, &mut o, &mut k, &mut p);
        assert_eq!(p, vec![1, 5]);
        // plateau
        find_peaks_distance(&[0.0, 1.0, 1.0, 1.0, 0.0], 1, &mut o, &mut k, &mut p);
        assert_eq!(p, vec![2]);
    }

    /// Elbow placed at a known swivel `phi` about the shoulder→wrist axis.
    fn swivel_arm(phi_deg: f64, out: [f64; 3]) -> ([f64; 3], [f64; 3], [f64; 3]) {
        let sh = [0.2 * out[0], 1.4, 0.0];
        let wr = [sh[0], 1.4, 0.5]; // wrist straight forward (z), horizontal axis
        let mid = [sh[0], 1.4, 0.25];
        let down = [0.0, -1.0, 0.0];
        let (s, c) = phi_deg.to_radians().sin_cos();
        let r = 0.12;
        let el = [mid[0] + r * (c * down[0] + s * out[0]), mid[1] + r * (c * down[1] + s * out[1]), mid[2]];
        (sh, el, wr)
    }

    #[test]
    fn known_swivel_both_sides() {
        for (phi, want) in
            [(0.0, 0.0), (20.0, 20.0), (45.0, 45.0), (89.0, 89.0), (120.0, 60.0), (-30.0, -30.0), (-150.0, -30.0)]
        {
            let out_l = [1.0, 0.0, 0.0];
            let (s, e, w) = swivel_arm(phi, out_l);
            let v = swivel_frame(s, e, w, [0.0, 1.0, 0.0], out_l, Side::Left, 15.0).unwrap();
            assert!((v - want).abs() < 1e-9, "left {phi}: {v}");
            let out_r = [-1.0, 0.0, 0.0];
            let (s, e, w) = swivel_arm(phi, out_r);
            let v = swivel_frame(s, e, w, [0.0, 1.0, 0.0], out_r, Side::Right, 15.0).unwrap();
            assert!((v + want).abs() < 1e-9, "right {phi}: {v}");
        }
        // hanging arm: ill-conditioned
        let v = swivel_frame(
            [0.2, 1.4, 0.0],
            [0.25, 1.1, 0.0],
            [0.2, 0.8, 0.0],
            [0.0, 1.0, 0.0],
            [1.0, 0.0, 0.0],
            Side::Left,
            15.0,
        );
        assert_eq!(v, None);
    }

    #[test]
    fn swivel_and_hand_opening_over_stroke() {
        let out = [1.0, 0.0, 0.0];
        let (s, e, w) = swivel_arm(30.0, out);
        let n = 10;
        let base = w;
        let tips: [Vec<[f64; 3]>; 4] = std::array::from_fn(|k| {
            let a = (k as f64 * 20.0).to_radians();
            vec![[base[0] + 0.08 * a.sin(), base[1], base[2] + 0.08 * a.cos()]; n]
        });
        let arm = ArmTracks {
            shoulder: Some(vec![s; n]),
            elbow: Some(vec![e; n]),
            wrist: Some(vec![w; n]),
            hand_base: Some(vec![base; n]),
            thumb_tip: None,
            fingertips: Some(tips),
        };
        let od = vec![out; n];
        let p = hand_params(
            &arm,
            [0.0, 1.0, 0.0],
            Some(&od),
            Side::Left,
            0..n,
            FPS,
            &ParamConfig::default(),
            &mut Scratch::default(),
        );
        assert!((p.arm_swivel.unwrap() - 30.0).abs() < 1e-9);
        assert!((p.hand_opening.unwrap() - 8.0).abs() < 1e-9);
        assert_eq!(p.velocity, Some(0.0));
    }
}
