//! `pitch_peaks`: peaks of an F0 column picked with `scipy.signal.find_peaks` semantics.
//!
//! Offline (`lookahead_ms` unbounded, the thesis system) the prominence is given or calibrated
//! on the whole track to a target gesture rate, so the node decides at the end of its input.
//! Live (`lookahead_ms` a number) it decides each peak within its share of the lookahead
//! ([`GestureBudget::peaks`]): the prominence is offline's (no window), exact whenever its right
//! base is resolved within the share and otherwise decided optimistically; with a `wlen` it is
//! scipy's within that window. The threshold, unless given, is calibrated on the past
//! candidates ([`crate::streaming_peaks`]). Live output depends only on the frames, never on how they were
//! batched.

use ggflow_core::{
    BuildContext, ElementType, Emitter, GestureBudget, Item, Lookahead, Micros, Node, NodeError, NodeKind, Payload,
    PitchPeak, PortSpec, Ports, Rate, END,
};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::find_peaks::{find_peaks, PeakOptions};
use crate::slots::{calibrate_prominence_with, DEFAULT_GESTURE_RATE_PER_S};
use crate::streaming_peaks::{
    CalibrationOptions, Decision, Prominence, StreamError, StreamingOptions, StreamingPeaks, Threshold,
    UnboundedOptions,
};

/// The frame step `check` assumes to turn `wlen` (frames) into time: the features nodes' 10 ms
/// hop. The node checks again with the actual step of its input.
const NOMINAL_STEP_US: Micros = 10_000;

/// The live threshold before there are past candidates, in Hz of F0 (the default column): the
/// median (188.35 Hz) of the offline whole-file thresholds (no `wlen`, the prominence the live
/// node estimates) of the shared speech clips (docs/live.md). Unvoiced frames are 0, so
/// the maxima of voiced stretches have prominences of the order of F0 itself.
pub const DEFAULT_PRIOR_PROMINENCE: f64 = 188.0;
/// Over how many seconds the prior fades out (linearly): from then on the threshold is the
/// past's alone, however far off the prior was (docs/live.md compares 1, 2 and 4 s).
pub const PRIOR_FADE_S: f64 = 2.0;
/// Live without `wlen`: seconds of past contour kept for the left bases (docs/live.md).
pub const LIVE_MEMORY_S: f64 = 30.0;
/// Live without `wlen`: where between the prominence so far (0) and the optimistic one (1) an
/// unresolved candidate is decided (docs/live.md compares 0, 0.5 and 1).
pub const LIVE_GUESS: f64 = 1.0;
/// Live without `wlen`: the calibration ranks the candidates' final prominences once known.
pub const LIVE_CALIBRATE_ON_FINAL: bool = false;

#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct PitchPeaksParams {
    /// Feature column holding the contour (0 = unvoiced, kept as 0 as in the reference).
    pub column: String,
    /// Minimum peak height (scipy `height`); none by default.
    pub height: Option<f64>,
    /// Minimum prominence (scipy `prominence`); when absent it is calibrated so that the peak
    /// rate matches `target_rate_per_s` (live: on the past candidates).
    pub prominence: Option<f64>,
    /// Minimum distance between peaks in frames (scipy `distance`, at least 1); none by default.
    /// Offline only (scipy's selection is a greedy over the whole file).
    #[schemars(range(min = 1.0))]
    pub distance: Option<f64>,
    /// Window for the prominence in frames (scipy `wlen`, above 1); none by default (live: the
    /// window the lookahead allows, 2·(peaks share in frames)+1).
    pub wlen: Option<f64>,
    /// Peaks per second aimed at when `prominence` is absent (default one per 1.5 s).
    #[schemars(range(min = 0.001, max = 100.0))]
    pub target_rate_per_s: f64,
    /// Unbounded (offline): decided at the end of the input, as the thesis. A number: live,
    /// with this node's share of the lookahead (ggflow_core::GestureBudget).
    pub lookahead_ms: Lookahead,
    /// Live calibration: only the candidates of the last this many seconds count.
    #[schemars(range(min = 1.0, max = 3600.0))]
    pub calibration_window_s: f64,
    /// Live calibration: the threshold assumed before there are past candidates, in the
    /// column's units (Hz for F0); it fades out over the first 2 s.
    #[schemars(range(min = 0.0))]
    pub prior_prominence: f64,
    /// Live calibration: aim at `2·target − kept` among the past candidates, so that the kept
    /// rate is pulled back to the target (fewer extra peaks, fewer offline peaks found:
    /// docs/live.md); off by default.
    pub rate_feedback: bool,
}

impl Default for PitchPeaksParams {
    fn default() -> Self {
        PitchPeaksParams {
            column: "F0_Hz".to_string(),
            height: None,
            prominence: None,
            distance: None,
            wlen: None,
            target_rate_per_s: DEFAULT_GESTURE_RATE_PER_S,
            lookahead_ms: Lookahead::Unbounded,
            calibration_window_s: 60.0,
            prior_prominence: DEFAULT_PRIOR_PROMINENCE,
            rate_feedback: false,
        }
    }
}

pub struct PitchPeaksNode {
    params: PitchPeaksParams,
    mode: Mode,
}

enum Mode {
    /// The whole track, decided in `finish` and emitted over several `finish` calls.
    Offline(Box<Offline>),
    /// Boxed: the detector is much larger than the offline vectors.
    Live(Box<Live>),
}

/// The live state: the first frame waits for the second (their step sets the window in
/// frames), then every frame goes through the streaming detector.
struct Live {
    /// This node's share of the lookahead: a peak is emitted within it.
    latency: Micros,
    first: Option<(Micros, f64)>,
    detector: Option<StreamingPeaks>,
}

/// The offline state. An hour of F0 rows is 360,000 values: they are kept as they came (f32),
/// on a time axis that costs nothing while the rows are evenly spaced, and once decided only
/// the candidates remain, emitted a chunk per `finish` call rather than all at once.
#[derive(Default)]
struct Offline {
    times: TimeAxis,
    values: Vec<f32>,
    /// Once decided: every candidate (frame index, kept as a peak or else an accent), in frame
    /// order, and how many have been emitted.
    candidates: Option<Vec<(usize, bool, PitchPeak)>>,
    emitted: usize,
}

/// Candidates emitted per `finish` call.
const CANDIDATES_PER_CHUNK: usize = 1024;

/// Frame times: `first + k × step` while they are evenly spaced, else listed.
#[derive(Default)]
enum TimeAxis {
    #[default]
    Empty,
    Even {
        first: Micros,
        step: Micros,
        len: usize,
    },
    Listed(Vec<Micros>),
}

impl TimeAxis {
    fn push(&mut self, t: Micros) {
        *self = match std::mem::take(self) {
            TimeAxis::Empty => TimeAxis::Even { first: t, step: 0, len: 1 },
            TimeAxis::Even { first, len: 1, .. } if t > first => TimeAxis::Even { first, step: t - first, len: 2 },
            TimeAxis::Even { first, step, len }
                if len >= 2 && Some(t) == (len as Micros).checked_mul(step).and_then(|d| first.checked_add(d)) =>
            {
                TimeAxis::Even { first, step, len: len + 1 }
            }
            even @ TimeAxis::Even { .. } => {
                let mut listed: Vec<Micros> = (0..even.len()).filter_map(|k| even.get(k)).collect();
                listed.push(t);
                TimeAxis::Listed(listed)
            }
            TimeAxis::Listed(mut listed) => {
                listed.push(t);
                TimeAxis::Listed(listed)
            }
        };
    }

    fn len(&self) -> usize {
        match self {
            TimeAxis::Empty => 0,
            TimeAxis::Even { len, .. } => *len,
            TimeAxis::Listed(v) => v.len(),
        }
    }

    fn get(&self, k: usize) -> Option<Micros> {
        match self {
            TimeAxis::Empty => None,
            TimeAxis::Even { first, step, len } => (k < *len).then(|| first + k as Micros * step),
            TimeAxis::Listed(v) => v.get(k).copied(),
        }
    }
}

impl NodeKind for PitchPeaksNode {
    type Params = PitchPeaksParams;
    const KIND: &'static str = "pitch_peaks";
    const DOC: &'static str =
        "Peaks of an F0 column (scipy find_peaks semantics); prominence given or calibrated to a gesture rate; offline at the end of the input, live within its share of lookahead_ms.";

    fn ports(_: &Self::Params) -> Ports {
        Ports {
            inputs: vec![PortSpec::new("features", ElementType::Features, Rate::AsInput, "frames with the F0 column")],
            outputs: vec![
                PortSpec::new("peaks", ElementType::PitchPeaks, Rate::Irregular, "one element per peak, at its frame time"),
                PortSpec::new(
                    "accents",
                    ElementType::PitchPeaks,
                    Rate::Irregular,
                    "the weaker pitch accents: every other maximum of the contour, below the threshold, at its frame time",
                ),
            ],
        }
    }

    fn latency(params: &Self::Params) -> Micros {
        params.lookahead_ms.budget().map_or(END, |b| b.peaks)
    }

    fn check(params: &Self::Params) -> Vec<(&'static str, String)> {
        let mut errors = Vec::new();
        if let Err(e) = PitchPeaksNode::options_of(params).validate() {
            let field = match e {
                crate::find_peaks::PeakError::Distance(_) => "distance",
                crate::find_peaks::PeakError::Wlen(_) => "wlen",
            };
            errors.push((field, e.to_string()));
        }
        if params.column.is_empty() {
            errors.push(("column", "must name a feature column".to_string()));
        }
        if !(params.target_rate_per_s.is_finite() && params.target_rate_per_s > 0.0) {
            errors.push(("target_rate_per_s", "must be > 0".to_string()));
        }
        if !(params.calibration_window_s.is_finite() && params.calibration_window_s > 0.0) {
            errors.push(("calibration_window_s", "must be > 0".to_string()));
        }
        if !(params.prior_prominence.is_finite() && params.prior_prominence >= 0.0) {
            errors.push(("prior_prominence", "must be finite and >= 0".to_string()));
        }
        if let Some(budget) = params.lookahead_ms.budget() {
            errors.extend(live_problems(params, &budget));
        }
        errors
    }

    fn build(params: Self::Params, _: &BuildContext) -> Result<Self, NodeError> {
        PitchPeaksNode::options_of(&params).validate().map_err(NodeError::other)?;
        let mode = match params.lookahead_ms.budget() {
            None => Mode::Offline(Box::default()),
            Some(budget) => {
                if let Some((param, message)) = live_problems(&params, &budget).into_iter().next() {
                    return Err(NodeError::input(format!("pitch_peaks: {param}: {message}")));
                }
                Mode::Live(Box::new(Live { latency: budget.peaks, first: None, detector: None }))
            }
        };
        Ok(PitchPeaksNode { params, mode })
    }
}

/// What live mode cannot do with these parameters.
fn live_problems(params: &PitchPeaksParams, budget: &GestureBudget) -> Vec<(&'static str, String)> {
    let mut errors = Vec::new();
    if params.distance.is_some() {
        errors.push((
            "distance",
            format!(
                "cannot be used with lookahead_ms = {}: scipy's distance selection ranks every \
                 peak against all higher ones in the file, which no bounded lookahead decides",
                params.lookahead_ms
            ),
        ));
    }
    if let Some(w) = params.wlen.filter(|w| *w > 1.0) {
        let half = (w.ceil() as u64) / 2;
        let allowed = budget.peaks / NOMINAL_STEP_US;
        if half > allowed {
            errors.push((
                "wlen",
                format!(
                    "{w} frames looks {half} frames past a peak ({} ms at the 10 ms hop), more than \
                     lookahead_ms = {} gives pitch_peaks ({} ms, at most wlen {})",
                    half * NOMINAL_STEP_US / 1000,
                    params.lookahead_ms,
                    budget.peaks / 1000,
                    2 * allowed + 1
                ),
            ));
        }
    }
    errors
}

impl PitchPeaksNode {
    fn options_of(p: &PitchPeaksParams) -> PeakOptions {
        PeakOptions { height: p.height, prominence: p.prominence, distance: p.distance, wlen: p.wlen }
    }
}

/// The prominence the live node computes for `p` on frames `step` apart: scipy's within
/// `wlen` when one is given, else offline's (no window), exact when resolved within the share.
pub fn live_prominence(p: &PitchPeaksParams, step: Micros) -> Prominence {
    match p.wlen.filter(|w| *w > 1.0) {
        Some(_) => Prominence::Windowed,
        None => Prominence::Unbounded(UnboundedOptions {
            memory_frames: ((LIVE_MEMORY_S * 1e6) as Micros / step.max(1)) as usize,
            guess: LIVE_GUESS,
            calibrate_on_final: LIVE_CALIBRATE_ON_FINAL,
        }),
    }
}

/// The live detector the node runs for `p` with a lookahead share of `latency` on frames
/// `step` apart (public for measurements: examples/live_peaks.rs).
pub fn live_detector(p: &PitchPeaksParams, latency: Micros, step: Micros) -> Result<StreamingPeaks, NodeError> {
    live_detector_with(p, latency, step, live_prominence(p, step))
}

/// [`live_detector`] with another prominence rule (measurements).
pub fn live_detector_with(
    p: &PitchPeaksParams,
    latency: Micros,
    step: Micros,
    prominence: Prominence,
) -> Result<StreamingPeaks, NodeError> {
    if step == 0 {
        return Err(NodeError::input("pitch_peaks: frame times do not advance"));
    }
    let allowed = (latency / step) as usize;
    let half = match p.wlen.filter(|w| *w > 1.0) {
        Some(w) => (w.ceil() as usize) / 2,
        None => allowed,
    };
    if half < 1 || half > allowed {
        return Err(NodeError::input(format!(
            "pitch_peaks: a prominence window of {half} frames each side does not fit the \
             {} ms lookahead share at this input's {step} µs frame step ({allowed} frames)",
            latency / 1000
        )));
    }
    let threshold = match p.prominence {
        Some(v) => Threshold::Fixed(v),
        None => Threshold::Running(CalibrationOptions {
            target_rate_per_s: p.target_rate_per_s,
            window_s: p.calibration_window_s,
            prior_prominence: p.prior_prominence,
            prior_fade_s: PRIOR_FADE_S,
            feedback: p.rate_feedback,
        }),
    };
    StreamingPeaks::new(StreamingOptions {
        height: p.height,
        half_window: half,
        threshold,
        prominence: match prominence {
            // The memory holds at least the window the horizon needs.
            Prominence::Unbounded(u) => {
                Prominence::Unbounded(UnboundedOptions { memory_frames: u.memory_frames.max(2 * half + 2), ..u })
            }
            w => w,
        },
        horizon_us: Some(latency),
    })
    .map_err(NodeError::other)
}

fn stream_error(e: StreamError) -> NodeError {
    NodeError::input(format!("pitch_peaks: {e}"))
}

impl Live {
    fn push(
        &mut self,
        params: &PitchPeaksParams,
        time: Micros,
        value: f64,
        out: &mut Emitter,
    ) -> Result<(), NodeError> {
        let detector = match &mut self.detector {
            Some(d) => d,
            None => {
                let Some((t0, x0)) = self.first else {
                    self.first = Some((time, value));
                    return Ok(());
                };
                if time <= t0 {
                    return Err(NodeError::input("pitch_peaks: frame times do not advance"));
                }
                let mut d = live_detector(params, self.latency, time - t0)?;
                d.push(t0, x0, &mut emit_kept(out)).map_err(stream_error)?;
                self.detector.insert(d)
            }
        };
        detector.push(time, value, &mut emit_kept(out)).map_err(stream_error)
    }
}

/// Emits a decided candidate: on `peaks` if it is selected, else on `accents`.
fn emit_kept(out: &mut Emitter) -> impl FnMut(Decision) + '_ {
    |d: Decision| {
        let port = if d.kept { 0 } else { 1 };
        out.emit(port, d.time, PitchPeak { value: d.value as f32, prominence: d.prominence as f32 });
    }
}

impl Node for PitchPeaksNode {
    fn on_item(&mut self, _: usize, item: Item, out: &mut Emitter) -> Result<(), NodeError> {
        let Payload::Features(frame) = &item.payload else {
            return Ok(());
        };
        let Some(v) = frame.get(&self.params.column) else {
            return Err(NodeError::input(format!(
                "pitch_peaks: no feature column `{}` (columns: {})",
                self.params.column,
                frame.columns.join(", ")
            )));
        };
        let value = f64::from(v);
        match &mut self.mode {
            Mode::Offline(offline) => {
                offline.times.push(item.time);
                offline.values.push(v);
            }
            Mode::Live(live) => live.push(&self.params, item.time, value, out)?,
        }
        Ok(())
    }

    fn finish(&mut self, out: &mut Emitter) -> Result<(), NodeError> {
        let offline = match &mut self.mode {
            Mode::Offline(offline) => offline,
            Mode::Live(live) => {
                if let Some(detector) = live.detector.as_mut() {
                    detector.finish(&mut emit_kept(out));
                }
                return Ok(());
            }
        };
        if offline.candidates.is_none() {
            let candidates = decide(&self.params, &offline.times, &offline.values)?;
            offline.values = Vec::new();
            offline.candidates = Some(candidates);
        }
        let Some(candidates) = &offline.candidates else { return Ok(()) };
        let end = (offline.emitted + CANDIDATES_PER_CHUNK).min(candidates.len());
        for &(index, kept, ref peak) in &candidates[offline.emitted..end] {
            if let Some(time) = offline.times.get(index) {
                out.emit(if kept { 0 } else { 1 }, time, peak.clone());
            }
        }
        offline.emitted = end;
        Ok(())
    }

    fn more_to_finish(&self) -> bool {
        match &self.mode {
            Mode::Offline(o) => o.candidates.as_ref().is_some_and(|c| o.emitted < c.len()),
            Mode::Live(_) => false,
        }
    }

    fn output_frontier(&self, input_frontier: Micros) -> Option<Micros> {
        match &self.mode {
            Mode::Offline(_) => Some(0),
            // Nothing is emitted before the oldest undecided candidate; with none, a peak can
            // only come from frames not delivered yet, at or after the input frontier.
            Mode::Live(live) => Some(
                live.detector
                    .as_ref()
                    .and_then(StreamingPeaks::earliest_pending)
                    .map_or(input_frontier, |t| t.min(input_frontier)),
            ),
        }
    }
}

/// The offline decision on the whole track: the prominence threshold (given, or calibrated to
/// the target rate on the whole file), then every candidate with whether it is kept.
fn decide(
    params: &PitchPeaksParams,
    times: &TimeAxis,
    values: &[f32],
) -> Result<Vec<(usize, bool, PitchPeak)>, NodeError> {
    if values.len() < 3 {
        return Ok(Vec::new());
    }
    let values: Vec<f64> = values.iter().map(|&v| f64::from(v)).collect();
    let mut opts = PitchPeaksNode::options_of(params);
    if opts.prominence.is_none() {
        let (Some(first), Some(last)) = (times.get(0), times.get(times.len() - 1)) else { return Ok(Vec::new()) };
        if last <= first {
            return Err(NodeError::input("pitch_peaks: frame times do not advance"));
        }
        let fps = (times.len() - 1) as f64 / ((last - first) as f64 / 1e6);
        let p = calibrate_prominence_with(&values, fps, params.target_rate_per_s, &opts).map_err(NodeError::other)?;
        opts.prominence = Some(p);
    }
    let kept = find_peaks(&values, &opts);
    let all = find_peaks(&values, &PeakOptions { prominence: None, ..opts });
    // Both lists are in frame order: every candidate is either a peak or an accent.
    let mut next_kept = kept.iter().map(|p| p.index).peekable();
    Ok(all
        .iter()
        .filter_map(|candidate| {
            let value = *values.get(candidate.index)?;
            let kept = next_kept.next_if_eq(&candidate.index).is_some();
            Some((candidate.index, kept, PitchPeak { value: value as f32, prominence: candidate.prominence as f32 }))
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use ggflow_core::FeatureFrame;
    use std::sync::Arc;

    fn run(params: PitchPeaksParams, xs: &[f32]) -> Result<Vec<Item>, NodeError> {
        let mut node = PitchPeaksNode::build(params, &BuildContext::default())?;
        let mut out = Emitter::new(vec![ElementType::PitchPeaks, ElementType::PitchPeaks]);
        let columns: Arc<[String]> = Arc::from(vec!["x".to_string(), "F0_Hz".to_string()]);
        for (k, &v) in xs.iter().enumerate() {
            let frame = FeatureFrame { columns: Arc::clone(&columns), values: vec![0.0, v] };
            node.on_item(0, Item::new(k as Micros * 10_000, frame), &mut out)?;
        }
        node.finish(&mut out)?;
        while node.more_to_finish() {
            node.finish(&mut out)?;
        }
        let mut items = Vec::new();
        out.take(0, &mut items)?;
        Ok(items)
    }

    #[test]
    fn emits_peaks_at_frame_times() {
        let xs = [0., 100., 0., 150., 150., 0., 120., 0.];
        let p = PitchPeaksParams { prominence: Some(110.0), ..Default::default() };
        let items = run(p, &xs).unwrap();
        let times: Vec<Micros> = items.iter().map(|i| i.time).collect();
        assert_eq!(times, vec![30_000, 60_000]);
        let Payload::PitchPeak(pk) = &items[0].payload else { panic!("type") };
        assert_eq!((pk.value, pk.prominence), (150.0, 150.0));
    }

    #[test]
    fn calibrates_without_prominence() {
        // 10 s at 100 fps, peaks of prominence 1..=10 once a second; 0.5/s -> 5 peaks.
        let mut xs = vec![0.0f32; 1000];
        for k in 0..10 {
            xs[50 + 100 * k] = (k + 1) as f32;
        }
        let p = PitchPeaksParams { target_rate_per_s: 0.5, ..Default::default() };
        assert_eq!(run(p, &xs).unwrap().len(), 5);
    }

    #[test]
    fn missing_column_and_bad_options_are_errors() {
        let p = PitchPeaksParams { column: "nope".into(), ..Default::default() };
        assert!(matches!(run(p, &[0., 1., 0.]), Err(NodeError::Input(_))));
        let p = PitchPeaksParams { distance: Some(0.5), ..Default::default() };
        assert_eq!(PitchPeaksNode::check(&p).len(), 1);
        assert!(run(p, &[0., 1., 0.]).is_err());
    }
}
