//! Spectral shape descriptors as in openSMILE's `cSpectral` (eGeMAPS): alpha ratio,
//! Hammarberg index, spectral slopes of bands, spectral flux.

/// Inclusive bin range `[lo, hi]` covering `lo_hz..=hi_hz` (bins at `k * bin_hz`), clamped.
pub fn band_bins(lo_hz: f64, hi_hz: f64, bin_hz: f64, n_bins: usize) -> (usize, usize) {
    if n_bins == 0 || bin_hz <= 0.0 {
        return (0, 0);
    }
    let lo = (lo_hz / bin_hz).ceil().max(0.0) as usize;
    let hi = ((hi_hz / bin_hz).floor().max(0.0) as usize).min(n_bins - 1);
    (lo.min(hi), hi)
}

fn db(ratio: f64) -> f32 {
    if ratio > 0.0 && ratio.is_finite() {
        (10.0 * ratio.log10()) as f32
    } else {
        0.0
    }
}

/// Alpha ratio in dB: energy in `low` band over energy in `high` band of a power spectrum
/// (eGeMAPS: 50–1000 Hz over 1–5 kHz). 0 when either band is empty or silent.
pub fn alpha_ratio(power: &[f32], bin_hz: f64, low: (f64, f64), high: (f64, f64)) -> f32 {
    let (a, b) = band_bins(low.0, low.1, bin_hz, power.len());
    let (c, d) = band_bins(high.0, high.1, bin_hz, power.len());
    let lo: f64 = power[a..=b].iter().map(|&v| v as f64).sum();
    let hi: f64 = power[c..=d].iter().map(|&v| v as f64).sum();
    if hi > 0.0 {
        db(lo / hi)
    } else {
        0.0
    }
}

/// Hammarberg index in dB: strongest bin in `low` over strongest bin in `high`
/// (eGeMAPS: 0–2 kHz over 2–5 kHz) of a power spectrum.
pub fn hammarberg_index(power: &[f32], bin_hz: f64, low: (f64, f64), high: (f64, f64)) -> f32 {
    let (a, b) = band_bins(low.0, low.1, bin_hz, power.len());
    let (c, d) = band_bins(high.0, high.1, bin_hz, power.len());
    let lo = power[a..=b].iter().fold(0.0f32, |m, &v| m.max(v)) as f64;
    let hi = power[c..=d].iter().fold(0.0f32, |m, &v| m.max(v)) as f64;
    if hi > 0.0 {
        db(lo / hi)
    } else {
        0.0
    }
}

/// Least-squares slope of `values[k]` against frequency `k * bin_hz` over the bins of
/// `lo_hz..=hi_hz` (units of `values` per Hz).
pub fn band_slope(values: &[f32], bin_hz: f64, lo_hz: f64, hi_hz: f64) -> f32 {
    let (a, b) = band_bins(lo_hz, hi_hz, bin_hz, values.len());
    let n = (b + 1 - a) as f64;
    if b <= a {
        return 0.0;
    }
    let (mut sx, mut sy, mut sxx, mut sxy) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for (k, &v) in values.iter().enumerate().take(b + 1).skip(a) {
        let x = k as f64 * bin_hz;
        let y = v as f64;
        sx += x;
        sy += y;
        sxx += x * x;
        sxy += x * y;
    }
    let den = n * sxx - sx * sx;
    if den.abs() < 1e-30 {
        0.0
    } else {
        ((n * sxy - sx * sy) / den) as f32
    }
}

/// The spectral slope of a band as openSMILE's `cSpectral` computes it (`slopes[] = lo-hi`,
/// no frequency axis, `oldSlopeScale = 0`): bins `floor(lo/Δf) ..= floor(hi/Δf)`, the edge bins
/// weighted by how much of them lies in the band (a weight of 0 counts as 1), and the
/// least-squares formula with `N = hi/Δf − lo/Δf` — one less than the number of bins summed.
/// That last quirk makes the result depend on the spectrum's level as well as its shape (a
/// constant `c` added to every bin changes it by `−c·Σf / (N·Σf² − (Σf)²)`), which is why
/// eGeMAPS slopes are strongly positive in quiet frames of a dB spectrum.
pub fn opensmile_band_slope(values: &[f32], bin_hz: f64, lo_hz: f64, hi_hz: f64) -> f32 {
    if values.is_empty() || bin_hz <= 0.0 {
        return 0.0;
    }
    let last = values.len() - 1;
    let (idx_l, idx_r) = (lo_hz / bin_hz, hi_hz / bin_hz);
    let mut w_l = idx_l.ceil() - idx_l;
    let mut w_r = idx_r - idx_r.floor();
    if w_l == 0.0 {
        w_l = 1.0;
    }
    if w_r == 0.0 {
        w_r = 1.0;
    }
    let (mut il, mut ir) = (idx_l.floor().max(0.0) as usize, idx_r.floor().max(0.0) as usize);
    if il > last {
        (il, ir, w_l, w_r) = (last, last, 0.0, 0.0);
    }
    if ir > last {
        (ir, w_r) = (last, 1.0);
    }
    let n = idx_r - idx_l;
    let y = |k: usize| values[k] as f64;
    let (mut sf, mut s2f) = (il as f64 * w_l, (il as f64 * w_l).powi(2));
    let (mut sum_a, mut sum_b) = (il as f64 * w_l * y(il), w_l * y(il));
    for k in il + 1..ir {
        let f = k as f64;
        s2f += f * f;
        sf += f;
        sum_a += f * y(k);
        sum_b += y(k);
    }
    let fr = ir as f64 * w_r;
    s2f += fr * fr;
    sf += fr;
    sum_a += fr * y(ir);
    sum_b += w_r * y(ir);
    let (s2f, sf, sum_a) = (s2f * bin_hz * bin_hz, sf * bin_hz, sum_a * bin_hz);
    let den = n * s2f - sf * sf;
    if den == 0.0 {
        0.0
    } else {
        ((n * sum_a - sf * sum_b) / den) as f32
    }
}

/// Spectral flux between consecutive frames: `Σ_k (X_t[k]/‖X_t‖ − X_{t−1}[k]/‖X_{t−1}‖)²`
/// with `‖·‖` the L2 norm over the bins used (or unnormalised when `normalise` is false).
/// The first frame gives 0. Keeps the previous spectrum; no allocation per frame.
#[derive(Debug, Clone)]
pub struct SpectralFlux {
    prev: Vec<f32>,
    have_prev: bool,
    normalise: bool,
}

impl SpectralFlux {
    /// Flux over `n_bins` bins.
    pub fn new(n_bins: usize, normalise: bool) -> Self {
        Self { prev: vec![0.0; n_bins], have_prev: false, normalise }
    }

    /// Forgets the previous frame.
    pub fn reset(&mut self) {
        self.have_prev = false;
    }

    /// Flux of `spec` against the previous call's spectrum.
    pub fn compute(&mut self, spec: &[f32]) -> f32 {
        let n = spec.len().min(self.prev.len());
        let norm = |s: &[f32]| -> f64 {
            let e: f64 = s.iter().map(|&v| (v as f64) * (v as f64)).sum();
            if e > 0.0 {
                e.sqrt()
            } else {
                1.0
            }
        };
        let (nc, np) = if self.normalise { (norm(&spec[..n]), norm(&self.prev[..n])) } else { (1.0, 1.0) };
        let out = if self.have_prev {
            spec[..n]
                .iter()
                .zip(&self.prev[..n])
                .map(|(&c, &p)| {
                    let d = c as f64 / nc - p as f64 / np;
                    d * d
                })
                .sum::<f64>() as f32
        } else {
            0.0
        };
        self.prev[..n].copy_from_slice(&spec[..n]);
        self.have_prev = true;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slope_of_line() {
        let v: Vec<f32> = (0..100).map(|k| 3.0 - 0.01 * (k as f32 * 31.25)).collect();
        let s = band_slope(&v, 31.25, 0.0, 500.0);
        assert!((s + 0.01).abs() < 1e-5, "{s}");
    }

    #[test]
    fn opensmile_slope_counts_one_bin_less() {
        // 0–500 Hz at 31.25 Hz: 17 bins summed, N = 16 in the formula. A flat spectrum at level
        // c then has slope −c·Σf / (16·Σf² − (Σf)²), not 0.
        let f: Vec<f64> = (0..=16).map(|k| k as f64 * 31.25).collect();
        let (sf, s2f) = (f.iter().sum::<f64>(), f.iter().map(|x| x * x).sum::<f64>());
        for c in [-60.0f32, 0.0, 20.0] {
            let flat = vec![c; 257];
            let want = -(c as f64) * sf / (16.0 * s2f - sf * sf);
            let got = opensmile_band_slope(&flat, 31.25, 0.0, 500.0) as f64;
            assert!((got - want).abs() < 1e-9, "c {c}: {got} vs {want}");
        }
        // A line y = 3 − 0.01 f: the same bias plus a slope near −0.01·17/16.
        let line: Vec<f32> = (0..257).map(|k| 3.0 - 0.01 * (k as f32 * 31.25)).collect();
        let (sy, sfy) =
            (f.iter().map(|x| 3.0 - 0.01 * x).sum::<f64>(), f.iter().map(|x| x * (3.0 - 0.01 * x)).sum::<f64>());
        let want = (16.0 * sfy - sf * sy) / (16.0 * s2f - sf * sf);
        assert!((opensmile_band_slope(&line, 31.25, 0.0, 500.0) as f64 - want).abs() < 1e-7);
        // A band edge inside a bin weights that bin: 50 Hz is 1.6 bins, so bin 1 counts 0.4
        // (its frequency too), and N = 16 − 1.6.
        let mut bump = vec![0.0f32; 257];
        bump[1] = 10.0;
        let b = 31.25;
        let ks = (2..16).map(|k| k as f64);
        let sf = (0.4 + ks.clone().sum::<f64>() + 16.0) * b;
        let s2f = (0.16 + ks.map(|k| k * k).sum::<f64>() + 256.0) * b * b;
        let (sum_a, sum_b, n) = (0.4 * 10.0 * b, 0.4 * 10.0, 14.4);
        let want = (n * sum_a - sf * sum_b) / (n * s2f - sf * sf);
        assert!((opensmile_band_slope(&bump, b, 50.0, 500.0) as f64 - want).abs() < 1e-9);
    }

    #[test]
    fn alpha_and_hammarberg_flat() {
        let p = vec![1.0f32; 257];
        let bin = 31.25;
        // flat: alpha = 10 log10(n_low / n_high)
        let (a, b) = band_bins(50.0, 1000.0, bin, 257);
        let (c, d) = band_bins(1000.0, 5000.0, bin, 257);
        let expect = 10.0 * ((b - a + 1) as f64 / (d - c + 1) as f64).log10();
        assert!((alpha_ratio(&p, bin, (50.0, 1000.0), (1000.0, 5000.0)) as f64 - expect).abs() < 1e-4);
        assert!(hammarberg_index(&p, bin, (0.0, 2000.0), (2000.0, 5000.0)).abs() < 1e-6);
    }

    #[test]
    fn flux_zero_for_repeated_frame() {
        let mut f = SpectralFlux::new(4, true);
        assert_eq!(f.compute(&[1.0, 2.0, 3.0, 4.0]), 0.0);
        assert!(f.compute(&[2.0, 4.0, 6.0, 8.0]).abs() < 1e-9);
        assert!(f.compute(&[8.0, 0.0, 0.0, 0.0]) > 0.1);
    }
}
