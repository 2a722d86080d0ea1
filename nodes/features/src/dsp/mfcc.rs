//! Log filterbank energies and MFCC (HTK / openSMILE `cMfcc`: DCT-II with `sqrt(2/N)`,
//! sinusoidal lifter `1 + L/2 sin(πi/L)`).

/// MFCC from filterbank energies. No allocation per frame.
#[derive(Debug, Clone)]
pub struct Mfcc {
    n_bands: usize,
    first: usize,
    /// Row-major `(last-first+1) × n_bands` DCT × lifter matrix.
    dct: Vec<f32>,
    floor: f32,
    log_buf: Vec<f32>,
}

impl Mfcc {
    /// Coefficients `first..=last` (0 = energy-like c0) from `n_bands` bands with cepstral
    /// lifter `lifter` (0 = none). Band values below `floor` are floored before the log
    /// (openSMILE uses 1e-8 for `cMfcc`).
    pub fn new(n_bands: usize, first: usize, last: usize, lifter: f64, floor: f32) -> Self {
        let last = last.max(first);
        let mut dct = Vec::with_capacity((last - first + 1) * n_bands);
        let nb = n_bands.max(1) as f64;
        for i in first..=last {
            let lift =
                if lifter > 0.0 { 1.0 + lifter / 2.0 * (std::f64::consts::PI * i as f64 / lifter).sin() } else { 1.0 };
            for j in 0..n_bands {
                let c = (2.0 / nb).sqrt() * (std::f64::consts::PI * i as f64 * (j as f64 + 0.5) / nb).cos();
                dct.push((c * lift) as f32);
            }
        }
        Self { n_bands, first, dct, floor, log_buf: vec![0.0; n_bands] }
    }

    /// Number of coefficients produced.
    pub fn n_coeffs(&self) -> usize {
        self.dct.len() / self.n_bands.max(1)
    }

    /// Index of the first coefficient.
    pub fn first(&self) -> usize {
        self.first
    }

    /// Computes the coefficients from filterbank energies `bands` into `out`.
    pub fn compute(&mut self, bands: &[f32], out: &mut [f32]) {
        for (l, &b) in self.log_buf.iter_mut().zip(bands) {
            *l = b.max(self.floor).ln();
        }
        for (row, o) in self.dct.chunks(self.n_bands.max(1)).zip(out.iter_mut()) {
            *o = row.iter().zip(&self.log_buf).map(|(a, b)| a * b).sum();
        }
    }
}

/// Natural-log filterbank energies (floored), e.g. the 27 log-mel bands.
pub fn log_bands(bands: &[f32], floor: f32, out: &mut [f32]) {
    for (o, &b) in out.iter_mut().zip(bands) {
        *o = b.max(floor).ln();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dsp::mel::{FreqScale, TriangularFilterbank};
    use crate::dsp::spectrum::Spectrum;
    use crate::dsp::window::{window_f32, WindowKind};

    /// Pure tone: filterbank + MFCC against a direct (naive DFT, explicit triangle) computation.
    #[test]
    fn pure_tone_mel_and_mfcc_match_direct_computation() {
        let sr = 16000.0;
        let n = 400;
        let nfft = 512;
        let f0 = 1000.0;
        let win = window_f32(WindowKind::Hamming, n);
        let frame: Vec<f32> =
            (0..n).map(|i| (2.0 * std::f64::consts::PI * f0 * i as f64 / sr).sin() as f32 * win[i]).collect();
        let mut sp = Spectrum::new(nfft);
        let mut pow = vec![0.0f32; sp.n_bins()];
        sp.power(&frame, &mut pow);
        let fb = TriangularFilterbank::new(26, nfft, sr, 20.0, 8000.0, FreqScale::Mel);
        let mut mel = vec![0.0f32; 26];
        fb.apply(&pow, &mut mel);
        // direct
        let mel_of = |f: f64| 1127.0 * (1.0 + f / 700.0).ln();
        let (zl, zh) = (mel_of(20.0), mel_of(8000.0));
        let edge = |i: usize| zl + (zh - zl) * i as f64 / 27.0;
        let mut direct = vec![0.0f64; 26];
        for k in 0..=nfft / 2 {
            let (mut re, mut im) = (0.0f64, 0.0f64);
            for (i, &x) in frame.iter().enumerate() {
                let a = -2.0 * std::f64::consts::PI * (k * i) as f64 / nfft as f64;
                re += x as f64 * a.cos();
                im += x as f64 * a.sin();
            }
            let p = re * re + im * im;
            let fk = k as f64 * sr / nfft as f64;
            if fk < 20.0 {
                continue;
            }
            let z = mel_of(fk);
            for (b, d) in direct.iter_mut().enumerate() {
                let (l, c, h) = (edge(b), edge(b + 1), edge(b + 2));
                let w = if z > l && z <= c {
                    (z - l) / (c - l)
                } else if z > c && z < h {
                    (h - z) / (h - c)
                } else {
                    0.0
                };
                *d += w * p;
            }
        }
        let peak = direct.iter().cloned().fold(0.0, f64::max);
        for b in 0..26 {
            assert!((mel[b] as f64 - direct[b]).abs() <= 1e-4 * peak, "band {b}: {} vs {}", mel[b], direct[b]);
        }
        // the tone lands in the band whose centre is nearest 1000 Hz
        let best = (0..26).max_by(|&a, &b| direct[a].total_cmp(&direct[b])).unwrap_or(0);
        let c = fb.centres_hz()[best];
        assert!((c - f0).abs() < 150.0, "peak band centre {c}");
        // MFCC vs direct DCT of the direct log energies
        let mut m = Mfcc::new(26, 0, 12, 22.0, 1e-8);
        let mut cep = vec![0.0f32; 13];
        m.compute(&mel, &mut cep);
        for (i, &ci) in cep.iter().enumerate() {
            let lift = 1.0 + 11.0 * (std::f64::consts::PI * i as f64 / 22.0).sin();
            let d: f64 = (0..26)
                .map(|j| direct[j].max(1e-8).ln() * (std::f64::consts::PI * i as f64 * (j as f64 + 0.5) / 26.0).cos())
                .sum::<f64>()
                * (2.0f64 / 26.0).sqrt()
                * lift;
            assert!((ci as f64 - d).abs() < 1e-2 * (1.0 + d.abs()), "c{i}: {ci} vs {d}");
        }
    }
}
