//! Kinematic stroke segmentation from wrist speed profiles (thesis ch. 5, "holds can be
//! pre-labelled as near-zero-velocity sections"; strokes are the high-effort segments).
//!
//! Algorithm (all thresholds in [`SegmenterParams`]):
//! 1. Per hand, the Euclidean wrist speed (m/s) smoothed by a centred moving average of
//!    `smooth_s`; the *effort* signal is the maximum over the two hands.
//! 2. **Holds**: runs of effort below `hold_speed` lasting at least `min_hold_s`.
//! 3. **Strokes**: effort peaks (scipy `find_peaks` semantics) with height ≥ `min_peak_speed`,
//!    prominence ≥ `min_prominence` and ≥ `min_relative_prominence` × height, and at least `min_peak_distance_s` apart. Each stroke
//!    spans the frames around its peak where the effort stays above
//!    `boundary_fraction × peak`, bounded by the deepest valley to each neighbouring peak and
//!    by holds; spans shorter than `min_stroke_s` are dropped, longer than `max_stroke_s`
//!    trimmed symmetrically around the peak.
//! 4. **Preparation**: the movement between a hold (or the take start) or the previous
//!    stroke and a stroke; **retraction**: the movement between a stroke and the next hold
//!    (or the take end); remaining frames are `Rest`.
//! 5. **Active hands**: a hand is active in a stroke when its peak smoothed speed in the
//!    stroke is ≥ `min_peak_speed` and ≥ `active_fraction` × the other hand's peak.

use crate::params::{find_peaks_distance, speeds_into, SpeedNorm};
use serde::{Deserialize, Serialize};
use std::ops::Range;

/// Tunable parameters of the segmenter (serde; missing fields take the defaults).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct SegmenterParams {
    /// Moving-average window on the speed (s).
    pub smooth_s: f64,
    /// Effort below this is "near-zero velocity" (m/s).
    pub hold_speed: f64,
    /// Minimum hold duration (s).
    pub min_hold_s: f64,
    /// Minimum effort at a stroke's peak (m/s).
    pub min_peak_speed: f64,
    /// Minimum prominence of a stroke peak (m/s).
    pub min_prominence: f64,
    /// Minimum prominence as a fraction of the peak's height: the effort must dip below
    /// `(1 − this) × peak` between two strokes. The default 0.7 matches
    /// `boundary_fraction` 0.3: a stroke is a speed bump that rises from below 30 % of its
    /// peak on both sides, and the same 30 % level delimits it.
    pub min_relative_prominence: f64,
    /// Minimum distance between stroke peaks (s).
    pub min_peak_distance_s: f64,
    /// A stroke extends while effort > this fraction of its peak.
    pub boundary_fraction: f64,
    /// Shortest stroke kept (s).
    pub min_stroke_s: f64,
    /// Longest stroke (s); longer ones are trimmed around the peak.
    pub max_stroke_s: f64,
    /// A hand is active if its peak ≥ this fraction of the other hand's peak.
    pub active_fraction: f64,
}

impl Default for SegmenterParams {
    fn default() -> Self {
        SegmenterParams {
            smooth_s: 0.1,
            hold_speed: 0.1,
            min_hold_s: 0.2,
            min_peak_speed: 0.3,
            min_prominence: 0.2,
            min_relative_prominence: 0.7,
            min_peak_distance_s: 0.5,
            boundary_fraction: 0.3,
            min_stroke_s: 0.2,
            max_stroke_s: 2.0,
            active_fraction: 0.5,
        }
    }
}

impl SegmenterParams {
    /// What makes the settings meaningless: a negative or non-finite value, fractions outside
    /// 0–1, a longest stroke shorter than the shortest. Each as (field, message).
    pub fn problems(&self) -> Vec<(&'static str, String)> {
        let mut out = Vec::new();
        let fields = [
            ("smooth_s", self.smooth_s),
            ("hold_speed", self.hold_speed),
            ("min_hold_s", self.min_hold_s),
            ("min_peak_speed", self.min_peak_speed),
            ("min_prominence", self.min_prominence),
            ("min_peak_distance_s", self.min_peak_distance_s),
            ("min_stroke_s", self.min_stroke_s),
            ("max_stroke_s", self.max_stroke_s),
        ];
        for (name, v) in fields {
            if !(v.is_finite() && v >= 0.0) {
                out.push((name, format!("{v} must be a number ≥ 0")));
            }
        }
        let fractions = [
            ("min_relative_prominence", self.min_relative_prominence),
            ("boundary_fraction", self.boundary_fraction),
            ("active_fraction", self.active_fraction),
        ];
        for (name, v) in fractions {
            if !(0.0..=1.0).contains(&v) {
                out.push((name, format!("{v} must be between 0 and 1")));
            }
        }
        if self.max_stroke_s < self.min_stroke_s {
            out.push(("max_stroke_s", format!("{} is below min_stroke_s {}", self.max_stroke_s, self.min_stroke_s)));
        }
        out
    }
}

/// Gesture phase of a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Phase {
    Rest,
    Preparation,
    Stroke,
    Hold,
    Retraction,
}

/// Which hands take part in a stroke.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ActiveHands {
    Left,
    Right,
    Both,
}

impl ActiveHands {
    pub fn code(self) -> u8 {
        match self {
            ActiveHands::Left => 1,
            ActiveHands::Right => 2,
            ActiveHands::Both => 3,
        }
    }
    pub fn from_code(c: u8) -> Option<Self> {
        match c {
            1 => Some(ActiveHands::Left),
            2 => Some(ActiveHands::Right),
            3 => Some(ActiveHands::Both),
            _ => None,
        }
    }
}

/// One segmented stroke: frames `start..end`, effort peak at `peak`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StrokeSpan {
    pub start: usize,
    pub end: usize,
    pub peak: usize,
    pub active: ActiveHands,
}

/// Result of segmentation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Segmentation {
    pub strokes: Vec<StrokeSpan>,
    pub holds: Vec<Range<usize>>,
    /// One phase per frame.
    pub phases: Vec<Phase>,
}

/// Per-frame smoothed Euclidean speed of a track (length = frames; first speed repeated at 0).
pub fn smoothed_speed(track: &[[f64; 3]], fps: f64, smooth_s: f64) -> Vec<f64> {
    let n = track.len();
    let mut raw = Vec::with_capacity(n);
    speeds_into(track, 0..n, fps, SpeedNorm::Euclidean, &mut raw);
    // frame-aligned: speed at frame i = mean of the steps touching it
    let mut s = vec![0.0; n];
    for (i, si) in s.iter_mut().enumerate() {
        let a = if i > 0 { raw.get(i - 1).copied() } else { None };
        let b = raw.get(i).copied();
        *si = match (a, b) {
            (Some(a), Some(b)) => 0.5 * (a + b),
            (Some(a), None) => a,
            (None, Some(b)) => b,
            (None, None) => 0.0,
        };
    }
    let half = ((smooth_s * fps) / 2.0).floor() as usize;
    if half == 0 || n == 0 {
        return s;
    }
    let mut prefix = Vec::with_capacity(n + 1);
    prefix.push(0.0);
    for v in &s {
        let l = prefix[prefix.len() - 1];
        prefix.push(l + v);
    }
    (0..n)
        .map(|i| {
            let a = i.saturating_sub(half);
            let b = (i + half + 1).min(n);
            (prefix[b] - prefix[a]) / (b - a) as f64
        })
        .collect()
}

/// scipy-style prominence of peak `p` in `x`.
fn prominence(x: &[f64], p: usize) -> f64 {
    let h = x[p];
    let mut lmin = h;
    let mut i = p;
    while i > 0 {
        i -= 1;
        if x[i] > h {
            break;
        }
        lmin = lmin.min(x[i]);
    }
    let mut rmin = h;
    let mut i = p + 1;
    while i < x.len() {
        if x[i] > h {
            break;
        }
        rmin = rmin.min(x[i]);
        i += 1;
    }
    h - lmin.max(rmin)
}

/// Segment a take from its two wrist tracks (metres; either may be missing).
pub fn segment(left: Option<&[[f64; 3]]>, right: Option<&[[f64; 3]]>, fps: f64, p: &SegmenterParams) -> Segmentation {
    let n = left.map(|t| t.len()).or(right.map(|t| t.len())).unwrap_or(0);
    let sl = left.map(|t| smoothed_speed(t, fps, p.smooth_s));
    let sr = right.map(|t| smoothed_speed(t, fps, p.smooth_s));
    let effort: Vec<f64> = (0..n)
        .map(|i| {
            let a = sl.as_ref().and_then(|s| s.get(i)).copied().unwrap_or(0.0);
            let b = sr.as_ref().and_then(|s| s.get(i)).copied().unwrap_or(0.0);
            a.max(b)
        })
        .collect();
    segment_effort(&effort, sl.as_deref(), sr.as_deref(), fps, p)
}

/// Segmentation from precomputed per-frame effort and per-hand smoothed speeds.
pub fn segment_effort(
    effort: &[f64],
    sl: Option<&[f64]>,
    sr: Option<&[f64]>,
    fps: f64,
    p: &SegmenterParams,
) -> Segmentation {
    let n = effort.len();
    let mut phases = vec![Phase::Rest; n];
    // holds
    let min_hold = (p.min_hold_s * fps).round().max(1.0) as usize;
    let mut holds = Vec::new();
    let mut i = 0;
    while i < n {
        if effort[i] < p.hold_speed {
            let s = i;
            while i < n && effort[i] < p.hold_speed {
                i += 1;
            }
            if i - s >= min_hold {
                holds.push(s..i);
            }
        } else {
            i += 1;
        }
    }
    let mut in_hold = vec![false; n];
    for h in &holds {
        for f in h.clone() {
            in_hold[f] = true;
            phases[f] = Phase::Hold;
        }
    }
    // peaks
    let dist = (p.min_peak_distance_s * fps).round().max(1.0) as usize;
    let (mut o, mut k, mut peaks) = (Vec::new(), Vec::new(), Vec::new());
    find_peaks_distance(effort, 1, &mut o, &mut k, &mut peaks);
    peaks.retain(|&q| {
        let pr = prominence(effort, q);
        effort[q] >= p.min_peak_speed && pr >= p.min_prominence && pr >= p.min_relative_prominence * effort[q]
    });
    // distance thinning after height/prominence filtering (scipy order: distance is applied
    // before prominence; doing it after keeps minor bumps from suppressing real peaks)
    let mut thinned = Vec::new();
    {
        let vals: Vec<f64> = peaks.iter().map(|&q| effort[q]).collect();
        let mut order: Vec<usize> = (0..peaks.len()).collect();
        order.sort_by(|&a, &b| vals[b].total_cmp(&vals[a]));
        let mut keep = vec![true; peaks.len()];
        for &a in &order {
            if !keep[a] {
                continue;
            }
            let mut b = a;
            while b > 0 && peaks[a] - peaks[b - 1] < dist {
                keep[b - 1] = false;
                b -= 1;
            }
            let mut b = a + 1;
            while b < peaks.len() && peaks[b] - peaks[a] < dist {
                keep[b] = false;
                b += 1;
            }
        }
        for (j, &q) in peaks.iter().enumerate() {
            if keep[j] {
                thinned.push(q);
            }
        }
    }
    let peaks = thinned;
    let min_len = (p.min_stroke_s * fps).round().max(2.0) as usize;
    let max_len = (p.max_stroke_s * fps).round().max(min_len as f64) as usize;
    let mut strokes: Vec<StrokeSpan> = Vec::new();
    for (j, &q) in peaks.iter().enumerate() {
        let thr = p.boundary_fraction * effort[q];
        // valley bounds
        let lo = if j > 0 { argmin(effort, peaks[j - 1]..q) } else { 0 };
        let hi = if j + 1 < peaks.len() { argmin(effort, q..peaks[j + 1] + 1) + 1 } else { n };
        let mut s = q;
        while s > lo && effort[s - 1] > thr && !in_hold[s - 1] {
            s -= 1;
        }
        let mut e = q + 1;
        while e < hi && effort[e] > thr && !in_hold[e] {
            e += 1;
        }
        if e - s > max_len {
            let half = max_len / 2;
            s = s.max(q.saturating_sub(half));
            e = e.min(s + max_len);
        }
        if e - s < min_len {
            continue;
        }
        let pk = |sp: Option<&[f64]>| {
            sp.and_then(|v| v.get(s..e)).map(|v| v.iter().copied().fold(0.0, f64::max)).unwrap_or(0.0)
        };
        let (pl, pr) = (pk(sl), pk(sr));
        let la = pl >= p.min_peak_speed && pl >= p.active_fraction * pr;
        let ra = pr >= p.min_peak_speed && pr >= p.active_fraction * pl;
        let active = match (la, ra) {
            (true, true) => ActiveHands::Both,
            (true, false) => ActiveHands::Left,
            (false, true) => ActiveHands::Right,
            (false, false) => {
                if pl >= pr {
                    ActiveHands::Left
                } else {
                    ActiveHands::Right
                }
            }
        };
        if let Some(prev) = strokes.last() {
            if s < prev.end {
                s = prev.end;
                if e - s < min_len {
                    continue;
                }
            }
        }
        strokes.push(StrokeSpan { start: s, end: e, peak: q, active });
    }
    for st in &strokes {
        for ph in &mut phases[st.start..st.end] {
            *ph = Phase::Stroke;
        }
    }
    // preparation / retraction in the gaps
    let mut f = 0;
    while f < n {
        if phases[f] != Phase::Rest {
            f += 1;
            continue;
        }
        let g0 = f;
        while f < n && phases[f] == Phase::Rest {
            f += 1;
        }
        let before = if g0 > 0 { Some(phases[g0 - 1]) } else { None };
        let after = if f < n { Some(phases[f]) } else { None };
        let label = match (before, after) {
            (_, Some(Phase::Stroke)) => Phase::Preparation,
            (Some(Phase::Stroke), _) => Phase::Retraction,
            _ => Phase::Rest,
        };
        for x in &mut phases[g0..f] {
            *x = label;
        }
    }
    Segmentation { strokes, holds, phases }
}

fn argmin(x: &[f64], r: Range<usize>) -> usize {
    let mut b = r.start;
    for i in r {
        if x[i] < x[b] {
            b = i;
        }
    }
    b
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Wrist doing `k` smooth back-and-forth strokes separated by holds.
    fn synthetic(fps: f64, k: usize) -> Vec<[f64; 3]> {
        let mut w = Vec::new();
        let mut x = 0.0;
        for g in 0..k {
            for _ in 0..(0.6 * fps) as usize {
                w.push([x, 1.0, 0.0]);
            }
            // one stroke: bell-shaped speed, 0.6 s, amplitude 0.3 m
            let m = (0.6 * fps) as usize;
            let dir = if g % 2 == 0 { 1.0 } else { -1.0 };
            let x0 = x;
            for i in 0..m {
                let t = i as f64 / m as f64;
                x = x0 + dir * 0.3 * (t - (2.0 * std::f64::consts::PI * t).sin() / (2.0 * std::f64::consts::PI));
                w.push([x, 1.0, 0.0]);
            }
        }
        for _ in 0..(0.6 * fps) as usize {
            w.push([x, 1.0, 0.0]);
        }
        w
    }

    #[test]
    fn finds_each_stroke_between_holds() {
        let fps = 30.0;
        let w = synthetic(fps, 5);
        let still = vec![[0.3, 1.0, 0.0]; w.len()];
        let seg = segment(Some(&still), Some(&w), fps, &SegmenterParams::default());
        assert_eq!(seg.strokes.len(), 5, "{:?}", seg.strokes);
        assert!(seg.strokes.iter().all(|s| s.active == ActiveHands::Right));
        assert_eq!(seg.holds.len(), 6);
        assert_eq!(seg.phases[0], Phase::Hold);
        assert!(seg.phases.contains(&Phase::Preparation));
        assert!(seg.phases.contains(&Phase::Retraction));
        for s in &seg.strokes {
            assert!(seg.phases[s.start..s.end].iter().all(|p| *p == Phase::Stroke));
        }
    }

    #[test]
    fn params_serde_defaults() {
        let p: SegmenterParams = serde_json::from_str("{\"hold_speed\": 0.05}").expect("json");
        assert_eq!(p.hold_speed, 0.05);
        assert_eq!(p.min_peak_speed, SegmenterParams::default().min_peak_speed);
    }
}
