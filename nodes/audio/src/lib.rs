//! Audio sources for ggflow: WAV decoding, raw PCM, resampling.
//!
//! The decoding core (everything except [`nodes`]) has no engine dependency; [`nodes`]
//! wraps it as ggflow graph nodes. Everything streams in fixed-size blocks, so
//! memory does not grow with the input length, and everything produces **mono `f32`
//! samples**: multi-channel input is downmixed by averaging all channels with equal weight.
//!
//! * [`WavReader`] — RIFF/WAVE with the project's own chunk walker (PCM 8/16/24/32-bit,
//!   float 32/64-bit, `WAVE_FORMAT_EXTENSIBLE`, 16-byte float `fmt `, odd chunks, unknown
//!   chunks, truncated data). Sample rates 8–96 kHz are expected; any other non-zero rate
//!   is decoded too, with a [`Warning::UnusualSampleRate`].
//! * [`PcmReader`] — headerless PCM (`s16le`, `s24le`, `s32le`, `f32le`, `f64le`, `u8`)
//!   from any `Read`, e.g. stdin.
//! * [`Resampler`] — streaming band-limited resampler (rubato FFT) with delay compensation.
//! * [`decode_file_mono`] — all of the above in one call, for tools.
//!
//! Errors ([`AudioError`]) name the file and the place (byte offset, chunk); a file that is
//! not a WAV is identified by its magic bytes (MP3, FLAC, Ogg, MP4, AIFF, text, ...).
//! Non-fatal problems are collected as [`Warning`]s.

mod decode;
mod error;
pub mod nodes;
mod pcm;
mod resample;
pub mod sniff;
mod wav;

pub use decode::SampleFormat;
pub use error::{AudioError, Warning};
pub use pcm::{PcmFormat, PcmReader};
pub use resample::{Resampler, ANALYSIS_RATE};
pub use sniff::DetectedFormat;
pub use wav::{format_tag_name, ForwardOnly, WavInfo, WavReader, NORMAL_RATE_RANGE};

use std::path::Path;

/// Block size (samples) used by [`decode_file_mono`].
const DECODE_BLOCK: usize = 16 * 1024;

/// Decode a whole WAV file to mono `f32` at `target_rate` Hz (pass `info.sample_rate`, or
/// use the same rate as the file, to skip resampling). Returns the samples, the header info
/// (of the file, i.e. at its own rate) and all warnings.
///
/// `target_rate == 0` is an [`AudioError::InvalidParameter`].
pub fn decode_file_mono(
    path: impl AsRef<Path>,
    target_rate: u32,
) -> Result<(Vec<f32>, WavInfo, Vec<Warning>), AudioError> {
    if target_rate == 0 {
        return Err(AudioError::InvalidParameter("target sample rate must be > 0 Hz".into()));
    }
    let mut reader = WavReader::open(path)?;
    let info = reader.info().clone();
    let mut rs = Resampler::new(info.sample_rate, target_rate)?;
    let expected = rs.output_len(reader.frames_available().unwrap_or(0));
    let mut out = Vec::with_capacity(usize::try_from(expected).unwrap_or(0).saturating_add(16));
    let mut block = vec![0.0f32; DECODE_BLOCK];
    loop {
        let n = reader.read_mono(&mut block)?;
        if n == 0 {
            break;
        }
        rs.process(&block[..n], &mut out)?;
    }
    rs.flush(&mut out)?;
    Ok((out, info, reader.take_warnings()))
}
