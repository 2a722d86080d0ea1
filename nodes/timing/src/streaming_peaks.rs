//! Peak picking with a bounded lookahead: `scipy.signal.find_peaks(x, height=, wlen=)` run one
//! frame at a time, each peak decided as soon as the frames its prominence window needs are
//! known, and the prominence threshold calibrated on the past ([`RunningCalibration`]).
//!
//! Two prominences ([`Prominence`]): scipy's within `wlen = 2h + 1` (below), or offline's,
//! with no window, **exact when resolved**. Without a window the left base (the minimum
//! between the peak and the nearest higher frame to the left, or the start) needs only the
//! past: it is searched in the last `memory_frames` frames (beyond them, only within them: the
//! prominence can only come out lower, and for F0 only when no unvoiced frame lies in the
//! memory). The right base is final once a higher frame (or NaN) stops its search, or once the
//! right minimum is at or below the left base (from then on `max(left, right)` is the left
//! base whatever follows; for F0, an unvoiced 0 does it): the prominence is then offline's to
//! the bit. Until then the prominence so far only falls as frames arrive, between the
//! pessimistic value (so far) and the optimistic one (`peak − left base`). A candidate is
//! decided at frame `i + h` (or at the end of the input) with its exact prominence when
//! resolved, else with `pessimistic + guess · (optimistic − pessimistic)`; anything certain
//! (prominence so far above the threshold) is therefore kept under every guess. Decisions
//! depend only on frames `≤ i + h` (and, with `calibrate_on_final`, earlier candidates' later
//! resolutions, also frame-driven).
//!
//! **Decision rule (windowed).** With the window's half length `h` (scipy's `wlen // 2`), the candidate
//! peak at frame `i` is decided when frame `i + h` arrives (or at the end of the input), from
//! frames `i − h ..= i + h` only, with exactly scipy's definitions (local maxima, plateau
//! middles rounded down, `height`, prominence within `wlen`). Its result therefore depends only
//! on frames `≤ i + h`, never on how the frames were batched.
//!
//! **Plateaus.** A flat top of `P` frames has its middle `m = left + (P − 1) / 2`, and its end
//! is seen at frame `left + P`, which is within the horizon `m + h` exactly when `P ≤ 2h − 1`:
//! such plateaus are decided as scipy does. A plateau of `2h` frames or more would reach past
//! the horizon; scipy with this `wlen` gives it prominence 0 whatever follows (its right half
//! window is all plateau), so it is dropped when its `2h`-th frame arrives: it is no
//! candidate, emits nothing and does not enter the calibration. That differs from scipy only
//! when the threshold is `≤ 0` (scipy keeps a zero-prominence peak there).
//!
//! Not supported here: scipy's `distance`, a greedy over the whole file from the highest peak
//! down whose outcome at one peak can depend on peaks arbitrarily far away.

use std::collections::VecDeque;

use ggflow_core::Micros;
use thiserror::Error;

use crate::find_peaks::prominence_in;

/// How candidates are kept once their prominence is known.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Threshold {
    /// Keep candidates with `prominence >= p` (scipy's `prominence`).
    Fixed(f64),
    /// A threshold calibrated on the candidates seen so far.
    Running(CalibrationOptions),
}

/// Options of [`RunningCalibration`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationOptions {
    /// Peaks per second aimed at.
    pub target_rate_per_s: f64,
    /// Only candidates of the last `window_s` seconds count (the calibration follows a change of
    /// speaker or style); `> 0`.
    pub window_s: f64,
    /// The threshold assumed before any candidate has been seen, in the contour's units.
    pub prior_prominence: f64,
    /// Over how many seconds the prior fades out: after `T` seconds the threshold is
    /// `a · prior + (1 − a) · empirical` with `a = max(0, 1 − T / prior_fade_s)`, so it is the
    /// past's alone from `prior_fade_s` on. `>= 0` (0: the prior only until the first candidate).
    pub prior_fade_s: f64,
    /// Rate feedback: the count aimed at among the past candidates is `2·target − kept` (at
    /// least 0), `kept` the candidates actually kept in the window, so that a threshold that
    /// kept too many (it lagged, or the past was short) is raised until the kept count over the
    /// window is back at the target.
    pub feedback: bool,
}

/// Which prominence the detector computes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Prominence {
    /// scipy's within `wlen = 2·half_window + 1` (module doc): final at the horizon.
    Windowed,
    /// scipy's without a window, as offline (`wlen` none), "exact when resolved" (module doc).
    Unbounded(UnboundedOptions),
}

/// Options of [`Prominence::Unbounded`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UnboundedOptions {
    /// Frames of past contour kept for the left bases (`>= 2·half_window + 2`): a left base
    /// further back than this is searched only within them.
    pub memory_frames: usize,
    /// For a candidate still unresolved at its horizon: `pessimistic + guess · (optimistic −
    /// pessimistic)`, in `[0, 1]`; pessimistic is the prominence so far (a lower bound of the
    /// final one), optimistic `peak − left base` (an upper bound: the right minimum falls to
    /// the left base before anything higher comes).
    pub guess: f64,
    /// The calibration pool holds each candidate's final prominence once it is resolved (after
    /// its decision, within `memory_frames`) instead of the value it was decided with.
    pub calibrate_on_final: bool,
}

/// Options of [`StreamingPeaks`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StreamingOptions {
    /// Minimum peak height (scipy `height`).
    pub height: Option<f64>,
    /// Frames after a candidate at which it is decided, `>= 1` (with [`Prominence::Windowed`]
    /// also half the prominence window, scipy `wlen // 2`).
    pub half_window: usize,
    pub threshold: Threshold,
    pub prominence: Prominence,
    /// When set, frames `k − half_window ..= k` must span at most this long: the caller's
    /// promise (its declared latency) that a peak is decided within this time of its frame.
    pub horizon_us: Option<Micros>,
}

#[derive(Debug, Clone, PartialEq, Error)]
pub enum StreamError {
    #[error("the prominence half window must be at least one frame")]
    HalfWindow,
    #[error("frame times must increase: {next} µs after {prev} µs")]
    NotIncreasing { prev: Micros, next: Micros },
    #[error(
        "frames {first}..={last} span {span} µs, more than the {horizon} µs lookahead allows for \
         a {half}-frame half window (the frame step is not constant)"
    )]
    Irregular { first: usize, last: usize, span: Micros, horizon: Micros, half: usize },
    #[error("calibration: {0}")]
    Calibration(&'static str),
    #[error("unbounded prominence: {0}")]
    Unbounded(&'static str),
}

/// One candidate peak, once decided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision {
    /// Frame index since the start of the stream.
    pub index: usize,
    pub time: Micros,
    pub value: f64,
    /// scipy's prominence within the window.
    pub prominence: f64,
    /// The threshold it was held to.
    pub threshold: f64,
    /// `threshold <= prominence`: the peak is selected.
    pub kept: bool,
    /// The prominence is final (windowed: always; unbounded: the right base was resolved by
    /// the horizon, so it is offline's), not a guess.
    pub exact: bool,
}

/// The running prominence threshold: for a candidate at time `t`, the past candidates of the
/// last `window_s` seconds (`T = min(t − start, window_s)` of speech) are ranked by prominence
/// and the threshold is the one that keeps the count closest to the target
/// `target_rate_per_s · T` among them, with the same rule and the same value as
/// [`crate::calibrate_prominence_with`] over a whole file: the threshold that would have given
/// the target rate over the elapsed time. For the first seconds it is blended with a prior
/// (`prior_fade_s`). Fewer candidates than targeted: threshold 0 (all kept, as offline).
#[derive(Debug, Clone)]
pub struct RunningCalibration {
    opts: CalibrationOptions,
    window_us: Micros,
    start: Option<Micros>,
    /// Past candidates in time order, for expiry.
    fifo: VecDeque<(Micros, f64)>,
    /// The same prominences, ascending, for the rank.
    sorted: Vec<f64>,
    /// Times of the kept candidates (feedback).
    kept: VecDeque<Micros>,
}

/// The smallest float above `x` (`x >= 0`): "strictly more prominent than `x`" as a threshold.
fn just_above(x: f64) -> f64 {
    if x.is_finite() && x >= 0.0 {
        f64::from_bits(x.to_bits() + 1)
    } else {
        x
    }
}

/// Candidates kept in memory before the pool grows (a minute of speech holds a few hundred).
const POOL_CAPACITY: usize = 4096;

impl RunningCalibration {
    pub fn new(opts: CalibrationOptions) -> Result<Self, StreamError> {
        if !(opts.target_rate_per_s.is_finite() && opts.target_rate_per_s > 0.0) {
            return Err(StreamError::Calibration("target rate must be finite and > 0"));
        }
        if !(opts.window_s.is_finite() && opts.window_s > 0.0) {
            return Err(StreamError::Calibration("window must be finite and > 0 s"));
        }
        if !(opts.prior_prominence.is_finite() && opts.prior_prominence >= 0.0) {
            return Err(StreamError::Calibration("prior prominence must be finite and >= 0"));
        }
        if !(opts.prior_fade_s.is_finite() && opts.prior_fade_s >= 0.0) {
            return Err(StreamError::Calibration("prior fade must be finite and >= 0 s"));
        }
        Ok(RunningCalibration {
            opts,
            window_us: (opts.window_s * 1e6).round() as Micros,
            start: None,
            fifo: VecDeque::with_capacity(POOL_CAPACITY),
            sorted: Vec::with_capacity(POOL_CAPACITY),
            kept: VecDeque::new(),
        })
    }

    /// When the speech starts (the stream's first voiced frame): elapsed time counts from here.
    pub fn start_at(&mut self, t: Micros) {
        if self.start.is_none() {
            self.start = Some(t);
        }
    }

    /// The threshold for a candidate at `t` (candidates must come in time order).
    pub fn threshold(&mut self, t: Micros) -> f64 {
        let oldest = t.saturating_sub(self.window_us);
        while let Some(&(time, p)) = self.fifo.front() {
            if time >= oldest {
                break;
            }
            self.fifo.pop_front();
            // The value is in the pool: it was inserted at this rank.
            let at = self.sorted.partition_point(|q| q.total_cmp(&p).is_lt());
            if at < self.sorted.len() {
                self.sorted.remove(at);
            }
        }
        while self.kept.front().is_some_and(|&time| time < oldest) {
            self.kept.pop_front();
        }
        let start = self.start.unwrap_or(t);
        let elapsed_us = t.saturating_sub(start).min(self.window_us);
        let elapsed_s = elapsed_us as f64 / 1e6;
        let mut target = self.opts.target_rate_per_s * elapsed_s;
        if self.opts.feedback {
            target = (2.0 * target - self.kept.len() as f64).max(0.0);
        }
        let n = self.sorted.len();
        // What `calibrate_prominence_with` returns on these candidates: the bisection ends at
        // the prominence `s_m` of the `m`-th most prominent, `m = floor(target) + 1`, and keeps
        // either `m` candidates (threshold `s_m`) or `m − 1` (just above `s_m`), whichever
        // count is closer to the target (ties: the smaller). Nothing seen yet: no estimate.
        let empirical = if n == 0 {
            None
        } else if n as f64 <= target {
            // Fewer candidates than targeted: no condition.
            Some(0.0)
        } else {
            // 1 <= m <= n because n > target >= 0.
            let m = (target.floor() as usize + 1).min(n);
            let s_m = self.sorted[n - m];
            // Ties at `s_m` move both counts, as they do the bisection's: compare the counts
            // the two thresholds really keep.
            let at_least = n - self.sorted.partition_point(|q| q.total_cmp(&s_m).is_lt());
            let above = n - self.sorted.partition_point(|q| q.total_cmp(&s_m).is_le());
            let keep_m = (at_least as f64 - target).abs() < (target - above as f64).abs();
            Some(if keep_m { s_m } else { just_above(s_m) })
        };
        let fade = self.opts.prior_fade_s;
        // A blend that ends: the prior cannot bias the threshold once the past is long enough,
        // however far off it was (a pseudo-count would bias it as 1/T).
        let a = if fade > 0.0 { (1.0 - elapsed_s / fade).max(0.0) } else { 0.0 };
        match empirical {
            None => self.opts.prior_prominence,
            Some(e) if a > 0.0 => a * self.opts.prior_prominence + (1.0 - a) * e,
            Some(e) => e,
        }
    }

    /// Replaces the prominence recorded for the candidate at `t` (if still in the window).
    pub fn replace(&mut self, t: Micros, old: f64, new: f64) {
        let Some(entry) = self.fifo.iter_mut().find(|(time, p)| *time == t && p.total_cmp(&old).is_eq()) else {
            return;
        };
        entry.1 = new;
        let at = self.sorted.partition_point(|q| q.total_cmp(&old).is_lt());
        if at < self.sorted.len() {
            self.sorted.remove(at);
        }
        let at = self.sorted.partition_point(|q| q.total_cmp(&new).is_lt());
        self.sorted.insert(at, new);
    }

    /// Records that the candidate at `t` was kept (feedback).
    pub fn kept(&mut self, t: Micros) {
        self.kept.push_back(t);
    }

    /// Records a decided candidate (kept or not) for the later thresholds.
    pub fn add(&mut self, t: Micros, prominence: f64) {
        self.fifo.push_back((t, prominence));
        let at = self.sorted.partition_point(|q| q.total_cmp(&prominence).is_lt());
        self.sorted.insert(at, prominence);
    }
}

/// The streaming detector (see the module doc). Memory is fixed: a ring of `2·half_window + 2`
/// frames (windowed) or `memory_frames` (unbounded), at most `half_window + 1` pending
/// candidates, and (unbounded, `calibrate_on_final`) the decided candidates still unresolved.
#[derive(Debug, Clone)]
pub struct StreamingPeaks {
    height: Option<f64>,
    half: usize,
    horizon_us: Option<Micros>,
    fixed: Option<f64>,
    calibration: Option<RunningCalibration>,
    unbounded: Option<UnboundedOptions>,
    ring_t: Vec<Micros>,
    ring_x: Vec<f64>,
    /// Frames pushed so far; the newest is `n − 1`.
    n: usize,
    /// The plateau a rise opened and no differing frame has closed yet: its first frame, value.
    plateau: Option<(usize, f64)>,
    /// Candidates (ascending frame indices) waiting for frame `index + half`.
    pending: VecDeque<Candidate>,
    /// Unbounded, `calibrate_on_final`: decided candidates whose right base is still open,
    /// with the prominence they entered the calibration with.
    tracked: VecDeque<(Candidate, f64)>,
}

/// A candidate peak and (unbounded) its prominence search so far.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    index: usize,
    time: Micros,
    value: f64,
    /// The left base's value (scipy's `left_min`, within the memory).
    left_min: f64,
    /// The lowest frame right of the peak so far (scipy's `right_min` while the search runs).
    right_min: f64,
    /// More frames can still lower the prominence: no higher frame (nor NaN) has stopped the
    /// right search and the right minimum is still above the left base.
    open: bool,
}

impl Candidate {
    /// scipy's final expression, on the bases found so far.
    fn prominence(&self) -> f64 {
        self.value - self.left_min.max(self.right_min)
    }

    /// The right search takes frame `x` (the loop of `prominence_in`).
    fn extend(&mut self, x: f64) {
        if !self.open {
            return;
        }
        if x <= self.value {
            if x < self.right_min {
                self.right_min = x;
            }
            // From here on `max(left_min, right_min)` is `left_min` whatever follows.
            if self.right_min <= self.left_min {
                self.open = false;
            }
        } else {
            self.open = false;
        }
    }
}

impl StreamingPeaks {
    pub fn new(opts: StreamingOptions) -> Result<Self, StreamError> {
        if opts.half_window < 1 {
            return Err(StreamError::HalfWindow);
        }
        let (fixed, calibration) = match opts.threshold {
            Threshold::Fixed(p) => (Some(p), None),
            Threshold::Running(c) => (None, Some(RunningCalibration::new(c)?)),
        };
        let mut cap = 2 * opts.half_window + 2;
        let unbounded = match opts.prominence {
            Prominence::Windowed => None,
            Prominence::Unbounded(u) => {
                if u.memory_frames < cap {
                    return Err(StreamError::Unbounded("the memory must hold at least 2·half_window + 2 frames"));
                }
                if !(0.0..=1.0).contains(&u.guess) {
                    return Err(StreamError::Unbounded("the guess must be in [0, 1]"));
                }
                cap = u.memory_frames;
                Some(u)
            }
        };
        Ok(StreamingPeaks {
            height: opts.height,
            half: opts.half_window,
            horizon_us: opts.horizon_us,
            fixed,
            calibration,
            unbounded,
            ring_t: vec![0; cap],
            ring_x: vec![0.0; cap],
            n: 0,
            plateau: None,
            pending: VecDeque::with_capacity(opts.half_window + 1),
            tracked: VecDeque::new(),
        })
    }

    pub fn half_window(&self) -> usize {
        self.half
    }

    /// The earliest time a peak may still be emitted at: the oldest pending candidate, else
    /// the start of the open plateau (its middle is not earlier), else `None` (only frames not
    /// pushed yet can make one).
    pub fn earliest_pending(&self) -> Option<Micros> {
        let at = |i: usize| self.ring_t[i % self.ring_t.len()];
        self.pending.front().map(|c| c.time).or_else(|| self.plateau.map(|(left, _)| at(left)))
    }

    /// Adds the next frame and decides every candidate whose horizon it reaches.
    pub fn push(&mut self, time: Micros, x: f64, on_decided: &mut impl FnMut(Decision)) -> Result<(), StreamError> {
        let cap = self.ring_t.len();
        let k = self.n;
        if k > 0 {
            let prev = self.ring_t[(k - 1) % cap];
            if time <= prev {
                return Err(StreamError::NotIncreasing { prev, next: time });
            }
        }
        // The calibration's elapsed time starts with the first voiced frame: a leading silence
        // has no candidates, and counting it would let the first peaks of the speech through
        // unconditionally (the target would exceed the candidates seen).
        if x > 0.0 {
            if let Some(c) = self.calibration.as_mut() {
                c.start_at(time);
            }
        }
        if let (Some(horizon), true) = (self.horizon_us, k >= self.half) {
            let first = k - self.half;
            let span = time - self.ring_t[first % cap];
            if span > horizon {
                return Err(StreamError::Irregular { first, last: k, span, horizon, half: self.half });
            }
        }
        let prev_x = (k > 0).then(|| self.ring_x[(k - 1) % cap]);
        self.ring_t[k % cap] = time;
        self.ring_x[k % cap] = x;
        self.n += 1;

        // The right searches of the open candidates take the new frame (a candidate opened
        // below has already seen it).
        if self.unbounded.is_some() {
            for c in self.pending.iter_mut() {
                c.extend(x);
            }
            if let Some(cal) = self.calibration.as_mut() {
                for (c, _) in self.tracked.iter_mut() {
                    c.extend(x);
                }
                // Resolved: the pool gets the final prominence. Past the memory: kept as is.
                let oldest = (k + 1).saturating_sub(cap);
                self.tracked.retain(|(c, used)| {
                    if !c.open {
                        cal.replace(c.time, *used, c.prominence());
                        false
                    } else {
                        c.index >= oldest
                    }
                });
            }
        }

        // scipy's `_local_maxima_1d`, one frame at a time: a rise opens a plateau; the first
        // differing frame closes it, a peak (its middle) when that frame is lower.
        if let Some((left, v)) = self.plateau {
            if x == v {
                if k + 1 - left >= 2 * self.half {
                    // Too long to end within the horizon; prominence 0 in scipy (module doc).
                    self.plateau = None;
                }
            } else {
                if x < v {
                    let middle = (left + k - 1) / 2;
                    // Comparisons with NaN are false, as in scipy.
                    if self.height.is_none_or(|h| h <= v) {
                        let c = self.open_candidate(middle, k);
                        self.pending.push_back(c);
                    }
                }
                self.plateau = None;
            }
        }
        if prev_x.is_some_and(|p| p < x) {
            self.plateau = Some((k, x));
        }
        while let Some(&c) = self.pending.front() {
            if c.index + self.half > k {
                break;
            }
            self.pending.pop_front();
            self.decide(c, k, on_decided);
        }
        Ok(())
    }

    /// A candidate at `m` found at frame `k`: (unbounded) its left search over the memory and
    /// its right search over frames `m + 1 ..= k`, as `prominence_in`.
    fn open_candidate(&self, m: usize, k: usize) -> Candidate {
        let cap = self.ring_x.len();
        let x = |i: usize| self.ring_x[i % cap];
        let value = x(m);
        let mut c =
            Candidate { index: m, time: self.ring_t[m % cap], value, left_min: value, right_min: value, open: true };
        if self.unbounded.is_some() {
            let oldest = (k + 1).saturating_sub(cap);
            let mut i = m as isize;
            while i >= oldest as isize && x(i as usize) <= value {
                if x(i as usize) < c.left_min {
                    c.left_min = x(i as usize);
                }
                i -= 1;
            }
            for i in m + 1..=k {
                c.extend(x(i));
            }
        }
        c
    }

    /// The input has ended: decides the pending candidates with the frames there are (scipy
    /// clips the window at the last sample). An open plateau is no peak.
    pub fn finish(&mut self, on_decided: &mut impl FnMut(Decision)) {
        self.plateau = None;
        let Some(last) = self.n.checked_sub(1) else {
            return;
        };
        while let Some(mut c) = self.pending.pop_front() {
            // The right search ends at the last frame, as scipy's: the prominence is final.
            c.open = false;
            self.decide(c, last, on_decided);
        }
        self.tracked.clear();
    }

    fn decide(&mut self, c: Candidate, last: usize, on_decided: &mut impl FnMut(Decision)) {
        let (prominence, exact) = match self.unbounded {
            None => {
                let cap = self.ring_x.len();
                let ring = &self.ring_x;
                let peak = prominence_in(|i| ring[i % cap], last, c.index, Some(self.half));
                (peak.prominence, true)
            }
            Some(_) if !c.open => (c.prominence(), true),
            Some(u) => {
                let low = c.prominence();
                let high = c.value - c.left_min;
                (low + u.guess * (high - low), false)
            }
        };
        let time = c.time;
        let threshold = match (self.fixed, self.calibration.as_mut()) {
            (Some(p), _) => p,
            (None, Some(cal)) => cal.threshold(time),
            (None, None) => 0.0,
        };
        if let Some(cal) = self.calibration.as_mut() {
            cal.add(time, prominence);
            if threshold <= prominence {
                cal.kept(time);
            }
            if !exact && self.unbounded.is_some_and(|u| u.calibrate_on_final) {
                self.tracked.push_back((c, prominence));
            }
        }
        on_decided(Decision {
            index: c.index,
            time,
            value: c.value,
            prominence,
            threshold,
            kept: threshold <= prominence,
            exact,
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::find_peaks::{find_peaks, PeakOptions};

    fn run(x: &[f64], half: usize, threshold: Threshold, height: Option<f64>) -> Vec<Decision> {
        let s = StreamingPeaks::new(StreamingOptions {
            height,
            half_window: half,
            threshold,
            horizon_us: None,
            prominence: Prominence::Windowed,
        })
        .unwrap();
        decisions(s, x)
    }

    /// Every decision of `s` on `x` (10 ms frames), the end of the input included.
    fn decisions(mut s: StreamingPeaks, x: &[f64]) -> Vec<Decision> {
        let mut out = Vec::new();
        for (k, &v) in x.iter().enumerate() {
            s.push(k as Micros * 10_000, v, &mut |d| out.push(d)).unwrap();
        }
        s.finish(&mut |d| out.push(d));
        out
    }

    /// Quantised random walks with zero runs (unvoiced) and plateaus of every length.
    fn signals() -> Vec<Vec<f64>> {
        let mut rng = ggflow_core::rng::SplitMix64::new(7);
        (0..200)
            .map(|trial| {
                let n = 20 + (rng.unit() * 400.0) as usize;
                let step = [1.0, 3.0, 10.0][trial % 3];
                let mut v = 100.0;
                (0..n)
                    .map(|_| {
                        let r = rng.unit();
                        if r < 0.05 {
                            v = 0.0;
                        } else if r < 0.1 {
                            v = 120.0;
                        } else if r > 0.45 {
                            v += ((rng.unit() - 0.5) * 4.0).round() * step;
                        }
                        v
                    })
                    .collect()
            })
            .collect()
    }

    #[test]
    fn equals_scipy_with_wlen_except_plateaus_past_the_horizon() {
        for x in signals() {
            for half in [1usize, 2, 3, 10] {
                for height in [None, Some(100.0)] {
                    let wlen = Some((2 * half + 1) as f64);
                    let offline = find_peaks(&x, &PeakOptions { height, prominence: Some(0.0), wlen, distance: None });
                    let live = run(&x, half, Threshold::Fixed(0.0), height);
                    // scipy's peaks minus the plateaus of 2·half frames or more (prominence 0).
                    let expected: Vec<(usize, f64)> = offline
                        .iter()
                        .filter(|p| {
                            let v = x[p.index];
                            let (mut l, mut r) = (p.index, p.index);
                            while l > 0 && x[l - 1] == v {
                                l -= 1;
                            }
                            while r + 1 < x.len() && x[r + 1] == v {
                                r += 1;
                            }
                            r + 1 - l < 2 * half
                        })
                        .map(|p| (p.index, p.prominence))
                        .collect();
                    let got: Vec<(usize, f64)> = live.iter().map(|d| (d.index, d.prominence)).collect();
                    assert_eq!(got, expected, "half {half}, height {height:?}, x {x:?}");
                    // The dropped ones all have prominence 0 in scipy.
                    assert!(offline
                        .iter()
                        .filter(|p| !got.iter().any(|g| g.0 == p.index))
                        .all(|p| p.prominence == 0.0));
                }
            }
        }
    }

    #[test]
    fn a_fixed_threshold_selects_as_scipy() {
        for x in signals() {
            let o = PeakOptions { prominence: Some(6.0), wlen: Some(7.0), ..Default::default() };
            let offline: Vec<usize> = find_peaks(&x, &o).iter().map(|p| p.index).collect();
            let live: Vec<usize> =
                run(&x, 3, Threshold::Fixed(6.0), None).iter().filter(|d| d.kept).map(|d| d.index).collect();
            assert_eq!(live, offline);
        }
    }

    #[test]
    fn a_peak_is_decided_when_its_horizon_arrives() {
        let x = [0., 1., 5., 1., 0., 0., 0., 0.];
        let mut s = StreamingPeaks::new(StreamingOptions {
            height: None,
            half_window: 3,
            threshold: Threshold::Fixed(1.0),
            horizon_us: Some(30_000),
            prominence: Prominence::Windowed,
        })
        .unwrap();
        let mut out = Vec::new();
        for (k, &v) in x.iter().enumerate() {
            s.push(k as Micros * 10_000, v, &mut |d| out.push((k, d.index))).unwrap();
        }
        // Peak at 2, decided by frame 2 + 3.
        assert_eq!(out, vec![(5, 2)]);
        // Irregular frames break the horizon promise.
        let mut s = StreamingPeaks::new(StreamingOptions {
            height: None,
            half_window: 2,
            threshold: Threshold::Fixed(1.0),
            horizon_us: Some(20_000),
            prominence: Prominence::Windowed,
        })
        .unwrap();
        let mut sink = |_: Decision| {};
        s.push(0, 0.0, &mut sink).unwrap();
        s.push(10_000, 0.0, &mut sink).unwrap();
        assert!(matches!(s.push(20_001, 0.0, &mut sink), Err(StreamError::Irregular { .. })));
        assert!(matches!(s.push(5, 0.0, &mut sink), Err(StreamError::NotIncreasing { .. })));
    }

    #[test]
    fn a_leading_silence_does_not_let_the_first_peaks_through() {
        // Voiced stretches (a peak each, prominence 1..=9 in a shuffled order) every 0.5 s,
        // after 0 s and after 6 s of silence (unvoiced: 0): the same decisions, shifted.
        let speech: Vec<f64> = [3.0, 7.0, 1.0, 9.0, 4.0, 2.0, 8.0, 5.0, 6.0, 3.0, 7.0, 1.0]
            .iter()
            .flat_map(|&p| {
                let mut stretch = vec![0.0; 50];
                for (i, v) in stretch.iter_mut().enumerate().skip(10).take(21) {
                    *v = 100.0 + p * (1.0 - (i as f64 - 20.0).abs() / 10.0);
                }
                stretch
            })
            .collect();
        let opts = || StreamingOptions {
            height: None,
            half_window: 12,
            threshold: Threshold::Running(CalibrationOptions {
                target_rate_per_s: 1.0,
                window_s: 60.0,
                prior_prominence: 0.0,
                prior_fade_s: 0.0,
                feedback: false,
            }),
            horizon_us: None,
            prominence: Prominence::Windowed,
        };
        let kept = |silence: usize| {
            let mut x = vec![0.0; silence];
            x.extend(&speech);
            decisions(StreamingPeaks::new(opts()).unwrap(), &x)
                .into_iter()
                .filter(|d| d.kept)
                .map(|d| d.time - silence as Micros * 10_000)
                .collect::<Vec<_>>()
        };
        let (now, later) = (kept(0), kept(600));
        assert!(!now.is_empty() && now.len() < 12, "{now:?}");
        assert_eq!(now, later);
    }

    #[test]
    fn running_threshold_ranks_the_past() {
        let opts = CalibrationOptions {
            target_rate_per_s: 1.0,
            window_s: 10.0,
            prior_prominence: 7.0,
            prior_fade_s: 0.0,
            feedback: false,
        };
        let mut c = RunningCalibration::new(opts).unwrap();
        c.start_at(0);
        // No past: the prior.
        assert_eq!(c.threshold(0), 7.0);
        for (k, p) in [5.0, 1.0, 4.0, 2.0, 3.0].into_iter().enumerate() {
            c.add(k as Micros * 500_000, p);
        }
        // 2.6 s: target 2.6 -> keep 3: the 3rd most prominent (3.0).
        assert_eq!(c.threshold(2_600_000), 3.0);
        // 2.5 s: target 2.5, equally close to 2 and 3 -> keep 2: just above the 3rd, the value
        // the whole-file bisection ends at.
        let t = c.threshold(2_500_000);
        assert!(t > 3.0 && t < 3.0 + 1e-12, "{t}");
        // 11.2 s: the window keeps candidates from 1.2 s on (2 at 1.5 s, 3 at 2 s); target 10 > 2 -> 0.
        assert_eq!(c.threshold(11_200_000), 0.0);
        assert!(RunningCalibration::new(CalibrationOptions { window_s: 0.0, ..opts }).is_err());
    }

    #[test]
    fn unbounded_is_offline_when_resolved_and_bracketed_otherwise() {
        for x in signals() {
            let offline = find_peaks(&x, &PeakOptions { prominence: Some(0.0), ..Default::default() });
            let final_of = |i: usize| offline.iter().find(|p| p.index == i).map(|p| p.prominence);
            for half in [1usize, 3, 10] {
                let mut by_guess = Vec::new();
                for guess in [0.0, 1.0] {
                    let s = StreamingPeaks::new(StreamingOptions {
                        height: None,
                        half_window: half,
                        threshold: Threshold::Fixed(0.0),
                        horizon_us: None,
                        prominence: Prominence::Unbounded(UnboundedOptions {
                            memory_frames: 1000,
                            guess,
                            calibrate_on_final: false,
                        }),
                    })
                    .unwrap();
                    by_guess.push(decisions(s, &x));
                }
                for (low, high) in by_guess[0].iter().zip(&by_guess[1]) {
                    assert_eq!((low.index, low.exact), (high.index, high.exact));
                    // Plateaus of 2·half frames or more are dropped (module doc); the rest are
                    // offline's candidates.
                    let f = final_of(low.index).expect("an offline candidate");
                    if low.exact {
                        assert_eq!((low.prominence, high.prominence), (f, f), "{x:?}");
                    } else {
                        assert!(low.prominence <= f && f <= high.prominence, "{x:?}");
                    }
                }
            }
        }
    }
}
