//! The voice half of openSMILE 2.6 eGeMAPSv02 low-level descriptors (mono input, 16 kHz by
//! default or any rate [`VoiceGeometry`] takes, 10 ms step, `frameTime` = frame start):
//!
//! `F0semitoneFrom27.5Hz_sma3nz, jitterLocal_sma3nz, shimmerLocaldB_sma3nz, HNRdBACF_sma3nz,
//! logRelF0-H1-H2_sma3nz, logRelF0-H1-A3_sma3nz, F1frequency_sma3nz, F1bandwidth_sma3nz,
//! F1amplitudeLogRelF0_sma3nz, F2…, F3…`
//!
//! Components: [`crate::dsp::shs_pitch`] (SHS candidates + Viterbi smoothing, energy gate
//! RMS > 0.001 on the Gaussian 60 ms frame), [`crate::dsp::formants`] (LPC formants),
//! [`crate::dsp::harmonics`] (HNR, H1-H2, H1-A3, formant amplitudes) and
//! [`JitterShimmer`] (openSMILE `cPitchJitter`, waveform period matching) in this module. `_sma3nz` = 3-frame moving average over the
//! non-zero values (0 stays 0), as openSMILE's `cContourSmoother` with `noZeroSma = 1`.
//! As in openSMILE's LLD output, formant frequencies/bandwidths are reported on every frame,
//! formant amplitudes are -201 on unvoiced frames, the other columns 0.

use crate::dsp::formants::{FormantLpc, FormantMode, Formants};
use crate::dsp::harmonics::Harmonics;
use crate::dsp::shs_pitch::{
    semitone_27_5, PitchCandidates, ShsPitch, Spectrum60, ViterbiSmoother, VoiceGeometry, BUFLEN, SHS_LANES,
};

/// Column names, in openSMILE order.
pub const VOICE_COLUMNS: [&str; 15] = [
    "F0semitoneFrom27.5Hz_sma3nz",
    "jitterLocal_sma3nz",
    "shimmerLocaldB_sma3nz",
    "HNRdBACF_sma3nz",
    "logRelF0-H1-H2_sma3nz",
    "logRelF0-H1-A3_sma3nz",
    "F1frequency_sma3nz",
    "F1bandwidth_sma3nz",
    "F1amplitudeLogRelF0_sma3nz",
    "F2frequency_sma3nz",
    "F2bandwidth_sma3nz",
    "F2amplitudeLogRelF0_sma3nz",
    "F3frequency_sma3nz",
    "F3bandwidth_sma3nz",
    "F3amplitudeLogRelF0_sma3nz",
];

const ENERGY_THRESHOLD: f32 = 0.001;
/// Frames held: the Viterbi smoother's 40 frames of lag plus a batch waiting for SHS.
const RING: usize = 48;
const _: () = assert!(RING > BUFLEN + SHS_LANES);

/// Raw (unsmoothed) voice LLDs of one frame, in [`VOICE_COLUMNS`] order.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct VoiceFrame {
    /// Frame index (frame start = index · 10 ms).
    pub index: usize,
    /// Final F0 in Hz (0 = unvoiced), before smoothing.
    pub f0_hz: f32,
    /// The 15 LLD values before `sma3nz` smoothing.
    pub values: [f32; 15],
}

struct Slot {
    mag: Vec<f32>,
    rms: f32,
    formants: Formants,
}

/// Streaming analyser: push samples (16 kHz unless built for another rate), receive raw
/// [`VoiceFrame`]s in order (lag up to ~0.4 s from the Viterbi smoother). Buffers are
/// allocated once.
pub struct VoiceAnalyzer {
    g: VoiceGeometry,
    spec: Spectrum60,
    shs: ShsPitch,
    vit: ViterbiSmoother,
    lpc: FormantLpc,
    harm: Harmonics,
    jit: JitterShimmer,
    pending: Vec<f32>,
    straddle: Vec<f32>,
    ring: Vec<Slot>,
    n_in: usize,
    /// Frames analysed whose pitch candidates are not computed yet (at most one batch).
    n_shs_pending: usize,
    n_out: usize,
    got_samples: bool,
}

impl Default for VoiceAnalyzer {
    fn default() -> Self {
        Self::new()
    }
}

impl VoiceAnalyzer {
    /// The analyser at 16 kHz.
    pub fn new() -> Self {
        Self::with_geometry(VoiceGeometry::default_16k())
    }

    /// The analyser at `sample_rate` Hz (as openSMILE analyses a file at its own rate), or
    /// `None` where [`VoiceGeometry::new`] has no geometry for the rate.
    pub fn with_rate(sample_rate: f64) -> Option<Self> {
        VoiceGeometry::new(sample_rate).map(Self::with_geometry)
    }

    pub fn with_geometry(g: VoiceGeometry) -> Self {
        VoiceAnalyzer {
            g,
            spec: Spectrum60::with_geometry(&g),
            shs: ShsPitch::with_geometry(&g),
            vit: ViterbiSmoother::new(),
            lpc: FormantLpc::with_geometry(&g, FormantMode::OpenSmile),
            harm: Harmonics::with_geometry(&g),
            jit: JitterShimmer::with_geometry(&g),
            pending: Vec::with_capacity(4 * g.frame60),
            straddle: Vec::with_capacity(g.frame60),
            ring: (0..RING)
                .map(|_| Slot { mag: vec![0.0; g.nbins60()], rms: 0.0, formants: Formants::default() })
                .collect(),
            n_in: 0,
            n_shs_pending: 0,
            n_out: 0,
            got_samples: false,
        }
    }

    /// The frame geometry (sample rate, step, frame sizes).
    pub fn geometry(&self) -> &VoiceGeometry {
        &self.g
    }

    /// Analyses the frame `src` (the held tail when `None`; a short frame is zero-padded).
    fn analyse_frame_from(&mut self, src: Option<&[f32]>, out: &mut Vec<VoiceFrame>) {
        let VoiceGeometry { frame60, step, frame20, .. } = self.g;
        let mut padded = std::mem::take(&mut self.straddle);
        let wave = match src {
            Some(src) if src.len() >= frame60 => &src[..frame60],
            _ => {
                let src = src.unwrap_or(&self.pending);
                let len = src.len().min(frame60);
                padded.clear();
                padded.extend_from_slice(&src[..len]);
                padded.resize(frame60, 0.0);
                &padded[..]
            }
        };
        // feed the jitter estimator's waveform buffer up to the end of this frame
        let fstart = self.n_in * step;
        let have = self.jit.n_wave;
        if have < fstart + frame60 {
            let from = have.saturating_sub(fstart).min(frame60);
            if have < fstart {
                // (cannot happen: frames are contiguous) fill the gap with zeros
                for _ in have..fstart {
                    self.jit.push_samples(&[0.0]);
                }
            }
            self.jit.push_samples(&wave[from..]);
        }
        self.spec.process(wave);
        let slot = &mut self.ring[self.n_in % RING];
        // The slot takes the spectrum's buffer (every bin is rewritten by the next frame).
        std::mem::swap(&mut slot.mag, &mut self.spec.mag);
        slot.rms = self.spec.rms;
        slot.formants = self.lpc.process(&wave[..frame20]);
        self.straddle = padded;
        self.n_in += 1;
        self.n_shs_pending += 1;
        if self.n_shs_pending == SHS_LANES {
            self.pitch_candidates();
            self.drain(out);
        }
    }

    /// SHS on the pending frames (one batch) and their candidates into the smoother.
    fn pitch_candidates(&mut self) {
        let k = self.n_shs_pending;
        let first = self.n_in - k;
        let ring = &self.ring;
        let mags: [&[f32]; SHS_LANES] = std::array::from_fn(|j| &ring[(first + j.min(k - 1)) % RING].mag[..]);
        let mut cands = [PitchCandidates::default(); SHS_LANES];
        self.shs.process_batch(&mags[..k], &mut cands[..k]);
        for c in &cands[..k] {
            self.vit.push(c);
        }
        self.n_shs_pending = 0;
    }

    fn drain(&mut self, out: &mut Vec<VoiceFrame>) {
        while let Some((f0, _vp)) = self.vit.pop() {
            let idx = self.n_out;
            self.n_out += 1;
            let slot = &self.ring[idx % RING];
            let f0 = if slot.rms > ENERGY_THRESHOLD { f0 } else { 0.0 };
            let h = self.harm.process(&slot.mag, f0, &slot.formants.freq);
            let (jitter, shimmer) = self.jit.process_frame(idx, f0);
            let fm = &slot.formants;
            out.push(VoiceFrame {
                index: idx,
                f0_hz: f0,
                values: [
                    semitone_27_5(f0),
                    jitter,
                    shimmer,
                    h.hnr_db,
                    h.h1_h2,
                    h.h1_a3,
                    fm.freq[0],
                    fm.bandwidth[0],
                    h.formant_amp[0],
                    fm.freq[1],
                    fm.bandwidth[1],
                    h.formant_amp[1],
                    fm.freq[2],
                    fm.bandwidth[2],
                    h.formant_amp[2],
                ],
            });
        }
    }

    /// Feeds samples (at the analyser's rate, full scale ±1). Decided frames are appended to
    /// `out`.
    pub fn push(&mut self, samples: &[f32], out: &mut Vec<VoiceFrame>) {
        let VoiceGeometry { frame60, step, .. } = self.g;
        if !samples.is_empty() {
            self.got_samples = true;
        }
        // Frames run over `pending` (the unconsumed tail of earlier blocks) followed by
        // `samples`: those inside `samples` are read in place, the few that straddle the two are
        // assembled in `straddle`, and only the new tail is kept (no per-frame buffer shifting).
        let held = self.pending.len();
        let total = held + samples.len();
        let mut start = 0usize;
        while start + frame60 <= total {
            if start >= held {
                let s = start - held;
                self.analyse_frame_from(Some(&samples[s..s + frame60]), out);
            } else {
                let mut frame = std::mem::take(&mut self.straddle);
                frame.clear();
                frame.extend_from_slice(&self.pending[start..]);
                frame.extend_from_slice(&samples[..frame60 - (held - start)]);
                self.analyse_frame_from(Some(&frame), out);
                self.straddle = frame;
            }
            start += step;
        }
        if start >= held {
            self.pending.clear();
            self.pending.extend_from_slice(&samples[start - held..]);
        } else {
            self.pending.drain(..start);
            self.pending.extend_from_slice(samples);
        }
    }

    /// Ends the input: analyses the final zero-padded frame (as openSMILE does) and flushes
    /// the Viterbi smoother. The analyser is reset afterwards.
    pub fn finish(&mut self, out: &mut Vec<VoiceFrame>) {
        if self.got_samples {
            self.analyse_frame_from(None, out);
        }
        if self.n_shs_pending > 0 {
            self.pitch_candidates();
        }
        self.vit.flush();
        self.drain(out);
        self.vit.reset();
        self.jit.reset();
        self.pending.clear();
        self.n_in = 0;
        self.n_shs_pending = 0;
        self.n_out = 0;
        self.got_samples = false;
    }
}

/// openSMILE `cContourSmoother` (smaWin = 3, noZeroSma = 1) applied in place to one column.
pub fn sma3nz(x: &[f32], y: &mut [f32]) {
    let n = x.len().min(y.len());
    for i in 0..n {
        if x[i] == 0.0 {
            y[i] = 0.0;
            continue;
        }
        let mut s = x[i];
        let mut c = 1.0f32;
        if i > 0 && x[i - 1] != 0.0 {
            s += x[i - 1];
            c += 1.0;
        }
        if i + 1 < n && x[i + 1] != 0.0 {
            s += x[i + 1];
            c += 1.0;
        }
        y[i] = s / c;
    }
}

/// Whole-signal voice LLDs (smoothed), one value per 10 ms frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct VoiceLld {
    /// Frame start times in seconds.
    pub frame_time: Vec<f64>,
    /// Unsmoothed final F0 in Hz (0 = unvoiced) — handy for pitch-peak detection.
    pub f0_hz: Vec<f32>,
    pub f0_semitone: Vec<f32>,
    pub jitter_local: Vec<f32>,
    pub shimmer_local_db: Vec<f32>,
    pub hnr_db_acf: Vec<f32>,
    pub log_rel_f0_h1_h2: Vec<f32>,
    pub log_rel_f0_h1_a3: Vec<f32>,
    pub f1_frequency: Vec<f32>,
    pub f1_bandwidth: Vec<f32>,
    pub f1_amplitude_log_rel_f0: Vec<f32>,
    pub f2_frequency: Vec<f32>,
    pub f2_bandwidth: Vec<f32>,
    pub f2_amplitude_log_rel_f0: Vec<f32>,
    pub f3_frequency: Vec<f32>,
    pub f3_bandwidth: Vec<f32>,
    pub f3_amplitude_log_rel_f0: Vec<f32>,
}

impl VoiceLld {
    /// Number of frames.
    pub fn len(&self) -> usize {
        self.frame_time.len()
    }

    pub fn is_empty(&self) -> bool {
        self.frame_time.is_empty()
    }

    /// The 15 smoothed columns with their openSMILE names, in openSMILE order.
    pub fn columns(&self) -> [(&'static str, &[f32]); 15] {
        let c = [
            &self.f0_semitone,
            &self.jitter_local,
            &self.shimmer_local_db,
            &self.hnr_db_acf,
            &self.log_rel_f0_h1_h2,
            &self.log_rel_f0_h1_a3,
            &self.f1_frequency,
            &self.f1_bandwidth,
            &self.f1_amplitude_log_rel_f0,
            &self.f2_frequency,
            &self.f2_bandwidth,
            &self.f2_amplitude_log_rel_f0,
            &self.f3_frequency,
            &self.f3_bandwidth,
            &self.f3_amplitude_log_rel_f0,
        ];
        let mut out: [(&'static str, &[f32]); 15] = [("", &[]); 15];
        for i in 0..15 {
            out[i] = (VOICE_COLUMNS[i], c[i].as_slice());
        }
        out
    }

    fn columns_mut(&mut self) -> [&mut Vec<f32>; 15] {
        [
            &mut self.f0_semitone,
            &mut self.jitter_local,
            &mut self.shimmer_local_db,
            &mut self.hnr_db_acf,
            &mut self.log_rel_f0_h1_h2,
            &mut self.log_rel_f0_h1_a3,
            &mut self.f1_frequency,
            &mut self.f1_bandwidth,
            &mut self.f1_amplitude_log_rel_f0,
            &mut self.f2_frequency,
            &mut self.f2_bandwidth,
            &mut self.f2_amplitude_log_rel_f0,
            &mut self.f3_frequency,
            &mut self.f3_bandwidth,
            &mut self.f3_amplitude_log_rel_f0,
        ]
    }
}

/// Computes the voice LLDs of a whole 16 kHz mono signal (samples in ±1 full scale).
/// Frame count follows openSMILE: `(N - 960) / 160 + 2` for `N >= 960`.
pub fn voice_lld(samples_16k: &[f32]) -> VoiceLld {
    voice_lld_with(VoiceAnalyzer::new(), samples_16k)
}

/// [`voice_lld`] of a signal at `sample_rate` Hz, analysed at that rate as openSMILE does;
/// `None` where [`VoiceGeometry::new`] has no geometry for the rate.
pub fn voice_lld_at(samples: &[f32], sample_rate: f64) -> Option<VoiceLld> {
    VoiceAnalyzer::with_rate(sample_rate).map(|an| voice_lld_with(an, samples))
}

fn voice_lld_with(mut an: VoiceAnalyzer, samples: &[f32]) -> VoiceLld {
    let g = an.g;
    let mut frames = Vec::with_capacity(samples.len() / g.step + 2);
    an.push(samples, &mut frames);
    an.finish(&mut frames);
    let n = frames.len();
    let mut out = VoiceLld {
        frame_time: (0..n).map(|i| (i * g.step) as f64 / g.fs).collect(),
        f0_hz: frames.iter().map(|f| f.f0_hz).collect(),
        ..Default::default()
    };
    let mut raw = vec![0.0f32; n];
    for (c, col) in out.columns_mut().into_iter().enumerate() {
        for (r, f) in raw.iter_mut().zip(frames.iter()) {
            *r = f.values[c];
        }
        col.resize(n, 0.0);
        sma3nz(&raw, col);
    }
    out
}

const JIT_MIN_CC: f64 = 0.5;
const JIT_SEARCH_REL: f64 = 0.1;
const JIT_MIN_PERIODS: i64 = 2;
/// Waveform kept for the period search at 16 kHz (2 s); other rates keep the same duration.
const WAVE_RING: usize = 1 << 15;

/// Period-level jitter (local) and shimmer (local, dB) following openSMILE's `cPitchJitter`
/// (eGeMAPSv02: searchRangeRel 0.1, minNumPeriods 2, minCC 0.5, peak-to-peak amplitudes):
/// for each 10 ms F0 frame it reads the waveform from where the previous frame's period
/// matching stopped, finds successive periods by maximising the mean-removed normalised
/// cross-correlation of neighbouring period-length segments (lags 0.9–1.1 T0), accepts a
/// period when the interpolated correlation exceeds 0.5, and reports
/// `mean|T_i − T_{i−1}| / mean T` and `20·log10(1 + mean|A_i − A_{i+1}| / mean A)`.
/// State (last period, read position) is carried across voiced frames and reset on
/// unvoiced frames. Samples are kept in an internal ring buffer (≥ 2 s).
pub struct JitterShimmer {
    g: VoiceGeometry,
    wave: Vec<f32>,
    n_wave: usize,
    last_idx: i64,
    last_mis: i64,
    last_t0: f64,
    last_jitter: f64,
    last_shimmer: f64,
    cc: Vec<f64>,
    mat: Vec<f32>,
    /// `mat` widened once per frame for the correlation sums.
    matd: Vec<f64>,
}

impl Default for JitterShimmer {
    fn default() -> Self {
        Self::new()
    }
}

/// Lanes of [`cross_corr_lags`]: lags evaluated side by side.
const CC_LANES: usize = 4;

/// Mean-removed normalised cross-correlation of `x[a..a+l]` with `x[a+l..a+2l]` for the
/// `CC_LANES` consecutive lags `l = l0..l0+CC_LANES`, written to `out`.
///
/// Bit-identical to evaluating each lag on its own with serial sums (each lane adds its terms in
/// the same order): a zero jitter marks a missing value in the `_sma3nz` smoothing, so even
/// last-bit changes in a period estimate would change the output. Running the lags side by side
/// turns one latency-bound add chain per sum into independent lanes.
fn cross_corr_lags(x: &[f64], a: usize, l0: usize, out: &mut [f64; CC_LANES]) {
    let xs = &x[a..];
    let need = 2 * (l0 + CC_LANES - 1);
    if l0 == 0 || xs.len() < need {
        // not reached by the period search (its reads stay inside the block); kept total
        for (j, o) in out.iter_mut().enumerate() {
            let l = l0 + j;
            *o = if 2 * l <= xs.len() { cross_corr(&xs[..l], &xs[l..2 * l]) } else { 0.0 };
        }
        return;
    }
    // lane j: x = xs[i], y = xs[l0 + j + i], i < l0 + j
    let (mut sx, mut sy) = ([0.0f64; CC_LANES], [0.0f64; CC_LANES]);
    for i in 0..l0 {
        let xv = xs[i];
        let yv = &xs[l0 + i..l0 + i + CC_LANES];
        for j in 0..CC_LANES {
            sx[j] += xv;
            sy[j] += yv[j];
        }
    }
    for j in 1..CC_LANES {
        for i in l0..l0 + j {
            sx[j] += xs[i];
            sy[j] += xs[l0 + j + i];
        }
    }
    let mut mx = [0.0f64; CC_LANES];
    let mut my = [0.0f64; CC_LANES];
    for j in 0..CC_LANES {
        mx[j] = sx[j] / (l0 + j) as f64;
        my[j] = sy[j] / (l0 + j) as f64;
    }
    let (mut cc, mut nx, mut ny) = ([0.0f64; CC_LANES], [0.0f64; CC_LANES], [0.0f64; CC_LANES]);
    for i in 0..l0 {
        let xv = xs[i];
        let yv = &xs[l0 + i..l0 + i + CC_LANES];
        for j in 0..CC_LANES {
            let u = xv - mx[j];
            let v = yv[j] - my[j];
            cc[j] += u * v;
            nx[j] += u * u;
            ny[j] += v * v;
        }
    }
    for j in 1..CC_LANES {
        for i in l0..l0 + j {
            let u = xs[i] - mx[j];
            let v = xs[l0 + j + i] - my[j];
            cc[j] += u * v;
            nx[j] += u * u;
            ny[j] += v * v;
        }
    }
    for j in 0..CC_LANES {
        let d = nx[j].sqrt() * ny[j].sqrt();
        out[j] = if d > 0.0 { cc[j] / d } else { 0.0 };
    }
}

/// One lag of [`cross_corr_lags`] (serial sums, openSMILE's order).
fn cross_corr(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len().min(y.len());
    if n == 0 {
        return 0.0;
    }
    let (mut mx, mut my) = (0.0f64, 0.0f64);
    for i in 0..n {
        mx += x[i];
        my += y[i];
    }
    mx /= n as f64;
    my /= n as f64;
    let (mut cc, mut nx, mut ny) = (0.0f64, 0.0f64, 0.0f64);
    for i in 0..n {
        let a = x[i] - mx;
        let b = y[i] - my;
        cc += a * b;
        nx += a * a;
        ny += b * b;
    }
    let d = nx.sqrt() * ny.sqrt();
    if d > 0.0 {
        cc / d
    } else {
        0.0
    }
}

/// Peak-to-peak amplitudes (samples 1..N-2, as openSMILE) of two periods.
fn p2p(x: &[f32]) -> f64 {
    if x.len() < 3 {
        return 0.0;
    }
    let (mut mx, mut mn) = (x[1], x[1]);
    for &v in &x[1..x.len() - 1] {
        mx = mx.max(v);
        mn = mn.min(v);
    }
    (mx - mn) as f64
}

impl JitterShimmer {
    pub fn new() -> Self {
        Self::with_geometry(&VoiceGeometry::default_16k())
    }

    pub fn with_geometry(g: &VoiceGeometry) -> Self {
        let ring = ((WAVE_RING as f64 * g.fs / 16000.0).ceil() as usize).next_power_of_two();
        JitterShimmer {
            g: *g,
            wave: vec![0.0; ring],
            n_wave: 0,
            last_idx: 0,
            last_mis: 0,
            last_t0: 0.0,
            last_jitter: 0.0,
            last_shimmer: 0.0,
            cc: Vec::with_capacity(64),
            mat: Vec::with_capacity(4096),
            matd: Vec::with_capacity(4096),
        }
    }

    /// Resets all state (start of a new signal).
    pub fn reset(&mut self) {
        self.n_wave = 0;
        self.last_idx = 0;
        self.last_mis = 0;
        self.last_t0 = 0.0;
        self.last_jitter = 0.0;
        self.last_shimmer = 0.0;
    }

    /// Appends waveform samples (16 kHz). Frames must not lag more than ~1.5 s behind.
    pub fn push_samples(&mut self, x: &[f32]) {
        let mask = self.wave.len() - 1;
        for &v in x {
            self.wave[self.n_wave & mask] = v;
            self.n_wave += 1;
        }
    }

    /// `out` = samples `from..from+len`, zeros outside what the ring holds (before the start or
    /// overwritten); copied as at most two contiguous ring slices, not one modulo per sample.
    fn read_block(&self, from: i64, len: usize, out: &mut Vec<f32>) {
        out.clear();
        let ring = self.wave.len();
        let held_lo = self.n_wave.saturating_sub(ring) as i64;
        let held_hi = self.n_wave as i64;
        let end = from.saturating_add(len as i64);
        let (lo, hi) = (from.clamp(held_lo, held_hi), end.clamp(held_lo, held_hi));
        out.resize((lo - from).clamp(0, len as i64) as usize, 0.0);
        if lo < hi {
            let (a, n) = (lo as usize & (ring - 1), (hi - lo) as usize);
            let first = n.min(ring - a);
            out.extend_from_slice(&self.wave[a..a + first]);
            out.extend_from_slice(&self.wave[..n - first]);
        }
        out.resize(len, 0.0);
    }

    /// One sample by the same rule as [`Self::read_block`] (the reference its test checks).
    #[cfg(test)]
    fn sample(&self, i: i64) -> f32 {
        if i < 0 || i as usize >= self.n_wave || self.n_wave - (i as usize) > self.wave.len() {
            0.0
        } else {
            self.wave[i as usize % self.wave.len()]
        }
    }

    /// Processes F0 frame `index` (start `index·step`, one 60 ms frame long) with final F0 in
    /// Hz (0 = unvoiced). Returns (jitterLocal, shimmerLocaldB).
    pub fn process_frame(&mut self, index: usize, f0: f32) -> (f32, f32) {
        let fs = self.g.fs;
        let len_f: i64 = self.g.frame60 as i64;
        let start_vidx = (index * self.g.step) as i64;
        let pp_len = self.g.step as i64;
        let to_read0 = pp_len + self.last_mis;
        let mut to_read = to_read0;
        let (mut tf, mut t0f, mut t0min_f, mut t0max_f) = (0.0f64, 0i64, 0i64, 0i64);
        if f0 > 0.0 {
            tf = fs / f0 as f64;
            t0f = tf.round() as i64;
            t0min_f = ((1.0 - JIT_SEARCH_REL) * tf).floor() as i64;
            t0max_f = ((1.0 + JIT_SEARCH_REL) * tf).ceil() as i64;
            let two_pp = JIT_MIN_PERIODS * t0max_f + JIT_MIN_PERIODS;
            to_read = to_read.max(two_pp);
        }
        let mut max_read = self.last_mis + len_f;
        to_read = to_read.min(max_read);
        if start_vidx - self.last_mis != self.last_idx {
            self.last_idx = start_vidx;
            to_read = to_read.min(len_f);
            max_read = max_read.min(len_f);
        }
        let _ = max_read;
        let searched = f0 > 0.0 && t0min_f >= 2;
        // read the waveform block (only the period search below looks at it)
        let mut mat = std::mem::take(&mut self.mat);
        mat.clear();
        if searched {
            self.read_block(self.last_idx, to_read.max(0) as usize, &mut mat);
        }
        self.mat = mat;
        self.matd.clear();
        self.matd.extend(self.mat.iter().map(|&v| v as f64));
        let nt = self.mat.len() as i64;
        let mut n_periods = 0.0f64;
        let mut n_local = 0.0f64;
        let mut avg_period = 0.0f64;
        let mut jit = 0.0f64;
        let mut avg_amp = 0.0f64;
        let mut avg_amp_diff = 0.0f64;
        let mut last_period = 0i64;
        if searched {
            let mut start = 0i64;
            let nlag = (t0max_f - t0min_f + 1) as usize;
            self.cc.clear();
            self.cc.resize(nlag, 0.0);
            while start < nt - 2 * t0max_f - 1 {
                let a = start as usize;
                let mut l = t0min_f;
                while l + CC_LANES as i64 - 1 <= t0max_f {
                    let mut c4 = [0.0f64; CC_LANES];
                    cross_corr_lags(&self.matd, a, l as usize, &mut c4);
                    let o = (l - t0min_f) as usize;
                    self.cc[o..o + CC_LANES].copy_from_slice(&c4);
                    l += CC_LANES as i64;
                }
                for l in l..=t0max_f {
                    let m = (start + l) as usize;
                    let c = cross_corr(&self.matd[a..a + l as usize], &self.matd[m..m + l as usize]);
                    self.cc[(l - t0min_f) as usize] = c;
                }
                let mut max_i: i64 = -1;
                let mut max = f64::MIN;
                let mut i = 1i64;
                while i < t0max_f - t0min_f - 1 {
                    let (cm, c, cp) = (self.cc[i as usize - 1], self.cc[i as usize], self.cc[i as usize + 1]);
                    if cm < c && c > cp && (max_i == -1 || c > max) {
                        max_i = i;
                        max = c;
                    }
                    i += 1;
                }
                let pp = if max_i == -1 { t0f } else { t0min_f + max_i };
                let os = start;
                if max_i >= 0 {
                    start += pp;
                    let (o, s2, p) = (os as usize, start as usize, pp as usize);
                    let a0 = p2p(&self.mat[o..o + p]);
                    let a1 = p2p(&self.mat[s2..(s2 + p).min(self.mat.len())]);
                    let ad = (a0 - a1).abs();
                    let mi = max_i as usize;
                    let (xv, cci) = crate::dsp::shs_pitch::quad_from_3pts(
                        mi as f64 - 1.0,
                        self.cc[mi - 1],
                        mi as f64,
                        self.cc[mi],
                        mi as f64 + 1.0,
                        self.cc[mi + 1],
                    );
                    let period = (t0min_f as f64 + xv).abs() / fs;
                    if cci > JIT_MIN_CC {
                        avg_period += period;
                        n_periods += 1.0;
                        if self.last_t0 > 0.0 {
                            jit += (self.last_t0 - period).abs();
                            n_local += 1.0;
                        }
                        self.last_t0 = period;
                        avg_amp += (a0 + a1) / 2.0;
                        avg_amp_diff += ad;
                    }
                } else {
                    start += t0f;
                }
                if start < to_read0 - 1 {
                    last_period = start;
                }
            }
            self.last_mis = to_read0 - last_period;
        } else {
            last_period = to_read0;
            self.last_mis = 0;
            self.last_t0 = 0.0;
            self.last_jitter = 0.0;
            self.last_shimmer = 0.0;
        }
        self.last_idx += last_period;
        let _ = tf;
        let voiced = f0 > 0.0;
        let jitter = if n_periods > 0.0 && n_local > 0.0 && voiced {
            self.last_jitter = (jit / n_local) / (avg_period / n_periods);
            self.last_jitter.min(1.0)
        } else if n_periods == 0.0 && voiced {
            self.last_jitter.min(1.0)
        } else {
            0.0
        };
        if n_periods > 0.0 && voiced {
            self.last_shimmer = if avg_amp > 0.0 { avg_amp_diff / avg_amp } else { 0.0 };
        }
        let shimmer = if voiced {
            let s = self.last_shimmer.min(1.0) + 1.0;
            if s > 10e-50 {
                20.0 * s.log10()
            } else {
                -1000.0
            }
        } else {
            0.0
        };
        (jitter as f32, shimmer as f32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sma_nz() {
        let x = [0.0, 1.0, 2.0, 0.0, 4.0];
        let mut y = [0.0; 5];
        sma3nz(&x, &mut y);
        assert_eq!(y, [0.0, 1.5, 1.5, 0.0, 4.0]);
    }

    #[test]
    fn lane_cross_correlation_is_bit_identical_to_serial() {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let x: Vec<f64> = (0..900)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                ((state >> 40) as f32 / 16_777_216.0 - 0.5) as f64
            })
            .collect();
        for l0 in [2usize, 17, 90, 181] {
            for a in [0usize, 3, 40] {
                let mut lanes = [0.0f64; CC_LANES];
                cross_corr_lags(&x, a, l0, &mut lanes);
                for (j, &v) in lanes.iter().enumerate() {
                    let l = l0 + j;
                    let serial = cross_corr(&x[a..a + l], &x[a + l..a + 2 * l]);
                    assert_eq!(v.to_bits(), serial.to_bits(), "l0 {l0} a {a} lane {j}");
                }
            }
        }
    }

    #[test]
    fn block_reads_match_sample_reads() {
        let mut js = JitterShimmer::new();
        let x: Vec<f32> = (0..WAVE_RING + 5000).map(|i| (i as f32 * 0.01).sin()).collect();
        let mut out = Vec::new();
        for &n in &[100usize, WAVE_RING - 7, WAVE_RING + 5000] {
            js.reset();
            js.push_samples(&x[..n]);
            for &from in
                &[-300i64, -5, 0, 17, n as i64 - 500, n as i64 - 3, n as i64 + 10, n as i64 - WAVE_RING as i64 - 20]
            {
                for &len in &[0usize, 1, 250, 960] {
                    js.read_block(from, len, &mut out);
                    let expect: Vec<f32> = (0..len as i64).map(|i| js.sample(from + i)).collect();
                    assert_eq!(out, expect, "n {n} from {from} len {len}");
                }
            }
        }
    }

    #[test]
    fn frames_do_not_depend_on_the_block_size() {
        // a voiced-looking signal (glide from 120 to 180 Hz with harmonics) over 1.3 s
        let x: Vec<f32> = (0..20_800)
            .map(|i| {
                let t = i as f32 / 16_000.0;
                let phase = 2.0 * std::f32::consts::PI * (120.0 * t + 23.0 * t * t);
                0.3 * phase.sin() + 0.1 * (2.0 * phase).sin() + 0.05 * (3.0 * phase).sin()
            })
            .collect();
        let run = |block: usize| {
            let mut an = VoiceAnalyzer::new();
            let mut frames = Vec::new();
            for chunk in x.chunks(block) {
                an.push(chunk, &mut frames);
            }
            an.finish(&mut frames);
            frames
        };
        let whole = run(x.len());
        assert_eq!(whole.len(), 126);
        assert!(whole.iter().any(|f| f.f0_hz > 0.0));
        for block in [1usize, 7, 160, 959, 960, 961, 1600, 5000] {
            assert_eq!(run(block), whole, "block {block}");
        }
    }

    #[test]
    fn frame_count_matches_opensmile() {
        let x = vec![0.0f32; 64000];
        let v = voice_lld(&x);
        assert_eq!(v.len(), 396);
        assert!(v.f0_semitone.iter().all(|&f| f == 0.0));
    }
}
