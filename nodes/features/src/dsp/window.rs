//! Window functions and framing helpers.
//!
//! Conventions follow openSMILE's `cWindower` (symmetric windows over `n` points,
//! `w[i]` for `i = 0..n`) unless a function says otherwise.

use std::f64::consts::PI;

/// A window shape.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WindowKind {
    /// All ones.
    Rectangular,
    /// `0.54 - 0.46 cos(2πi/(n-1))` (openSMILE / HTK Hamming).
    Hamming,
    /// `0.5 - 0.5 cos(2πi/(n-1))` (symmetric Hann).
    Hann,
    /// openSMILE's Gaussian: `exp(-0.5 ((i - (n-1)/2) / (σ (n-1)/2))²)`.
    Gaussian { sigma: f64 },
}

/// Fills `out` with the window of length `out.len()`.
pub fn fill_window(kind: WindowKind, out: &mut [f64]) {
    let n = out.len();
    if n == 0 {
        return;
    }
    if n == 1 {
        out[0] = 1.0;
        return;
    }
    let nm1 = (n - 1) as f64;
    for (i, w) in out.iter_mut().enumerate() {
        let x = i as f64;
        *w = match kind {
            WindowKind::Rectangular => 1.0,
            WindowKind::Hamming => 0.54 - 0.46 * (2.0 * PI * x / nm1).cos(),
            WindowKind::Hann => 0.5 - 0.5 * (2.0 * PI * x / nm1).cos(),
            WindowKind::Gaussian { sigma } => {
                let h = nm1 / 2.0;
                let d = (x - h) / (sigma * h);
                (-0.5 * d * d).exp()
            }
        };
    }
}

/// Returns a window of length `n`.
pub fn window(kind: WindowKind, n: usize) -> Vec<f64> {
    let mut w = vec![0.0; n];
    fill_window(kind, &mut w);
    w
}

/// Returns a window of length `n` as `f32`.
pub fn window_f32(kind: WindowKind, n: usize) -> Vec<f32> {
    window(kind, n).into_iter().map(|v| v as f32).collect()
}

/// Number of complete frames of `frame_len` samples at hop `hop` in `n_samples`
/// (frames start at sample `k * hop`; only frames that fit completely are counted).
pub fn frame_count(n_samples: usize, frame_len: usize, hop: usize) -> usize {
    if hop == 0 || n_samples < frame_len {
        return 0;
    }
    (n_samples - frame_len) / hop + 1
}

/// Copies frame `index` (start `index * hop`) of `samples` into `out` (length = frame length),
/// multiplying by `win` and zero-padding past the end of the signal.
pub fn frame_into(samples: &[f32], index: usize, hop: usize, win: &[f32], out: &mut [f32]) {
    let start = index.saturating_mul(hop);
    for (j, o) in out.iter_mut().enumerate() {
        let w = win.get(j).copied().unwrap_or(1.0);
        *o = samples.get(start + j).map_or(0.0, |&s| s * w);
    }
}

/// Seconds to samples, rounded to the nearest sample.
pub fn seconds_to_samples(seconds: f64, sample_rate: f64) -> usize {
    (seconds * sample_rate).round().max(0.0) as usize
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hamming_endpoints_and_symmetry() {
        let w = window(WindowKind::Hamming, 11);
        assert!((w[0] - 0.08).abs() < 1e-12);
        assert!((w[5] - 1.0).abs() < 1e-12);
        for i in 0..11 {
            assert!((w[i] - w[10 - i]).abs() < 1e-12);
        }
    }

    #[test]
    fn gaussian_peak() {
        let w = window(WindowKind::Gaussian { sigma: 0.4 }, 9);
        assert!((w[4] - 1.0).abs() < 1e-12);
        assert!((w[0] - (-0.5f64 / 0.16).exp()).abs() < 1e-12);
    }

    #[test]
    fn framing() {
        assert_eq!(frame_count(1000, 320, 160), 5);
        assert_eq!(frame_count(100, 320, 160), 0);
        let s: Vec<f32> = (0..10).map(|i| i as f32).collect();
        let mut out = [0.0f32; 4];
        frame_into(&s, 2, 4, &[1.0; 4], &mut out);
        assert_eq!(out, [8.0, 9.0, 0.0, 0.0]);
    }
}
