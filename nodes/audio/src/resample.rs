//! Streaming band-limited mono resampler (wraps `rubato`'s synchronous FFT resampler) with
//! delay compensation: output sample `n` corresponds to time `n / to`, exactly as input
//! sample `m` corresponds to `m / from`.

use rubato::audioadapter_buffers::direct::InterleavedSlice;
use rubato::{Fft, FixedSync, Indexing, Resampler as _, WindowFunction};

use crate::error::AudioError;

/// Default analysis rate of the pipeline (Hz).
pub const ANALYSIS_RATE: u32 = 16_000;

/// Target input frames handed to rubato per call.
const CHUNK: usize = 1024;
/// Smallest FFT block (frames, on the lower-rate side) to aim for: bigger blocks give a
/// sharper anti-aliasing filter (flatter passband), smaller ones less delay.
const MIN_FFT: usize = 256;
/// Largest FFT block accepted (very irregular rate ratios).
const MAX_FFT_IN: usize = 1 << 20;

fn gcd(mut a: u64, mut b: u64) -> u64 {
    while b != 0 {
        (a, b) = (b, a % b);
    }
    a
}

struct Inner {
    rs: Fft<f32>,
    inbuf: Vec<f32>,
    fill: usize,
    outbuf: Vec<f32>,
    /// Output frames of startup delay still to drop.
    skip: usize,
    delay: usize,
}

/// Streaming mono sample-rate converter.
///
/// Feed any number of samples with [`process`](Self::process) (output is appended to the
/// given `Vec`; it lags the input by a few milliseconds), then call
/// [`flush`](Self::flush) once at the end: the total output is then exactly
/// `round(total_input * to / from)` samples, and sample `n` of the output is the
/// band-limited value of the input signal at time `n / to` (the filter delay is removed).
/// After `flush` the resampler is reset and can be reused for a new stream.
///
/// When `from == to` samples pass through untouched. No allocation happens per call apart
/// from growing the caller's output `Vec` (reserve with [`output_len`](Self::output_len)).
pub struct Resampler {
    from: u32,
    to: u32,
    inner: Option<Box<Inner>>,
    total_in: u64,
    total_out: u64,
}

impl std::fmt::Debug for Resampler {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Resampler")
            .field("from", &self.from)
            .field("to", &self.to)
            .field("passthrough", &self.inner.is_none())
            .field("total_in", &self.total_in)
            .field("total_out", &self.total_out)
            .finish()
    }
}

impl Resampler {
    /// Create a resampler from `from` Hz to `to` Hz (both > 0).
    pub fn new(from: u32, to: u32) -> Result<Self, AudioError> {
        let err = |reason: String| AudioError::Resample { from, to, reason };
        if from == 0 || to == 0 {
            return Err(err("sample rates must be > 0".into()));
        }
        let inner = if from == to {
            None
        } else {
            // rubato's FFT resampler works on blocks of `k * from/g` input and `k * to/g`
            // output frames (g = gcd). Its filter is centred on the block middle, so the
            // reported delay (half the output block) is exact only when both block sizes
            // are even; with an odd size the output would be off by half an input or output
            // sample. `from/g` and `to/g` are coprime, so an even `k` is needed (and enough).
            let g = gcd(from as u64, to as u64);
            let m = (from as u64 / g) as usize;
            let n = (to as u64 / g) as usize;
            let mut k = MIN_FFT.div_ceil(m.min(n)).max(1);
            k += k % 2;
            let fft_in = k.checked_mul(m).filter(|&f| f <= MAX_FFT_IN).ok_or_else(|| {
                err(format!(
                    "the rate ratio reduces to {m}:{n} which needs an FFT block of over {MAX_FFT_IN} samples; resample to a common rate first"
                ))
            })?;
            let subs = (CHUNK / fft_in).max(1);
            if fft_in.max(k * n) > MAX_FFT_IN {
                return Err(err(format!("the rate ratio reduces to {m}:{n}, too irregular for the FFT resampler")));
            }
            let rs = Fft::<f32>::new_custom(
                from as usize,
                to as usize,
                subs * fft_in,
                subs,
                1,
                WindowFunction::BlackmanHarris2,
                FixedSync::Input,
            )
            .map_err(|e| err(e.to_string()))?;
            let delay = rs.output_delay();
            let outbuf = vec![0.0; rs.output_frames_max()];
            let inbuf = vec![0.0; rs.input_frames_max().max(CHUNK)];
            Some(Box::new(Inner { rs, inbuf, fill: 0, outbuf, skip: delay, delay }))
        };
        Ok(Resampler { from, to, inner, total_in: 0, total_out: 0 })
    }

    /// Input rate (Hz).
    pub fn from_rate(&self) -> u32 {
        self.from
    }
    /// Output rate (Hz).
    pub fn to_rate(&self) -> u32 {
        self.to
    }
    /// Anti-aliasing cutoff as reported by rubato, relative to the *input* Nyquist frequency
    /// (e.g. 0.347 for 44.1 kHz -> 16 kHz, i.e. 7.66 kHz); `None` when passing through.
    pub fn cutoff(&self) -> Option<f32> {
        self.inner.as_ref().map(|i| i.rs.cutoff())
    }

    /// Filter delay in output samples that is compensated for (dropped at the start, pushed
    /// out by `flush`). For live use: output sample `n` becomes available once input up to
    /// time `(n + delay) / to` has been fed, plus up to one internal block of input
    /// (`input_block()` samples). 0 when passing through.
    pub fn delay(&self) -> usize {
        self.inner.as_ref().map_or(0, |i| i.delay)
    }

    /// Input samples buffered before each internal resampling step (0 when passing through).
    pub fn input_block(&self) -> usize {
        self.inner.as_ref().map_or(0, |i| i.rs.input_frames_next())
    }

    /// True when the rates are equal and samples pass through.
    pub fn is_passthrough(&self) -> bool {
        self.inner.is_none()
    }

    /// Number of output samples a stream of `input_len` samples produces in total
    /// (after `flush`): `round(input_len * to / from)`.
    pub fn output_len(&self, input_len: u64) -> u64 {
        let (f, t) = (self.from as u128, self.to as u128);
        ((input_len as u128 * t * 2 + f) / (2 * f)) as u64
    }

    /// Resample `input` and append the output produced so far to `out`.
    pub fn process(&mut self, input: &[f32], out: &mut Vec<f32>) -> Result<(), AudioError> {
        self.total_in += input.len() as u64;
        let Some(inner) = self.inner.as_deref_mut() else {
            out.extend_from_slice(input);
            self.total_out += input.len() as u64;
            return Ok(());
        };
        let mut rest = input;
        while !rest.is_empty() {
            let need = inner.rs.input_frames_next();
            let take = (need - inner.fill).min(rest.len());
            inner.inbuf[inner.fill..inner.fill + take].copy_from_slice(&rest[..take]);
            inner.fill += take;
            rest = &rest[take..];
            if inner.fill == need {
                let n = run_chunk(inner, None, self.from, self.to, out, u64::MAX)?;
                inner.fill = 0;
                self.total_out += n as u64;
            }
        }
        Ok(())
    }

    /// End of stream: push out the remaining samples so the total output is
    /// `round(total_input * to / from)`, then reset for a new stream.
    pub fn flush(&mut self, out: &mut Vec<f32>) -> Result<(), AudioError> {
        let expected = self.output_len(self.total_in);
        if let Some(inner) = self.inner.as_deref_mut() {
            // Last partial chunk, then zeros until the delayed tail is out.
            let mut partial = Some(inner.fill);
            let mut guard = 0;
            while self.total_out < expected {
                let left = expected - self.total_out;
                let n = run_chunk(inner, partial.take().or(Some(0)), self.from, self.to, out, left)?;
                self.total_out += n as u64;
                inner.fill = 0;
                guard += 1;
                if guard > 1_000_000 {
                    return Err(AudioError::Resample {
                        from: self.from,
                        to: self.to,
                        reason: "flush made no progress".into(),
                    });
                }
            }
            inner.rs.reset();
            inner.fill = 0;
            inner.skip = inner.delay;
        }
        self.total_in = 0;
        self.total_out = 0;
        Ok(())
    }

    /// Drop all buffered state (start a new stream without flushing).
    pub fn reset(&mut self) {
        if let Some(inner) = self.inner.as_deref_mut() {
            inner.rs.reset();
            inner.fill = 0;
            inner.skip = inner.delay;
        }
        self.total_in = 0;
        self.total_out = 0;
    }

    /// Resample a whole signal in one go (convenience for tools and tests).
    pub fn resample_all(from: u32, to: u32, input: &[f32]) -> Result<Vec<f32>, AudioError> {
        let mut r = Resampler::new(from, to)?;
        let mut out = Vec::with_capacity(r.output_len(input.len() as u64) as usize);
        r.process(input, &mut out)?;
        r.flush(&mut out)?;
        Ok(out)
    }
}

/// Run one rubato call over `inner.inbuf` (`partial` = number of valid frames for the last
/// chunk), drop the startup delay and append at most `limit` frames to `out`.
fn run_chunk(
    inner: &mut Inner,
    partial: Option<usize>,
    from: u32,
    to: u32,
    out: &mut Vec<f32>,
    limit: u64,
) -> Result<usize, AudioError> {
    let err = |reason: String| AudioError::Resample { from, to, reason };
    let in_len = inner.inbuf.len();
    let out_len = inner.outbuf.len();
    let input = InterleavedSlice::new(&inner.inbuf[..], 1, in_len).map_err(|e| err(e.to_string()))?;
    let mut output = InterleavedSlice::new_mut(&mut inner.outbuf[..], 1, out_len).map_err(|e| err(e.to_string()))?;
    let mut indexing = Indexing::new();
    indexing.partial_len = partial;
    let (_, n) = inner.rs.process_into_buffer(&input, &mut output, Some(&indexing)).map_err(|e| err(e.to_string()))?;
    let drop = inner.skip.min(n);
    inner.skip -= drop;
    let avail = n - drop;
    let emit = (avail as u64).min(limit) as usize;
    out.extend_from_slice(&inner.outbuf[drop..drop + emit]);
    Ok(emit)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sine(rate: u32, freq: f64, len: usize, phase: f64) -> Vec<f32> {
        (0..len)
            .map(|i| (0.5 * (2.0 * std::f64::consts::PI * freq * i as f64 / rate as f64 + phase).sin()) as f32)
            .collect()
    }

    fn check_sine(from: u32, to: u32, freq: f64, len: usize, block: usize) {
        let input = sine(from, freq, len, 0.3);
        let mut r = Resampler::new(from, to).unwrap();
        let mut out = Vec::new();
        for c in input.chunks(block) {
            r.process(c, &mut out).unwrap();
        }
        r.flush(&mut out).unwrap();
        let expect_len = (len as f64 * to as f64 / from as f64).round() as i64;
        assert!((out.len() as i64 - expect_len).abs() <= 1, "{from}->{to}: len {} vs {expect_len}", out.len());
        let truth = sine(to, freq, out.len(), 0.3);
        // Skip the edges (filter ringing against the implicit zeros outside the signal).
        let edge = (to / 50) as usize; // 20 ms
        let mut max_err = 0.0f32;
        for i in edge..out.len() - edge {
            max_err = max_err.max((out[i] - truth[i]).abs());
        }
        eprintln!("{from}->{to} @ {freq} Hz: max error {max_err}, cutoff {:?}", r.cutoff());
        assert!(max_err < 1e-4, "{from}->{to} @ {freq} Hz: max error {max_err}");
    }

    #[test]
    fn sine_44100_to_16000_matches_analytic() {
        check_sine(44_100, 16_000, 440.0, 44_100, 1000);
        check_sine(44_100, 16_000, 3_000.0, 44_100 + 377, 4096);
    }

    #[test]
    fn sine_other_ratios() {
        check_sine(48_000, 16_000, 1_000.0, 30_000, 333);
        check_sine(8_000, 16_000, 500.0, 12_345, 100);
        check_sine(22_050, 16_000, 2_000.0, 22_050, 7);
        check_sine(16_000, 44_100, 3_000.0, 16_000, 500);
        check_sine(96_000, 16_000, 5_000.0, 96_000, 4096);
        check_sine(44_056, 16_000, 1_000.0, 44_056, 1024);
        check_sine(11_025, 16_000, 1_000.0, 11_025, 256);
    }

    #[test]
    fn tones_above_new_nyquist_are_removed() {
        // 10 kHz at 44.1 kHz would alias to 6 kHz at 16 kHz without filtering.
        let input = sine(44_100, 10_000.0, 44_100, 0.0);
        let out = Resampler::resample_all(44_100, 16_000, &input).unwrap();
        let peak = out[800..out.len() - 800].iter().fold(0.0f32, |m, x| m.max(x.abs()));
        assert!(peak < 0.5e-2, "alias peak {peak}"); // > 40 dB down
    }

    #[test]
    fn passthrough_and_reuse() {
        let mut r = Resampler::new(16_000, 16_000).unwrap();
        assert!(r.is_passthrough());
        let mut out = Vec::new();
        r.process(&[0.1, 0.2, 0.3], &mut out).unwrap();
        r.flush(&mut out).unwrap();
        assert_eq!(out, vec![0.1, 0.2, 0.3]);

        let mut r = Resampler::new(44_100, 16_000).unwrap();
        assert_eq!((r.delay(), r.input_block()), (160, 882));
        for _ in 0..2 {
            let mut out = Vec::new();
            r.process(&sine(44_100, 300.0, 4410, 0.0), &mut out).unwrap();
            r.flush(&mut out).unwrap();
            assert_eq!(out.len(), 1600);
        }
        let mut out = Vec::new();
        r.flush(&mut out).unwrap();
        assert!(out.is_empty());
        assert!(Resampler::new(0, 16_000).is_err());
    }

    #[test]
    fn tiny_inputs() {
        for len in [0usize, 1, 2, 3, 10, 441, 1023, 1024, 1025] {
            let out = Resampler::resample_all(44_100, 16_000, &vec![0.25; len]).unwrap();
            assert_eq!(out.len() as u64, Resampler::new(44_100, 16_000).unwrap().output_len(len as u64));
        }
    }
}
