//! Gesture slots from peak times (thesis §7.4) and calibration of the peak prominence to a target
//! gesture rate.
//!
//! Each peak places one slot. The stroke is [`SlotOptions::completion`] (55 %) complete at the
//! peak, and its maximum duration is twice the time to the nearest neighbouring peak; that
//! window, `[peak − 0.55·D, peak + 0.45·D]`, is also the slot's speech segment. A lone peak
//! (no neighbour) gets [`SlotOptions::single_peak_duration_s`] (default 1.5 s, the thesis
//! speakers' mean time between gestures). Windows of neighbouring slots may overlap: `D` is a
//! maximum, and [`Slot::stroke_window`] realigns a shorter chosen stroke on the peak.

use crate::find_peaks::{find_peaks, PeakError, PeakOptions};
use thiserror::Error;

/// Fraction of the stroke completed at the peak (thesis §7.4).
pub const STROKE_COMPLETION_AT_PEAK: f64 = 0.55;
/// Maximum stroke duration of a slot whose peak has no neighbour, in seconds.
pub const DEFAULT_SINGLE_PEAK_DURATION_S: f64 = 1.5;
/// The thesis speakers make roughly one gesture every 1.5 s.
pub const DEFAULT_GESTURE_RATE_PER_S: f64 = 1.0 / 1.5;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlotOptions {
    /// Fraction of the stroke done at the peak, in `[0, 1]` (default 0.55).
    pub completion: f64,
    /// Maximum stroke duration for a peak without neighbours, seconds, `> 0` (default 1.5).
    pub single_peak_duration_s: f64,
}

impl Default for SlotOptions {
    fn default() -> Self {
        SlotOptions { completion: STROKE_COMPLETION_AT_PEAK, single_peak_duration_s: DEFAULT_SINGLE_PEAK_DURATION_S }
    }
}

/// One gesture slot, in seconds since the start of the input (`start` may be negative for a
/// peak close to the start; callers that need non-negative times clamp).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Slot {
    /// The peak time: the stroke is `completion` done here.
    pub anchor_s: f64,
    /// Start of the maximum stroke window (and of the speech segment).
    pub start_s: f64,
    /// End of the maximum stroke window (and of the speech segment).
    pub end_s: f64,
}

impl Slot {
    /// Maximum stroke duration, `end − start`.
    pub fn max_duration_s(&self) -> f64 {
        self.end_s - self.start_s
    }

    /// The window of a chosen stroke of `duration_s` (capped at the maximum), realigned so that
    /// it is `completion` done at the anchor (thesis §7.4).
    pub fn stroke_window(&self, duration_s: f64, completion: f64) -> (f64, f64) {
        let d = duration_s.max(0.0).min(self.max_duration_s());
        let start = self.anchor_s - completion * d;
        (start, start + d)
    }
}

#[derive(Debug, Clone, PartialEq, Error)]
pub enum SlotError {
    #[error("peak time {index} is not finite: {value}")]
    NotFinite { index: usize, value: f64 },
    #[error("peak times must increase strictly: {prev} s then {next} s")]
    NotIncreasing { prev: f64, next: f64 },
    #[error("stroke completion at the peak must be in [0, 1], got {0}")]
    Completion(f64),
    #[error("single-peak duration must be finite and > 0 s, got {0}")]
    SinglePeakDuration(f64),
}

/// One slot per peak time (seconds, strictly increasing).
pub fn slots_from_peaks(peak_times_s: &[f64], opts: &SlotOptions) -> Result<Vec<Slot>, SlotError> {
    if !(0.0..=1.0).contains(&opts.completion) {
        return Err(SlotError::Completion(opts.completion));
    }
    let single = opts.single_peak_duration_s;
    if !(single.is_finite() && single > 0.0) {
        return Err(SlotError::SinglePeakDuration(single));
    }
    for (index, &value) in peak_times_s.iter().enumerate() {
        if !value.is_finite() {
            return Err(SlotError::NotFinite { index, value });
        }
    }
    for w in peak_times_s.windows(2) {
        if w[1] <= w[0] {
            return Err(SlotError::NotIncreasing { prev: w[0], next: w[1] });
        }
    }
    let n = peak_times_s.len();
    Ok((0..n)
        .map(|i| {
            let t = peak_times_s[i];
            let left = if i > 0 { Some(t - peak_times_s[i - 1]) } else { None };
            let right = peak_times_s.get(i + 1).map(|&r| r - t);
            let d = match (left, right) {
                (Some(l), Some(r)) => 2.0 * l.min(r),
                (Some(g), None) | (None, Some(g)) => 2.0 * g,
                (None, None) => single,
            };
            Slot { anchor_s: t, start_s: t - opts.completion * d, end_s: t + (1.0 - opts.completion) * d }
        })
        .collect())
}

#[derive(Debug, Clone, PartialEq, Error)]
pub enum CalibrationError {
    #[error("empty contour")]
    Empty,
    #[error("frame rate must be finite and > 0, got {0}")]
    FrameRate(f64),
    #[error("target gesture rate must be finite and > 0 per second, got {0}")]
    TargetRate(f64),
    #[error("contour has no finite values")]
    NoFiniteValues,
    #[error(transparent)]
    Options(#[from] PeakError),
}

/// [`calibrate_prominence_with`] with no other peak condition.
pub fn calibrate_prominence(f0: &[f64], fps: f64, target_rate_per_s: f64) -> Result<f64, CalibrationError> {
    calibrate_prominence_with(f0, fps, target_rate_per_s, &PeakOptions::default())
}

/// The minimum prominence that makes [`find_peaks`] (with the other conditions of `base`) give
/// the number of peaks closest to `target_rate_per_s × duration` (`duration = len / fps`),
/// found by bisection (the peak count does not increase with the prominence). Of two equally
/// close counts, the smaller (higher prominence) wins; `0` when even no prominence condition
/// gives fewer peaks than the target.
pub fn calibrate_prominence_with(
    f0: &[f64],
    fps: f64,
    target_rate_per_s: f64,
    base: &PeakOptions,
) -> Result<f64, CalibrationError> {
    if f0.is_empty() {
        return Err(CalibrationError::Empty);
    }
    if !(fps.is_finite() && fps > 0.0) {
        return Err(CalibrationError::FrameRate(fps));
    }
    if !(target_rate_per_s.is_finite() && target_rate_per_s > 0.0) {
        return Err(CalibrationError::TargetRate(target_rate_per_s));
    }
    base.validate()?;
    let finite = f0.iter().copied().filter(|v| v.is_finite());
    let (lo_v, hi_v) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if lo_v > hi_v {
        return Err(CalibrationError::NoFiniteValues);
    }
    let target = target_rate_per_s * f0.len() as f64 / fps;
    let count = |p: f64| find_peaks(f0, &PeakOptions { prominence: Some(p), ..*base }).len() as f64;
    let mut lo = 0.0;
    let c_lo = count(lo);
    if c_lo <= target {
        return Ok(0.0);
    }
    // Above the value range no peak is prominent enough: count(hi) = 0 <= target.
    let mut hi = (hi_v - lo_v) + 1.0;
    for _ in 0..64 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if count(mid) > target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    // count(lo) > target >= count(hi): take the closer.
    Ok(if count(lo) - target < target - count(hi) { lo } else { hi })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-9
    }

    #[test]
    fn slot_windows_follow_the_nearest_neighbour() {
        let s = slots_from_peaks(&[1.0, 2.0, 4.0], &SlotOptions::default()).unwrap();
        // first: neighbour 1 s away -> D = 2 s
        assert!(close(s[0].start_s, 1.0 - 1.1) && close(s[0].end_s, 1.0 + 0.9));
        // middle: nearest is 1 s (left) -> D = 2 s
        assert!(close(s[1].max_duration_s(), 2.0) && close(s[1].start_s, 0.9));
        // last: neighbour 2 s away -> D = 4 s, 55 % before the peak
        assert!(close(s[2].start_s, 4.0 - 2.2) && close(s[2].end_s, 4.0 + 1.8));
        assert!(s.iter().all(|x| close((x.anchor_s - x.start_s) / x.max_duration_s(), 0.55)));
    }

    #[test]
    fn single_peak_uses_the_default_cap_and_empty_is_empty() {
        let s = slots_from_peaks(&[3.0], &SlotOptions::default()).unwrap();
        assert!(close(s[0].max_duration_s(), 1.5) && close(s[0].start_s, 3.0 - 0.825));
        assert!(slots_from_peaks(&[], &SlotOptions::default()).unwrap().is_empty());
    }

    #[test]
    fn shorter_stroke_is_realigned_on_the_peak() {
        let s = slots_from_peaks(&[1.0, 2.0], &SlotOptions::default()).unwrap();
        let (a, b) = s[0].stroke_window(1.0, 0.55);
        assert!(close(a, 0.45) && close(b, 1.45));
        let (a, b) = s[0].stroke_window(10.0, 0.55); // capped at D = 2
        assert!(close(b - a, 2.0) && close(a, -0.1));
    }

    #[test]
    fn bad_inputs_are_typed_errors() {
        let o = SlotOptions::default();
        assert!(matches!(slots_from_peaks(&[1.0, 1.0], &o), Err(SlotError::NotIncreasing { .. })));
        assert!(matches!(slots_from_peaks(&[f64::NAN], &o), Err(SlotError::NotFinite { index: 0, .. })));
        let bad = SlotOptions { completion: 1.5, ..o };
        assert_eq!(slots_from_peaks(&[1.0], &bad), Err(SlotError::Completion(1.5)));
        let bad = SlotOptions { single_peak_duration_s: 0.0, ..o };
        assert!(slots_from_peaks(&[1.0], &bad).is_err());
    }

    /// 10 s at 100 fps with 10 triangular peaks of prominence 1..=10.
    fn ten_peaks() -> Vec<f64> {
        let mut x = vec![0.0; 1000];
        for k in 0..10 {
            let c = 50 + 100 * k;
            let h = (k + 1) as f64;
            for j in 0..10 {
                x[c - j] = h * (10 - j) as f64 / 10.0;
                x[c + j] = h * (10 - j) as f64 / 10.0;
            }
        }
        x
    }

    #[test]
    fn calibration_reaches_the_target_rate() {
        let x = ten_peaks();
        for (rate, n) in [(0.5, 5usize), (0.3, 3), (1.0, 10), (0.05, 0)] {
            let p = calibrate_prominence(&x, 100.0, rate).unwrap();
            let got = find_peaks(&x, &PeakOptions { prominence: Some(p), ..Default::default() }).len();
            assert_eq!(got, n, "rate {rate}: prominence {p}");
        }
        // More gestures than peaks asked: no prominence condition.
        assert_eq!(calibrate_prominence(&x, 100.0, 5.0).unwrap(), 0.0);
        // Default rate (one per 1.5 s over 10 s = 6.67): 7 peaks.
        let p = calibrate_prominence(&x, 100.0, DEFAULT_GESTURE_RATE_PER_S).unwrap();
        assert_eq!(find_peaks(&x, &PeakOptions { prominence: Some(p), ..Default::default() }).len(), 7);
    }

    #[test]
    fn calibration_errors() {
        assert_eq!(calibrate_prominence(&[], 100.0, 1.0), Err(CalibrationError::Empty));
        assert_eq!(calibrate_prominence(&[1.0], 0.0, 1.0), Err(CalibrationError::FrameRate(0.0)));
        assert!(matches!(calibrate_prominence(&[1.0], 100.0, -1.0), Err(CalibrationError::TargetRate(_))));
        assert_eq!(calibrate_prominence(&[f64::NAN; 3], 100.0, 1.0), Err(CalibrationError::NoFiniteValues));
        let bad = PeakOptions { distance: Some(0.0), ..Default::default() };
        assert!(matches!(
            calibrate_prominence_with(&[0.0, 1.0, 0.0], 100.0, 1.0, &bad),
            Err(CalibrationError::Options(_))
        ));
    }
}
