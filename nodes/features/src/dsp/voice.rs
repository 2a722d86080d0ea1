//! The voice half of openSMILE 2.6 eGeMAPSv02 low-level descriptors (16 kHz mono input,
//! 10 ms step, `frameTime` = frame start):
//!
//! `F0semitoneFrom27.5Hz_sma3nz, jitterLocal_sma3nz, shimmerLocaldB_sma3nz, HNRdBACF_sma3nz,
//! logRelF0-H1-H2_sma3nz, logRelF0-H1-A3_sma3nz, F1frequency_sma3nz, F1bandwidth_sma3nz,
//! F1amplitudeLogRelF0_sma3nz, F2…, F3…`
//!
//! Components: [`crate::dsp::shs_pitch`] (SHS candidates + Viterbi smoothing, energy gate
//! RMS > 0.001 on the Gaussian 60 ms frame), [`crate::dsp::formants`] (LPC formants),
//! [`crate::dsp::harmonics`] (HNR, H1-H2, H1-A3, formant amplitudes) and a period-level
//! jitter/shimmer estimator in this module. `_sma3nz` = 3-frame moving average over the
//! non-zero values (0 stays 0), as openSMILE's `cContourSmoother` with `noZeroSma = 1`.
//! As in openSMILE's LLD output, formant frequencies/bandwidths are reported on every frame,
//! formant amplitudes are -201 on unvoiced frames, the other columns 0.

use crate::dsp::formants::{FormantLpc, Formants, FRAME20};
use crate::dsp::harmonics::Harmonics;
use crate::dsp::shs_pitch::{semitone_27_5, ShsPitch, Spectrum60, ViterbiSmoother, FRAME60, NBINS60, STEP};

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
const RING: usize = 48;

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
    wave: Vec<f32>,
}

/// Streaming analyser: push 16 kHz samples, receive raw [`VoiceFrame`]s in order (lag up to
/// ~0.4 s from the Viterbi smoother). Buffers are allocated once.
pub struct VoiceAnalyzer {
    spec: Spectrum60,
    shs: ShsPitch,
    vit: ViterbiSmoother,
    lpc: FormantLpc,
    harm: Harmonics,
    jit: JitterShimmer,
    pending: Vec<f32>,
    ring: Vec<Slot>,
    n_in: usize,
    n_out: usize,
    got_samples: bool,
}

impl Default for VoiceAnalyzer {
    fn default() -> Self {
        Self::new()
    }
}

impl VoiceAnalyzer {
    pub fn new() -> Self {
        VoiceAnalyzer {
            spec: Spectrum60::new(),
            shs: ShsPitch::new(),
            vit: ViterbiSmoother::new(),
            lpc: FormantLpc::new(),
            harm: Harmonics::new(),
            jit: JitterShimmer::new(),
            pending: Vec::with_capacity(4 * FRAME60),
            ring: (0..RING)
                .map(|_| Slot { mag: vec![0.0; NBINS60], rms: 0.0, formants: Formants::default(), wave: vec![0.0; FRAME60] })
                .collect(),
            n_in: 0,
            n_out: 0,
            got_samples: false,
        }
    }

    fn analyse_frame_from(&mut self, src: Option<&[f32]>, out: &mut Vec<VoiceFrame>) {
        let slot = &mut self.ring[self.n_in % RING];
        let src = src.unwrap_or(&self.pending);
        let len = src.len().min(FRAME60);
        slot.wave[..len].copy_from_slice(&src[..len]);
        slot.wave[len..].iter_mut().for_each(|v| *v = 0.0);
        self.spec.process(&slot.wave);
        slot.mag.copy_from_slice(&self.spec.mag);
        slot.rms = self.spec.rms;
        slot.formants = self.lpc.process(&slot.wave[..]);
        let cand = self.shs.process(&self.spec.mag);
        self.n_in += 1;
        self.vit.push(&cand);
        self.drain(out);
    }

    fn drain(&mut self, out: &mut Vec<VoiceFrame>) {
        while let Some((f0, _vp)) = self.vit.pop() {
            let idx = self.n_out;
            self.n_out += 1;
            let slot = &self.ring[idx % RING];
            let f0 = if slot.rms > ENERGY_THRESHOLD { f0 } else { 0.0 };
            let h = self.harm.process(&slot.mag, f0, &slot.formants.freq);
            let (jitter, shimmer) = if f0 > 0.0 { self.jit.process(&slot.wave, f0) } else { self.jit.reset_and_zero() };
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

    /// Feeds samples (16 kHz, full scale ±1). Decided frames are appended to `out`.
    pub fn push(&mut self, samples: &[f32], out: &mut Vec<VoiceFrame>) {
        if !samples.is_empty() {
            self.got_samples = true;
        }
        // consume frames straight from `samples` where possible (no O(N^2) buffer shifting)
        let mut pos = 0usize;
        if !self.pending.is_empty() {
            let need = FRAME60.saturating_sub(self.pending.len()).min(samples.len());
            self.pending.extend_from_slice(&samples[..need]);
            pos = need;
            while self.pending.len() >= FRAME60 {
                self.analyse_frame_from(None, out);
                self.pending.drain(..STEP);
                let need = FRAME60.saturating_sub(self.pending.len()).min(samples.len() - pos);
                self.pending.extend_from_slice(&samples[pos..pos + need]);
                pos += need;
            }
            if self.pending.len() < FRAME60 && pos >= samples.len() {
                return;
            }
            // pending is shorter than a frame but samples remain: cannot happen (need filled it)
        }
        // here pending is empty; the current frame starts at `pos` in `samples`
        while pos + FRAME60 <= samples.len() {
            self.analyse_frame_from(Some(&samples[pos..pos + FRAME60]), out);
            pos += STEP;
        }
        self.pending.extend_from_slice(&samples[pos..]);
    }

    /// Ends the input: analyses the final zero-padded frame (as openSMILE does) and flushes
    /// the Viterbi smoother. The analyser is reset afterwards.
    pub fn finish(&mut self, out: &mut Vec<VoiceFrame>) {
        if self.got_samples {
            self.analyse_frame_from(None, out);
        }
        self.vit.flush();
        self.drain(out);
        self.vit.reset();
        self.pending.clear();
        self.n_in = 0;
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
    let mut an = VoiceAnalyzer::new();
    let mut frames = Vec::with_capacity(samples_16k.len() / STEP + 2);
    an.push(samples_16k, &mut frames);
    an.finish(&mut frames);
    let n = frames.len();
    let mut out = VoiceLld {
        frame_time: (0..n).map(|i| (i * STEP) as f64 / 16000.0).collect(),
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

/// Period-level jitter (local, relative) and shimmer (local, dB) of a voiced frame, in the
/// spirit of openSMILE's `cPitchJitter`: successive pitch periods are found by maximising the
/// normalised cross-correlation of neighbouring period-length segments within ±10 % of the
/// previous period; a period is accepted when the correlation exceeds 0.5. The first period
/// of a voiced segment has no predecessor, so the first voiced frame reports 0.
pub struct JitterShimmer {
    prev_t: f64,
    prev_a: f64,
}

impl Default for JitterShimmer {
    fn default() -> Self {
        Self::new()
    }
}

impl JitterShimmer {
    pub fn new() -> Self {
        JitterShimmer { prev_t: 0.0, prev_a: 0.0 }
    }

    fn reset_and_zero(&mut self) -> (f32, f32) {
        self.prev_t = 0.0;
        self.prev_a = 0.0;
        (0.0, 0.0)
    }

    fn ncc(x: &[f32], p: usize, t: usize) -> f64 {
        let (mut sxy, mut sxx, mut syy) = (0.0f64, 0.0f64, 0.0f64);
        for i in 0..t {
            let a = x[p + i] as f64;
            let b = x[p + t + i] as f64;
            sxy += a * b;
            sxx += a * a;
            syy += b * b;
        }
        if sxx <= 0.0 || syy <= 0.0 {
            0.0
        } else {
            sxy / (sxx * syy).sqrt()
        }
    }

    /// Analyses the 10 ms hop at the start of the frame (plus look-ahead within the frame).
    pub fn process(&mut self, frame: &[f32], f0: f32) -> (f32, f32) {
        let fs = 16000.0f64;
        let t0 = fs / f0 as f64;
        let n = frame.len();
        let mut p = 0usize;
        let mut t_prev = t0;
        let mut periods = [0f64; 32];
        let mut amps = [0f64; 32];
        let mut np = 0usize;
        // periods starting within this frame's first 10 ms hop
        while np < periods.len() {
            let lo = ((t_prev * (1.0 - JIT_SEARCH_REL)).floor() as usize).max(2);
            let hi = (t_prev * (1.0 + JIT_SEARCH_REL)).ceil() as usize;
            if p + 2 * hi > n || p >= STEP {
                break;
            }
            let mut best_t = 0usize;
            let mut best_c = -1.0f64;
            for t in lo..=hi {
                let c = Self::ncc(frame, p, t);
                if c > best_c {
                    best_c = c;
                    best_t = t;
                }
            }
            if best_c < JIT_MIN_CC || best_t == 0 {
                break;
            }
            // refine with parabolic interpolation of the correlation
            let mut tf = best_t as f64;
            if best_t > lo && best_t < hi {
                let cm = Self::ncc(frame, p, best_t - 1);
                let cp = Self::ncc(frame, p, best_t + 1);
                let d = cm - 2.0 * best_c + cp;
                if d < 0.0 {
                    tf += 0.5 * (cm - cp) / d;
                }
            }
            let seg = &frame[p..p + best_t];
            let (mut mn, mut mx) = (f32::MAX, f32::MIN);
            for &v in seg {
                mn = mn.min(v);
                mx = mx.max(v);
            }
            periods[np] = tf;
            amps[np] = (mx - mn) as f64;
            np += 1;
            t_prev = tf;
            p += best_t;
        }
        if np == 0 {
            return self.reset_and_zero();
        }
        let mut dj = 0.0;
        let mut ds = 0.0;
        let mut nd = 0usize;
        let mut sum_t = 0.0;
        let mut last_t = self.prev_t;
        let mut last_a = self.prev_a;
        for i in 0..np {
            sum_t += periods[i];
            if last_t > 0.0 && last_a > 0.0 && amps[i] > 0.0 {
                dj += (periods[i] - last_t).abs();
                ds += (20.0 * (amps[i] / last_a).log10()).abs();
                nd += 1;
            }
            last_t = periods[i];
            last_a = amps[i];
        }
        self.prev_t = last_t;
        self.prev_a = last_a;
        if nd == 0 {
            return (0.0, 0.0);
        }
        let mean_t = sum_t / np as f64;
        ((dj / nd as f64 / mean_t) as f32, (ds / nd as f64) as f32)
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
    fn frame_count_matches_opensmile() {
        let x = vec![0.0f32; 64000];
        let v = voice_lld(&x);
        assert_eq!(v.len(), 396);
        assert!(v.f0_semitone.iter().all(|&f| f == 0.0));
    }
}
