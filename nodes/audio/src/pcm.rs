//! Headerless raw PCM from any `Read` (stdin, a pipe, a socket, a file).

use std::fmt;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::decode::{Decoder, SampleFormat};
use crate::error::{AudioError, Warning};

/// Raw PCM sample encodings (all little-endian, interleaved).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum PcmFormat {
    /// Unsigned 8-bit (128 = silence).
    U8,
    /// Signed 16-bit little-endian.
    S16Le,
    /// Signed 24-bit little-endian, packed in 3 bytes.
    S24Le,
    /// Signed 32-bit little-endian.
    S32Le,
    /// 32-bit IEEE float little-endian.
    F32Le,
    /// 64-bit IEEE float little-endian.
    F64Le,
}

impl PcmFormat {
    /// All formats, with their canonical names.
    pub const ALL: [PcmFormat; 6] =
        [PcmFormat::U8, PcmFormat::S16Le, PcmFormat::S24Le, PcmFormat::S32Le, PcmFormat::F32Le, PcmFormat::F64Le];

    /// Canonical name: `u8`, `s16le`, `s24le`, `s32le`, `f32le`, `f64le`.
    pub fn name(self) -> &'static str {
        match self {
            PcmFormat::U8 => "u8",
            PcmFormat::S16Le => "s16le",
            PcmFormat::S24Le => "s24le",
            PcmFormat::S32Le => "s32le",
            PcmFormat::F32Le => "f32le",
            PcmFormat::F64Le => "f64le",
        }
    }

    /// The container encoding.
    pub fn sample_format(self) -> SampleFormat {
        match self {
            PcmFormat::U8 => SampleFormat::U8,
            PcmFormat::S16Le => SampleFormat::I16,
            PcmFormat::S24Le => SampleFormat::I24,
            PcmFormat::S32Le => SampleFormat::I32,
            PcmFormat::F32Le => SampleFormat::F32,
            PcmFormat::F64Le => SampleFormat::F64,
        }
    }

    /// Bytes per sample.
    pub fn bytes(self) -> usize {
        self.sample_format().bytes()
    }
}

impl fmt::Display for PcmFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for PcmFormat {
    type Err = AudioError;

    /// Parses `s16le` and common spellings: case-insensitive, with optional `pcm_` prefix
    /// (ffmpeg) and `_` separators (arecord's `S16_LE`); `s16`, `f32` etc. mean little-endian.
    fn from_str(s: &str) -> Result<Self, AudioError> {
        let norm: String = s
            .trim()
            .to_ascii_lowercase()
            .trim_start_matches("pcm_")
            .chars()
            .filter(|&c| c != '_' && c != '-')
            .collect();
        let f = match norm.as_str() {
            "u8" | "u8le" => PcmFormat::U8,
            "s16le" | "s16" | "i16" | "i16le" => PcmFormat::S16Le,
            "s24le" | "s24" | "s243le" | "i24" | "i24le" => PcmFormat::S24Le,
            "s32le" | "s32" | "i32" | "i32le" => PcmFormat::S32Le,
            "f32le" | "f32" | "float" | "floatle" => PcmFormat::F32Le,
            "f64le" | "f64" | "double" | "float64le" => PcmFormat::F64Le,
            _ => {
                let names: Vec<&str> = PcmFormat::ALL.iter().map(|f| f.name()).collect();
                let hint = if norm.ends_with("be") { " (big-endian formats are not supported)" } else { "" };
                return Err(AudioError::InvalidParameter(format!(
                    "unknown raw PCM format '{s}'{hint}; expected one of: {}",
                    names.join(", ")
                )));
            }
        };
        Ok(f)
    }
}

/// Streaming reader for headerless PCM from any `Read`, producing mono `f32` samples
/// (channels averaged, like [`crate::WavReader`]).
///
/// `read_mono` returns as soon as at least one whole frame is available (low latency for
/// live input), carrying incomplete frames over to the next call; it returns 0 only at end
/// of stream. A trailing partial frame at the end is dropped with a
/// [`Warning::PartialFrame`]. An empty stream is [`AudioError::NoSamples`].
///
/// ```no_run
/// # fn main() -> Result<(), ggflow_audio::AudioError> {
/// use ggflow_audio::{PcmReader, PcmFormat};
/// let fmt: PcmFormat = "s16le".parse()?;
/// let mut r = PcmReader::new(std::io::stdin().lock(), fmt, 16_000, 1)?.with_name("<stdin>");
/// let mut block = [0.0f32; 1600];
/// while let n @ 1.. = r.read_mono(&mut block)? {
///     let _samples = &block[..n];
/// }
/// # Ok(()) }
/// ```
#[derive(Debug)]
pub struct PcmReader<R: Read> {
    src: R,
    format: PcmFormat,
    dec: Decoder,
}

impl<R: Read> PcmReader<R> {
    /// `sample_rate` > 0 and `channels` ≥ 1 are required.
    pub fn new(src: R, format: PcmFormat, sample_rate: u32, channels: u16) -> Result<Self, AudioError> {
        if sample_rate == 0 {
            return Err(AudioError::InvalidParameter("raw PCM sample rate must be > 0 Hz".into()));
        }
        if channels == 0 {
            return Err(AudioError::InvalidParameter("raw PCM channel count must be >= 1".into()));
        }
        let mut dec =
            Decoder::new(PathBuf::from("<raw pcm>"), format.sample_format(), channels as usize, sample_rate, 0, None);
        dec.low_latency = true;
        Ok(PcmReader { src, format, dec })
    }

    /// Label used in errors and warnings (default `<raw pcm>`), e.g. `<stdin>` or a path.
    pub fn with_name(mut self, name: impl Into<PathBuf>) -> Self {
        self.dec.path = name.into();
        self
    }

    /// If `true` (default), `read_mono` returns after the first read that yields a whole
    /// frame; if `false` it fills the buffer unless the stream ends.
    pub fn set_low_latency(&mut self, on: bool) {
        self.dec.low_latency = on;
    }

    /// Decode up to `buf.len()` mono samples; 0 means end of stream (or empty `buf`).
    pub fn read_mono(&mut self, buf: &mut [f32]) -> Result<usize, AudioError> {
        self.dec.read_mono(&mut self.src, buf)
    }

    pub fn format(&self) -> PcmFormat {
        self.format
    }
    pub fn sample_rate(&self) -> u32 {
        self.dec.sample_rate
    }
    pub fn channels(&self) -> u16 {
        self.dec.channels as u16
    }
    pub fn name(&self) -> &Path {
        &self.dec.path
    }
    /// Frames decoded so far.
    pub fn frames_read(&self) -> u64 {
        self.dec.frames_done
    }
    /// Seconds decoded so far.
    pub fn time(&self) -> f64 {
        self.dec.frames_done as f64 / self.dec.sample_rate as f64
    }
    pub fn warnings(&self) -> &[Warning] {
        &self.dec.warnings
    }
    pub fn take_warnings(&mut self) -> Vec<Warning> {
        std::mem::take(&mut self.dec.warnings)
    }
    pub fn into_inner(self) -> R {
        self.src
    }
}
