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
    for k in a..=b {
        let x = k as f64 * bin_hz;
        let y = values[k] as f64;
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
