//! Harmonics-based voice quality after openSMILE 2.6 `cHarmonics` (eGeMAPSv02 settings):
//! HNR from the autocorrelation of the 60 ms Gaussian-windowed frame (inverse FFT of the power
//! spectrum; lag `floor(fs/F0)` refined to the closest ACF peak, `10·log10(r[T0]/(r[0]-r[T0]))`),
//! harmonic peaks of the magnitude spectrum near `k·F0` (levels in dB relative to the first
//! peak), `H1-H2` and `H1-A3`, and the formant amplitudes `F{1,2,3}amplitudeLogRelF0`
//! (strongest harmonic within ±20 % of the formant, dB re the first peak).
//! openSMILE parses "H1"/"H2" as indices 1 and 2 of its 0-based harmonic array, so its
//! `H1-H2` is really the level difference of the 2nd and 3rd harmonic peaks and `H1-A3` that of
//! the 2nd harmonic and the F3 amplitude; this module reproduces that exactly.

use crate::dsp::shs_pitch::{quad_from_3pts, VoiceGeometry};
use realfft::{ComplexToReal, RealFftPlanner};
use rustfft::num_complex::Complex;
use std::sync::Arc;

/// Number of harmonics searched (openSMILE `nHarmonics = 100`).
pub const N_HARM: usize = 100;

/// Harmonic features of one frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HarmonicFeatures {
    /// HNR in dB (0 when F0 = 0).
    pub hnr_db: f32,
    /// H1-H2 in dB (0 when unvoiced).
    pub h1_h2: f32,
    /// H1-A3 in dB (0 when unvoiced).
    pub h1_a3: f32,
    /// F1..F3 amplitude relative to H1 in dB (-201 when unvoiced, 0 when no harmonic found).
    pub formant_amp: [f32; 3],
}

#[derive(Clone, Copy, Default)]
struct Harm {
    bin: isize,
    freq_interp: f32,
    mag: f32,
    mag_interp: f32,
    /// Removed as a duplicate of the harmonic before it (openSMILE then reports -201 dB).
    removed: bool,
}

/// Streaming harmonics analyser (one call per frame, buffers reused).
pub struct Harmonics {
    inv: Arc<dyn ComplexToReal<f32>>,
    pspec: Vec<Complex<f32>>,
    acf_t: Vec<f32>,
    scratch: Vec<Complex<f32>>,
    acf: Vec<f32>,
    frq: Vec<f64>,
    harm: Vec<Harm>,
    /// log10 of the first harmonic's peak magnitude (`None` when it is 0) of the last frame.
    log_h1: Option<f64>,
}

impl Default for Harmonics {
    fn default() -> Self {
        Self::new()
    }
}

fn is_peak(x: &[f32], n: isize) -> bool {
    let len = x.len() as isize;
    if n >= len || n < 0 {
        return false;
    }
    let n = n as usize;
    if (n as isize) + 1 < len {
        if n > 0 {
            x[n] > x[n - 1] && x[n] > x[n + 1]
        } else {
            x[0] > x[1]
        }
    } else {
        n > 0 && x[n] > x[n - 1]
    }
}

impl Harmonics {
    pub fn new() -> Self {
        Self::with_geometry(&VoiceGeometry::default_16k())
    }

    /// The analyser for the 60 ms spectrum of `g`.
    pub fn with_geometry(g: &VoiceGeometry) -> Self {
        let mut planner = RealFftPlanner::<f32>::new();
        let inv = planner.plan_fft_inverse(g.fft60);
        let pspec = inv.make_input_vec();
        let acf_t = inv.make_output_vec();
        let scratch = inv.make_scratch_vec();
        let df = g.fs / g.fft60 as f64;
        let nbins = g.nbins60();
        Harmonics {
            inv,
            pspec,
            acf_t,
            scratch,
            acf: vec![0.0; nbins],
            frq: (0..nbins).map(|k| k as f64 * df).collect(),
            harm: vec![Harm::default(); N_HARM],
            log_h1: None,
        }
    }

    /// openSMILE `freqToBin`: first bin `b >= start` with `frq[b] > freq`, rounded to the
    /// nearer of `b-1`/`b`; 0 when there is none. O(1) on the uniform axis.
    #[inline]
    fn freq_to_bin(&self, freq: f32, start: usize) -> usize {
        let freq = freq as f64;
        let n = self.frq.len();
        let df = self.frq[1];
        let first = if freq < 0.0 { 0 } else { (freq / df).floor() as usize + 1 };
        let mut b = first.max(start.max(1));
        // guard against rounding at exact bin frequencies
        while b > start.max(1) && self.frq[b.min(n - 1)] > freq && self.frq[b - 1] > freq {
            b -= 1;
        }
        while b < n && self.frq[b] <= freq {
            b += 1;
        }
        if b >= n {
            return 0;
        }
        if self.frq[b] - freq > freq - self.frq[b - 1] {
            b - 1
        } else {
            b
        }
    }

    fn closest_peak(x: &[f32], idx: usize) -> usize {
        let n = x.len();
        if idx >= n {
            return 0;
        }
        if is_peak(x, idx as isize) {
            return idx;
        }
        let mut o = 1usize;
        while idx > o || idx + o < n - 1 {
            if idx > o && is_peak(x, (idx - o) as isize) {
                return idx - o;
            }
            if idx + o < n - 1 && is_peak(x, (idx + o) as isize) {
                return idx + o;
            }
            o += 1;
        }
        if x[0] > x[idx] && x[n - 1] <= x[idx] {
            0
        } else if x[0] <= x[idx] && x[n - 1] > x[idx] {
            n - 1
        } else if x[0] > x[idx] && x[n - 1] > x[idx] {
            if idx < n / 2 {
                0
            } else {
                n - 1
            }
        } else {
            idx
        }
    }

    /// HNR (dB) from the ACF of the 60 ms frame's magnitude spectrum.
    pub fn hnr_db(&mut self, mag: &[f32], f0: f32) -> f32 {
        if f0 <= 0.0 {
            return 0.0;
        }
        let nb = self.pspec.len().min(mag.len());
        for (k, v) in self.pspec.iter_mut().enumerate() {
            let m = if k < nb { mag[k] } else { 0.0 };
            *v = Complex::new(m * m, 0.0);
        }
        if self.inv.process_with_scratch(&mut self.pspec, &mut self.acf_t, &mut self.scratch).is_err() {
            return 0.0;
        }
        for (a, t) in self.acf.iter_mut().zip(self.acf_t.iter()) {
            *a = t.abs();
        }
        let fs = self.frq[self.frq.len() - 1] * 2.0;
        let t0 = (fs / f0 as f64).floor() as usize;
        if t0 == 0 {
            return 0.0;
        }
        let t = Self::closest_peak(&self.acf, t0);
        if t == 0 {
            return 0.0;
        }
        let a0 = self.acf[0] as f64;
        let at = self.acf[t] as f64;
        let d = a0 - at;
        let hnr = if d == 0.0 { 10e10 } else { at / d };
        if hnr > 10e10 {
            (10.0 * 10e10f64.log10()) as f32
        } else if hnr < 10e-10 {
            (10.0 * 10e-10f64.log10()) as f32
        } else {
            (10.0 * hnr.log10()) as f32
        }
    }

    fn find_harmonics(&mut self, f0: f32, mag: &[f32]) {
        let nbins = mag.len().min(self.frq.len());
        let last0 = self.freq_to_bin(0.5 * f0, 1);
        let first_bin = self.freq_to_bin(0.5 * f0, last0) as isize;
        let mut last_bin = last0;
        let top = self.frq[nbins.max(1) - 1];
        for i in 0..N_HARM {
            if last_bin == 0 && i > 0 && (((i as f32 + 0.5) * f0) as f64) > top {
                // The search window lies wholly above the last bin, so this harmonic and every
                // later one lands on bin 0 like the one before it and is removed as its
                // duplicate below: the same entries as running the search, at a fraction of
                // the cost (most of the 100 harmonics lie above fs/2).
                self.harm[i..].fill(Harm { bin: 0, ..Default::default() });
                break;
            }
            let cand = self.freq_to_bin((i as f32 + 1.0) * f0, last_bin);
            let mut h = Harm { bin: -1, ..Default::default() };
            if cand >= nbins {
                self.harm[i] = h;
                continue;
            }
            let mut peak: isize = -1;
            if is_peak(&mag[..nbins], cand as isize) {
                peak = cand as isize;
            } else {
                let mut l = cand as isize - 1;
                let mut r = cand as isize + 1;
                let lower = self.freq_to_bin((i as f32 + 0.5) * f0, last_bin) as isize;
                let upper = self.freq_to_bin((i as f32 + 1.5) * f0, cand) as isize;
                while (l >= lower || r <= upper) && peak == -1 {
                    if r <= upper {
                        if is_peak(&mag[..nbins], r) {
                            peak = r;
                            break;
                        }
                        r += 1;
                    }
                    if l >= lower {
                        if is_peak(&mag[..nbins], l) {
                            peak = l;
                            break;
                        }
                        l -= 1;
                    }
                }
            }
            if peak >= first_bin && peak >= 1 && peak < nbins as isize - 1 {
                let p = peak as usize;
                h.bin = peak;
                h.mag = mag[p];
                let (fx, m) = quad_from_3pts(
                    self.frq[p - 1],
                    mag[p - 1] as f64,
                    self.frq[p],
                    mag[p] as f64,
                    self.frq[p + 1],
                    mag[p + 1] as f64,
                );
                h.freq_interp = fx as f32;
                h.mag_interp = m as f32;
            } else {
                h.bin = cand as isize;
            }
            self.harm[i] = h;
            last_bin = cand;
        }
        // post-processing: remove duplicates; the levels relative to H1 are computed by
        // `log_rel` for the few harmonics the descriptors read
        let m0 = self.harm[0].mag;
        self.log_h1 = (m0 != 0.0).then(|| (m0 as f64).log10());
        for i in 1..N_HARM {
            if self.harm[i].bin == self.harm[i - 1].bin {
                self.harm[i] = Harm { bin: 0, removed: true, ..Default::default() };
            }
        }
    }

    /// Level of harmonic `i` in dB relative to the first (openSMILE's `cHarmonics` post-
    /// processing): 0 for the first, -201 for a removed duplicate or when the first has no
    /// magnitude, -200 for a harmonic without an interpolated peak, else
    /// `20·(log10 m_i − log10 m_0)` floored at -200.
    fn log_rel(&self, i: usize) -> f32 {
        if i == 0 {
            return 0.0;
        }
        let h = &self.harm[i];
        match self.log_h1 {
            Some(_) if h.removed => -201.0,
            Some(lm0) if h.mag_interp > 0.0 => ((20.0 * ((h.mag_interp as f64).log10() - lm0)) as f32).max(-200.0),
            Some(_) => -200.0,
            None => -201.0,
        }
    }

    fn formant_harmonic(&self, f: f32) -> Option<usize> {
        let fl = 0.8 * f;
        let fr = 1.2 * f;
        let mut best: Option<usize> = None;
        let mut max_mag = 0.0f32;
        for (h, hv) in self.harm.iter().enumerate() {
            if hv.freq_interp >= fl && hv.freq_interp <= fr && hv.mag > max_mag {
                best = Some(h);
                max_mag = hv.mag;
            }
        }
        best
    }

    /// All harmonic features of one frame. `mag`: magnitude spectrum of the 60 ms
    /// Gaussian frame; `f0`: final F0 in Hz (0 = unvoiced); `formant_freq`: F1..F5 in Hz.
    pub fn process(&mut self, mag: &[f32], f0: f32, formant_freq: &[f32]) -> HarmonicFeatures {
        let mut out = HarmonicFeatures { hnr_db: self.hnr_db(mag, f0), ..Default::default() };
        if f0 <= 0.0 || mag.len() < 3 {
            out.formant_amp = [-201.0; 3];
            return out;
        }
        self.find_harmonics(f0, mag);
        let clip = |v: f32| v.clamp(-201.0, 201.0);
        // openSMILE parses "H1-H2" as harmonic indices 1 and 2 of its 0-based array (i.e. the
        // 2nd and 3rd peaks, levels relative to the 1st peak), and "H1-A3" as index 1 vs. the
        // F3 amplitude; we reproduce that.
        out.h1_h2 = clip(self.log_rel(1) - self.log_rel(2));
        let fa: [Option<usize>; 3] = [
            formant_freq.first().and_then(|&f| self.formant_harmonic(f)),
            formant_freq.get(1).and_then(|&f| self.formant_harmonic(f)),
            formant_freq.get(2).and_then(|&f| self.formant_harmonic(f)),
        ];
        out.h1_a3 = match fa[2] {
            Some(h) => clip(self.log_rel(1) - self.log_rel(h)),
            None => clip(self.log_rel(1) - 201.0),
        };
        for k in 0..3 {
            out.formant_amp[k] = match fa[k] {
                Some(h) => self.log_rel(h),
                None => 0.0,
            };
        }
        out
    }
}
