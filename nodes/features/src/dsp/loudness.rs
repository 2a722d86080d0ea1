//! openSMILE-style loudness: 26-band Bark auditory spectrum of the power spectrum
//! (`cMelspec`, 20–8000 Hz), HTK/PLP equal-loudness weighting and intensity–loudness power law
//! (`cPlp`, compression 0.33), summed over bands (`cVectorOperation ll1`).

use crate::dsp::mel::{FreqScale, TriangularFilterbank};

/// PLP equal-loudness weight at `f` Hz (HTK / openSMILE `cPlp`).
pub fn equal_loudness(f: f64) -> f64 {
    let fsq = f * f;
    let fsub = fsq / (fsq + 1.6e5);
    fsub * fsub * ((fsq + 1.44e6) / (fsq + 9.61e6))
}

/// Loudness per frame from a power spectrum. No allocation per frame.
#[derive(Debug, Clone)]
pub struct Loudness {
    fb: TriangularFilterbank,
    eql: Vec<f32>,
    compression: f32,
    bands: Vec<f32>,
}

impl Loudness {
    /// `n_bands` Bark bands between `lo_hz` and `hi_hz` for spectra of `fft_len` at `sample_rate`.
    pub fn new(fft_len: usize, sample_rate: f64, n_bands: usize, lo_hz: f64, hi_hz: f64, compression: f64) -> Self {
        let fb = TriangularFilterbank::new(n_bands, fft_len, sample_rate, lo_hz, hi_hz, FreqScale::Bark);
        let eql = fb.centres_hz().iter().map(|&f| equal_loudness(f) as f32).collect();
        Self { bands: vec![0.0; fb.n_bands()], fb, eql, compression: compression as f32 }
    }

    /// The eGeMAPS configuration (26 bands, 20–8000 Hz, compression 0.33).
    pub fn egemaps(fft_len: usize, sample_rate: f64) -> Self {
        Self::new(fft_len, sample_rate, 26, 20.0, 8000.0, 0.33)
    }

    /// Loudness of one frame's power spectrum.
    pub fn compute(&mut self, power: &[f32]) -> f32 {
        self.fb.apply(power, &mut self.bands);
        let c = self.compression;
        self.bands.iter().zip(&self.eql).map(|(&b, &w)| (b * w).max(0.0).powf(c)).sum()
    }

    /// The auditory spectrum of the last frame (after weighting and compression it is summed).
    pub fn bands(&self) -> &[f32] {
        &self.bands
    }
}
