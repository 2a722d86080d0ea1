//! Praat's autocorrelation pitch (Boersma 1993), `Sound: To Pitch (ac)`.
//!
//! A re-implementation of Praat's `Sound_to_Pitch_any` (method `AC_HANNING`) and
//! `Pitch_pathFinder` with Praat's defaults (`to_pitch_ac(time_step=0.01, pitch_floor=75,
//! pitch_ceiling=600)`): 3 periods per Hanning window, 15 candidates, silence threshold 0.03,
//! voicing threshold 0.45, octave cost 0.01, octave-jump cost 0.35, voiced/unvoiced cost 0.14.
//! Per frame: local-mean removal, Hanning window, autocorrelation by FFT divided by the
//! window's autocorrelation, candidates at local maxima refined by sinc interpolation (depth 70)
//! and Brent maximisation, then a Viterbi path through the candidates.
//!
//! Frame `i` is centred at `t1 + i * time_step` seconds (Praat's `Sampled_shortTermAnalysis`:
//! the frames are centred in the signal). [`PraatPitch::compute`] analyses a whole signal;
//! [`PraatPitch::analyze_frame`] + [`PathFinder`] allow frame-at-a-time use, and
//! [`PraatPitch::analyze_frame_in`] (a sliding buffer), [`RunningPeak`] (the peak of what has
//! been heard) and [`PathFinder::with_lag`] (a fixed-lag Viterbi) streaming use with bounded
//! memory and delay (the `praat_pitch` node's live mode).

// Tests such as `!(x > 0.0)` are meant to be true for NaN as well: they reject bad
// parameters and values in one comparison.

use ggflow_core::{Spill, SpillError};
use realfft::num_complex::Complex;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
use std::sync::Arc;

/// Parameters of Praat's `To Pitch (ac)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PraatPitchConfig {
    /// Frame step in seconds (Praat default 0.01 here; 0 means 0.75 / floor).
    pub time_step: f64,
    /// Pitch floor in Hz (75).
    pub pitch_floor: f64,
    /// Pitch ceiling in Hz (600).
    pub pitch_ceiling: f64,
    /// Maximum number of candidates per frame, including the unvoiced one (15).
    pub max_candidates: usize,
    /// Silence threshold relative to the global peak (0.03).
    pub silence_threshold: f64,
    /// Voicing threshold (0.45).
    pub voicing_threshold: f64,
    /// Octave cost (0.01).
    pub octave_cost: f64,
    /// Octave-jump cost (0.35).
    pub octave_jump_cost: f64,
    /// Voiced/unvoiced transition cost (0.14).
    pub voiced_unvoiced_cost: f64,
    /// Periods per analysis window (3).
    pub periods_per_window: f64,
}

impl Default for PraatPitchConfig {
    fn default() -> Self {
        Self {
            time_step: 0.01,
            pitch_floor: 75.0,
            pitch_ceiling: 600.0,
            max_candidates: 15,
            silence_threshold: 0.03,
            voicing_threshold: 0.45,
            octave_cost: 0.01,
            octave_jump_cost: 0.35,
            voiced_unvoiced_cost: 0.14,
            periods_per_window: 3.0,
        }
    }
}

/// Errors of the pitch analyser.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PitchError {
    #[error("invalid pitch parameters: {0}")]
    InvalidConfig(&'static str),
}

/// One pitch candidate: frequency in Hz (0 = unvoiced) and strength (0..1).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PitchCandidate {
    pub frequency: f64,
    pub strength: f64,
}

/// Candidates of one frame. `candidates[0]` is always the unvoiced candidate.
#[derive(Debug, Clone, Default)]
pub struct PitchFrame {
    /// Local peak relative to the global peak (0..1).
    pub intensity: f64,
    pub candidates: Vec<PitchCandidate>,
}

/// A pitch track: frame centre times (s) and F0 in Hz (0 = unvoiced).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PitchTrack {
    pub times: Vec<f64>,
    pub f0: Vec<f64>,
}

impl PitchTrack {
    /// The track on a grid of `rows` rows every 10 ms from 0, as the offline `praat_pitch` node
    /// emits it: each row takes the nearest frame within 5 ms, 0 (unvoiced) where there is none.
    pub fn on_10ms_grid(&self, rows: usize) -> Vec<f32> {
        let mut grid = Grid10ms::default();
        (0..rows)
            .map(|k| grid.frame_for(k, self.times.len(), |j| self.times[j]).map_or(0.0, |j| self.f0[j] as f32))
            .collect()
    }
}

/// Rows every 10 ms from 0 against frames at increasing times: each row takes the nearest
/// frame within 5 ms. Asked for rows in increasing order, it walks the frames once.
#[derive(Debug, Clone, Default)]
pub struct Grid10ms {
    j: usize,
}

impl Grid10ms {
    /// The frame row `k` takes, of `n` frames with centres `time(j)`; `None`: unvoiced.
    pub fn frame_for(&mut self, k: usize, n: usize, time: impl Fn(usize) -> f64) -> Option<usize> {
        let t = k as f64 * 0.01;
        while self.j + 1 < n && (time(self.j + 1) - t).abs() <= (time(self.j) - t).abs() {
            self.j += 1;
        }
        (self.j < n && (time(self.j) - t).abs() <= 0.005 + 1e-9).then_some(self.j)
    }
}

/// [`PraatPitch::compute_spilled`]'s result: the frame layout and each frame's F0 as the
/// `praat_pitch` node emits it (`f32`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SpilledTrack {
    /// Frames, and the first one's centre (s); frame `i` is centred at `t1 + i × time_step`.
    pub frames: usize,
    pub t1: f64,
    pub time_step: f64,
    pub f0: Vec<f32>,
}

impl SpilledTrack {
    /// Frame `i`'s centre, computed as [`PraatPitch::compute`] computes its `times`.
    pub fn time(&self, i: usize) -> f64 {
        self.t1 + i as f64 * self.time_step
    }
}

/// Praat-style autocorrelation pitch analyser for one sample rate. Buffers and FFT plans are
/// allocated once; [`analyze_frame`](Self::analyze_frame) does not allocate.
pub struct PraatPitch {
    cfg: PraatPitchConfig,
    sample_rate: f64,
    dx: f64,
    ceiling: f64,
    nsamp_window: usize,
    half_window: usize,
    nsamp_period: usize,
    half_period: usize,
    maximum_lag: usize,
    brent_ixmax: usize,
    nfft: usize,
    window: Vec<f64>,
    /// 1 / (the window's own normalised autocorrelation), per lag.
    inv_window_r: Vec<f64>,
    fwd: Arc<dyn RealToComplex<Ft>>,
    inv: Arc<dyn ComplexToReal<Ft>>,
    frame: Vec<Ft>,
    spec: Vec<Complex<Ft>>,
    ac: Vec<Ft>,
    scratch_f: Vec<Complex<Ft>>,
    scratch_i: Vec<Complex<Ft>>,
    /// r[lag + brent_ixmax], lag = -brent_ixmax..=brent_ixmax.
    r: Vec<f64>,
    imax: Vec<usize>,
    /// Per candidate slot: strength less the octave cost, for finding the weakest.
    local_strength: Vec<f64>,
}

impl std::fmt::Debug for PraatPitch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PraatPitch").field("cfg", &self.cfg).field("sample_rate", &self.sample_rate).finish()
    }
}

/// Sample type of the autocorrelation FFTs.
type Ft = f32;

const SINC70: usize = 70;
const SINC700: usize = 700;

impl PraatPitch {
    /// Creates an analyser for signals at `sample_rate` Hz.
    pub fn new(sample_rate: f64, cfg: PraatPitchConfig) -> Result<Self, PitchError> {
        if !(sample_rate > 0.0) || !sample_rate.is_finite() {
            return Err(PitchError::InvalidConfig("sample rate must be positive"));
        }
        if !(cfg.pitch_floor > 0.0) || !(cfg.pitch_ceiling > cfg.pitch_floor) {
            return Err(PitchError::InvalidConfig("need 0 < pitch_floor < pitch_ceiling"));
        }
        if cfg.max_candidates < 2 {
            return Err(PitchError::InvalidConfig("max_candidates must be >= 2"));
        }
        if !(cfg.periods_per_window > 0.0) {
            return Err(PitchError::InvalidConfig("periods_per_window must be positive"));
        }
        let mut cfg = cfg;
        if !(cfg.time_step > 0.0) {
            cfg.time_step = cfg.periods_per_window / cfg.pitch_floor / 4.0;
        }
        let dx = 1.0 / sample_rate;
        let ceiling = cfg.pitch_ceiling.min(0.5 * sample_rate);
        let nsamp_period = (1.0 / dx / cfg.pitch_floor).floor() as usize;
        let half_period = nsamp_period / 2 + 1;
        let dt_window = cfg.periods_per_window / cfg.pitch_floor;
        let nsamp_window0 = (dt_window / dx).floor() as usize;
        let half_window = (nsamp_window0 / 2).saturating_sub(1);
        if half_window < 2 {
            return Err(PitchError::InvalidConfig("analysis window too short"));
        }
        let nsamp_window = half_window * 2;
        let maximum_lag = ((nsamp_window as f64 / cfg.periods_per_window).floor() as usize + 2).min(nsamp_window);
        let interpolation_depth = 0.5;
        let mut nfft = 1usize;
        while (nfft as f64) < nsamp_window as f64 * (1.0 + interpolation_depth) {
            nfft *= 2;
        }
        let brent_ixmax = (nsamp_window as f64 * interpolation_depth).floor() as usize;

        let mut planner = RealFftPlanner::<Ft>::new();
        let fwd = planner.plan_fft_forward(nfft);
        let inv = planner.plan_fft_inverse(nfft);
        let window: Vec<f64> = (1..=nsamp_window)
            .map(|i| 0.5 - 0.5 * (i as f64 * 2.0 * std::f64::consts::PI / (nsamp_window as f64 + 1.0)).cos())
            .collect();
        let mut me = Self {
            cfg,
            sample_rate,
            dx,
            ceiling,
            nsamp_window,
            half_window,
            nsamp_period,
            half_period,
            maximum_lag,
            brent_ixmax,
            nfft,
            window,
            inv_window_r: vec![0.0; nfft],
            frame: fwd.make_input_vec(),
            spec: fwd.make_output_vec(),
            ac: inv.make_output_vec(),
            scratch_f: fwd.make_scratch_vec(),
            scratch_i: inv.make_scratch_vec(),
            fwd,
            inv,
            r: vec![0.0; 2 * brent_ixmax + 1],
            imax: vec![0; cfg.max_candidates],
            local_strength: vec![0.0; cfg.max_candidates],
        };
        // Normalised autocorrelation of the window.
        for i in 0..nfft {
            me.frame[i] = if i < nsamp_window { me.window[i] as Ft } else { 0.0 };
        }
        me.autocorrelate();
        let r0 = me.ac[0] as f64;
        for i in 0..nfft {
            let window_r = if r0 != 0.0 { me.ac[i] as f64 / r0 } else { 0.0 };
            me.inv_window_r[i] = 1.0 / window_r;
        }
        Ok(me)
    }

    /// The configuration in use (with `time_step` resolved).
    pub fn config(&self) -> &PraatPitchConfig {
        &self.cfg
    }

    /// Samples needed left and right of the frame centre (the longest of window and
    /// local-mean span).
    pub fn half_span_samples(&self) -> usize {
        self.half_window.max(self.nsamp_period) + 1
    }

    /// Number of frames and the centre time of the first frame for `n_samples` samples
    /// (Praat's `Sampled_shortTermAnalysis`). Returns `(0, 0.0)` if the signal is shorter
    /// than one window.
    pub fn frame_layout(&self, n_samples: usize) -> (usize, f64) {
        let duration = n_samples as f64 * self.dx;
        let window_duration = self.cfg.periods_per_window / self.cfg.pitch_floor;
        if window_duration > duration {
            return (0, 0.0);
        }
        let n = ((duration - window_duration) / self.cfg.time_step).floor() as usize + 1;
        let mid = 0.5 * duration; // x1 - dx/2 + duration/2 with x1 = dx/2
        let t1 = mid - 0.5 * (n as f64 * self.cfg.time_step) + 0.5 * self.cfg.time_step;
        (n, t1)
    }

    /// Praat's global peak: the maximum absolute deviation from the signal's mean.
    pub fn global_peak(samples: &[f32]) -> f64 {
        if samples.is_empty() {
            return 0.0;
        }
        let mean = samples.iter().map(|&v| v as f64).sum::<f64>() / samples.len() as f64;
        samples.iter().map(|&v| (v as f64 - mean).abs()).fold(0.0, f64::max)
    }

    fn autocorrelate(&mut self) {
        // frame -> power spectrum -> inverse: autocorrelation (unnormalised).
        if self.fwd.process_with_scratch(&mut self.frame, &mut self.spec, &mut self.scratch_f).is_err() {
            self.ac.iter_mut().for_each(|v| *v = 0.0);
            return;
        }
        for c in self.spec.iter_mut() {
            *c = Complex::new(c.norm_sqr(), 0.0);
        }
        if self.inv.process_with_scratch(&mut self.spec, &mut self.ac, &mut self.scratch_i).is_err() {
            self.ac.iter_mut().for_each(|v| *v = 0.0);
        }
    }

    /// The 0-based index of the sample left of (or at) time `t`, the frame centre (Praat:
    /// `leftSample = floor((t - x1) / dx) + 1`, 1-based).
    fn left_sample(&self, t: f64) -> i64 {
        ((t - 0.5 * self.dx) / self.dx).floor() as i64
    }

    /// The samples `[start, end)` that [`analyze_frame`](Self::analyze_frame) reads for the
    /// frame centred at `t` (the window and the local-mean span; the window is the longer).
    /// A streaming caller analyses a frame once it has all of them.
    pub fn frame_span(&self, t: f64) -> (i64, i64) {
        let right = self.left_sample(t) + 1;
        let half = self.half_window.max(self.nsamp_period) as i64;
        // Window: right - half_window .. right + half_window; mean: right - np ..= left + np.
        (right - half, right + half)
    }

    /// Analyses the frame centred at time `t` (seconds, time 0 = start of `samples`, sample `i`
    /// at `(i + 0.5) / sample_rate` as in Praat) and writes its candidates into `out`
    /// (capacity reused). `global_peak` is [`global_peak`](Self::global_peak) of the whole signal
    /// (or a running estimate when streaming). Samples outside `samples` count as zero.
    pub fn analyze_frame(&mut self, samples: &[f32], t: f64, global_peak: f64, out: &mut PitchFrame) {
        self.analyze_frame_in(samples, 0, t, global_peak, out);
    }

    /// [`analyze_frame`](Self::analyze_frame) on a piece of a longer signal: `samples[0]` is
    /// sample `first` of the signal and `t` is the time in the whole signal. The frame's
    /// position is computed from `t` alone, never from where the piece starts, so a streaming
    /// caller that keeps a sliding buffer gets the same result as one holding the whole signal.
    pub fn analyze_frame_in(&mut self, samples: &[f32], first: u64, t: f64, global_peak: f64, out: &mut PitchFrame) {
        let len = samples.len() as isize;
        let get = |i: isize| -> f64 {
            if i >= 0 && i < len {
                samples[i as usize] as f64
            } else {
                0.0
            }
        };
        let left = (self.left_sample(t) - first as i64) as isize;
        let right = left + 1;
        let np = self.nsamp_period as isize;
        // Samples outside the signal are zeros: sum only the part inside, without a bounds
        // test per sample.
        let (m_lo, m_hi) = ((right - np).clamp(0, len), (left + np + 1).clamp(0, len));
        let mut mean = if m_lo < m_hi { sum_f32(&samples[m_lo as usize..m_hi as usize]) } else { 0.0 };
        mean /= 2.0 * np as f64;
        let start = right - self.half_window as isize;
        let nw = self.nsamp_window as isize;
        let (w_lo, w_hi) = (start.clamp(0, len), (start + nw).clamp(0, len));
        if w_lo < w_hi && w_hi - w_lo == nw {
            let src = &samples[w_lo as usize..w_hi as usize];
            for ((d, &x), &w) in self.frame[..self.nsamp_window].iter_mut().zip(src).zip(&self.window) {
                *d = ((x as f64 - mean) * w) as Ft;
            }
        } else {
            for j in 0..self.nsamp_window {
                self.frame[j] = ((get(start + j as isize) - mean) * self.window[j]) as Ft;
            }
        }
        for j in self.nsamp_window..self.nfft {
            self.frame[j] = 0.0;
        }
        // Local peak: half a longest period to both sides of the centre.
        let lo = (self.half_window + 1).saturating_sub(self.half_period).max(1) - 1;
        let hi = (self.half_window + self.half_period).min(self.nsamp_window);
        let local_peak = self.frame[lo..hi].iter().fold(0.0f64, |m, v| m.max((*v as f64).abs()));
        out.intensity = if global_peak <= 0.0 || local_peak > global_peak { 1.0 } else { local_peak / global_peak };
        out.candidates.clear();
        out.candidates.push(PitchCandidate { frequency: 0.0, strength: 0.0 });
        if local_peak == 0.0 || global_peak <= 0.0 {
            return;
        }

        self.autocorrelate();
        let b = self.brent_ixmax;
        let ac0 = self.ac[0] as f64;
        if !(ac0 > 0.0) {
            return;
        }
        self.r[b] = 1.0;
        // ac[i] / (ac0 · window_r[i]), the divisions by window_r done once, at setup.
        let inv_ac0 = 1.0 / ac0;
        for i in 1..=b {
            let v = self.ac[i] as f64 * inv_ac0 * self.inv_window_r[i];
            self.r[b + i] = v;
            self.r[b - i] = v;
        }
        let r = &self.r;
        let rl = |lag: usize| r[b + lag];
        let fs = self.sample_rate;
        let floor = self.cfg.pitch_floor;
        let oc = self.cfg.octave_cost;
        let maxc = self.cfg.max_candidates;
        let vt = self.cfg.voicing_threshold;
        self.imax[0] = 0;
        let upper = self.maximum_lag.min(b);
        let mut i = 2;
        while i < upper {
            let (rm, r0, rp) = (rl(i - 1), rl(i), rl(i + 1));
            if r0 > 0.5 * vt && r0 > rm && r0 >= rp {
                let dr = 0.5 * (rp - rm);
                let d2r = 2.0 * r0 - rm - rp;
                let freq = fs / (i as f64 + dr / d2r);
                // 1-based index into r[-b..=b] is lag + b + 1.
                let xs = fs / freq + b as f64 + 1.0;
                let mut strength = match sinc_sym(r, xs, 30, false) {
                    Some((v, _, _)) => v,
                    None => interpolate_sinc(r, xs, 30),
                };
                if strength > 1.0 {
                    strength = 1.0 / strength;
                }
                // Octave-cost-corrected strength, computed once per candidate.
                let local = strength - oc * (floor / freq).log2();
                let mut place = None;
                if out.candidates.len() < maxc {
                    out.candidates.push(PitchCandidate::default());
                    place = Some(out.candidates.len() - 1);
                } else {
                    let mut weakest = 2.0;
                    for (iw, &ls) in self.local_strength.iter().enumerate().take(out.candidates.len()).skip(1) {
                        if ls < weakest {
                            weakest = ls;
                            place = Some(iw);
                        }
                    }
                    if local <= weakest {
                        place = None;
                    }
                }
                if let Some(p) = place {
                    out.candidates[p] = PitchCandidate { frequency: freq, strength };
                    self.imax[p] = i;
                    self.local_strength[p] = local;
                }
            }
            i += 1;
        }
        // Second pass: maximise the sinc-interpolated autocorrelation (Brent).
        for (ic, c) in out.candidates.iter_mut().enumerate().skip(1) {
            let depth = if c.frequency > 0.3 / self.dx { SINC700 } else { SINC70 };
            let ixmid = self.imax[ic] + b + 1; // 1-based
            let (xmid, mut ymid) = improve_maximum(r, ixmid, depth);
            let lag = xmid - (b as f64 + 1.0);
            c.frequency = fs / lag;
            if ymid > 1.0 {
                ymid = 1.0 / ymid;
            }
            c.strength = ymid;
        }
    }

    /// Analyses a whole signal (Praat-identical frame layout, global peak and path finder).
    pub fn compute(&mut self, samples: &[f32]) -> PitchTrack {
        let (n, t1) = self.frame_layout(samples.len());
        let times: Vec<f64> = (0..n).map(|i| t1 + i as f64 * self.cfg.time_step).collect();
        let gp = Self::global_peak(samples);
        if n == 0 {
            return PitchTrack::default();
        }
        if gp == 0.0 {
            return PitchTrack { f0: vec![0.0; n], times };
        }
        let mut pf = PathFinder::new(&self.cfg, self.ceiling, n);
        let mut frame = PitchFrame { intensity: 0.0, candidates: Vec::with_capacity(self.cfg.max_candidates) };
        for &t in &times {
            self.analyze_frame(samples, t, gp, &mut frame);
            pf.push(&frame);
        }
        PitchTrack { times, f0: pf.finish() }
    }

    /// [`compute`](Self::compute) on a signal kept in a [`Spill`], bit for bit, in memory
    /// bounded whatever the signal's length (but for 4 bytes of F0 per frame): the frames are
    /// centred on the whole signal and the silence threshold is relative to its peak, so the
    /// analysis starts once the signal is complete; the samples are read back in a sliding
    /// window, and the Viterbi's back-pointers go to a spill of their own and come back in
    /// reverse for the backtrack.
    pub fn compute_spilled(&mut self, samples: &mut Spill<f32>) -> Result<SpilledTrack, SpillError> {
        const CHUNK: usize = 1 << 16;
        let len = samples.len();
        let (n, t1) = self.frame_layout(len as usize);
        let mut track = SpilledTrack { frames: n, t1, time_step: self.cfg.time_step, f0: Vec::new() };
        // `global_peak`, in the same order: f64's `Sum` is a fold from −0.0.
        let mut chunk = Vec::with_capacity(CHUNK);
        let mut sum = -0.0f64;
        let mut at = 0;
        while at < len {
            samples.read(at, CHUNK, &mut chunk)?;
            sum = chunk.iter().map(|&v| v as f64).fold(sum, |a, b| a + b);
            at += chunk.len() as u64;
        }
        let gp = if len == 0 {
            0.0
        } else {
            let mean = sum / len as f64;
            let mut peak = 0.0f64;
            let mut at = 0;
            while at < len {
                samples.read(at, CHUNK, &mut chunk)?;
                peak = chunk.iter().map(|&v| (v as f64 - mean).abs()).fold(peak, f64::max);
                at += chunk.len() as u64;
            }
            peak
        };
        if n == 0 {
            return Ok(SpilledTrack::default());
        }
        track.f0 = vec![0.0; n];
        if gp == 0.0 {
            return Ok(track);
        }
        let mut pf = PathFinder::spilled(&self.cfg, self.ceiling)?;
        let mut frame = PitchFrame { intensity: 0.0, candidates: Vec::with_capacity(self.cfg.max_candidates) };
        // Samples from absolute index `buf_start` on.
        let mut buf: Vec<f32> = Vec::with_capacity(2 * CHUNK);
        let mut buf_start = 0u64;
        for i in 0..n {
            let t = track.time(i);
            let (start, stop) = self.frame_span(t);
            let (start, stop) = ((start.max(0) as u64).min(len), (stop.max(0) as u64).min(len));
            // Frames start in increasing order; move the buffer only when half of it is
            // spent, so each sample is moved about once.
            let spent = (start - buf_start) as usize;
            if spent >= buf.len() {
                buf.clear();
                buf_start = start;
            } else if spent > 0 && spent * 2 >= buf.len() {
                buf.drain(..spent);
                buf_start = start;
            }
            while buf_start + (buf.len() as u64) < stop {
                samples.read(buf_start + buf.len() as u64, CHUNK, &mut chunk)?;
                buf.extend_from_slice(&chunk);
            }
            let piece = &buf[(start - buf_start) as usize..(stop - buf_start) as usize];
            self.analyze_frame_in(piece, start, t, gp, &mut frame);
            pf.push_spilled(&frame)?;
        }
        pf.backtrack_spilled(|i, f0| track.f0[i] = f0 as f32)?;
        Ok(track)
    }
}

/// The sum of `xs` in f64, in four interleaved partial sums (a single running sum waits on
/// each addition's latency).
fn sum_f32(xs: &[f32]) -> f64 {
    let mut partial = [0.0f64; 4];
    let mut quads = xs.chunks_exact(4);
    for q in &mut quads {
        for j in 0..4 {
            partial[j] += q[j] as f64;
        }
    }
    for (j, &x) in quads.remainder().iter().enumerate() {
        partial[j] += x as f64;
    }
    (partial[0] + partial[1]) + (partial[2] + partial[3])
}

/// Praat's `NUM_interpolate_sinc` on 1-based `y` (y(k) = `y[k-1]`) at real index `x`.
pub(crate) fn interpolate_sinc(y: &[f64], x: f64, max_depth: usize) -> f64 {
    let n = y.len() as isize;
    if n < 1 {
        return f64::NAN;
    }
    if x < 1.0 {
        return y[0];
    }
    if x > n as f64 {
        return y[(n - 1) as usize];
    }
    let midleft = x.floor() as isize;
    let midright = midleft + 1;
    if x == midleft as f64 {
        return y[(midleft - 1) as usize];
    }
    let mut depth = max_depth as isize;
    depth = depth.min(midright - 1).min(n - midleft);
    let at = |k: isize| y[(k - 1) as usize];
    if depth <= 0 {
        return at(x.round() as isize);
    }
    if depth == 1 {
        return at(midleft) + (x - midleft as f64) * (at(midright) - at(midleft));
    }
    let left = midright - depth;
    let right = midleft + depth;
    let pi = std::f64::consts::PI;
    let mut result = 0.0;
    add_windowed_sinc(&mut result, &at, pi * (x - midleft as f64), x - left as f64 + 1.0, midleft, -1, left);
    add_windowed_sinc(&mut result, &at, pi * (midright as f64 - x), right as f64 - x + 1.0, midright, 1, right);
    result
}

/// One side of Praat's windowed-sinc sum: from `ix` in steps of `step` up to `last`, the
/// samples weighted by sin(a)/a under a raised-cosine window of half-width `span` (the sines
/// and cosines advance by rotation, as Praat's `NUM_interpolate_sinc`).
fn add_windowed_sinc(
    result: &mut f64,
    at: &impl Fn(isize) -> f64,
    mut a: f64,
    span: f64,
    mut ix: isize,
    step: isize,
    last: isize,
) {
    let pi = std::f64::consts::PI;
    let mut halfsina = 0.5 * a.sin();
    let aa = a / span;
    let daa = pi / span;
    let (mut sinaa, mut cosaa) = aa.sin_cos();
    let (sindaa, cosdaa) = daa.sin_cos();
    while if step < 0 { ix >= last } else { ix <= last } {
        let d = halfsina / a * (1.0 + cosaa);
        *result += at(ix) * d;
        a += pi;
        let help = cosaa * cosdaa - sinaa * sindaa;
        sinaa = cosaa * sindaa + sinaa * cosdaa;
        cosaa = help;
        halfsina = -halfsina;
        ix += step;
    }
}

/// Praat's `NUMimproveMaximum` with sinc interpolation on the symmetric array `y`
/// (`y[j] == y[len-1-j]`, as the autocorrelation is): returns (1-based position, value).
///
/// Praat maximises the sinc interpolant by Brent's method on `[ixmid-1, ixmid+1]` (tolerance
/// ≈ 1.5e-8·x). Here Newton's method on the same interpolant (analytic first and second
/// derivatives, one pass each), started from the maximum of the quartic through five samples,
/// stops once a step is below 0.02 samples, which leaves it within ~1e-4 samples of the
/// maximum (a relative lag error below 1e-6, i.e. under 0.001 Hz at speech pitches): mostly
/// one pass per candidate. Brent is the fallback when Newton misbehaves.
fn improve_maximum(y: &[f64], ixmid: usize, depth: usize) -> (f64, f64) {
    let n = y.len();
    if ixmid <= 1 {
        return (1.0, y[0]);
    }
    if ixmid >= n {
        return (n as f64, y[n - 1]);
    }
    let lo = ixmid as f64 - 1.0;
    let hi = ixmid as f64 + 1.0;
    // Parabolic start.
    let (ym, y0, yp) = (y[ixmid - 2], y[ixmid - 1], y[ixmid]);
    let d2 = 2.0 * y0 - ym - yp;
    let mut off = if d2 > 0.0 { (0.5 * (yp - ym) / d2).clamp(-0.5, 0.5) } else { 0.0 };
    // Refined on the quartic through five samples where they exist (closer to the sinc
    // interpolant's maximum, so that Newton's first step is usually its last).
    if d2 > 0.0 && ixmid >= 3 && ixmid + 1 < n {
        let (ymm, ypp) = (y[ixmid - 3], y[ixmid + 1]);
        let a1 = (8.0 * (yp - ym) - (ypp - ymm)) / 12.0;
        let a2 = (16.0 * (yp + ym) - 30.0 * y0 - (ypp + ymm)) / 24.0;
        let a3 = ((ypp - ymm) - 2.0 * (yp - ym)) / 12.0;
        let a4 = ((ypp + ymm) - 4.0 * (yp + ym) + 6.0 * y0) / 24.0;
        for _ in 0..2 {
            let g = a1 + off * (2.0 * a2 + off * (3.0 * a3 + off * 4.0 * a4));
            let h = 2.0 * a2 + off * (6.0 * a3 + off * 12.0 * a4);
            if h < 0.0 {
                off = (off - g / h).clamp(-0.5, 0.5);
            }
        }
    }
    let mut x = ixmid as f64 + off;
    for _ in 0..10 {
        let Some((v, d1, dd)) = sinc_sym(y, x, depth, true) else { break };
        if !(dd < 0.0) {
            break;
        }
        let step = -d1 / dd;
        let xn = x + step;
        if !(xn > lo && xn < hi) {
            break;
        }
        if step.abs() < 2e-2 {
            // Quadratic convergence: after a step this small xn is within ~1e-4 samples of
            // the maximum; Taylor for the value.
            return (xn, v + 0.5 * d1 * step);
        }
        x = xn;
    }
    let value = |x: f64| sinc_sym(y, x, depth, false).map_or_else(|| interpolate_sinc(y, x, depth), |(v, _, _)| v);
    let (x, fx) = minimize_brent(|x| -value(x), lo, hi, 1e-10);
    (x, -fx)
}

/// One side of Praat's windowed-sinc kernel as a function of the distance `f` (0 < f < 1)
/// from the evaluation point to the nearest sample on that side, with `D = ys.len()` terms:
/// `Σ_k (-1)^k y_k (1 + cos(π(f+k)/(f+D))) / (2(f+k))` and its first two derivatives in `f`.
/// `ys[k]` is the k-th sample going outwards.
#[inline]
fn side_sums(ys: &[f64], f: f64, deriv: bool) -> (f64, f64, f64) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the processor has AVX2 and FMA (checked just above).
        return unsafe {
            if deriv {
                avx2::side_sums::<true>(ys, f)
            } else {
                avx2::side_sums::<false>(ys, f)
            }
        };
    }
    if deriv {
        side_sums_lanes::<true>(ys, f)
    } else {
        side_sums_lanes::<false>(ys, f)
    }
}

/// Where `L` interleaved lanes start: lane `j` takes the terms `k ≡ j (mod L)`, its window
/// angle turned by `Lδ` per step.
struct Lanes<const L: usize> {
    /// cos and sin of the window angle `φ_j = (f + j) δ`.
    cs: [f64; L],
    sn: [f64; L],
    /// cos and sin of `Lδ`.
    turn: (f64, f64),
    /// `f + j` and `D − j`.
    u: [f64; L],
    dk: [f64; L],
    /// `dφ_k/df = p1 (D − k)`, `d²φ_k/df² = p2 (D − k)`.
    p1: f64,
    p2: f64,
}

impl<const L: usize> Lanes<L> {
    #[inline(always)]
    fn start(d: usize, f: f64) -> Self {
        let pi = std::f64::consts::PI;
        let w = f + d as f64;
        let delta = pi / w;
        let (s0, c0) = small_sin_cos(f * delta);
        let (sd, cd) = small_sin_cos(delta);
        let mut cs = [c0; L];
        let mut sn = [s0; L];
        for j in 1..L {
            cs[j] = cs[j - 1] * cd - sn[j - 1] * sd;
            sn[j] = sn[j - 1] * cd + cs[j - 1] * sd;
        }
        let (mut rc, mut rs) = (1.0f64, 0.0f64);
        for _ in 0..L {
            (rc, rs) = (rc * cd - rs * sd, rs * cd + rc * sd);
        }
        Lanes {
            cs,
            sn,
            turn: (rc, rs),
            u: std::array::from_fn(|j| f + j as f64),
            dk: std::array::from_fn(|j| (d - j.min(d)) as f64),
            p1: pi / (w * w),
            p2: -2.0 * pi / (w * w * w),
        }
    }
}

/// `x.sin_cos()`, by Taylor series for the small angles of the window (|x| ≤ 0.1, as with
/// 30 or more terms per side: error below 1e-22 with terms up to x¹³); else by the library.
#[inline(always)]
fn small_sin_cos(x: f64) -> (f64, f64) {
    if x.abs() > 0.1 {
        return x.sin_cos();
    }
    // Horner in x² with the coefficients 1/k! (multiplications only: a division by a
    // constant stays a division).
    const S: [f64; 7] =
        [1.0, -1.0 / 6.0, 1.0 / 120.0, -1.0 / 5040.0, 1.0 / 362_880.0, -1.0 / 39_916_800.0, 1.0 / 6_227_020_800.0];
    const C: [f64; 7] = [1.0, -0.5, 1.0 / 24.0, -1.0 / 720.0, 1.0 / 40_320.0, -1.0 / 3_628_800.0, 1.0 / 479_001_600.0];
    let x2 = x * x;
    let horner = |c: &[f64; 7]| c.iter().rev().fold(0.0, |acc, &k| acc * x2 + k);
    (x * horner(&S), horner(&C))
}

/// The side sums in two interleaved lanes (baseline x86-64 and other targets).
#[inline(always)]
fn side_sums_lanes<const DERIV: bool>(ys: &[f64], f: f64) -> (f64, f64, f64) {
    let Lanes { mut cs, mut sn, turn: (rc, rs), mut u, mut dk, p1, p2 } = Lanes::<2>::start(ys.len(), f);
    let sign = [1.0f64, -1.0];
    let mut acc = [[0.0f64; 2]; 3];
    let mut term = |j: usize, y: f64, cs: &[f64; 2], sn: &[f64; 2], u: &[f64; 2], dk: &[f64; 2]| {
        let inv = 1.0 / u[j];
        let yk = sign[j] * y;
        let t0 = yk * (1.0 + cs[j]) * inv;
        acc[0][j] += t0;
        if DERIV {
            let ph1 = p1 * dk[j];
            let c1 = -sn[j] * ph1;
            let c2 = -cs[j] * ph1 * ph1 - sn[j] * (p2 * dk[j]);
            let e1 = (yk * c1 - t0) * inv;
            acc[1][j] += e1;
            acc[2][j] += (yk * c2 - 2.0 * e1) * inv;
        }
    };
    let mut chunks = ys.chunks_exact(2);
    for ch in &mut chunks {
        for (j, &y) in ch.iter().enumerate() {
            term(j, y, &cs, &sn, &u, &dk);
        }
        for j in 0..2 {
            let nc = cs[j] * rc - sn[j] * rs;
            sn[j] = sn[j] * rc + cs[j] * rs;
            cs[j] = nc;
            u[j] += 2.0;
            dk[j] -= 2.0;
        }
    }
    // The last term, if odd: lane 0 is at it already.
    if let Some(&y) = chunks.remainder().first() {
        term(0, y, &cs, &sn, &u, &dk);
    }
    let [a0, a1, a2] = acc.map(|a| 0.5 * (a[0] + a[1]));
    (a0, a1, a2)
}

/// The side sums in four lanes of one 256-bit register (AVX2 and FMA): about twice as fast
/// as the two lanes of baseline x86-64. Sums differ from those by rounding only.
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use std::arch::x86_64::*;

    use super::Lanes;

    #[target_feature(enable = "avx2,fma")]
    pub(super) fn side_sums<const DERIV: bool>(ys: &[f64], f: f64) -> (f64, f64, f64) {
        let lanes = Lanes::<4>::start(ys.len(), f);
        let v = |a: [f64; 4]| _mm256_setr_pd(a[0], a[1], a[2], a[3]);
        let (mut cs, mut sn, mut u, mut dk) = (v(lanes.cs), v(lanes.sn), v(lanes.u), v(lanes.dk));
        let (rc, rs) = (_mm256_set1_pd(lanes.turn.0), _mm256_set1_pd(lanes.turn.1));
        let (p1, p2) = (_mm256_set1_pd(lanes.p1), _mm256_set1_pd(lanes.p2));
        let (one, two, four) = (_mm256_set1_pd(1.0), _mm256_set1_pd(2.0), _mm256_set1_pd(4.0));
        let sign = _mm256_setr_pd(1.0, -1.0, 1.0, -1.0);
        let zero = _mm256_setzero_pd();
        let (mut acc0, mut acc1, mut acc2) = (zero, zero, zero);
        let mut terms = |y: __m256d, cs: __m256d, sn: __m256d, u: __m256d, dk: __m256d| {
            let inv = _mm256_div_pd(one, u);
            let yk = _mm256_mul_pd(sign, y);
            let t0 = _mm256_mul_pd(_mm256_mul_pd(yk, _mm256_add_pd(one, cs)), inv);
            acc0 = _mm256_add_pd(acc0, t0);
            if DERIV {
                let ph1 = _mm256_mul_pd(p1, dk);
                let ph2 = _mm256_mul_pd(p2, dk);
                // c1 = −sn·ph1 ; c2 = −cs·ph1² − sn·ph2
                let c1 = _mm256_sub_pd(zero, _mm256_mul_pd(sn, ph1));
                let c2 = _mm256_sub_pd(
                    zero,
                    _mm256_add_pd(_mm256_mul_pd(_mm256_mul_pd(cs, ph1), ph1), _mm256_mul_pd(sn, ph2)),
                );
                let e1 = _mm256_mul_pd(_mm256_sub_pd(_mm256_mul_pd(yk, c1), t0), inv);
                acc1 = _mm256_add_pd(acc1, e1);
                let e2 = _mm256_mul_pd(_mm256_sub_pd(_mm256_mul_pd(yk, c2), _mm256_mul_pd(two, e1)), inv);
                acc2 = _mm256_add_pd(acc2, e2);
            }
        };
        let mut chunks = ys.chunks_exact(4);
        for ch in &mut chunks {
            terms(_mm256_setr_pd(ch[0], ch[1], ch[2], ch[3]), cs, sn, u, dk);
            let nc = _mm256_sub_pd(_mm256_mul_pd(cs, rc), _mm256_mul_pd(sn, rs));
            sn = _mm256_add_pd(_mm256_mul_pd(sn, rc), _mm256_mul_pd(cs, rs));
            cs = nc;
            u = _mm256_add_pd(u, four);
            dk = _mm256_sub_pd(dk, four);
        }
        // The last few terms: lane j is at term `done + j` already; lanes past the end get
        // y = 0, which adds nothing.
        let rest = chunks.remainder();
        if !rest.is_empty() {
            let y = |j: usize| rest.get(j).copied().unwrap_or(0.0);
            terms(_mm256_setr_pd(y(0), y(1), y(2), y(3)), cs, sn, u, dk);
        }
        let sum = |a: __m256d| {
            let pair = _mm_add_pd(_mm256_castpd256_pd128(a), _mm256_extractf128_pd::<1>(a));
            0.5 * (_mm_cvtsd_f64(pair) + _mm_cvtsd_f64(_mm_unpackhi_pd(pair, pair)))
        };
        (sum(acc0), sum(acc1), sum(acc2))
    }
}

/// Praat's sinc interpolant (`NUM_interpolate_sinc`) at 1-based `x` on a symmetric array
/// (`y[j] == y[len-1-j]`), with its first and second derivatives when `deriv`.
/// `None` at the borders, at integer `x` or where Praat would not use sinc interpolation.
fn sinc_sym(y: &[f64], x: f64, max_depth: usize, deriv: bool) -> Option<(f64, f64, f64)> {
    let n = y.len() as isize;
    if !(x > 1.0 && x < n as f64) {
        return None;
    }
    let midleft = x.floor() as isize;
    let f = x - midleft as f64;
    if !(1e-9..=1.0 - 1e-9).contains(&f) {
        return None;
    }
    let midright = midleft + 1;
    let depth = (max_depth as isize).min(midright - 1).min(n - midleft);
    if depth < 2 {
        return None;
    }
    let du = depth as usize;
    // Left samples outwards y[midleft-1-k] (0-based) = y[n-midleft+k] by symmetry.
    let l0 = (n - midleft) as usize;
    let r0 = (midright - 1) as usize;
    let left = y.get(l0..l0 + du)?;
    let right = y.get(r0..r0 + du)?;
    let g = 1.0 - f;
    let (a0, a1, a2) = side_sums(left, f, deriv);
    let (b0, b1, b2) = side_sums(right, g, deriv);
    let pi = std::f64::consts::PI;
    let (sp, cp) = (pi * f).sin_cos();
    let s = sp / pi;
    let sum0 = a0 + b0;
    if !deriv {
        return Some((s * sum0, 0.0, 0.0));
    }
    let sum1 = a1 - b1;
    let sum2 = a2 + b2;
    Some((s * sum0, cp * sum0 + s * sum1, -pi * sp * sum0 + 2.0 * cp * sum1 + s * sum2))
}

/// Praat's `NUMminimize_brent` (Brent's method, golden section + parabolic steps).
fn minimize_brent<F: Fn(f64) -> f64>(f: F, mut a: f64, mut b: f64, tol: f64) -> (f64, f64) {
    let golden = 1.0 - 0.618_033_988_749_894_8;
    let sqrt_epsilon = f64::EPSILON.sqrt();
    let mut v = a + golden * (b - a);
    let mut fv = f(v);
    let mut x = v;
    let mut w = v;
    let mut fx = fv;
    let mut fw = fv;
    for _ in 0..60 {
        let middle = 0.5 * (a + b);
        let tol_act = sqrt_epsilon * x.abs() + tol / 3.0;
        if (x - middle).abs() + 0.5 * (b - a) <= 2.0 * tol_act {
            return (x, fx);
        }
        let mut new_step = golden * if x < middle { b - x } else { a - x };
        if (x - w).abs() >= tol_act {
            let t = (x - w) * (fx - fv);
            let mut q = (x - v) * (fx - fw);
            let mut p = (x - v) * q - (x - w) * t;
            q = 2.0 * (q - t);
            if q > 0.0 {
                p = -p;
            } else {
                q = -q;
            }
            if p.abs() < (new_step * q).abs() && p > q * (a - x + 2.0 * tol_act) && p < q * (b - x - 2.0 * tol_act) {
                new_step = p / q;
            }
        }
        if new_step.abs() < tol_act {
            new_step = if new_step > 0.0 { tol_act } else { -tol_act };
        }
        let t = x + new_step;
        let ft = f(t);
        if ft <= fx {
            if t < x {
                b = x;
            } else {
                a = x;
            }
            v = w;
            w = x;
            x = t;
            fv = fw;
            fw = fx;
            fx = ft;
        } else {
            if t < x {
                a = t;
            } else {
                b = t;
            }
            if ft <= fw || w == x {
                v = w;
                w = t;
                fv = fw;
                fw = ft;
            } else if ft <= fv || v == x || v == w {
                v = t;
                fv = ft;
            }
        }
    }
    (x, fx)
}

/// Praat's global peak ([`PraatPitch::global_peak`]: the largest absolute deviation from the
/// mean) of a growing prefix of a signal, for streaming. Fed sample by sample in order, so the
/// value for a prefix does not depend on how the signal was cut into blocks.
#[derive(Debug, Clone, Default)]
pub struct RunningPeak {
    count: u64,
    sum: f64,
    max: f64,
    min: f64,
}

impl RunningPeak {
    pub fn new() -> Self {
        Self::default()
    }

    /// Samples of the prefix so far.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// Extends the prefix by `samples`.
    pub fn extend(&mut self, samples: &[f32]) {
        for &v in samples {
            let v = v as f64;
            if self.count == 0 {
                self.max = v;
                self.min = v;
            } else {
                self.max = self.max.max(v);
                self.min = self.min.min(v);
            }
            self.sum += v;
            self.count += 1;
        }
    }

    /// The peak of the prefix: max |x − mean| is reached at the largest or the smallest sample.
    pub fn peak(&self) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let mean = self.sum / self.count as f64;
        (self.max - mean).max(mean - self.min)
    }
}

/// Praat's `Pitch_pathFinder` (Viterbi through the candidates), fed one frame at a time.
///
/// Two ways to keep the frames: [`new`](Self::new) keeps all of them and decides the whole
/// path at [`finish`](Self::finish), as Praat does; [`with_lag`](Self::with_lag) keeps a ring
/// of the last `lag + 1` frames (memory bounded whatever the input's length) and decides each
/// frame, once `lag` more have followed it, by backtracking from the best state of the newest
/// frame ([`decide_lagged`](Self::decide_lagged)): a fixed-lag Viterbi. Both run the same
/// forward pass.
#[derive(Debug)]
pub struct PathFinder {
    silence_threshold: f64,
    voicing_threshold: f64,
    octave_cost: f64,
    octave_jump_cost: f64,
    vu_cost: f64,
    ceiling: f64,
    stride: usize,
    /// `Some(n)`: the frames are kept in a ring of `n` slots.
    ring: Option<usize>,
    /// [`spilled`](Self::spilled): every frame's frequencies and back-pointers, `stride` each.
    spill: Option<Box<(Spill<f64>, Spill<u32>)>>,
    pushed: usize,
    /// Per slot: the number of candidates, then `stride` frequencies and back-pointers.
    counts: Vec<usize>,
    freqs: Vec<f64>,
    psi: Vec<u32>,
    prev_delta: Vec<f64>,
    cur_delta: Vec<f64>,
}

impl PathFinder {
    /// A path finder for pitch `cfg` with effective `ceiling` (Hz); `capacity` frames expected.
    pub fn new(cfg: &PraatPitchConfig, ceiling: f64, capacity: usize) -> Self {
        let stride = cfg.max_candidates.max(1);
        let mut me = Self::empty(cfg, ceiling, None);
        me.counts.reserve(capacity);
        me.freqs.reserve(capacity * stride);
        me.psi.reserve(capacity * stride);
        me
    }

    /// A fixed-lag path finder: frame `i` is decided once frame `i + lag` has been pushed.
    /// Holds `lag + 1` frames, allocated here once.
    pub fn with_lag(cfg: &PraatPitchConfig, ceiling: f64, lag: usize) -> Self {
        let slots = lag + 1;
        let mut me = Self::empty(cfg, ceiling, Some(slots));
        me.counts = vec![0; slots];
        me.freqs = vec![0.0; slots * me.stride];
        me.psi = vec![0; slots * me.stride];
        me
    }

    /// A path finder for a whole signal, as [`new`](Self::new), that keeps only the last two
    /// frames in memory and the rest in temporary files: feed it with
    /// [`push_spilled`](Self::push_spilled), end it with [`backtrack_spilled`](Self::backtrack_spilled).
    pub fn spilled(cfg: &PraatPitchConfig, ceiling: f64) -> Result<Self, SpillError> {
        let mut me = Self::with_lag(cfg, ceiling, 1);
        me.spill = Some(Box::new((
            Spill::new("praat_pitch's candidate frequencies")?,
            Spill::new("praat_pitch's path back-pointers")?,
        )));
        Ok(me)
    }

    fn empty(cfg: &PraatPitchConfig, ceiling: f64, ring: Option<usize>) -> Self {
        let tsc = 0.01 / cfg.time_step;
        let stride = cfg.max_candidates.max(1);
        Self {
            silence_threshold: cfg.silence_threshold,
            voicing_threshold: cfg.voicing_threshold,
            octave_cost: cfg.octave_cost,
            octave_jump_cost: cfg.octave_jump_cost * tsc,
            vu_cost: cfg.voiced_unvoiced_cost * tsc,
            ceiling,
            stride,
            ring,
            spill: None,
            pushed: 0,
            counts: Vec::new(),
            freqs: Vec::new(),
            psi: Vec::new(),
            prev_delta: vec![0.0; stride],
            cur_delta: vec![0.0; stride],
        }
    }

    #[inline]
    fn voiced(ceiling: f64, f: f64) -> bool {
        f > 0.0 && f < ceiling
    }

    /// Where frame `i` is stored.
    #[inline]
    fn slot(&self, i: usize) -> usize {
        match self.ring {
            Some(n) => i % n,
            None => i,
        }
    }

    /// The decision lag of a fixed-lag path finder (`None` when it keeps every frame).
    pub fn lag(&self) -> Option<usize> {
        self.ring.map(|n| n - 1)
    }

    /// Number of frames pushed so far.
    pub fn len(&self) -> usize {
        self.pushed
    }

    /// Whether no frame was pushed.
    pub fn is_empty(&self) -> bool {
        self.pushed == 0
    }

    /// Adds the next frame (candidates beyond `max_candidates` are ignored).
    pub fn push(&mut self, frame: &PitchFrame) {
        let ceiling = self.ceiling;
        let unvoiced = if self.silence_threshold <= 0.0 {
            0.0
        } else {
            2.0 - frame.intensity / (self.silence_threshold / (1.0 + self.voicing_threshold))
        };
        let unvoiced = self.voicing_threshold + unvoiced.max(0.0);
        let nc = frame.candidates.len().min(self.stride);
        let i = self.pushed;
        let s = self.slot(i);
        if self.ring.is_none() {
            self.counts.push(0);
            self.freqs.resize((s + 1) * self.stride, 0.0);
            self.psi.resize((s + 1) * self.stride, 0);
        }
        let base = s * self.stride;
        for (ic, c) in frame.candidates[..nc].iter().enumerate() {
            self.freqs[base + ic] = c.frequency;
            self.cur_delta[ic] = if Self::voiced(ceiling, c.frequency) {
                c.strength - self.octave_cost * (ceiling / c.frequency).log2()
            } else {
                unvoiced
            };
        }
        if i > 0 {
            let ps = self.slot(i - 1);
            let np = self.counts[ps];
            let pbase = ps * self.stride;
            for ic in 0..nc {
                let f2 = self.freqs[base + ic];
                let cur_v = Self::voiced(ceiling, f2);
                let mut maximum = -1e30;
                let mut place = 0usize;
                for ip in 0..np {
                    let f1 = self.freqs[pbase + ip];
                    let prev_v = Self::voiced(ceiling, f1);
                    let cost = match (prev_v, cur_v) {
                        (false, false) => 0.0,
                        (true, true) => self.octave_jump_cost * (f1 / f2).log2().abs(),
                        _ => self.vu_cost,
                    };
                    let value = self.prev_delta[ip] - cost + self.cur_delta[ic];
                    if value > maximum {
                        maximum = value;
                        place = ip;
                    }
                }
                self.cur_delta[ic] = maximum;
                self.psi[base + ic] = place as u32;
            }
        }
        std::mem::swap(&mut self.prev_delta, &mut self.cur_delta);
        self.counts[s] = nc;
        self.pushed += 1;
    }

    /// [`push`](Self::push) for a [`spilled`](Self::spilled) path finder: the frame's
    /// frequencies and back-pointers also go to the spill.
    pub fn push_spilled(&mut self, frame: &PitchFrame) -> Result<(), SpillError> {
        self.push(frame);
        let base = self.slot(self.pushed - 1) * self.stride;
        if let Some(spill) = &mut self.spill {
            spill.0.extend(&self.freqs[base..base + self.stride])?;
            spill.1.extend(&self.psi[base..base + self.stride])?;
        }
        Ok(())
    }

    /// [`finish`](Self::finish) for a [`spilled`](Self::spilled) path finder: the same
    /// backtrack, from the best state of the newest frame down to frame 0, calling
    /// `visit(frame, f0)` newest first, with the frames read back from the spill in chunks.
    pub fn backtrack_spilled(&mut self, mut visit: impl FnMut(usize, f64)) -> Result<(), SpillError> {
        const FRAMES: usize = 4096;
        if self.pushed == 0 {
            return Ok(());
        }
        let mut place = self.best_last();
        let Some(spill) = self.spill.as_mut() else { return Ok(()) };
        let stride = self.stride;
        let (mut freqs, mut psi) = (Vec::new(), Vec::new());
        // Frames from `lo` on (up to the previous `lo`) are in `freqs` and `psi`.
        let mut lo = self.pushed;
        for i in (0..self.pushed).rev() {
            if i < lo {
                let hi = lo;
                lo = hi.saturating_sub(FRAMES);
                spill.0.read((lo * stride) as u64, (hi - lo) * stride, &mut freqs)?;
                spill.1.read((lo * stride) as u64, (hi - lo) * stride, &mut psi)?;
            }
            let base = (i - lo) * stride;
            let p = place.min(stride - 1);
            let f = freqs[base + p];
            visit(i, if Self::voiced(self.ceiling, f) { f } else { 0.0 });
            place = psi[base + p] as usize;
        }
        Ok(())
    }

    /// The best state of the newest frame (Praat: the first of equal maxima).
    fn best_last(&self) -> usize {
        let Some(last) = self.pushed.checked_sub(1) else { return 0 };
        let mut place = 0usize;
        let mut maximum = f64::NEG_INFINITY;
        for (i, &d) in self.prev_delta[..self.counts[self.slot(last)]].iter().enumerate() {
            if d > maximum {
                maximum = d;
                place = i;
            }
        }
        place
    }

    /// Backtracks from the best state of the newest frame down to frame `from`, calling
    /// `visit(frame, f0)` newest first (f0 = 0 when unvoiced or above the ceiling). A ring
    /// holds only its last frames: `from` is raised to the oldest one still held.
    fn backtrack(&self, from: usize, mut visit: impl FnMut(usize, f64)) {
        if self.pushed == 0 {
            return;
        }
        let oldest = self.ring.map_or(0, |n| self.pushed.saturating_sub(n));
        let mut place = self.best_last();
        for i in (from.max(oldest)..self.pushed).rev() {
            let base = self.slot(i) * self.stride;
            let p = place.min(self.stride - 1);
            let f = self.freqs[base + p];
            visit(i, if Self::voiced(self.ceiling, f) { f } else { 0.0 });
            place = self.psi[base + p] as usize;
        }
    }

    /// Fixed-lag decision: once frame `i + lag` is the newest, frame `i`'s F0 on the best path
    /// ending there, as `(i, f0)`. `None` before `lag + 1` frames, or without a lag.
    pub fn decide_lagged(&self) -> Option<(usize, f64)> {
        let lag = self.lag()?;
        let i = self.pushed.checked_sub(lag + 1)?;
        let mut decided = 0.0;
        self.backtrack(i, |frame, f0| {
            if frame == i {
                decided = f0;
            }
        });
        Some((i, decided))
    }

    /// The end of the input for a fixed-lag path finder: F0 of the frames from `from` on (at
    /// most the `lag + 1` still held), by backtracking from the newest frame, written into `out`
    /// (`out[k]` is frame `from + k`; `out` is cleared first).
    pub fn decide_rest(&self, from: usize, out: &mut Vec<f64>) {
        out.clear();
        let oldest = self.ring.map_or(0, |n| self.pushed.saturating_sub(n));
        let from = from.max(oldest);
        out.resize(self.pushed.saturating_sub(from), 0.0);
        self.backtrack(from, |i, f0| out[i - from] = f0);
    }

    /// Backtracks the best path; returns F0 per frame (0 = unvoiced or above the ceiling).
    /// With a lag, only the frames still held are returned (see [`decide_rest`](Self::decide_rest)).
    pub fn finish(&self) -> Vec<f64> {
        let mut out = Vec::new();
        self.decide_rest(0, &mut out);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pulse_train(f0: f64, fs: f64, secs: f64) -> Vec<f32> {
        let n = (fs * secs) as usize;
        let period = fs / f0;
        let mut x = vec![0.0f32; n];
        let mut t = 0.0;
        while (t as usize) < n {
            // band-limited-ish pulse: short decaying resonance
            let i0 = t as usize;
            for k in 0..40 {
                if i0 + k < n {
                    x[i0 + k] +=
                        ((-(k as f64) / 8.0).exp() * (2.0 * std::f64::consts::PI * 500.0 * k as f64 / fs).cos()) as f32;
                }
            }
            t += period;
        }
        x
    }

    #[test]
    fn pulse_train_pitch_within_1_percent() {
        for &f0 in &[90.0, 120.0, 220.0, 400.0] {
            let x = pulse_train(f0, 16000.0, 1.0);
            let mut p = PraatPitch::new(16000.0, PraatPitchConfig::default()).unwrap();
            let tr = p.compute(&x);
            assert!(!tr.f0.is_empty());
            let voiced: Vec<f64> = tr.f0.iter().copied().filter(|&f| f > 0.0).collect();
            assert!(voiced.len() as f64 > 0.9 * tr.f0.len() as f64, "f0 {f0}: {} of {}", voiced.len(), tr.f0.len());
            for f in voiced {
                assert!((f - f0).abs() < 0.01 * f0, "f0 {f0}: got {f}");
            }
        }
    }

    #[test]
    fn running_peak_is_the_global_peak_of_the_prefix() {
        let x: Vec<f32> = (0..5000).map(|i| ((i as f32) * 0.013).sin() * (1.0 + i as f32 / 1000.0) + 0.1).collect();
        let mut run = RunningPeak::new();
        assert_eq!(run.peak(), 0.0);
        let mut at = 0;
        for n in [1, 7, 100, 1999, 5000] {
            run.extend(&x[at..n]);
            at = n;
            let exact = PraatPitch::global_peak(&x[..n]);
            assert!((run.peak() - exact).abs() <= 1e-12 * exact.max(1.0), "{n}: {} vs {exact}", run.peak());
        }
    }

    /// Frames of a signal with voiced and unvoiced parts and a pitch jump, for the path finder.
    fn frames_of_test_signal(p: &mut PraatPitch) -> Vec<PitchFrame> {
        let mut x = pulse_train(110.0, 16000.0, 0.5);
        x.extend(std::iter::repeat_n(0.0, 3000));
        x.extend(pulse_train(230.0, 16000.0, 0.4));
        x.extend(pulse_train(115.0, 16000.0, 0.3));
        let gp = PraatPitch::global_peak(&x);
        let (n, t1) = p.frame_layout(x.len());
        (0..n)
            .map(|i| {
                let mut f = PitchFrame::default();
                p.analyze_frame(&x, t1 + i as f64 * 0.01, gp, &mut f);
                f
            })
            .collect()
    }

    #[test]
    fn fixed_lag_decisions_are_the_best_path_to_the_newest_frame() {
        let mut p = PraatPitch::new(16000.0, PraatPitchConfig::default()).unwrap();
        let frames = frames_of_test_signal(&mut p);
        let cfg = *p.config();
        for lag in [0usize, 1, 4, 10] {
            let mut ring = PathFinder::with_lag(&cfg, 600.0, lag);
            let mut full = PathFinder::new(&cfg, 600.0, frames.len());
            let mut decided = Vec::new();
            for (m, f) in frames.iter().enumerate() {
                ring.push(f);
                full.push(f);
                match ring.decide_lagged() {
                    Some((i, f0)) => {
                        assert_eq!(i + lag, m);
                        // The whole path's backtrack from frame m, at frame m − lag.
                        assert_eq!(f0.to_bits(), full.finish()[i].to_bits(), "lag {lag}, frame {i}");
                        decided.push(f0);
                    }
                    None => assert!(m < lag),
                }
            }
            let mut rest = Vec::new();
            ring.decide_rest(decided.len(), &mut rest);
            assert_eq!(rest.len(), lag.min(frames.len()));
            decided.extend(rest);
            // The last lag + 1 frames are decided as the whole path is.
            let whole = full.finish();
            let tail = frames.len() - lag - 1;
            assert_eq!(&decided[tail..], &whole[tail..], "lag {lag}");
            assert_eq!(decided.len(), whole.len());
        }
        // A lag longer than the input: the ring decides at the end exactly as Praat.
        let mut ring = PathFinder::with_lag(&cfg, 600.0, frames.len() + 3);
        let mut full = PathFinder::new(&cfg, 600.0, frames.len());
        for f in &frames {
            ring.push(f);
            full.push(f);
            assert!(ring.decide_lagged().is_none());
        }
        assert_eq!(ring.finish(), full.finish());
    }

    #[test]
    fn silence_and_noise_unvoiced() {
        let mut p = PraatPitch::new(16000.0, PraatPitchConfig::default()).unwrap();
        let tr = p.compute(&vec![0.0f32; 16000]);
        assert!(tr.f0.iter().all(|&f| f == 0.0));
        // xorshift white noise
        let mut s = 0x1234_5678_9abc_def0u64;
        let noise: Vec<f32> = (0..16000)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                ((s >> 11) as f64 / (1u64 << 53) as f64 - 0.5) as f32
            })
            .collect();
        let tr = p.compute(&noise);
        let v = tr.f0.iter().filter(|&&f| f > 0.0).count();
        assert!(v as f64 <= 0.02 * tr.f0.len() as f64, "{v} voiced noise frames");
    }

    #[test]
    fn layout_matches_praat() {
        let p = PraatPitch::new(16000.0, PraatPitchConfig::default()).unwrap();
        let (n, t1) = p.frame_layout(64000);
        assert_eq!(n, 397);
        assert!((t1 - 0.02).abs() < 1e-9);
    }

    #[test]
    fn sinc_derivatives_match_reference() {
        let y: Vec<f64> =
            (0..301).map(|i| ((i as f64 - 150.0) * 0.05).cos() * (1.0 + 0.001 * (i as f64 - 150.0).abs())).collect();
        for &x in &[100.3, 150.77, 200.01, 42.5, 270.2] {
            assert!((sinc_sym(&y, x, 30, false).unwrap().0 - interpolate_sinc(&y, x, 30)).abs() < 1e-12);
            let (v, d1, d2) = sinc_sym(&y, x, 70, true).unwrap();
            assert!((v - interpolate_sinc(&y, x, 70)).abs() < 1e-12);
            let h = 1e-4;
            let fp = interpolate_sinc(&y, x + h, 70);
            let fm = interpolate_sinc(&y, x - h, 70);
            assert!((d1 - (fp - fm) / (2.0 * h)).abs() < 1e-6, "x {x} d1 {d1} fd {}", (fp - fm) / (2.0 * h));
            assert!(
                (d2 - (fp - 2.0 * v + fm) / (h * h)).abs() < 1e-3,
                "x {x} d2 {d2} fd {}",
                (fp - 2.0 * v + fm) / (h * h)
            );
        }
        // maximum of a cosine bump: Newton stops within ~1e-4 samples of Brent's maximum
        let (xm, vm) = improve_maximum(&y, 277, 70);
        let (xb, fb) = minimize_brent(|x| -interpolate_sinc(&y, x, 70), 276.0, 278.0, 1e-10);
        assert!((xm - xb).abs() < 5e-4, "{xm} {xb}");
        assert!((vm + fb).abs() < 1e-7, "{vm} {}", -fb);
    }

    #[test]
    fn small_angle_sin_cos_is_exact_to_rounding() {
        for i in -200..=200 {
            let x = i as f64 * 0.1 / 200.0 + 1e-7;
            let ((s, c), (ls, lc)) = (small_sin_cos(x), x.sin_cos());
            assert!((s - ls).abs() <= 2e-17 && (c - lc).abs() <= 2.3e-16, "{x}: {s} {ls} {c} {lc}");
        }
        assert_eq!(small_sin_cos(0.7), 0.7f64.sin_cos());
    }

    #[test]
    fn both_side_sum_paths_agree() {
        // The portable two-lane sums against the four-lane AVX2 ones (when this processor has
        // them), at every depth from 1 to 70 (odd and even remainders).
        let ys: Vec<f64> = (0..70).map(|i| ((i as f64) * 0.37).sin() + 0.2).collect();
        for depth in 1..=70 {
            for &f in &[0.01, 0.25, 0.5, 0.93] {
                let portable = side_sums_lanes::<true>(&ys[..depth], f);
                // Σ_k (−1)^k y_k (1 + cos(π(f+k)/(f+D))) / (2(f+k)), derivatives by differences.
                let value = |f: f64| -> f64 {
                    let w = f + depth as f64;
                    let pi = std::f64::consts::PI;
                    let term = |k: usize| if k.is_multiple_of(2) { 1.0 } else { -1.0 } * ys[k] * (1.0 + (pi * (f + k as f64) / w).cos()) / (2.0 * (f + k as f64));
                    (0..depth).map(term).sum()
                };
                let h = 1e-5;
                let reference = (
                    value(f),
                    (value(f + h) - value(f - h)) / (2.0 * h),
                    (value(f + h) - 2.0 * value(f) + value(f - h)) / (h * h),
                );
                assert!((portable.0 - reference.0).abs() < 1e-12, "depth {depth} f {f}");
                assert!((portable.1 - reference.1).abs() < 1e-5 * (1.0 + reference.1.abs()), "depth {depth} f {f}");
                assert!((portable.2 - reference.2).abs() < 1e-2 * (1.0 + reference.2.abs()), "depth {depth} f {f}");
                assert_eq!(side_sums_lanes::<false>(&ys[..depth], f).0, portable.0);
                #[cfg(target_arch = "x86_64")]
                if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
                    // SAFETY: checked just above.
                    let fast = unsafe { avx2::side_sums::<true>(&ys[..depth], f) };
                    for (x, y) in [(fast.0, portable.0), (fast.1, portable.1), (fast.2, portable.2)] {
                        assert!((x - y).abs() <= 1e-12 * (1.0 + y.abs()), "depth {depth} f {f}: {x} vs {y}");
                    }
                }
            }
        }
    }

    #[test]
    fn sinc_interpolation_exact_on_integers() {
        let y: Vec<f64> = (0..20).map(|i| (i as f64 * 0.3).sin()).collect();
        assert_eq!(interpolate_sinc(&y, 5.0, 70), y[4]);
        let v = interpolate_sinc(&y, 10.5, 70);
        assert!((v - (9.5f64 * 0.3).sin()).abs() < 0.05);
    }

    /// `compute_spilled` against `compute`: the same F0 bits on the same grid.
    fn assert_spilled_is_compute(x: &[f32], what: &str) {
        for rate in [16000.0, 44100.0] {
            let mut p = PraatPitch::new(rate, PraatPitchConfig::default()).unwrap();
            let reference = p.compute(x);
            let mut spill = Spill::new("test samples").unwrap();
            spill.extend(x).unwrap();
            let spilled = p.compute_spilled(&mut spill).unwrap();
            assert_eq!(spilled.frames, reference.times.len(), "{what}");
            for (i, &t) in reference.times.iter().enumerate() {
                assert_eq!(spilled.time(i).to_bits(), t.to_bits(), "{what}: frame {i}");
            }
            let bits = |f: &[f32]| f.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            let want = reference.f0.iter().map(|&f| f as f32).collect::<Vec<_>>();
            assert_eq!(bits(&spilled.f0), bits(&want), "{what} at {rate} Hz");
        }
    }

    #[test]
    fn the_spilled_analysis_is_compute_bit_for_bit() {
        // Speech-like pulses, quiet, then a loud burst near the end: the global peak (and every
        // frame's unvoiced strength) changes only with the last samples.
        let mut x: Vec<f32> = pulse_train(110.0, 16000.0, 2.0).iter().map(|v| 0.05 * v).collect();
        x.extend(std::iter::repeat_n(0.0, 4000));
        x.extend(pulse_train(180.0, 16000.0, 1.5).iter().map(|v| 0.02 * v));
        x.extend(pulse_train(240.0, 16000.0, 0.2).iter().map(|v| 0.9 * v));
        x.extend(std::iter::repeat_n(1e-4, 800));
        // Longer than the sample chunks and the back-pointer chunks (4096 frames = 41 s).
        let mut long = Vec::new();
        while long.len() < 16000 * 50 {
            long.extend_from_slice(&x);
        }
        long.extend(pulse_train(300.0, 16000.0, 0.1).iter().map(|v| 1.5 * v));
        assert_spilled_is_compute(&x, "a burst at the end");
        assert_spilled_is_compute(&long, "50 s with a burst at the end");
        assert_spilled_is_compute(&vec![0.0; 16000], "silence");
        assert_spilled_is_compute(&vec![-0.0; 16000], "negative zeros");
        assert_spilled_is_compute(&vec![0.25; 16000], "a constant");
        assert_spilled_is_compute(&[0.5], "one sample");
        assert_spilled_is_compute(&x[..639], "shorter than a window");
        assert_spilled_is_compute(&x[..641], "about one window");
        let mut p = PraatPitch::new(16000.0, PraatPitchConfig::default()).unwrap();
        let mut empty = Spill::new("test samples").unwrap();
        assert_eq!(p.compute_spilled(&mut empty).unwrap(), SpilledTrack::default());
    }
}
