//! F0 by subharmonic summation (SHS) on an octave-scaled magnitude spectrum, plus the
//! Viterbi pitch smoother, following openSMILE 2.6's `cSpecScale` + `cPitchShs` +
//! `cPitchSmootherViterbi` as configured in eGeMAPSv02 / GeMAPSv01b.
//!
//! Pipeline per 10 ms frame (16 kHz input):
//! 60 ms frame → Gaussian window (σ = 0.4) → 1024-point FFT magnitude (513 bins) →
//! peak enhancement (zero everything more than 2 bins away from a local maximum) →
//! 3-tap smoothing → natural cubic spline onto a log2 frequency axis (25 Hz – 8 kHz, 513 points)
//! → auditory weighting → subharmonic summation (15 harmonics, compression 0.85) →
//! up to 6 peak candidates with voicing `1 - mean/peak`, restricted to 55–1000 Hz.
//! The Viterbi smoother (buffer 40 frames) then picks a candidate or "unvoiced" per frame,
//! reproducing openSMILE's cost functions including its quirks (u→u cost 1.0,
//! `wTvvd` = `wTvv`, the running `lastChange` state).

use realfft::{RealFftPlanner, RealToComplex};
use rustfft::num_complex::Complex;
use std::sync::Arc;

/// The default analysis rate (the rate every input is resampled to unless asked otherwise).
pub const FS: f64 = 16000.0;
/// 60 ms analysis frame at 16 kHz.
pub const FRAME60: usize = 960;
/// FFT size for the 60 ms frame at 16 kHz (zero padded).
pub const FFT60: usize = 1024;
/// Number of magnitude bins of the 60 ms spectrum at 16 kHz.
pub const NBINS60: usize = FFT60 / 2 + 1;
/// Frame step (10 ms at 16 kHz).
pub const STEP: usize = 160;

/// Frame sizes of the voice analysis at one sample rate, as openSMILE derives them from its
/// eGeMAPS configuration (which is written in seconds): a 60 ms frame for pitch and harmonics,
/// a 20 ms frame for the formants, a 10 ms step, each FFT zero padded to the next power of two.
/// openSMILE analyses a file at the file's own rate, so its voice descriptors depend on the rate
/// (the octave-scale resolution of the pitch search and the formant band limit change with it);
/// a geometry other than 16 kHz reproduces that.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VoiceGeometry {
    /// Sample rate in Hz.
    pub fs: f64,
    /// Samples per 10 ms step.
    pub step: usize,
    /// Samples in the 60 ms frame.
    pub frame60: usize,
    /// FFT size of the 60 ms frame.
    pub fft60: usize,
    /// Samples in the 20 ms formant frame.
    pub frame20: usize,
    /// FFT size of the 20 ms frame.
    pub fft20: usize,
}

impl VoiceGeometry {
    /// Lowest rate the voice analysis accepts (the pitch search needs harmonics up to ~4 kHz).
    pub const MIN_RATE: f64 = 8000.0;
    /// Highest rate accepted.
    pub const MAX_RATE: f64 = 192_000.0;

    /// The geometry at `fs` Hz, or `None` outside [`Self::MIN_RATE`]..=[`Self::MAX_RATE`] or
    /// where 10 ms is not a whole number of samples (22,050 Hz: openSMILE would round the step
    /// to 221 samples and its frames would drift off the 10 ms grid the other columns use).
    pub fn new(fs: f64) -> Option<Self> {
        if !(Self::MIN_RATE..=Self::MAX_RATE).contains(&fs) || (fs / 100.0).fract() != 0.0 {
            return None;
        }
        let samples = |seconds: f64| (seconds * fs).round() as usize;
        let (frame60, frame20) = (samples(0.060), samples(0.020));
        Some(VoiceGeometry {
            fs,
            step: samples(0.010),
            frame60,
            fft60: frame60.next_power_of_two(),
            frame20,
            fft20: frame20.next_power_of_two(),
        })
    }

    /// The 16 kHz geometry (960/1024-point pitch frames, 320/512-point formant frames).
    pub fn default_16k() -> Self {
        VoiceGeometry { fs: FS, step: STEP, frame60: FRAME60, fft60: FFT60, frame20: 320, fft20: 512 }
    }

    /// Magnitude bins of the 60 ms spectrum.
    pub fn nbins60(&self) -> usize {
        self.fft60 / 2 + 1
    }
}

/// Number of pitch candidates per frame.
pub const NCAND: usize = 6;

const MIN_PITCH: f32 = 55.0;
const MAX_PITCH: f32 = 1000.0;
const VOICING_CUTOFF: f32 = 0.7;
const N_HARMONICS: usize = 15;
const COMPRESSION: f32 = 0.85;

/// Pitch candidates of one frame (as produced by openSMILE's `cPitchShs` + `cPitchBase`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PitchCandidates {
    /// Number of valid candidates (0..=6).
    pub n: usize,
    /// Candidate frequencies in Hz (0 = empty slot); slot 0 holds the highest score.
    pub f0: [f32; NCAND],
    /// Voicing (pseudo) probabilities `1 - mean(SS)/peak`.
    pub voicing: [f32; NCAND],
    /// Interpolated SHS peak scores.
    pub score: [f32; NCAND],
}

/// Gaussian window as in openSMILE (`winFunc = gauss`).
pub fn gauss_window(n: usize, sigma: f64) -> Vec<f32> {
    let nm1 = (n as f64 - 1.0).max(1.0);
    (0..n)
        .map(|i| {
            let x = (i as f64 - nm1 / 2.0) / (sigma * nm1 / 2.0);
            (-0.5 * x * x).exp() as f32
        })
        .collect()
}

/// Parabola through three points: returns (vertex x, vertex y). Falls back to the middle
/// point when the points are collinear.
pub(crate) fn quad_from_3pts(x1: f64, y1: f64, x2: f64, y2: f64, x3: f64, y3: f64) -> (f64, f64) {
    let d = (x1 - x2) * (x1 - x3) * (x2 - x3);
    if d == 0.0 {
        return (x2, y2);
    }
    let a = (x3 * (y2 - y1) + x2 * (y1 - y3) + x1 * (y3 - y2)) / d;
    let b = (x3 * x3 * (y1 - y2) + x2 * x2 * (y3 - y1) + x1 * x1 * (y2 - y3)) / d;
    let c = (x2 * x3 * (x2 - x3) * y1 + x3 * x1 * (x3 - x1) * y2 + x1 * x2 * (x1 - x2) * y3) / d;
    if a == 0.0 {
        return (x2, y2);
    }
    let xv = -b / (2.0 * a);
    (xv, c - b * b / (4.0 * a))
}

/// Magnitude spectrum of a Gaussian-windowed 60 ms frame (shared by SHS pitch, HNR and
/// harmonics). Reuses its buffers; no allocation per frame.
pub struct Spectrum60 {
    window: Vec<f32>,
    fft: Arc<dyn RealToComplex<f32>>,
    input: Vec<f32>,
    output: Vec<Complex<f32>>,
    scratch: Vec<Complex<f32>>,
    /// Magnitudes of the last frame (at 16 kHz 513 bins, bin k at k·15.625 Hz).
    pub mag: Vec<f32>,
    /// RMS energy of the last windowed frame (openSMILE `cEnergy`, rms=1).
    pub rms: f32,
}

impl Default for Spectrum60 {
    fn default() -> Self {
        Self::new()
    }
}

impl Spectrum60 {
    pub fn new() -> Self {
        Self::with_geometry(&VoiceGeometry::default_16k())
    }

    pub fn with_geometry(g: &VoiceGeometry) -> Self {
        let mut planner = RealFftPlanner::<f32>::new();
        let fft = planner.plan_fft_forward(g.fft60);
        let input = fft.make_input_vec();
        let output = fft.make_output_vec();
        let scratch = fft.make_scratch_vec();
        Spectrum60 {
            window: gauss_window(g.frame60, 0.4),
            fft,
            input,
            output,
            scratch,
            mag: vec![0.0; g.nbins60()],
            rms: 0.0,
        }
    }

    /// `frame` holds up to one 60 ms frame (missing samples are treated as zeros).
    pub fn process(&mut self, frame: &[f32]) {
        let frame60 = self.window.len();
        let n = frame.len().min(frame60);
        for ((d, &x), &w) in self.input[..n].iter_mut().zip(&frame[..n]).zip(&self.window[..n]) {
            *d = x * w;
        }
        self.input[n..].fill(0.0);
        // Four partial sums instead of one serial chain (the padding adds nothing); the order
        // only changes the last bits of an RMS that is compared against a 0.001 gate.
        let mut e = [0.0f64; 4];
        let mut chunks = self.input[..n].chunks_exact(4);
        for c in &mut chunks {
            for j in 0..4 {
                e[j] += (c[j] as f64) * (c[j] as f64);
            }
        }
        for &v in chunks.remainder() {
            e[0] += (v as f64) * (v as f64);
        }
        let e = (e[0] + e[1]) + (e[2] + e[3]);
        self.rms = (e / frame60 as f64).sqrt() as f32;
        if self.fft.process_with_scratch(&mut self.input, &mut self.output, &mut self.scratch).is_err() {
            self.mag.iter_mut().for_each(|m| *m = 0.0);
            return;
        }
        for (m, c) in self.mag.iter_mut().zip(self.output.iter()) {
            *m = (c.re * c.re + c.im * c.im).sqrt();
        }
    }
}

/// SHS pitch detector working on a 513-bin magnitude spectrum of the 60 ms frame.
pub struct ShsPitch {
    // spline on the log2 axis (natural cubic spline, Numerical Recipes form)
    xk: Vec<f64>,
    // forward sweep u[i] = d[i]·fa[i] − fb[i]·u[i−1] (fa = 6/(x[i+1]−x[i−1])/p, fb = σ/p)
    fa: Vec<f64>,
    fb: Vec<f64>,
    /// fb[i+1]·fb[i] (two-step forward sweep)
    fg: Vec<f64>,
    y2c: Vec<f64>,
    /// y2c[k-1]·y2c[k] (two-step back substitution)
    cg: Vec<f64>,
    rdx: Vec<f64>,
    // per target point: interval index, weights
    t_lo: Vec<usize>,
    t_a: Vec<f64>,
    t_b: Vec<f64>,
    t_ca: Vec<f64>,
    t_cb: Vec<f64>,
    audw: Vec<f32>,
    shifts: Vec<usize>,
    /// Weight of harmonic h = 2..=15: COMPRESSION^(h-1), by repeated f32 multiplication.
    scales: Vec<f32>,
    fmin_t: f64,
    fstep_t: f64,
    // work buffers: one frame's spectrum for the peak enhancement, then the frames of a batch
    // side by side (`yb[bin][lane]`) for the spline
    y: Vec<f64>,
    yb: Vec<[f64; SHS_LANES]>,
    y2b: Vec<[f64; SHS_LANES]>,
    ub: Vec<[f64; SHS_LANES]>,
    posmax: Vec<usize>,
    octs: [Vec<f32>; SHS_LANES],
    ss: Vec<f32>,
}

/// Frames whose octave spectra [`ShsPitch::process_batch`] computes together. The spline's
/// two sweeps are serial chains of multiply-adds within a frame; four frames' chains side by
/// side fill the SIMD lanes and hide the latency, and the target points' gathers load four
/// frames at once. Every lane performs exactly the single-frame operations, so the candidates
/// do not depend on how frames are batched.
pub const SHS_LANES: usize = 4;

impl Default for ShsPitch {
    fn default() -> Self {
        Self::new()
    }
}

impl ShsPitch {
    pub fn new() -> Self {
        Self::with_geometry(&VoiceGeometry::default_16k())
    }

    /// The detector for the 60 ms spectrum of `g` (the octave scale has as many points as the
    /// spectrum has bins, openSMILE's `nPointsTarget = 0`, and reaches up to fs/2).
    pub fn with_geometry(g: &VoiceGeometry) -> Self {
        let n = g.nbins60();
        let df = g.fs / g.fft60 as f64; // 15.625 Hz at 16 kHz
        let mut xk = vec![0.0f64; n];
        for (i, x) in xk.iter_mut().enumerate().skip(1) {
            *x = (i as f64 * df).log2();
        }
        xk[0] = 2.0 * xk[1] - xk[2];
        // NR spline x-dependent factors
        let mut sig = vec![0.0; n];
        let mut pinv = vec![0.0; n];
        let mut y2c = vec![0.0; n];
        for i in 1..n - 1 {
            let s = (xk[i] - xk[i - 1]) / (xk[i + 1] - xk[i - 1]);
            let p = s * y2c[i - 1] + 2.0;
            sig[i] = s;
            pinv[i] = 1.0 / p;
            y2c[i] = (s - 1.0) / p;
        }
        let rdx: Vec<f64> = (0..n).map(|i| if i + 1 < n { 1.0 / (xk[i + 1] - xk[i]) } else { 0.0 }).collect();
        let r6dx2: Vec<f64> =
            (0..n).map(|i| if i >= 1 && i + 1 < n { 6.0 / (xk[i + 1] - xk[i - 1]) } else { 0.0 }).collect();
        let min_f = 25.0f64;
        let max_f = df * (n as f64 - 1.0);
        let fmin_t = min_f.log2();
        let fmax_t = max_f.log2();
        let npt = n;
        let fstep_t = (fmax_t - fmin_t) / (npt as f64 - 1.0);
        let mut t_lo = Vec::with_capacity(npt);
        let mut t_a = Vec::with_capacity(npt);
        let mut t_b = Vec::with_capacity(npt);
        let mut t_ca = Vec::with_capacity(npt);
        let mut t_cb = Vec::with_capacity(npt);
        let mut lo = 0usize;
        for i in 0..npt {
            let x = fmin_t + i as f64 * fstep_t;
            while lo + 2 < n && xk[lo + 1] <= x {
                lo += 1;
            }
            let h = xk[lo + 1] - xk[lo];
            let a = (xk[lo + 1] - x) / h;
            let b = (x - xk[lo]) / h;
            t_lo.push(lo);
            t_a.push(a);
            t_b.push(b);
            t_ca.push((a * a * a - a) * h * h / 6.0);
            t_cb.push((b * b * b - b) * h * h / 6.0);
        }
        let n_oct = (max_f / min_f).ln() / 2f64.ln();
        let ppo = npt as f64 / n_oct;
        let atan_s = ppo * (65.0f64 / 50.0).log2() - 1.0;
        let audw = (0..npt)
            .map(|i| (0.5 + (3.0 * (i as f64 + 1.0 - atan_s) / ppo).atan() / std::f64::consts::PI) as f32)
            .collect();
        let shifts: Vec<usize> = (2..=N_HARMONICS).map(|h| (ppo * (h as f64).log2()).floor() as usize).collect();
        let scales = std::iter::successors(Some(COMPRESSION), |s| Some(s * COMPRESSION)).take(shifts.len()).collect();
        let fa = (0..n).map(|i| r6dx2[i] * pinv[i]).collect();
        let fb: Vec<f64> = (0..n).map(|i| sig[i] * pinv[i]).collect();
        let fg = (0..n).map(|i| if i + 1 < n { fb[i + 1] * fb[i] } else { 0.0 }).collect();
        let cg = (0..n).map(|k| if k >= 1 { y2c[k - 1] * y2c[k] } else { 0.0 }).collect();
        ShsPitch {
            xk,
            fa,
            fb,
            fg,
            y2c,
            cg,
            rdx,
            t_lo,
            t_a,
            t_b,
            t_ca,
            t_cb,
            audw,
            shifts,
            scales,
            fmin_t,
            fstep_t,
            y: vec![0.0; n],
            yb: vec![[0.0; SHS_LANES]; n],
            y2b: vec![[0.0; SHS_LANES]; n],
            ub: vec![[0.0; SHS_LANES]; n],
            posmax: vec![0; n + 1],
            octs: std::array::from_fn(|_| vec![0.0; npt]),
            ss: vec![0.0; npt],
        }
    }

    /// Octave-scaled, enhanced, auditory-weighted spectrum of the first frame of the last
    /// call (for inspection).
    pub fn octave_spectrum(&self) -> &[f32] {
        &self.octs[0]
    }

    fn enhance(&mut self) {
        let a = &mut self.y;
        let n = a.len();
        let mut nmax = 0usize;
        let pm = &mut self.posmax;
        if a[0] > a[1] {
            pm[nmax] = 0;
            nmax += 1;
        }
        // Branch-free peak collection (peaks of a speech spectrum are unpredictable). `pm` has
        // room for every bin, so no capacity test is needed (the old n/2+2 bound was never hit:
        // interior peaks are at least two bins apart).
        for i in 1..n - 1 {
            pm[nmax] = i;
            nmax += usize::from((a[i] > a[i - 1]) & (a[i] >= a[i + 1]));
        }
        if a[n - 1] > a[n - 2] && nmax < pm.len() {
            pm[nmax] = n - 1;
            nmax += 1;
        }
        if nmax == 1 {
            // openSMILE reads posmax[1] (zero-initialised) here
            for v in a.iter_mut().skip(3) {
                *v = 0.0;
            }
        } else {
            for i in 1..nmax {
                let lo = pm[i - 1] + 3;
                let hi = pm[i] as isize - 3;
                if hi >= lo as isize {
                    a[lo..=hi as usize].fill(0.0);
                }
            }
        }
    }

    /// Runs SHS on a 513-bin magnitude spectrum and returns the candidates.
    pub fn process(&mut self, mag: &[f32]) -> PitchCandidates {
        let mut out = [PitchCandidates::default()];
        self.process_batch(&[mag], &mut out);
        out[0]
    }

    /// Runs SHS on up to [`SHS_LANES`] magnitude spectra (one per frame); `out[i]` receives
    /// the candidates of `mags[i]`, exactly as [`Self::process`] would return them.
    pub fn process_batch(&mut self, mags: &[&[f32]], out: &mut [PitchCandidates]) {
        let frames = mags.len().min(out.len()).min(SHS_LANES);
        if frames == 0 {
            return;
        }
        let n = self.xk.len();
        for lane in 0..frames {
            let mag = mags[lane];
            for i in 0..n {
                self.y[i] = mag.get(i).copied().unwrap_or(0.0) as f64;
            }
            self.enhance();
            for (b, &v) in self.yb.iter_mut().zip(&self.y) {
                b[lane] = v;
            }
        }
        // idle lanes repeat the first frame (their results are not read)
        for b in self.yb.iter_mut() {
            for lane in frames..SHS_LANES {
                b[lane] = b[0];
            }
        }
        self.octave_scale();
        for (lane, o) in out.iter_mut().enumerate().take(frames) {
            *o = self.shs(lane);
        }
    }

    /// Smoothing, natural-spline second derivatives and the octave-scale interpolation of the
    /// enhanced spectra in `yb`, every lane by the single-frame operations; writes `octs`.
    fn octave_scale(&mut self) {
        const L: usize = SHS_LANES;
        let n = self.xk.len();
        let y = &mut self.yb;
        // 3-tap smoothing (in place, using the original left neighbour)
        let mut aim1 = [0.0f64; L];
        for i in 0..n - 1 {
            let next = y[i + 1];
            let yi = &mut y[i];
            for j in 0..L {
                let ai = yi[j];
                yi[j] = (aim1[j] + 2.0 * ai + next[j]) / 4.0;
                aim1[j] = ai;
            }
        }
        let y = &self.yb;
        let (y2, u) = (&mut self.y2b, &mut self.ub);
        y2[0] = [0.0; L];
        u[0] = [0.0; L];
        // The divided differences do not depend on the sweep: compute them first (vectorised),
        // leaving only the recurrences below serial.
        for i in 1..n - 1 {
            let (r, rm, fa) = (self.rdx[i], self.rdx[i - 1], self.fa[i]);
            let (yp, yc, yn) = (y[i - 1], y[i], y[i + 1]);
            for j in 0..L {
                y2[i][j] = ((yn[j] - yc[j]) * r - (yc[j] - yp[j]) * rm) * fa;
            }
        }
        // Both sweeps advance two knots per step through the two-step form of the recurrence
        // (coefficient products precomputed), which halves the serial multiply-add chain; the
        // values differ from the one-step sweep only in rounding.
        let (t, fb, fg) = (&*y2, &self.fb, &self.fg);
        let mut prev = [0.0f64; L];
        let mut i = 1;
        while i + 1 < n - 1 {
            let (ti, tn) = (t[i], t[i + 1]);
            let (b0, b1, g) = (fb[i], fb[i + 1], fg[i]);
            for j in 0..L {
                u[i][j] = ti[j] - b0 * prev[j];
                prev[j] = (tn[j] - b1 * ti[j]) + g * prev[j];
            }
            u[i + 1] = prev;
            i += 2;
        }
        if i < n - 1 {
            let (ti, b0) = (t[i], fb[i]);
            for j in 0..L {
                prev[j] = ti[j] - b0 * prev[j];
            }
            u[i] = prev;
        }
        let (c, cg) = (&self.y2c, &self.cg);
        y2[n - 1] = [0.0; L];
        let mut next = [0.0f64; L];
        // `k` knots are left to fill: 0..k
        let mut k = n - 1;
        while k >= 2 {
            let a = k - 1;
            let (ua, ub) = (u[a], u[a - 1]);
            let (ca, cb, g) = (c[a], c[a - 1], cg[a]);
            let mut ya = [0.0f64; L];
            for j in 0..L {
                ya[j] = ca * next[j] + ua[j];
                next[j] = (cb * ua[j] + ub[j]) + g * next[j];
            }
            y2[a] = ya;
            y2[a - 1] = next;
            k -= 2;
        }
        if k == 1 {
            let u0 = u[0];
            for j in 0..L {
                y2[0][j] = c[0] * next[j] + u0[j];
            }
        }
        let y2 = &self.y2b;
        let [o0, o1, o2, o3] = &mut self.octs;
        let coef = self.t_a.iter().zip(&self.t_b).zip(self.t_ca.iter().zip(&self.t_cb));
        let points = self.t_lo.iter().zip(&self.audw).zip(coef);
        for (t, ((&lo, &w), ((&a, &b), (&ca, &cb)))) in points.enumerate() {
            let (ylo, yhi, dlo, dhi) = (y[lo], y[lo + 1], y2[lo], y2[lo + 1]);
            let mut v = [0.0f32; L];
            for j in 0..L {
                let x = (a * ylo[j] + b * yhi[j] + ca * dlo[j] + cb * dhi[j]) as f32;
                v[j] = if x > 0.0 { x * w } else { 0.0 };
            }
            o0[t] = v[0];
            o1[t] = v[1];
            o2[t] = v[2];
            o3[t] = v[3];
        }
    }

    /// Subharmonic summation and candidate picking on the octave spectrum of `lane`.
    fn shs(&mut self, lane: usize) -> PitchCandidates {
        let inp = &self.octs[lane];
        let n = inp.len();
        let ss = &mut self.ss;
        ss.copy_from_slice(&inp[..n]);
        for (&shift, &scale) in self.shifts.iter().zip(&self.scales) {
            if shift < n {
                for (d, &v) in ss[..n - shift].iter_mut().zip(inp[shift..n].iter()) {
                    *d += v * scale;
                }
            }
        }
        for v in ss.iter_mut() {
            *v /= N_HARMONICS as f32;
            if *v < 0.0 {
                *v = 0.0;
            }
        }
        // greedy peak picking of the top candidates
        let mut idx = [0usize; NCAND];
        let mut sc = [0f32; NCAND];
        let mut ncand = 0usize;
        // Collect the local maxima without branching (their positions are unpredictable), then
        // run the insertion over that short list in the same order.
        let pk = &mut self.posmax;
        let mut npk = 0usize;
        for i in 1..n - 1 {
            pk[npk] = i;
            npk += usize::from((ss[i - 1] < ss[i]) & (ss[i] > ss[i + 1]));
        }
        for &i in &pk[..npk] {
            // a full list of non-zero scores takes only a score above its last one
            if sc[NCAND - 1] != 0.0 && sc[NCAND - 1] >= ss[i] {
                continue;
            }
            for j in 0..NCAND {
                if sc[j] == 0.0 || sc[j] < ss[i] {
                    for jj in (j + 1..NCAND).rev() {
                        sc[jj] = sc[jj - 1];
                        idx[jj] = idx[jj - 1];
                    }
                    idx[j] = i;
                    sc[j] = ss[i];
                    if ncand < NCAND {
                        ncand += 1;
                    }
                    break;
                }
            }
        }
        // Mean in four partial sums (vectorisable; differs from a serial sum in the last bits).
        let mut acc = [0.0f64; 4];
        let mut chunks = ss.chunks_exact(4);
        for c in &mut chunks {
            for j in 0..4 {
                acc[j] += c[j] as f64;
            }
        }
        for &v in chunks.remainder() {
            acc[0] += v as f64;
        }
        let ss_mean = ((acc[0] + acc[1]) + (acc[2] + acc[3])) / n as f64;
        let mut c = PitchCandidates::default();
        for i in 0..ncand {
            let j = idx[i];
            let f1 = j as f64 * self.fstep_t + self.fmin_t;
            let (fx, s) = quad_from_3pts(
                f1 - self.fstep_t,
                ss[j - 1] as f64,
                f1,
                ss[j] as f64,
                f1 + self.fstep_t,
                ss[j + 1] as f64,
            );
            c.f0[i] = fx.exp2() as f32;
            c.score[i] = s as f32;
            c.voicing[i] = if s > 0.0 && s > ss_mean { (1.0 - ss_mean / s) as f32 } else { 0.0 };
        }
        // cPitchBase: drop out-of-range candidates (keeping order), then best score first
        let mut out = PitchCandidates::default();
        let mut k = 0usize;
        for i in 0..ncand {
            if c.f0[i] >= MIN_PITCH && c.f0[i] <= MAX_PITCH {
                out.f0[k] = c.f0[i];
                out.voicing[k] = c.voicing[i];
                out.score[k] = c.score[i];
                k += 1;
            }
        }
        out.n = k;
        let mut max_i = 0usize;
        for i in 1..NCAND {
            if out.score[i] > out.score[max_i] {
                max_i = i;
            }
        }
        if max_i > 0 {
            out.f0.swap(0, max_i);
            out.voicing.swap(0, max_i);
            out.score.swap(0, max_i);
        }
        out
    }
}

/// Voicing cutoff used by the SHS detector and the smoother.
pub fn voicing_cutoff() -> f32 {
    VOICING_CUTOFF
}

const NSTATES: usize = NCAND + 1;
pub(crate) const BUFLEN: usize = 40;
const W_LOCAL: f64 = 2.0;
const W_TVV: f64 = 10.0;
const W_TVVD: f64 = 10.0; // openSMILE's setWeights() copies wTvv into wTvvd
const W_TVUV: f64 = 10.0;
const W_THR: f64 = 4.0;
const W_RANGE: f64 = 1.0;

fn f_weight(f: f32) -> f64 {
    let f = f as f64;
    if f > 0.0 && f < 100.0 {
        1.0 - f / 100.0
    } else if (100.0..350.0).contains(&f) {
        0.0
    } else if (350.0..600.0).contains(&f) {
        (f - 350.0) / 250.0
    } else if f >= 600.0 {
        1.2
    } else {
        2.0
    }
}

/// Streaming Viterbi pitch smoother (openSMILE `cPitchSmootherViterbi`, bufferLength 40).
/// Feed candidates with [`ViterbiSmoother::push`]; decided frames come out in order
/// (lag up to 40 frames) through [`ViterbiSmoother::pop`]; call [`ViterbiSmoother::flush`]
/// at the end of the input.
pub struct ViterbiSmoother {
    buf: Vec<PitchCandidates>,
    wr: usize,
    rd: usize,
    path_idx: usize,
    conv_idx: isize,
    path_buf: usize,
    paths: [Vec<u8>; 2],
    best: Vec<u8>,
    costs: [f64; NSTATES],
    costs_new: [f64; NSTATES],
    last_change: f64,
    thresh: f32,
}

impl Default for ViterbiSmoother {
    fn default() -> Self {
        Self::new()
    }
}

impl ViterbiSmoother {
    pub fn new() -> Self {
        ViterbiSmoother {
            buf: vec![PitchCandidates::default(); BUFLEN],
            wr: 0,
            rd: 0,
            path_idx: 0,
            conv_idx: -1,
            path_buf: 0,
            paths: [vec![0; NSTATES * BUFLEN], vec![0; NSTATES * BUFLEN]],
            best: vec![0; BUFLEN],
            costs: [0.0; NSTATES],
            costs_new: [0.0; NSTATES],
            last_change: 1.0,
            thresh: VOICING_CUTOFF,
        }
    }

    /// Resets the smoother to its initial state (keeps buffers).
    pub fn reset(&mut self) {
        self.wr = 0;
        self.rd = 0;
        self.path_idx = 0;
        self.conv_idx = -1;
        self.path_buf = 0;
        self.last_change = 1.0;
    }

    fn local_cost(&self, i: usize, fr: &PitchCandidates) -> f64 {
        if i < NCAND {
            let mut pv = fr.voicing[i] as f64;
            pv = pv.clamp(0.01, 1.0);
            let thr = if pv < self.thresh as f64 { W_THR } else { 0.0 };
            (-pv.ln() + thr) * W_LOCAL + f_weight(fr.f0[i]) * W_RANGE
        } else {
            let any = fr.voicing.iter().any(|&v| v >= self.thresh);
            if any {
                W_LOCAL * W_THR
            } else {
                0.0
            }
        }
    }

    fn transition_cost(&mut self, i: usize, j: usize, prev: &PitchCandidates, cur: &PitchCandidates) -> f64 {
        let u = NSTATES - 1;
        if i < u && j < u {
            let f0 = prev.f0[j];
            let f1 = cur.f0[i];
            if f0 == 0.0 || f1 == 0.0 {
                return 999.0;
            }
            let r = ((f1 / f0) as f64).ln();
            let x = W_TVV * r.abs() + W_TVVD * (r - self.last_change).abs();
            self.last_change = r;
            x
        } else if (i == u) != (j == u) {
            self.last_change = 0.0;
            W_TVUV
        } else {
            // u -> u: openSMILE's `i == j == nStates-1` never matches, the fallback is 1.0
            1.0
        }
    }

    /// Adds one frame of candidates. Returns the number of frames ready for [`Self::pop`].
    pub fn push(&mut self, cand: &PitchCandidates) -> usize {
        if self.wr - self.rd >= BUFLEN {
            // caller did not pop; drop the oldest decided frames (should not happen)
            return self.avail();
        }
        let prev = if self.wr > 0 { Some(self.buf[(self.wr - 1) % BUFLEN]) } else { None };
        self.buf[self.wr % BUFLEN] = *cand;
        self.wr += 1;
        match prev {
            Some(prev) if self.path_idx > 0 => {
                let old = self.path_buf;
                let newb = (old + 1) % 2;
                for i in 0..NSTATES {
                    let mut min_state = 0usize;
                    let mut min_cost = self.transition_cost(i, 0, &prev, cand) + self.costs[0];
                    for j in 1..NSTATES {
                        let c = self.transition_cost(i, j, &prev, cand) + self.costs[j];
                        if c < min_cost {
                            min_state = j;
                            min_cost = c;
                        }
                    }
                    self.costs_new[i] = min_cost + self.local_cost(i, cand);
                    let (a, b) = if old == 0 {
                        let (p0, p1) = self.paths.split_at_mut(1);
                        (&p0[0], &mut p1[0])
                    } else {
                        let (p0, p1) = self.paths.split_at_mut(1);
                        (&p1[0], &mut p0[0])
                    };
                    b[i * BUFLEN..(i + 1) * BUFLEN].copy_from_slice(&a[min_state * BUFLEN..(min_state + 1) * BUFLEN]);
                    b[i * BUFLEN + self.path_idx % BUFLEN] = i as u8;
                }
                std::mem::swap(&mut self.costs, &mut self.costs_new);
                self.path_buf = newb;
            }
            _ => {
                self.path_idx = 0;
                self.conv_idx = -1;
                for i in 0..NSTATES {
                    self.costs[i] = self.local_cost(i, cand);
                    self.paths[self.path_buf][i * BUFLEN] = i as u8;
                }
            }
        }
        self.path_idx += 1;
        let pb = self.path_buf;
        if self.path_idx as isize - self.conv_idx > BUFLEN as isize {
            let mut min_state = 0usize;
            for i in 1..NSTATES {
                if self.costs[i] < self.costs[min_state] {
                    min_state = i;
                }
            }
            self.conv_idx += 1;
            let ci = self.conv_idx as usize % BUFLEN;
            self.best[ci] = self.paths[pb][min_state * BUFLEN + ci];
        } else {
            let mut nn = (self.conv_idx + 1) as usize;
            while nn < self.path_idx {
                let x = self.paths[pb][nn % BUFLEN];
                let all = (1..NSTATES).all(|i| self.paths[pb][i * BUFLEN + nn % BUFLEN] == x);
                if !all {
                    break;
                }
                self.conv_idx += 1;
                self.best[self.conv_idx as usize % BUFLEN] = x;
                nn += 1;
            }
        }
        self.avail()
    }

    /// Number of decided frames waiting to be popped.
    pub fn avail(&self) -> usize {
        (self.conv_idx + 1 - self.rd as isize).max(0) as usize
    }

    /// Decides all remaining frames (end of input).
    pub fn flush(&mut self) -> usize {
        let mut min_state = 0usize;
        for i in 1..NSTATES {
            if self.costs[i] < self.costs[min_state] {
                min_state = i;
            }
        }
        let pb = self.path_buf;
        while ((self.conv_idx + 1) as usize) < self.path_idx {
            self.conv_idx += 1;
            let ci = self.conv_idx as usize % BUFLEN;
            self.best[ci] = self.paths[pb][min_state * BUFLEN + ci];
        }
        self.avail()
    }

    /// Next decided frame: (F0 in Hz or 0 for unvoiced, voicing probability of the chosen state).
    pub fn pop(&mut self) -> Option<(f32, f32)> {
        if self.avail() == 0 {
            return None;
        }
        let s = self.best[self.rd % BUFLEN] as usize;
        let fr = &self.buf[self.rd % BUFLEN];
        let f0 = if s < NCAND { fr.f0[s] } else { 0.0 };
        let vp = if s < NCAND { fr.voicing[s] } else { fr.voicing[0] };
        self.rd += 1;
        Some((f0, vp))
    }
}

/// Semitones above 27.5 Hz as openSMILE writes them (0 = unvoiced, values ≤ 29.136 Hz → 1).
pub fn semitone_27_5(f0: f32) -> f32 {
    if f0 > 29.136 {
        12.0 * (f0 / 27.5).log2()
    } else if f0 > 0.0 {
        1.0
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quad_vertex() {
        let (x, y) = quad_from_3pts(0.0, 0.0, 1.0, 1.0, 2.0, 0.0);
        assert!((x - 1.0).abs() < 1e-12 && (y - 1.0).abs() < 1e-12);
    }

    #[test]
    fn harmonic_tone_pitch() {
        let f0 = 180.0f32;
        let sig: Vec<f32> = (0..FRAME60)
            .map(|n| {
                (1..10)
                    .map(|h| (2.0 * std::f32::consts::PI * f0 * h as f32 * n as f32 / FS as f32).sin() / h as f32)
                    .sum::<f32>()
                    * 0.1
            })
            .collect();
        let mut sp = Spectrum60::new();
        let mut shs = ShsPitch::new();
        sp.process(&sig);
        let c = shs.process(&sp.mag);
        assert!(c.n > 0);
        assert!((c.f0[0] - f0).abs() / f0 < 0.01, "f0 {:?}", c);
        assert!(c.voicing[0] > 0.7);
    }

    #[test]
    fn batched_frames_give_the_single_frame_candidates() {
        // harmonic tones of several pitches with a little noise, and silence
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut noise = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 40) as f32 / 16_777_216.0 - 0.5
        };
        let mut sp = Spectrum60::new();
        let mags: Vec<Vec<f32>> = [95.0f32, 140.0, 0.0, 210.0, 330.0, 120.0, 480.0]
            .iter()
            .map(|&f0| {
                let sig: Vec<f32> = (0..FRAME60)
                    .map(|n| {
                        let t = n as f32 / FS as f32;
                        let tone: f32 =
                            (1..8).map(|h| (2.0 * std::f32::consts::PI * f0 * h as f32 * t).sin() / h as f32).sum();
                        0.1 * tone + 0.01 * noise()
                    })
                    .collect();
                sp.process(&sig);
                sp.mag.clone()
            })
            .collect();
        let mut single = ShsPitch::new();
        let expect: Vec<PitchCandidates> = mags.iter().map(|m| single.process(m)).collect();
        let mut batched = ShsPitch::new();
        for size in 1..=SHS_LANES {
            for start in 0..mags.len() {
                let refs: Vec<&[f32]> = mags.iter().cycle().skip(start).take(size).map(|m| &m[..]).collect();
                let mut got = vec![PitchCandidates::default(); size];
                batched.process_batch(&refs, &mut got);
                for (k, c) in got.iter().enumerate() {
                    assert_eq!(*c, expect[(start + k) % mags.len()], "batch of {size} from {start}, lane {k}");
                }
            }
        }
        assert!(expect.iter().filter(|c| c.n > 0).count() >= 5);
    }
}
