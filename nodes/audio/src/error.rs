//! Error and warning types.
//!
//! Every error names the file (or stream label, e.g. `<stdin>`) it is about and,
//! where it makes sense, the place in it: a byte offset and/or a chunk id.

use std::fmt;
use std::io;
use std::path::PathBuf;

use crate::sniff::DetectedFormat;

/// Errors produced while opening, decoding or resampling audio.
///
/// `path` is the file path given to [`crate::WavReader::open`], or the label given to a
/// stream reader (e.g. `<stdin>`).
#[derive(Debug, thiserror::Error)]
pub enum AudioError {
    /// The OS refused an operation (open, read, seek).
    #[error("{}: I/O error{}: {source}", path.display(), at_offset(*offset))]
    Io {
        path: PathBuf,
        /// Byte offset of the failed operation, when known.
        offset: Option<u64>,
        #[source]
        source: io::Error,
    },

    /// The file does not start with a RIFF/WAVE header. `detected` says what the magic
    /// bytes look like (MP3, FLAC, OGG, ...).
    #[error("{}: not a RIFF/WAVE file (at byte 0): it looks like {detected}{}", path.display(), convert_hint(detected))]
    NotWav { path: PathBuf, detected: DetectedFormat },

    /// The RIFF/WAVE structure is broken (truncated header, impossible field values, ...).
    #[error("{}: malformed WAV at byte {offset}{}: {reason}", path.display(), in_chunk(chunk))]
    Malformed {
        path: PathBuf,
        offset: u64,
        /// Chunk id (e.g. `"fmt "`) the problem was found in, if any.
        chunk: Option<String>,
        reason: String,
    },

    /// A required chunk (`fmt ` or `data`) was not found before the end of the file.
    #[error("{}: no '{chunk}' chunk found (scanned chunks up to byte {scanned_to}; chunks seen: {seen})", path.display())]
    MissingChunk {
        path: PathBuf,
        chunk: &'static str,
        scanned_to: u64,
        /// Comma-separated list of the chunk ids that were present.
        seen: String,
    },

    /// The codec (format tag) or sample layout is not one this crate decodes.
    #[error("{}: unsupported WAV encoding {name} (format tag 0x{format_tag:04X}, {bits} bits) in 'fmt ' chunk at byte {offset}; supported: PCM integer 8/16/24/32-bit and IEEE float 32/64-bit{}", path.display(), unsupported_hint(*format_tag))]
    UnsupportedFormat {
        path: PathBuf,
        offset: u64,
        format_tag: u16,
        /// Human-readable codec name, e.g. `"A-law"`, `"IMA ADPCM"`.
        name: String,
        bits: u16,
    },

    /// The file (or stream) holds no audio samples at all.
    #[error("{}: contains zero audio samples ({detail})", path.display())]
    NoSamples { path: PathBuf, detail: String },

    /// A float sample is NaN or infinite.
    #[error("{}: non-finite sample value {value} at frame {frame} (t = {time:.6} s), channel {channel}, byte offset {offset}", path.display())]
    NonFinite {
        path: PathBuf,
        /// Frame index (sample index per channel) from the start of the audio.
        frame: u64,
        channel: u16,
        /// `frame / sample_rate` in seconds.
        time: f64,
        /// Byte offset of the sample in the file/stream.
        offset: u64,
        value: f64,
    },

    /// A caller-supplied parameter is invalid (unknown PCM format name, zero rate, ...).
    #[error("invalid parameter: {0}")]
    InvalidParameter(String),

    /// The resampler could not be built or failed.
    #[error("resampler {from} Hz -> {to} Hz: {reason}")]
    Resample { from: u32, to: u32, reason: String },
}

fn at_offset(offset: Option<u64>) -> String {
    match offset {
        Some(o) => format!(" at byte {o}"),
        None => String::new(),
    }
}

fn in_chunk(chunk: &Option<String>) -> String {
    match chunk {
        Some(c) => format!(" (chunk '{c}')"),
        None => String::new(),
    }
}

fn convert_hint(d: &DetectedFormat) -> &'static str {
    if d.is_audio() {
        "; convert it first, e.g. `ffmpeg -i INPUT -ac 1 -ar 16000 -c:a pcm_s16le OUT.wav`"
    } else {
        ""
    }
}

fn unsupported_hint(tag: u16) -> &'static str {
    match tag {
        0x0001 | 0x0003 | 0xFFFE => "",
        _ => "; convert it first, e.g. `ffmpeg -i INPUT -c:a pcm_s16le OUT.wav`",
    }
}

impl AudioError {
    /// The file path or stream label this error is about, if any.
    pub fn path(&self) -> Option<&std::path::Path> {
        match self {
            AudioError::Io { path, .. }
            | AudioError::NotWav { path, .. }
            | AudioError::Malformed { path, .. }
            | AudioError::MissingChunk { path, .. }
            | AudioError::UnsupportedFormat { path, .. }
            | AudioError::NoSamples { path, .. }
            | AudioError::NonFinite { path, .. } => Some(path),
            AudioError::InvalidParameter(_) | AudioError::Resample { .. } => None,
        }
    }
}

/// A non-fatal problem found while decoding. The audio is still usable; tools should
/// show these to the user. Retrieve them with `warnings()` on a reader.
#[derive(Debug, Clone, PartialEq)]
pub enum Warning {
    /// The data chunk is shorter than its header claims (file truncated, e.g. an
    /// interrupted download or recording). Everything present was decoded.
    TruncatedData {
        path: PathBuf,
        /// Byte offset of the first audio byte.
        data_offset: u64,
        /// Bytes the `data` chunk header declares.
        declared_bytes: u64,
        /// Bytes actually present.
        actual_bytes: u64,
        /// Declared frames.
        declared_frames: u64,
        /// Complete frames actually present.
        actual_frames: u64,
    },
    /// The stream/data ended in the middle of a frame; the incomplete frame was dropped.
    PartialFrame {
        path: PathBuf,
        /// Byte offset where the partial frame starts.
        offset: u64,
        /// Number of bytes of the incomplete frame.
        bytes: usize,
        /// Bytes in a complete frame.
        frame_bytes: usize,
    },
    /// Sample rate outside the 8–96 kHz range this project is tuned for. The audio is
    /// decoded anyway (and can be resampled).
    UnusualSampleRate { path: PathBuf, sample_rate: u32 },
    /// The data chunk length is unknown (0xFFFFFFFF or 0 in a streamed file); audio is
    /// read until the end of the file/stream.
    UnknownDataLength { path: PathBuf, data_offset: u64 },
    /// The fmt chunk's block-align field disagrees with channels × bytes per sample; the
    /// computed value was used.
    BlockAlignMismatch { path: PathBuf, declared: u16, used: u16 },
    /// A chunk after an odd-sized chunk was found one byte early: the writer forgot the
    /// RIFF pad byte. The file was read as written.
    MissingPadByte { path: PathBuf, chunk: String, offset: u64 },
    /// A float sample's magnitude exceeds 1.0 (first occurrence reported). Values are
    /// passed through unclipped.
    FloatOutOfRange { path: PathBuf, frame: u64, value: f32 },
    /// Something else worth knowing (duplicate chunks, ignored fields...).
    Other { path: PathBuf, message: String },
}

impl fmt::Display for Warning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Warning::TruncatedData {
                path,
                data_offset,
                declared_bytes,
                actual_bytes,
                declared_frames,
                actual_frames,
            } => write!(
                f,
                "{}: data chunk (audio from byte {data_offset}) is shorter than its header claims: expected {declared_bytes} bytes ({declared_frames} frames), found {actual_bytes} bytes ({actual_frames} frames); decoded what is there",
                path.display()
            ),
            Warning::PartialFrame { path, offset, bytes, frame_bytes } => write!(
                f,
                "{}: audio ends with an incomplete frame at byte {offset} ({bytes} of {frame_bytes} bytes); it was dropped",
                path.display()
            ),
            Warning::UnusualSampleRate { path, sample_rate } => write!(
                f,
                "{}: sample rate {sample_rate} Hz is outside the expected 8000-96000 Hz range; decoding anyway",
                path.display()
            ),
            Warning::UnknownDataLength { path, data_offset } => write!(
                f,
                "{}: data chunk (audio from byte {data_offset}) has no valid length (streamed WAV); reading to end of file",
                path.display()
            ),
            Warning::BlockAlignMismatch { path, declared, used } => write!(
                f,
                "{}: fmt block align is {declared} but channels x sample size gives {used}; using {used}",
                path.display()
            ),
            Warning::MissingPadByte { path, chunk, offset } => write!(
                f,
                "{}: chunk '{chunk}' at byte {offset} follows an odd-sized chunk without the RIFF pad byte",
                path.display()
            ),
            Warning::FloatOutOfRange { path, frame, value } => write!(
                f,
                "{}: float sample {value} at frame {frame} is outside [-1, 1] (passed through unclipped)",
                path.display()
            ),
            Warning::Other { path, message } => write!(f, "{}: {message}", path.display()),
        }
    }
}
