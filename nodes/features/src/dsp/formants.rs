//! Formant frequencies and bandwidths by LPC, reproducing openSMILE 2.6 `cTransformFFT` +
//! `cSpecResample` + `cLpc` + `cFormantLpc` as configured in eGeMAPSv02, quirks included:
//!
//! 1. 20 ms Hamming frame, zero padded *symmetrically* to 512 points (96 zeros in front,
//!    openSMILE's `zeroPadSymmetric = 1` default), real FFT.
//! 2. "Resampling" to 11 kHz by an inverse DFT evaluated at 220 points with a 352-point time
//!    base, anti-aliased to bins 1..109 (≈ 3.4 kHz) plus DC — so LPC sees 6 ms of zeros and
//!    the first 14 ms of the windowed frame, band-limited to 3.4 kHz.
//! 3. Single-precision autocorrelation and Durbin recursion, order 11.
//! 4. Roots of `z^11 − a1 z^10 − … − a11` (openSMILE negates the coefficients when it builds
//!    the polynomial), found by Aberth iteration warm-started from the previous frame,
//!    reflected into the unit circle.
//! 5. Every root with non-negative imaginary part and 50 ≤ f ≤ 5450 Hz is a formant
//!    (`f = |arg z|·fs/2π`, `bw = −ln|z|·fs/π`, fs = 11 kHz), sorted by frequency, at most 5.
//!
//! No voicing gate: openSMILE's eGeMAPSv02 LLD output has formants on every frame.
//! [`FormantMode::Physical`] is a conventional estimator for callers who want real formants.

use crate::dsp::shs_pitch::VoiceGeometry;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
use rustfft::num_complex::Complex;
use std::sync::Arc;

/// 20 ms frame at 16 kHz.
pub const FRAME20: usize = 320;
/// LPC order.
pub const LPC_ORDER: usize = 11;
/// Number of formants reported by the LPC stage (openSMILE `nFormants = 5`).
pub const N_FORMANTS: usize = 5;
const TARGET_FS: f64 = 11000.0;
const MIN_F: f64 = 50.0;
const MAX_F: f64 = 5450.0;

/// Formants of one frame: frequencies and bandwidths in Hz, ascending by frequency; 0 = none.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Formants {
    pub freq: [f32; N_FORMANTS],
    pub bandwidth: [f32; N_FORMANTS],
    /// Number of valid formants.
    pub n: usize,
}

/// Hamming window as in openSMILE (`0.54 - 0.46 cos(2πi/(N-1))`).
pub fn hamming_window(n: usize) -> Vec<f32> {
    let nm1 = (n as f64 - 1.0).max(1.0);
    (0..n).map(|i| (0.54 - 0.46 * (2.0 * std::f64::consts::PI * i as f64 / nm1).cos()) as f32).collect()
}

/// Levinson–Durbin recursion. `r` has `p+1` autocorrelation values; writes `a[0..p]` with
/// A(z) = 1 + Σ a[k-1] z^-k. Returns the prediction error, or `None` when `r[0] <= 0` or the
/// recursion becomes unstable.
pub fn levinson(r: &[f64], a: &mut [f64]) -> Option<f64> {
    let p = a.len();
    if r.len() < p + 1 || r[0] <= 0.0 || !r[0].is_finite() {
        return None;
    }
    let mut tmp = [0.0f64; 64];
    if p > tmp.len() {
        return None;
    }
    a.iter_mut().for_each(|x| *x = 0.0);
    let mut err = r[0];
    for i in 0..p {
        let mut acc = r[i + 1];
        for j in 0..i {
            acc += a[j] * r[i - j];
        }
        let k = -acc / err;
        tmp[..i].copy_from_slice(&a[..i]);
        for j in 0..i {
            a[j] = tmp[j] + k * tmp[i - 1 - j];
        }
        a[i] = k;
        err *= 1.0 - k * k;
        if err <= 0.0 || !err.is_finite() {
            return None;
        }
    }
    Some(err)
}

/// Durbin recursion in single precision, operation order as openSMILE's
/// `smileDsp_calcLpcAcf`; writes `a` (A(z) = 1 + Σ a[k-1] z^-k) as f64.
pub fn levinson_f32(r: &[f32], a: &mut [f64]) -> Option<f32> {
    let p = a.len();
    if r.len() < p + 1 || r[0] == 0.0 || !r[0].is_finite() || p > 64 {
        return None;
    }
    let mut af = [0.0f32; 64];
    let mut e = r[0];
    for m in 1..=p {
        let mut sum = r[m];
        for i in 1..m {
            sum += af[i - 1] * r[m - i];
        }
        let k = (-1.0f32 / e) * sum;
        af[m - 1] = k;
        for i in 1..=m / 2 {
            let x = af[i - 1];
            af[i - 1] += k * af[m - i - 1];
            if i < m / 2 || (m & 1) == 1 {
                af[m - i - 1] += k * x;
            }
        }
        e *= 1.0 - k * k;
        if e == 0.0 {
            break;
        }
    }
    if !e.is_finite() {
        return None;
    }
    for (d, s) in a.iter_mut().zip(af.iter()) {
        *d = *s as f64;
    }
    Some(e)
}

/// The first `LPC_ORDER + 1` autocorrelation lags of `x` in single precision. Each lag is
/// summed in ascending sample order, exactly as a lag-by-lag loop would (the LPC stage is
/// ill-conditioned, so the f32 rounding sequence is part of the result); running all lags in
/// one pass over `x` turns twelve serial add chains into independent lanes.
fn autocorr_f32(x: &[f32]) -> [f32; LPC_ORDER + 1] {
    const L: usize = LPC_ORDER + 1;
    let mut r = [0.0f32; L];
    let n = x.len();
    // Head: sample i only contributes to lags 0..=i.
    for i in 0..n.min(L - 1) {
        for lag in 0..=i {
            r[lag] += x[i] * x[i - lag];
        }
    }
    // Body: all lags present; `w` is x[i-L+1..=i], reversed so that w_rev[lag] = x[i - lag].
    for i in (L - 1)..n {
        let w = &x[i + 1 - L..=i];
        for lag in 0..L {
            r[lag] += x[i] * w[L - 1 - lag];
        }
    }
    r
}

/// Squared size of an Aberth correction below which a root counts as converged. Near a simple
/// root the iteration converges cubically, so a correction under 1e-6 leaves an error far below
/// f32 resolution: the reported formants are bit-identical to those at 1e-20 on every WAV of
/// the shared data, with 7 % fewer sweeps.
const ABERTH_TOLERANCE: f64 = 1e-12;

/// Roots of the monic polynomial `z^n + c[0] z^(n-1) + … + c[n-1]` by Aberth–Ehrlich iteration.
/// `roots` (length n) holds the initial guesses on entry (any distinct values) and the roots
/// on exit. Returns false when the iteration did not converge.
pub fn poly_roots_aberth(c: &[f64], roots: &mut [Complex<f64>], max_iter: usize) -> bool {
    let n = c.len();
    if roots.len() != n || n == 0 {
        return false;
    }
    // Root k is only moved at its own step of a sweep, so p(z_k) and p'(z_k) can be evaluated
    // for all roots at the start of the sweep (the same values as evaluating them just before
    // each step): the eleven Horner chains then run side by side instead of back to back.
    let batch = n <= HORNER_LANES;
    let mut pv = [Complex::new(0.0, 0.0); HORNER_LANES];
    let mut dpv = [Complex::new(0.0, 0.0); HORNER_LANES];
    // A root whose correction has fallen below the tolerance is left where it is while the
    // others converge (they still see it in their sums): about half the steps of the last
    // sweeps, and a change in the roots far below f32 resolution.
    let mut settled = [false; HORNER_LANES];
    for _ in 0..max_iter {
        let mut max_corr = 0.0f64;
        if batch {
            horner_batch(c, &roots[..n], &mut pv[..n], &mut dpv[..n]);
        }
        for k in 0..n {
            if batch && settled[k] {
                continue;
            }
            let z = roots[k];
            let (p, dp) = if batch { (pv[k], dpv[k]) } else { horner(c, z) };
            if p.norm_sqr() == 0.0 {
                if batch {
                    settled[k] = true;
                }
                continue;
            }
            let s = if batch { inv_sum_batch(z, roots, k) } else { inv_sum(z, roots, k) };
            // Aberth step w / (1 - w·s) with w = p/p', rewritten as p / (p' - p·s): one complex
            // division instead of two (the same value up to rounding).
            let den = dp - p * s;
            let dn = den.norm_sqr();
            let corr = if dn > 0.0 { cdiv(p, den, dn) } else { p / dp };
            if !corr.re.is_finite() || !corr.im.is_finite() {
                return false;
            }
            roots[k] = z - corr;
            let m = corr.norm_sqr();
            if m > max_corr {
                max_corr = m;
            }
            if batch && m < ABERTH_TOLERANCE {
                settled[k] = true;
            }
        }
        if max_corr < ABERTH_TOLERANCE {
            return true;
        }
    }
    false
}

/// p(z) and p'(z) of the monic polynomial with coefficients `c` (Horner).
#[inline(always)]
fn horner(c: &[f64], z: Complex<f64>) -> (Complex<f64>, Complex<f64>) {
    let mut p = Complex::new(1.0, 0.0);
    let mut dp = Complex::new(0.0, 0.0);
    for &ci in c {
        dp = dp * z + p;
        p = p * z + ci;
    }
    (p, dp)
}

/// Points evaluated together by [`horner_batch`] (the LPC order 11 fits; larger polynomials
/// fall back to [`horner`]).
const HORNER_LANES: usize = 12;

/// [`horner`] at every point of `z` (`z.len() <= HORNER_LANES`): the same operations per point
/// (num_complex's multiply and add, written out), on split real/imaginary lanes so that the
/// points run side by side in SIMD registers.
#[inline(always)]
fn horner_batch(c: &[f64], z: &[Complex<f64>], p: &mut [Complex<f64>], dp: &mut [Complex<f64>]) {
    const L: usize = HORNER_LANES;
    let (mut zr, mut zi) = ([0.0f64; L], [0.0f64; L]);
    for (k, zk) in z.iter().take(L).enumerate() {
        zr[k] = zk.re;
        zi[k] = zk.im;
    }
    let (mut pr, mut pi) = ([1.0f64; L], [0.0f64; L]);
    let (mut dr, mut di) = ([0.0f64; L], [0.0f64; L]);
    for &ci in c {
        for k in 0..L {
            let (r, i) = (pr[k], pi[k]);
            let (a, b) = (dr[k], di[k]);
            dr[k] = (a * zr[k] - b * zi[k]) + r;
            di[k] = (a * zi[k] + b * zr[k]) + i;
            pr[k] = (r * zr[k] - i * zi[k]) + ci;
            pi[k] = r * zi[k] + i * zr[k];
        }
    }
    for k in 0..z.len().min(L) {
        p[k] = Complex::new(pr[k], pi[k]);
        dp[k] = Complex::new(dr[k], di[k]);
    }
}

/// Σ_{j≠k} 1/(z − z_j) in j order (`1/d = conj(d)/|d|²`: one division, not num_complex's two;
/// coincident roots are skipped).
#[inline(always)]
fn inv_sum(z: Complex<f64>, roots: &[Complex<f64>], k: usize) -> Complex<f64> {
    let mut s = Complex::new(0.0, 0.0);
    for &zj in roots[..k].iter().chain(&roots[k + 1..]) {
        let d = z - zj;
        let m = d.norm_sqr();
        if m > 0.0 {
            let rm = 1.0 / m;
            s.re += d.re * rm;
            s.im -= d.im * rm;
        }
    }
    s
}

/// [`inv_sum`] for `roots.len() <= HORNER_LANES`: the reciprocals are independent, so they are
/// computed side by side first (SIMD divisions); the sum then runs in the same j order. A
/// coincident root gets weight 0 instead of being skipped, which adds ±0 and leaves the sum as it is.
#[inline(always)]
fn inv_sum_batch(z: Complex<f64>, roots: &[Complex<f64>], k: usize) -> Complex<f64> {
    const L: usize = HORNER_LANES;
    let (mut dr, mut di, mut rm) = ([0.0f64; L], [0.0f64; L], [0.0f64; L]);
    let mut m = 0usize;
    for (t, &zj) in roots[..k].iter().chain(&roots[k + 1..]).enumerate().take(L) {
        dr[t] = z.re - zj.re;
        di[t] = z.im - zj.im;
        m = t + 1;
    }
    for t in 0..L {
        let q = dr[t] * dr[t] + di[t] * di[t];
        rm[t] = if q > 0.0 { 1.0 / q } else { 0.0 };
    }
    let mut s = Complex::new(0.0, 0.0);
    for t in 0..m {
        s.re += dr[t] * rm[t];
        s.im -= di[t] * rm[t];
    }
    s
}

/// `a / b` given `|b|²`, with a single real division.
#[inline(always)]
fn cdiv(a: Complex<f64>, b: Complex<f64>, b_norm_sqr: f64) -> Complex<f64> {
    let r = 1.0 / b_norm_sqr;
    Complex::new((a.re * b.re + a.im * b.im) * r, (a.im * b.re - a.re * b.im) * r)
}

fn init_roots(roots: &mut [Complex<f64>]) {
    let n = roots.len();
    for (k, r) in roots.iter_mut().enumerate() {
        let ang = 2.0 * std::f64::consts::PI * (k as f64 + 0.25) / n as f64 + 0.1;
        *r = Complex::from_polar(0.9, ang);
    }
}

/// Streaming LPC formant tracker; one call per 10 ms frame, no allocation per frame.
pub struct FormantLpc {
    window: Vec<f32>,
    fwd: Arc<dyn RealToComplex<f32>>,
    inv: Arc<dyn ComplexToReal<f32>>,
    tin: Vec<f32>,
    spec: Vec<Complex<f32>>,
    rspec: Vec<Complex<f32>>,
    rout: Vec<f32>,
    scratch_f: Vec<Complex<f32>>,
    scratch_i: Vec<Complex<f32>>,
    /// The inverse DFT as openSMILE's `smileDsp_irdft` evaluates it, for rates where its time
    /// base is not a whole number of points (e.g. 234.67 at 48 kHz) and no FFT fits.
    direct: Option<DirectIrdft>,
    n_out: usize,
    n_bins: usize,
    fs: f64,
    roots: Vec<Complex<f64>>,
    warm: bool,
    /// LPC coefficients of the last frame (A(z) = 1 + Σ a_k z^-k).
    pub lpc: [f64; LPC_ORDER],
    mode: FormantMode,
}

/// Which formant estimator [`FormantLpc`] runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum FormantMode {
    /// Bug-compatible with openSMILE 2.6 eGeMAPSv02 (band limit ≈ 3.4 kHz from its
    /// anti-aliased inverse DFT, root polynomial `z^p − Σ a_k z^(p−k)`); use this for
    /// `F{1,2,3}frequency_sma3nz` etc.
    #[default]
    OpenSmile,
    /// Textbook LPC formants: band limit 5.5 kHz, poles of 1/A(z). Accurate on synthetic
    /// vowels (F1–F3 within a few %), but not what openSMILE reports.
    Physical,
}

impl Default for FormantLpc {
    fn default() -> Self {
        Self::new()
    }
}

/// `out[i] = X[0] + Σ_{k=1}^{K-1} (Re X[k]·cos 2πki/nd + Im' X[k]·sin 2πki/nd)` with Ooura's sign
/// convention (`Im' = −Im` of a forward FFT), in single precision and openSMILE's order.
struct DirectIrdft {
    /// Row `i`: cos and sin of `2πki/nd` for k = 1..K, interleaved.
    table: Vec<f32>,
    bins: usize,
}

impl DirectIrdft {
    fn new(n_out: usize, bins: usize, nd: f64) -> Self {
        let mut table = Vec::with_capacity(n_out * 2 * bins.saturating_sub(1));
        for i in 0..n_out {
            for k in 1..bins {
                let a = 2.0 * std::f64::consts::PI * (k * i) as f64 / nd;
                table.push(a.cos() as f32);
                table.push(a.sin() as f32);
            }
        }
        DirectIrdft { table, bins }
    }

    fn eval(&self, spec: &[Complex<f32>], out: &mut [f32]) {
        let row = 2 * self.bins.saturating_sub(1);
        for (o, cs) in out.iter_mut().zip(self.table.chunks_exact(row.max(1))) {
            let mut acc = spec[0].re;
            for (c, x) in cs.chunks_exact(2).zip(&spec[1..self.bins]) {
                acc += x.re * c[0];
                acc += -x.im * c[1];
            }
            *o = acc;
        }
    }
}

impl FormantLpc {
    pub fn new() -> Self {
        Self::with_mode(FormantMode::OpenSmile)
    }

    pub fn with_mode(mode: FormantMode) -> Self {
        Self::with_geometry(&VoiceGeometry::default_16k(), mode)
    }

    /// The estimator for the 20 ms frames of `g`.
    pub fn with_geometry(g: &VoiceGeometry, mode: FormantMode) -> Self {
        let mut planner = RealFftPlanner::<f32>::new();
        let fwd = planner.plan_fft_forward(g.fft20);
        // openSMILE's cSpecResample rounds the output to whole samples of the unpadded 20 ms
        // frame (220 at 11 kHz) and adjusts the ratio to match: the time base of its inverse
        // DFT is then fft20 · 220 / frame20 points (352 at 16 kHz, 234.67 at 48 kHz) and the
        // effective rate 11 kHz · (rounding).
        let fl = g.frame20;
        let n_out = (fl as f64 * TARGET_FS / g.fs).round().max(1.0) as usize; // 220
        let nd_exact = g.fft20 as f64 * n_out as f64 / fl as f64;
        let nd = nd_exact.round() as usize;
        let whole = (nd_exact - nd as f64).abs() < 1e-9;
        let inv = planner.plan_fft_inverse(nd.max(2));
        let tin = fwd.make_input_vec();
        let spec = fwd.make_output_vec();
        let rspec = inv.make_input_vec();
        let rout = inv.make_output_vec();
        let scratch_f = fwd.make_scratch_vec();
        let scratch_i = inv.make_scratch_vec();
        // smileDsp_irdft with anti-aliasing sums bins below min(fft20, n_out)/2 (even-rounded)
        let n_bins = if mode == FormantMode::OpenSmile { g.fft20.min(n_out) / 2 } else { (nd_exact / 2.0) as usize };
        let n_bins = n_bins.min(g.fft20 / 2 + 1);
        FormantLpc {
            window: hamming_window(fl),
            fwd,
            inv,
            tin,
            spec,
            rspec,
            rout,
            scratch_f,
            scratch_i,
            direct: (!whole).then(|| DirectIrdft::new(n_out, n_bins, nd_exact)),
            n_out,
            n_bins,
            fs: g.fs * nd_exact / g.fft20 as f64,
            roots: vec![Complex::new(0.0, 0.0); LPC_ORDER],
            warm: false,
            lpc: [0.0; LPC_ORDER],
            mode,
        }
    }

    /// Processes one 20 ms frame (320 samples at 16 kHz; missing samples are zeros).
    pub fn process(&mut self, frame: &[f32]) -> Formants {
        let mut out = Formants::default();
        // openSMILE's cTransformFFT pads symmetrically by default (zeroPadSymmetric = 1): the
        // 320 windowed samples sit at offset 96 of the 512-point buffer. The resampler then
        // evaluates only the first 220 samples (20 ms) of that buffer at 11 kHz, i.e. 6 ms of
        // zeros followed by the first 14 ms of the frame.
        let wl = self.window.len();
        let pad = if self.mode == FormantMode::OpenSmile { (self.tin.len() - wl) / 2 } else { 0 };
        for v in self.tin.iter_mut() {
            *v = 0.0;
        }
        for i in 0..wl.min(frame.len()) {
            self.tin[pad + i] = frame[i] * self.window[i];
        }
        if self.fwd.process_with_scratch(&mut self.tin, &mut self.spec, &mut self.scratch_f).is_err() {
            return out;
        }
        // openSMILE's smileDsp_irdft with anti-aliasing uses bins 1..kMax/2-1 where
        // kMax = min(512, 220) = 220, i.e. up to 109 · 31.25 Hz ≈ 3.4 kHz, and the DC bin
        // with weight 1 (a real inverse FFT counts the other bins twice, so DC is doubled here).
        if let Some(direct) = &self.direct {
            direct.eval(&self.spec, &mut self.rout[..self.n_out]);
        } else {
            for (k, v) in self.rspec.iter_mut().enumerate() {
                *v =
                    if k > 0 && k < self.n_bins && k < self.spec.len() { self.spec[k] } else { Complex::new(0.0, 0.0) };
            }
            self.rspec[0] = Complex::new(self.spec[0].re * 2.0, 0.0);
            if self.inv.process_with_scratch(&mut self.rspec, &mut self.rout, &mut self.scratch_i).is_err() {
                return out;
            }
        }
        if self.mode == FormantMode::Physical {
            for i in (1..self.n_out).rev() {
                self.rout[i] -= 0.9 * self.rout[i - 1];
            }
        }
        let x = &self.rout[..self.n_out];
        // openSMILE computes the autocorrelation and the Durbin recursion in single precision;
        // the band-limited input makes the normal equations ill-conditioned, so precision
        // matters for reproducing its formants.
        let r = autocorr_f32(x);
        if levinson_f32(&r, &mut self.lpc).is_none() {
            self.warm = false;
            return out;
        }
        if !self.warm {
            init_roots(&mut self.roots);
        }
        // openSMILE builds the root polynomial as z^p - a1 z^(p-1) - ... - ap from the
        // Durbin coefficients of A(z) = 1 + a1 z^-1 + ...; reproduced here (it explains the
        // large bandwidths in its output).
        let mut coef = self.lpc;
        if self.mode == FormantMode::OpenSmile {
            for c in coef.iter_mut() {
                *c = -*c;
            }
        }
        let mut ok = poly_roots_aberth(&coef, &mut self.roots, 80);
        if !ok && self.warm {
            init_roots(&mut self.roots);
            ok = poly_roots_aberth(&coef, &mut self.roots, 200);
        }
        self.warm = ok;
        if !ok {
            return out;
        }
        let t = 1.0 / self.fs;
        let mut n = 0usize;
        for z in self.roots.iter() {
            let mut z = *z;
            let m2 = z.norm_sqr();
            if m2 > 1.0 {
                z /= m2; // 1 / conj(z)
            }
            if z.im < 0.0 {
                continue;
            }
            let f = z.im.atan2(z.re).abs() / (2.0 * std::f64::consts::PI * t);
            if (MIN_F..=MAX_F).contains(&f) && n < N_FORMANTS {
                out.freq[n] = f as f32;
                out.bandwidth[n] = (-(z.norm().ln()) / (std::f64::consts::PI * t)) as f32;
                n += 1;
            }
        }
        // sort ascending by frequency
        for i in 0..n {
            for j in i + 1..n {
                if out.freq[j] < out.freq[i] {
                    out.freq.swap(i, j);
                    out.bandwidth.swap(i, j);
                }
            }
        }
        out.n = n;
        // keep the warm start away from exact conjugate symmetry problems
        for z in self.roots.iter_mut() {
            if z.im.abs() < 1e-6 {
                z.im += 1e-4;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roots_of_quadratic_product() {
        // (z^2 - 1)(z^2 + 1) = z^4 - 1
        let c = [0.0, 0.0, 0.0, -1.0];
        let mut r = vec![Complex::new(0.0, 0.0); 4];
        init_roots(&mut r);
        assert!(poly_roots_aberth(&c, &mut r, 100));
        for z in r {
            assert!((z.norm() - 1.0).abs() < 1e-9);
        }
    }

    #[test]
    fn batched_horner_and_autocorrelation_match_the_serial_forms() {
        let c = [0.3, -1.2, 0.05, 0.7, -0.4, 0.11, 0.9, -0.02, 0.33, -0.6, 0.2];
        let mut z = vec![Complex::new(0.0, 0.0); c.len()];
        init_roots(&mut z);
        let (mut p, mut dp) = (vec![Complex::new(0.0, 0.0); c.len()], vec![Complex::new(0.0, 0.0); c.len()]);
        horner_batch(&c, &z, &mut p, &mut dp);
        for k in 0..c.len() {
            assert_eq!(horner(&c, z[k]), (p[k], dp[k]));
        }
        for k in 0..z.len() {
            assert_eq!(inv_sum(z[0] * 0.7, &z, k), inv_sum_batch(z[0] * 0.7, &z, k));
        }
        let x: Vec<f32> = (0..220).map(|i| (i as f32 * 0.37).sin() * 0.3 + (i as f32 * 0.011).cos() * 0.01).collect();
        let r = autocorr_f32(&x);
        for (lag, &v) in r.iter().enumerate() {
            let mut s = 0.0f32;
            for i in lag..x.len() {
                s += x[i] * x[i - lag];
            }
            assert_eq!(v.to_bits(), s.to_bits(), "lag {lag}");
        }
    }

    #[test]
    fn levinson_ar1() {
        let r = [1.0, 0.5, 0.25];
        let mut a = [0.0; 2];
        levinson(&r, &mut a).unwrap();
        assert!((a[0] + 0.5).abs() < 1e-12 && a[1].abs() < 1e-12);
    }
}
