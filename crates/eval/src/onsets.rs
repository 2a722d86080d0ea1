//! Speech onsets, the audio beats of Beat Consistency, as librosa's `onset_detect` finds them
//! (the BEAT and EMAGE evaluation code calls it with its defaults), in ggflow's own code:
//!
//! 1. a centred STFT (Hann window of `n_fft` = 2048, hop 512, zero padding), power spectra;
//! 2. 128 triangular mel bands up to Nyquist, in dB (floor 10⁻¹⁰, at most 80 dB below the
//!    loudest value of the take);
//! 3. spectral flux: the mean over bands of the positive frame-to-frame increase, delayed by
//!    `1 + n_fft / (2 · hop)` frames as librosa pads it, then normalised to 0–1;
//! 4. peak picking: frame `n` is an onset when it is the maximum of `[n − pre_max, n + post_max)`,
//!    at least `delta` above the mean of `[n − pre_avg, n + post_avg)`, and more than `wait` frames
//!    after the previous onset; the windows are librosa's 0.03, 0, 0.1 and 0.1 s (+1 frame after)
//!    and 0.03 s, in frames of the hop.
//!
//! One difference: the mel bands are HTK's (`1127 ln(1 + f/700)`, the filterbank ggflow's
//! features use) where librosa's default is Slaney's, and are not area-normalised; a constant
//! gain per band cancels in the frame-to-frame dB differences.

use ggflow_features::dsp::mel::{FreqScale, TriangularFilterbank};
use ggflow_features::dsp::spectrum::Spectrum;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OnsetOptions {
    pub n_fft: usize,
    pub hop: usize,
    pub n_mels: usize,
    /// Threshold above the local mean of the normalised envelope (0.07).
    pub delta: f64,
}

impl Default for OnsetOptions {
    fn default() -> Self {
        OnsetOptions { n_fft: 2048, hop: 512, n_mels: 128, delta: 0.07 }
    }
}

/// The onset strength envelope, one value per hop (frame `t` centred at `t · hop`), 0–1.
pub fn onset_envelope(samples: &[f32], sample_rate: u32, o: &OnsetOptions) -> Vec<f64> {
    let (n_fft, hop) = (o.n_fft.max(2), o.hop.max(1));
    let half = n_fft / 2;
    let frames = 1 + samples.len() / hop;
    let window: Vec<f32> =
        (0..n_fft).map(|i| (0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / n_fft as f64).cos()) as f32).collect();
    let mut spectrum = Spectrum::new(n_fft);
    let bank = TriangularFilterbank::new(
        o.n_mels.max(1),
        n_fft,
        f64::from(sample_rate),
        0.0,
        f64::from(sample_rate) / 2.0,
        FreqScale::Mel,
    );
    let mut frame = vec![0f32; n_fft];
    let mut power = vec![0f32; spectrum.n_bins()];
    let mut mel = vec![0f32; bank.n_bands()];
    let mut db: Vec<Vec<f64>> = Vec::with_capacity(frames);
    for t in 0..frames {
        // Centred: frame t covers samples t·hop − n_fft/2 .. t·hop + n_fft/2, zeros outside.
        for (i, v) in frame.iter_mut().enumerate() {
            let s = (t * hop + i).checked_sub(half).and_then(|k| samples.get(k)).copied().unwrap_or(0.0);
            *v = s * window[i];
        }
        spectrum.power(&frame, &mut power);
        bank.apply(&power, &mut mel);
        db.push(mel.iter().map(|&p| 10.0 * f64::from(p).max(1e-10).log10()).collect());
    }
    let top = db.iter().flatten().copied().fold(f64::NEG_INFINITY, f64::max);
    for row in &mut db {
        for v in row.iter_mut() {
            *v = v.max(top - 80.0);
        }
    }
    let delay = 1 + n_fft / (2 * hop);
    let mut env = vec![0.0; frames];
    for t in 1..frames {
        let flux = db[t].iter().zip(&db[t - 1]).map(|(a, b)| (a - b).max(0.0)).sum::<f64>() / db[t].len() as f64;
        if let Some(e) = env.get_mut(t - 1 + delay) {
            *e = flux;
        }
    }
    let lo = env.iter().copied().fold(f64::INFINITY, f64::min);
    env.iter_mut().for_each(|v| *v -= lo);
    let hi = env.iter().copied().fold(0.0, f64::max);
    if hi > 0.0 {
        env.iter_mut().for_each(|v| *v /= hi);
    }
    env
}

/// Onset times (s) of `samples`.
pub fn speech_onsets(samples: &[f32], sample_rate: u32, o: &OnsetOptions) -> Vec<f64> {
    if samples.is_empty() || sample_rate == 0 {
        return Vec::new();
    }
    let env = onset_envelope(samples, sample_rate, o);
    let per_hop = f64::from(sample_rate) / o.hop.max(1) as f64;
    let frames = |s: f64| (s * per_hop).floor() as usize;
    let (pre_max, post_max) = (frames(0.03), frames(0.0) + 1);
    let (pre_avg, post_avg) = (frames(0.10), frames(0.10) + 1);
    let wait = frames(0.03);
    let n = env.len();
    let mut onsets = Vec::new();
    let mut last: Option<usize> = None;
    for i in 0..n {
        let window_max = env[i.saturating_sub(pre_max)..(i + post_max).min(n)].iter().copied().fold(f64::MIN, f64::max);
        if env[i] != window_max {
            continue;
        }
        let avg = &env[i.saturating_sub(pre_avg)..(i + post_avg).min(n)];
        let mean = avg.iter().sum::<f64>() / avg.len() as f64;
        if env[i] >= mean + o.delta && last.is_none_or(|l| i > l + wait) {
            onsets.push(i as f64 / per_hop);
            last = Some(i);
        }
    }
    onsets
}
