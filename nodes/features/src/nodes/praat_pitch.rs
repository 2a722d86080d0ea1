//! `praat_pitch`: F0 by Praat's autocorrelation method (`To Pitch (ac)`: floor 75 Hz, ceiling
//! 600 Hz, 10 ms), one row per 10 ms with `F0_Hz` (0 = unvoiced), at times k × 10 ms for
//! k < floor(duration / 10 ms).
//!
//! Offline (`lookahead_ms: "unbounded"`, the default) it is Praat's own global analysis: frames
//! centred on the whole signal, the silence threshold relative to the whole signal's peak, the
//! Viterbi path decided at the end; so it decides at the end of its input. The frame grid
//! depends on the signal's duration, so no frame can be analysed before the end: the samples
//! wait in a temporary file, and the rows go out in chunks, so its memory does not grow with
//! the input's length.
//!
//! Live (`lookahead_ms` a number) it decides each row at most its latency (the pitch share of
//! the lookahead, [`GestureBudget`]) after the row's time, from that much audio and nothing
//! later, so that its output does not depend on how the audio was cut into blocks or when
//! frontiers arrived:
//! - frame k is centred on row k's time (a grid that does not depend on the duration);
//! - the silence threshold of frame k is relative to the peak of the audio from the start up
//!   to a fixed horizon, frame k's centre + `slack` (see [`LiveConfig`]), never "what has
//!   arrived so far";
//! - the path is a fixed-lag Viterbi ([`PathFinder::with_lag`]): row k is decided, finally,
//!   by backtracking from the best state of frame k + N once that frame is analysed.
//!
//! The latency L buys the window's right half (20 ms at 75 Hz: three periods of the floor) and
//! N = ⌊(L − 20 ms) / 10 ms⌋ frames of lag; frame k + N's window then ends, and its peak
//! horizon lies, at or before row k's time + L, which the input frontier passes only once all
//! of that audio has arrived.

use std::collections::VecDeque;
use std::sync::Arc;

use ggflow_core::{
    time::sample_time, BuildContext, ElementType, Emitter, FeatureFrame, GestureBudget, Item, Lookahead, Micros, Node,
    NodeError, NodeKind, Payload, PortSpec, Ports, Rate, Spill, END,
};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::dsp::praat_pitch::{
    Grid10ms, PathFinder, PitchFrame, PraatPitch, PraatPitchConfig, RunningPeak, SpilledTrack,
};

#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct PraatPitchParams {
    /// Lowest F0 considered (Hz).
    #[schemars(range(min = 20.0, max = 1000.0))]
    pub floor_hz: f64,
    /// Highest F0 considered (Hz).
    #[schemars(range(min = 40.0, max = 5000.0))]
    pub ceiling_hz: f64,
    /// Unbounded (offline): Praat's own global analysis, decided at the end. A number: live,
    /// decided with at most the pitch share of this lookahead (ggflow_core::GestureBudget) past
    /// each row.
    pub lookahead_ms: Lookahead,
    /// Live only: the Viterbi's decision lag in 10 ms frames, instead of the most the pitch
    /// share allows; the latency becomes the window's half span (1.5 / floor_hz) + this × 10 ms.
    /// For measuring what the lag buys; leave unset in graphs.
    pub lag_frames: Option<u32>,
}

impl Default for PraatPitchParams {
    fn default() -> Self {
        PraatPitchParams { floor_hz: 75.0, ceiling_hz: 600.0, lookahead_ms: Lookahead::Unbounded, lag_frames: None }
    }
}

const STEP_US: Micros = 10_000;
/// Row / frame step in seconds (Praat's time step here).
const STEP_S: f64 = 0.01;
/// Longest decision lag accepted (`lag_frames`): 5 s.
const MAX_LAG_FRAMES: u32 = 500;
/// Largest gap in the audio filled with silence in one go (1 s at 48 kHz), so that a frontier
/// far ahead of the samples does not make the buffer grow with the gap.
const GAP_CHUNK: u64 = 48_000;
/// The longest gap read as silence: a frontier further ahead of the samples is an error (the
/// stream is broken, and filling it would take as long as the gap).
const MAX_GAP_US: Micros = 600_000_000;

/// How a live `praat_pitch` shares out its latency.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LiveConfig {
    /// The declared latency.
    pub latency: Micros,
    /// N: row k is decided once frame k + N is analysed.
    pub lag: usize,
    /// The peak horizon past a frame's centre: latency − N × 10 ms, at least the window's half
    /// span (a frame's window ends before its centre + the half span).
    pub slack: Micros,
}

impl LiveConfig {
    /// `None` offline; an error message when the latency cannot hold the window's half span.
    pub fn of(params: &PraatPitchParams) -> Option<Result<LiveConfig, String>> {
        let budget: GestureBudget = params.lookahead_ms.budget()?;
        Some(Self::from_parts(params, budget.pitch))
    }

    fn from_parts(params: &PraatPitchParams, pitch_share: Micros) -> Result<LiveConfig, String> {
        let half = half_span_us(params.floor_hz)
            .ok_or_else(|| format!("floor_hz {} is not a pitch floor", params.floor_hz))?;
        let (latency, lag) = match params.lag_frames {
            Some(n) if n > MAX_LAG_FRAMES => return Err(format!("lag_frames {n} is above {MAX_LAG_FRAMES}")),
            Some(n) => (half + Micros::from(n) * STEP_US, n as usize),
            None => {
                if pitch_share < half {
                    return Err(format!(
                        "the pitch share of the lookahead ({} ms) is below the analysis window's half span \
                         (1.5 / floor_hz = {} ms): raise lookahead_ms or floor_hz",
                        pitch_share as f64 / 1000.0,
                        half as f64 / 1000.0
                    ));
                }
                (pitch_share, ((pitch_share - half) / STEP_US) as usize)
            }
        };
        Ok(LiveConfig { latency, lag, slack: latency - lag as Micros * STEP_US })
    }
}

/// Half of Praat's window (3 periods of the floor), rounded up to the microsecond: the
/// analysis of a frame reads no sample beyond its centre + this.
fn half_span_us(floor_hz: f64) -> Option<Micros> {
    let us = (1.5e6 / floor_hz).ceil();
    (us.is_finite() && us > 0.0 && us < 1e12).then_some(us as Micros)
}

pub struct PraatPitchNode {
    params: PraatPitchParams,
    columns: Arc<[String]>,
    mode: Mode,
}

enum Mode {
    /// All samples, kept in a temporary file (made by the first block) and analysed at the
    /// end; then the rows, emitted in chunks.
    Offline(Box<Offline>),
    /// The state is made by the first block, which gives the sample rate.
    Live(LiveConfig, Option<Box<Live>>),
}

impl NodeKind for PraatPitchNode {
    type Params = PraatPitchParams;
    const KIND: &'static str = "praat_pitch";
    const DOC: &'static str = "F0 by Praat's autocorrelation method (75–600 Hz), every 10 ms; decides at the end of \
                               the input, or within the pitch share of `lookahead_ms` (live).";

    fn ports(_: &Self::Params) -> Ports {
        Ports {
            inputs: vec![PortSpec::new("audio", ElementType::Audio, Rate::AsInput, "mono audio")],
            outputs: vec![PortSpec::new("features", ElementType::Features, Rate::Hz(100.0), "F0_Hz per 10 ms")],
        }
    }

    fn latency(params: &Self::Params) -> Micros {
        match LiveConfig::of(params) {
            None => END,
            Some(Ok(live)) => live.latency,
            // `check` reports it; until then, the share as asked.
            Some(Err(_)) => params.lookahead_ms.budget().map_or(END, |b| b.pitch),
        }
    }

    fn check(params: &Self::Params) -> Vec<(&'static str, String)> {
        let mut problems = Vec::new();
        if params.ceiling_hz <= params.floor_hz {
            problems.push(("ceiling_hz", format!("must be above floor_hz ({})", params.floor_hz)));
        }
        match LiveConfig::of(params) {
            None if params.lag_frames.is_some() => {
                problems.push(("lag_frames", "applies to a live analysis: give lookahead_ms a number".to_string()));
            }
            Some(Err(e)) => problems.push((if params.lag_frames.is_some() { "lag_frames" } else { "lookahead_ms" }, e)),
            _ => {}
        }
        problems
    }

    fn build(params: Self::Params, _: &BuildContext) -> Result<Self, NodeError> {
        let mode = match LiveConfig::of(&params) {
            None => Mode::Offline(Box::default()),
            Some(Ok(live)) => Mode::Live(live, None),
            Some(Err(e)) => return Err(NodeError::input(format!("praat_pitch: {e}"))),
        };
        Ok(PraatPitchNode { params, columns: Arc::from(vec!["F0_Hz".to_string()]), mode })
    }
}

impl PraatPitchNode {
    fn config(&self) -> PraatPitchConfig {
        PraatPitchConfig {
            pitch_floor: self.params.floor_hz,
            pitch_ceiling: self.params.ceiling_hz,
            ..Default::default()
        }
    }
}

impl Node for PraatPitchNode {
    fn on_item(&mut self, _: usize, item: Item, out: &mut Emitter) -> Result<(), NodeError> {
        let Payload::Audio(block) = item.payload else { return Ok(()) };
        if block.channels != 1 {
            return Err(NodeError::input("praat_pitch takes mono audio"));
        }
        let cfg = self.config();
        match &mut self.mode {
            Mode::Offline(offline) => {
                offline.rate = block.sample_rate;
                let samples = match &mut offline.samples {
                    Some(s) => s,
                    None => offline.samples.insert(Spill::new("praat_pitch's samples")?),
                };
                samples.extend(&block.samples)?;
                Ok(())
            }
            Mode::Live(live, state) => {
                let state = match state {
                    Some(s) => s,
                    None => state.insert(Box::new(Live::new(*live, cfg, block.sample_rate)?)),
                };
                state.push_block(block.sample_rate, block.first_sample, &block.samples, &self.columns, out)
            }
        }
    }

    fn on_frontier(&mut self, frontier: Micros, out: &mut Emitter) -> Result<(), NodeError> {
        if let Mode::Live(_, Some(state)) = &mut self.mode {
            state.reach_frontier(frontier, &self.columns, out)?;
        }
        Ok(())
    }

    fn finish(&mut self, out: &mut Emitter) -> Result<(), NodeError> {
        let cfg = self.config();
        let columns = &self.columns;
        match &mut self.mode {
            Mode::Offline(offline) => offline.finish(cfg, columns, out),
            Mode::Live(_, Some(state)) => state.finish(columns, out),
            Mode::Live(_, None) => Ok(()),
        }
    }

    fn more_to_finish(&self) -> bool {
        matches!(&self.mode, Mode::Offline(offline) if offline.track.is_some())
    }

    fn output_frontier(&self, _: Micros) -> Option<Micros> {
        match &self.mode {
            // Rows go out in order, in chunks at the end.
            Mode::Offline(offline) => Some(offline.next_row * STEP_US),
            // Rows go out in order: nothing before the next one.
            Mode::Live(_, state) => Some(state.as_ref().map_or(0, |s| s.next_row * STEP_US)),
        }
    }
}

/// Rows emitted per `finish` call at the end of an offline analysis (an hour has 360,000).
/// Small, because an edge holds up to its capacity in batches (64 by default) while a slower
/// consumer (a CSV sink) catches up: 256 rows of about 80 bytes each, 1.3 MB in all.
const ROWS_PER_CHUNK: u64 = 256;

/// The offline analysis: the samples in a spill (4 bytes each: 230 MB an hour at 16 kHz),
/// Praat's global analysis at the end ([`PraatPitch::compute_spilled`], the same bits as
/// [`PraatPitch::compute`] on the samples in memory), the rows in chunks.
#[derive(Default)]
struct Offline {
    rate: u32,
    samples: Option<Spill<f32>>,
    /// Once analysed: the track, the grid's place and the rows to emit.
    track: Option<SpilledTrack>,
    grid: Grid10ms,
    next_row: u64,
    rows: u64,
}

impl Offline {
    fn finish(&mut self, cfg: PraatPitchConfig, columns: &Arc<[String]>, out: &mut Emitter) -> Result<(), NodeError> {
        if self.track.is_none() {
            let Some(samples) = self.samples.as_mut().filter(|s| !s.is_empty()) else { return Ok(()) };
            let mut pitch = PraatPitch::new(f64::from(self.rate), cfg).map_err(NodeError::other)?;
            let track = pitch.compute_spilled(samples)?;
            self.rows = row_count(samples.len(), self.rate);
            // The samples' file is not needed any more.
            self.samples = None;
            self.track = Some(track);
        }
        let Some(track) = &self.track else { return Ok(()) };
        let end = (self.next_row + ROWS_PER_CHUNK).min(self.rows);
        for k in self.next_row..end {
            let frame = self.grid.frame_for(k as usize, track.frames, |j| track.time(j));
            let f0 = frame.map_or(0.0, |j| track.f0[j]);
            out.emit(0, k * STEP_US, FeatureFrame { columns: Arc::clone(columns), values: vec![f0] });
        }
        self.next_row = end;
        if self.next_row >= self.rows {
            self.track = None;
        }
        Ok(())
    }
}

/// Rows for `n` samples at `rate`: floor(duration / 10 ms), computed as the offline analysis
/// does, so that both modes give the same number of rows.
fn row_count(n: u64, rate: u32) -> u64 {
    if rate == 0 {
        return 0;
    }
    let duration = n as f64 / f64::from(rate);
    (duration / STEP_S).floor() as u64
}

/// The live analysis of one stream.
struct Live {
    cfg: LiveConfig,
    rate: u32,
    pitch: PraatPitch,
    paths: PathFinder,
    frame: PitchFrame,
    peak: RunningPeak,
    /// Samples from absolute index `buf_start` on (what the next frames and the peak need).
    buf: Vec<f32>,
    buf_start: u64,
    /// Samples received (absolute index of the next one).
    received: u64,
    /// The first frame whose window lies inside the signal (as in Praat's layout, earlier
    /// rows have no frame and are unvoiced); path index p is frame `first_frame + p`.
    first_frame: u64,
    next_frame: u64,
    /// Rows from `next_row` on that are decided but not emitted yet.
    decided: VecDeque<f32>,
    next_row: u64,
    /// The end of the input's backtrack.
    rest: Vec<f64>,
}

impl Live {
    fn new(cfg: LiveConfig, pitch_cfg: PraatPitchConfig, rate: u32) -> Result<Self, NodeError> {
        let pitch = PraatPitch::new(f64::from(rate), pitch_cfg).map_err(NodeError::other)?;
        let paths = PathFinder::with_lag(pitch.config(), pitch_cfg.pitch_ceiling.min(0.5 * f64::from(rate)), cfg.lag);
        let mut first_frame = 0u64;
        while pitch.frame_span(first_frame as f64 * STEP_S).0 < 0 {
            first_frame += 1;
        }
        let (_, end) = pitch.frame_span(0.0);
        // The window, a block's worth and the peak's horizon: the buffer's usual size.
        let capacity = (2 * end.max(0) as usize + rate as usize / 10).max(1024);
        let mut decided = VecDeque::with_capacity(cfg.lag + first_frame as usize + 2);
        // Rows before the first frame have no frame: unvoiced, decided at once.
        decided.extend(std::iter::repeat_n(0.0, first_frame as usize));
        Ok(Live {
            cfg,
            rate,
            pitch,
            paths,
            frame: PitchFrame { intensity: 0.0, candidates: Vec::with_capacity(pitch_cfg.max_candidates) },
            peak: RunningPeak::new(),
            buf: Vec::with_capacity(capacity),
            buf_start: 0,
            received: 0,
            first_frame,
            next_frame: first_frame,
            decided,
            next_row: 0,
            rest: Vec::with_capacity(cfg.lag + 1),
        })
    }

    fn push_block(
        &mut self,
        rate: u32,
        first_sample: u64,
        samples: &[f32],
        columns: &Arc<[String]>,
        out: &mut Emitter,
    ) -> Result<(), NodeError> {
        if rate != self.rate {
            return Err(NodeError::input(format!(
                "praat_pitch: sample rate changed from {} to {rate} Hz mid-stream",
                self.rate
            )));
        }
        if first_sample < self.received {
            return Err(NodeError::input(format!(
                "praat_pitch: audio blocks overlap: expected sample {}, got {first_sample}",
                self.received
            )));
        }
        // A gap (blocks dropped upstream) is silence: the rows keep their times.
        let gap = sample_time(first_sample, f64::from(rate)) - sample_time(self.received, f64::from(rate));
        if gap > MAX_GAP_US {
            return Err(NodeError::input(format!(
                "praat_pitch: {} s of audio missing before sample {first_sample}",
                gap / 1_000_000
            )));
        }
        self.fill_silence(first_sample, columns, out);
        self.buf.extend_from_slice(samples);
        self.received += samples.len() as u64;
        self.advance(false);
        self.emit(columns, out);
        Ok(())
    }

    /// No element before `frontier` will follow: samples before it that have not come never
    /// will (a gap), and are read as silence, so that the rows the latency promises can go.
    /// Sources advance their frontier to their next sample, so normally there is nothing to fill.
    fn reach_frontier(
        &mut self,
        frontier: Micros,
        columns: &Arc<[String]>,
        out: &mut Emitter,
    ) -> Result<(), NodeError> {
        let known = sample_time(self.received, f64::from(self.rate));
        if frontier <= known {
            return Ok(());
        }
        if frontier - known > MAX_GAP_US {
            return Err(NodeError::input(format!(
                "praat_pitch: the audio's frontier ({frontier} µs) ran more than {} s ahead of its samples ({known} µs)",
                MAX_GAP_US / 1_000_000
            )));
        }
        // The first sample at or after the frontier.
        let rate = f64::from(self.rate);
        let mut c = (u128::from(frontier) * u128::from(self.rate) / 1_000_000) as u64;
        while sample_time(c, rate) < frontier {
            c += 1;
        }
        while c > 0 && sample_time(c - 1, rate) >= frontier {
            c -= 1;
        }
        self.fill_silence(c, columns, out);
        Ok(())
    }

    /// Zeros up to absolute sample `until`, in chunks (analysing as it goes, so the buffer
    /// stays small).
    fn fill_silence(&mut self, until: u64, columns: &Arc<[String]>, out: &mut Emitter) {
        while self.received < until {
            let n = (until - self.received).min(GAP_CHUNK);
            self.buf.resize(self.buf.len() + n as usize, 0.0);
            self.received += n;
            self.advance(false);
            self.emit(columns, out);
        }
    }

    /// The peak horizon of frame `j`: the samples whose time is before the frame's centre +
    /// `slack` (for frame k + N: row k's time + the latency).
    fn horizon(&self, j: u64) -> u64 {
        let until = u128::from(j * STEP_US + self.cfg.slack);
        (until * u128::from(self.rate) / 1_000_000) as u64
    }

    /// Analyses every frame whose samples (and peak horizon) have arrived and decides the rows
    /// N frames behind. At the end of the input (`end`), every frame whose window fits, with
    /// the horizon cut at the end.
    fn advance(&mut self, end: bool) {
        loop {
            let j = self.next_frame;
            let t = j as f64 * STEP_S;
            let (start, stop) = self.pitch.frame_span(t);
            let (start, stop) = (start.max(0) as u64, stop.max(0) as u64);
            let horizon = self.horizon(j);
            let ready = if end { stop <= self.received } else { stop.max(horizon) <= self.received };
            if !ready {
                break;
            }
            let horizon = horizon.min(self.received);
            if horizon > self.peak.count() {
                let from = (self.peak.count() - self.buf_start) as usize;
                let to = (horizon - self.buf_start) as usize;
                self.peak.extend(&self.buf[from..to]);
            }
            let piece = &self.buf[(start - self.buf_start) as usize..(stop - self.buf_start) as usize];
            self.pitch.analyze_frame_in(piece, start, t, self.peak.peak(), &mut self.frame);
            self.paths.push(&self.frame);
            if let Some((_, f0)) = self.paths.decide_lagged() {
                self.decided.push_back(f0 as f32);
            }
            self.next_frame += 1;
        }
        // Keep what the next frame and the peak still need; move the buffer only when half of
        // it is spent, so each sample is moved about once.
        let (next_start, _) = self.pitch.frame_span(self.next_frame as f64 * STEP_S);
        let keep = (next_start.max(0) as u64).min(self.peak.count()).min(self.received).max(self.buf_start);
        let spent = (keep - self.buf_start) as usize;
        if spent > 0 && spent * 2 >= self.buf.len() {
            self.buf.drain(..spent);
            self.buf_start = keep;
        }
    }

    /// Emits the decided rows that exist (a row exists once the audio covers its 10 ms).
    fn emit(&mut self, columns: &Arc<[String]>, out: &mut Emitter) {
        let rows = row_count(self.received, self.rate);
        while self.next_row < rows {
            let Some(f0) = self.decided.pop_front() else { break };
            out.emit(0, self.next_row * STEP_US, FeatureFrame { columns: Arc::clone(columns), values: vec![f0] });
            self.next_row += 1;
        }
    }

    /// The end of the input: the frames that still fit, the last rows by backtracking from the
    /// last frame, and unvoiced rows after the last frame, up to floor(duration / 10 ms) rows.
    fn finish(&mut self, columns: &Arc<[String]>, out: &mut Emitter) -> Result<(), NodeError> {
        self.advance(true);
        let undecided = (self.next_row + self.decided.len() as u64).saturating_sub(self.first_frame) as usize;
        self.paths.decide_rest(undecided, &mut self.rest);
        self.decided.extend(self.rest.iter().map(|&f| f as f32));
        let rows = row_count(self.received, self.rate);
        let have = self.next_row + self.decided.len() as u64;
        self.decided.extend(std::iter::repeat_n(0.0, rows.saturating_sub(have) as usize));
        self.emit(columns, out);
        self.decided.clear();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ggflow_core::{AudioBlock, NodeHost, Registry};

    /// A voice-like signal: glottal pulses at `f0(t)` through a two-pole resonator at 700 Hz,
    /// between silences, with faint noise (never exactly silent, as a recording).
    fn voice(rate: u32, segments: &[(f64, Option<(f64, f64)>)]) -> Vec<f32> {
        let fs = f64::from(rate);
        let (r, theta) = (0.97f64, 2.0 * std::f64::consts::PI * 700.0 / fs);
        let (a1, a2) = (2.0 * r * theta.cos(), -r * r);
        let (mut y1, mut y2) = (0.0f64, 0.0f64);
        let mut noise = 0x9e37_79b9_7f4a_7c15u64;
        let mut out = Vec::new();
        for &(secs, pitch) in segments {
            let n = (secs * fs) as usize;
            let mut phase = 1.0;
            for i in 0..n {
                let mut x = 0.0;
                if let Some((f_start, f_end)) = pitch {
                    let f = f_start + (f_end - f_start) * i as f64 / n as f64;
                    phase += f / fs;
                    if phase >= 1.0 {
                        phase -= 1.0;
                        x = 1.0;
                    }
                }
                noise ^= noise << 13;
                noise ^= noise >> 7;
                noise ^= noise << 17;
                x += 1e-4 * ((noise >> 11) as f64 / (1u64 << 53) as f64 - 0.5);
                let y = x + a1 * y1 + a2 * y2;
                y2 = y1;
                y1 = y;
                out.push((0.05 * y) as f32);
            }
        }
        out
    }

    fn test_signal(rate: u32) -> Vec<f32> {
        voice(
            rate,
            &[
                (0.3, None),
                (0.6, Some((120.0, 120.0))),
                (0.15, None),
                (0.5, Some((180.0, 240.0))),
                (0.25, None),
                (0.4, Some((95.0, 95.0))),
                (0.2, None),
            ],
        )
    }

    fn host(params: serde_json::Value) -> (NodeHost, Micros) {
        let mut registry = Registry::new();
        registry.add::<PraatPitchNode>("features");
        let configured = registry.get("praat_pitch").expect("registered").configure(&params).expect("params");
        let node = configured.build(&BuildContext::default()).expect("build");
        (NodeHost::new(node, &configured), configured.latency)
    }

    /// How the audio reaches the node.
    #[derive(Clone, Copy, Debug)]
    enum Feed {
        /// Blocks of this many samples, each with the frontier at its end (a source).
        Blocks(usize),
        /// Blocks of this many samples, stepped only every `k` blocks, with the frontier held
        /// back to the last block's start (an executor that batches and lags).
        Batched(usize, usize),
    }

    /// Runs the node as the host does and checks, after every step, the host's rule: every row
    /// earlier than the input frontier − latency has been emitted. Returns (time, F0) per row.
    fn run(params: serde_json::Value, samples: &[f32], rate: u32, feed: Feed) -> Vec<(Micros, f32)> {
        let (mut host, latency) = host(params);
        let total_rows = row_count(samples.len() as u64, rate);
        let mut out = vec![Vec::new()];
        let (size, every) = match feed {
            Feed::Blocks(n) => (n, 1),
            Feed::Batched(n, k) => (n, k),
        };
        let mut pending = Vec::new();
        let chunks = samples.chunks(size).collect::<Vec<_>>();
        for (k, chunk) in chunks.iter().enumerate() {
            let first = (k * size) as u64;
            let block = AudioBlock { sample_rate: rate, channels: 1, first_sample: first, samples: chunk.to_vec() };
            pending.push(Item::new(sample_time(first, f64::from(rate)), block));
            if (k + 1) % every != 0 && k + 1 < chunks.len() {
                continue;
            }
            let frontier = match feed {
                Feed::Blocks(_) => sample_time(first + chunk.len() as u64, f64::from(rate)),
                Feed::Batched(..) => sample_time(first, f64::from(rate)),
            };
            host.push(0, pending.drain(..), frontier).expect("push");
            host.step(&mut out).expect("an honest step");
            let due = (0..total_rows).take_while(|&r| r * STEP_US < frontier.saturating_sub(latency)).count();
            assert!(out[0].len() >= due, "{feed:?}: frontier {frontier} µs: {} rows out, {due} due", out[0].len());
        }
        host.close(0);
        // Offline, the rows come in chunks, one per step.
        while !host.is_finished() {
            host.step(&mut out).expect("the last steps");
        }
        out.remove(0)
            .into_iter()
            .map(|i| match i.payload {
                Payload::Features(f) => (i.time, f.values[0]),
                other => panic!("unexpected {other:?}"),
            })
            .collect()
    }

    /// What the node emitted before it had a live mode: `PraatPitch::compute` on the whole
    /// signal, each row taking the nearest frame within 5 ms.
    fn offline_reference(samples: &[f32], rate: u32) -> Vec<(Micros, f32)> {
        let mut pitch = PraatPitch::new(f64::from(rate), PraatPitchConfig::default()).expect("pitch");
        let track = pitch.compute(samples);
        let duration = samples.len() as f64 / f64::from(rate);
        let rows = (duration / 0.01).floor() as usize;
        track.on_10ms_grid(rows).into_iter().enumerate().map(|(k, f0)| (k as Micros * 10_000, f0)).collect()
    }

    fn bits(rows: &[(Micros, f32)]) -> Vec<(Micros, u32)> {
        rows.iter().map(|&(t, f)| (t, f.to_bits())).collect()
    }

    #[test]
    fn latency_is_the_pitch_share_of_the_lookahead() {
        let lat = |p: serde_json::Value| host(p).1;
        assert_eq!(lat(serde_json::json!({})), END);
        assert_eq!(lat(serde_json::json!({"lookahead_ms": "unbounded"})), END);
        assert_eq!(lat(serde_json::json!({"lookahead_ms": 250})), 40_000);
        assert_eq!(lat(serde_json::json!({"lookahead_ms": 500})), 60_000);
        assert_eq!(lat(serde_json::json!({"lookahead_ms": 1000})), 120_000);
        assert_eq!(lat(serde_json::json!({"lookahead_ms": 500, "lag_frames": 0})), 20_000);
        assert_eq!(lat(serde_json::json!({"lookahead_ms": 500, "lag_frames": 7})), 90_000);
        let live =
            |ms: f64| LiveConfig::of(&PraatPitchParams { lookahead_ms: Lookahead::from_ms(ms), ..Default::default() });
        assert_eq!(live(250.0), Some(Ok(LiveConfig { latency: 40_000, lag: 2, slack: 20_000 })));
        assert_eq!(live(500.0), Some(Ok(LiveConfig { latency: 60_000, lag: 4, slack: 20_000 })));
        assert_eq!(live(1000.0), Some(Ok(LiveConfig { latency: 120_000, lag: 10, slack: 20_000 })));
        assert_eq!(live(700.0), Some(Ok(LiveConfig { latency: 84_000, lag: 6, slack: 24_000 })));
    }

    #[test]
    fn bad_live_parameters_are_reported() {
        let check = |p: PraatPitchParams| PraatPitchNode::check(&p);
        // A 30 Hz floor needs a 50 ms half window: more than 40 ms.
        let low = PraatPitchParams { floor_hz: 30.0, lookahead_ms: Lookahead::from_ms(250.0), ..Default::default() };
        assert_eq!(check(low.clone()).first().map(|p| p.0), Some("lookahead_ms"));
        assert!(PraatPitchNode::build(low, &BuildContext::default()).is_err());
        let lag_offline = PraatPitchParams { lag_frames: Some(3), ..Default::default() };
        assert_eq!(check(lag_offline).first().map(|p| p.0), Some("lag_frames"));
        let fine =
            PraatPitchParams { lookahead_ms: Lookahead::from_ms(500.0), lag_frames: Some(3), ..Default::default() };
        assert!(check(fine).is_empty());
    }

    #[test]
    fn unbounded_output_is_unchanged() {
        for rate in [16000, 44100] {
            let x = test_signal(rate);
            let reference = offline_reference(&x, rate);
            assert_eq!(reference.len() as u64, row_count(x.len() as u64, rate));
            assert!(reference.iter().filter(|r| r.1 > 0.0).count() > 100);
            for feed in [Feed::Blocks(x.len()), Feed::Blocks(rate as usize / 100)] {
                let rows = run(serde_json::json!({}), &x, rate, feed);
                assert_eq!(bits(&rows), bits(&reference), "{rate} Hz, {feed:?}");
            }
        }
    }

    #[test]
    fn unbounded_output_is_unchanged_on_a_long_input_with_a_loud_end() {
        // Longer than the spilled path's chunks of frames (4096: 41 s), the loudest samples
        // last, so that the global peak changes late.
        let rate = 16000;
        let mut x = Vec::new();
        while x.len() < rate as usize * 45 {
            x.extend(test_signal(rate));
        }
        x.extend(test_signal(rate).iter().map(|v| 8.0 * v));
        let reference = offline_reference(&x, rate);
        assert!(reference.len() > 4096);
        let rows = run(serde_json::json!({}), &x, rate, Feed::Blocks(1600));
        assert_eq!(bits(&rows), bits(&reference));
    }

    #[test]
    fn unbounded_edge_cases_are_unchanged() {
        let rate = 16000;
        for (what, x) in [
            ("one sample", vec![0.3f32]),
            ("silence", vec![0.0; 16000]),
            ("a constant", vec![0.1; 16000]),
            ("under a window", test_signal(rate)[..600].to_vec()),
            ("a window and a row", test_signal(rate)[..800].to_vec()),
        ] {
            let rows = run(serde_json::json!({}), &x, rate, Feed::Blocks(160));
            assert_eq!(bits(&rows), bits(&offline_reference(&x, rate)), "{what}");
        }
        // No samples at all: no rows, as before.
        assert!(run(serde_json::json!({}), &[], rate, Feed::Blocks(160)).is_empty());
    }

    #[test]
    fn bounded_output_does_not_depend_on_blocks_or_frontiers() {
        for rate in [16000, 22050] {
            let x = test_signal(rate);
            for lookahead in [250, 500, 1000] {
                let params = serde_json::json!({"lookahead_ms": lookahead});
                let one = run(params.clone(), &x, rate, Feed::Blocks(x.len()));
                assert_eq!(one.len() as u64, row_count(x.len() as u64, rate), "as many rows as offline");
                for (k, row) in one.iter().enumerate() {
                    assert_eq!(row.0, k as Micros * STEP_US);
                }
                for feed in
                    [Feed::Blocks(rate as usize / 100), Feed::Blocks(37), Feed::Blocks(1999), Feed::Batched(160, 7)]
                {
                    let rows = run(params.clone(), &x, rate, feed);
                    assert_eq!(bits(&rows), bits(&one), "{rate} Hz, {lookahead} ms, {feed:?}");
                }
            }
        }
    }

    #[test]
    fn bounded_track_finds_a_known_f0_within_1_percent() {
        let rate = 16000;
        for f0 in [90.0, 120.0, 220.0, 400.0] {
            let x = voice(rate, &[(0.2, None), (1.0, Some((f0, f0))), (0.2, None)]);
            for lookahead in [250, 500, 1000] {
                let rows = run(serde_json::json!({"lookahead_ms": lookahead}), &x, rate, Feed::Blocks(160));
                // Rows well inside the voiced second (the window is 40 ms long).
                let inside = rows.iter().filter(|r| (250_000..1_150_000).contains(&r.0)).collect::<Vec<_>>();
                let voiced = inside.iter().filter(|r| r.1 > 0.0).collect::<Vec<_>>();
                assert!(
                    voiced.len() as f64 >= 0.98 * inside.len() as f64,
                    "{f0} Hz, {lookahead} ms: {} of {} voiced",
                    voiced.len(),
                    inside.len()
                );
                for r in voiced {
                    assert!(
                        (f64::from(r.1) - f0).abs() < 0.01 * f0,
                        "{f0} Hz, {lookahead} ms: {} Hz at {} µs",
                        r.1,
                        r.0
                    );
                }
                // The silences stay unvoiced.
                assert!(
                    rows.iter().filter(|r| r.0 < 150_000 || r.0 >= 1_260_000).all(|r| r.1 == 0.0),
                    "{f0} Hz, {lookahead} ms"
                );
            }
        }
    }

    #[test]
    fn rows_are_never_later_than_the_latency_allows() {
        // `run` asserts after every step that each row before frontier − latency is out, and
        // the host itself stops a node that emits below the frontier it promised.
        for rate in [8000, 11025, 16000, 44100, 48000] {
            let x = test_signal(rate);
            for params in [
                serde_json::json!({"lookahead_ms": 250}),
                serde_json::json!({"lookahead_ms": 500}),
                serde_json::json!({"lookahead_ms": 1000}),
                serde_json::json!({"lookahead_ms": 500, "lag_frames": 0}),
                serde_json::json!({"lookahead_ms": 700, "lag_frames": 1}),
            ] {
                for feed in [Feed::Blocks(1), Feed::Blocks(rate as usize / 100), Feed::Blocks(333)] {
                    if matches!(feed, Feed::Blocks(1)) && rate > 8000 {
                        continue; // sample by sample once is enough
                    }
                    let rows = run(params.clone(), &x, rate, feed);
                    assert_eq!(rows.len() as u64, row_count(x.len() as u64, rate), "{rate} Hz {params} {feed:?}");
                }
            }
        }
    }

    #[test]
    fn a_gap_in_the_audio_is_silence_and_overlap_is_an_error() {
        let rate = 16000;
        let x = test_signal(rate);
        let (mut host, _) = host(serde_json::json!({"lookahead_ms": 500}));
        let mut out = vec![Vec::new()];
        let block = |first: u64, s: &[f32]| {
            Item::new(
                sample_time(first, 16000.0),
                AudioBlock { sample_rate: rate, channels: 1, first_sample: first, samples: s.to_vec() },
            )
        };
        host.push(0, [block(0, &x[..8000])], sample_time(8000, 16000.0)).expect("push");
        host.step(&mut out).expect("step");
        // The stream promises nothing before 600 ms, but samples from 500 ms on never came:
        // silence, and the rows due by then go out.
        host.push(0, [], 600_000).expect("push");
        host.step(&mut out).expect("a frontier ahead of the samples is not an error");
        assert!(out[0].len() >= 54, "{} rows", out[0].len());
        // Samples 9600..11200 were dropped upstream.
        host.push(0, [block(11200, &x[11200..16000])], sample_time(16000, 16000.0)).expect("push");
        host.step(&mut out).expect("a gap is not an error");
        assert!(out[0].len() >= 94, "{} rows", out[0].len());
        let mut overlapping = block(15000, &x[15000..17000]);
        overlapping.time = sample_time(16000, 16000.0);
        host.push(0, [overlapping], sample_time(17000, 16000.0)).expect("push");
        let e = host.step(&mut out).err().map(|e| e.to_string()).unwrap_or_default();
        assert!(e.contains("overlap"), "{e}");
    }

    #[test]
    fn memory_stays_bounded() {
        let rate = 16000;
        let x = voice(rate, &[(30.0, Some((110.0, 140.0)))]);
        let mut node = PraatPitchNode::build(
            PraatPitchParams { lookahead_ms: Lookahead::from_ms(500.0), ..Default::default() },
            &BuildContext::default(),
        )
        .expect("build");
        let mut out = Emitter::new(vec![ElementType::Features]);
        for (k, chunk) in x.chunks(160).enumerate() {
            let first = (k * 160) as u64;
            let item = Item::new(
                sample_time(first, 16000.0),
                AudioBlock { sample_rate: rate, channels: 1, first_sample: first, samples: chunk.to_vec() },
            );
            node.on_item(0, item, &mut out).expect("item");
            let Mode::Live(_, Some(state)) = &node.mode else { panic!("live") };
            assert!(state.buf.len() < 2 * 640 + 320, "buffer {} at block {k}", state.buf.len());
            assert!(state.decided.len() <= 1);
        }
    }
}
