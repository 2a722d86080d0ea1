//! Frequency scales and triangular filterbanks (HTK / openSMILE `cMelspec` style).

/// A perceptual frequency scale.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FreqScale {
    /// HTK mel: `1127 ln(1 + f/700)`.
    Mel,
    /// openSMILE's Bark (Traunmüller 1990 with low/high corrections).
    Bark,
    /// Schroeder's Bark `6 asinh(f/600)`.
    BarkSchroeder,
    /// Linear (Hz).
    Linear,
}

impl FreqScale {
    /// Hz to this scale.
    pub fn from_hz(self, f: f64) -> f64 {
        match self {
            FreqScale::Mel => 1127.0 * (1.0 + f / 700.0).ln(),
            FreqScale::Bark => {
                let z = 26.81 * f / (1960.0 + f) - 0.53;
                if z < 2.0 {
                    z + 0.15 * (2.0 - z)
                } else if z > 20.1 {
                    z + 0.22 * (z - 20.1)
                } else {
                    z
                }
            }
            FreqScale::BarkSchroeder => 6.0 * (f / 600.0).asinh(),
            FreqScale::Linear => f,
        }
    }

    /// This scale to Hz.
    pub fn to_hz(self, z: f64) -> f64 {
        match self {
            FreqScale::Mel => 700.0 * ((z / 1127.0).exp() - 1.0),
            FreqScale::Bark => {
                let z0 = if z < 2.0 {
                    (z - 0.3) / 0.85
                } else if z > 20.1 {
                    (z + 4.422) / 1.22
                } else {
                    z
                };
                1960.0 * (z0 + 0.53) / (26.28 - z0)
            }
            FreqScale::BarkSchroeder => 600.0 * (z / 6.0).sinh(),
            FreqScale::Linear => z,
        }
    }
}

/// A bank of triangular filters equally spaced on `scale` between `lo_hz` and `hi_hz`
/// (`n_bands + 2` edge points; band `b` rises from edge `b` to `b+1` and falls to `b+2`),
/// applied to a spectrum of `n_bins = fft_len/2 + 1` bins. Weights are computed on the warped
/// scale as in HTK. Stored sparsely: no allocation when applied.
#[derive(Debug, Clone)]
pub struct TriangularFilterbank {
    scale: FreqScale,
    centres_hz: Vec<f64>,
    /// Per band: first bin and weights.
    bands: Vec<(usize, Vec<f32>)>,
}

impl TriangularFilterbank {
    /// Builds the filterbank. `hi_hz` is clamped to Nyquist.
    pub fn new(n_bands: usize, fft_len: usize, sample_rate: f64, lo_hz: f64, hi_hz: f64, scale: FreqScale) -> Self {
        let nyq = sample_rate / 2.0;
        let hi_hz = if hi_hz <= 0.0 || hi_hz > nyq { nyq } else { hi_hz };
        let lo_hz = lo_hz.clamp(0.0, hi_hz);
        let zlo = scale.from_hz(lo_hz);
        let zhi = scale.from_hz(hi_hz);
        let step = (zhi - zlo) / (n_bands + 1) as f64;
        let edges: Vec<f64> = (0..n_bands + 2).map(|i| zlo + step * i as f64).collect();
        let n_bins = fft_len / 2 + 1;
        let bin_hz = sample_rate / fft_len.max(1) as f64;
        let warped: Vec<f64> = (0..n_bins).map(|k| scale.from_hz(k as f64 * bin_hz)).collect();
        let mut bands = Vec::with_capacity(n_bands);
        for b in 0..n_bands {
            let (l, c, h) = (edges[b], edges[b + 1], edges[b + 2]);
            let mut first = None;
            let mut w = Vec::new();
            for (k, &z) in warped.iter().enumerate() {
                let k_hz = k as f64 * bin_hz;
                if k_hz < lo_hz || k_hz > hi_hz {
                    continue;
                }
                let v = if z > l && z <= c {
                    (z - l) / (c - l)
                } else if z > c && z < h {
                    (h - z) / (h - c)
                } else {
                    0.0
                };
                if v > 0.0 {
                    if first.is_none() {
                        first = Some(k);
                    }
                    if let Some(f0) = first {
                        w.resize(k - f0, 0.0);
                        w.push(v as f32);
                    }
                }
            }
            bands.push((first.unwrap_or(0), w));
        }
        let centres_hz = (0..n_bands).map(|b| scale.to_hz(edges[b + 1])).collect();
        Self { scale, centres_hz, bands }
    }

    /// Number of bands.
    pub fn n_bands(&self) -> usize {
        self.bands.len()
    }

    /// Scale used.
    pub fn scale(&self) -> FreqScale {
        self.scale
    }

    /// Band centre frequencies in Hz.
    pub fn centres_hz(&self) -> &[f64] {
        &self.centres_hz
    }

    /// Applies the filterbank to `spec` (magnitude or power), writing `n_bands` values.
    pub fn apply(&self, spec: &[f32], out: &mut [f32]) {
        for ((first, w), o) in self.bands.iter().zip(out.iter_mut()) {
            let s = spec.get(*first..).unwrap_or(&[]);
            *o = w.iter().zip(s).map(|(a, b)| a * b).sum();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scales_roundtrip() {
        for s in [FreqScale::Mel, FreqScale::Bark, FreqScale::BarkSchroeder] {
            for f in [50.0, 300.0, 1000.0, 4000.0, 7900.0] {
                assert!((s.to_hz(s.from_hz(f)) - f).abs() < 1e-6 * f.max(1.0), "{s:?} {f}");
            }
        }
        assert!((FreqScale::Mel.from_hz(700.0) - 1127.0 * 2f64.ln()).abs() < 1e-9);
    }

    #[test]
    fn triangles_partition_of_unity_inside() {
        let fb = TriangularFilterbank::new(26, 512, 16000.0, 20.0, 8000.0, FreqScale::Mel);
        // flat spectrum: inside the range, adjacent triangles sum to 1 per bin
        let mut total = vec![0.0f32; 257];
        for (first, w) in &fb.bands {
            for (j, v) in w.iter().enumerate() {
                total[first + j] += v;
            }
        }
        let (c0, c1) = (fb.centres_hz()[0] / 31.25, fb.centres_hz()[25] / 31.25);
        for (k, t) in total.iter().enumerate().take(c1.floor() as usize + 1).skip(c0.ceil() as usize) {
            assert!((t - 1.0).abs() < 1e-5, "bin {k}: {t}");
        }
    }
}
