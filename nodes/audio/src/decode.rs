//! Sample conversion and the block-wise streaming core shared by the WAV and raw PCM readers.

use std::io::{self, Read};
use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::error::{AudioError, Warning};

/// Encoding of one sample as stored (little-endian), i.e. the *container* layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum SampleFormat {
    /// Unsigned 8-bit, offset binary (128 = silence).
    U8,
    /// Signed 16-bit integer.
    I16,
    /// Signed 24-bit integer, packed in 3 bytes.
    I24,
    /// Signed 32-bit integer (also used for 24-bit samples in 4-byte containers).
    I32,
    /// 32-bit IEEE float.
    F32,
    /// 64-bit IEEE float.
    F64,
}

impl SampleFormat {
    /// Bytes per sample in the container.
    pub fn bytes(self) -> usize {
        match self {
            SampleFormat::U8 => 1,
            SampleFormat::I16 => 2,
            SampleFormat::I24 => 3,
            SampleFormat::I32 | SampleFormat::F32 => 4,
            SampleFormat::F64 => 8,
        }
    }

    /// True for the IEEE float formats.
    pub fn is_float(self) -> bool {
        matches!(self, SampleFormat::F32 | SampleFormat::F64)
    }
}

#[inline(always)]
fn conv_u8(b: &[u8]) -> f32 {
    (b[0] as f32 - 128.0) * (1.0 / 128.0)
}
#[inline(always)]
fn conv_i16(b: &[u8]) -> f32 {
    i16::from_le_bytes([b[0], b[1]]) as f32 * (1.0 / 32768.0)
}
#[inline(always)]
fn conv_i24(b: &[u8]) -> f32 {
    // Put the 24 bits in the top of an i32 and shift back down to sign-extend.
    let v = i32::from_le_bytes([0, b[0], b[1], b[2]]) >> 8;
    v as f32 * (1.0 / 8_388_608.0)
}
#[inline(always)]
fn conv_i32(b: &[u8]) -> f32 {
    (i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64 * (1.0 / 2_147_483_648.0)) as f32
}
#[inline(always)]
fn conv_f32(b: &[u8]) -> f32 {
    f32::from_le_bytes([b[0], b[1], b[2], b[3]])
}
#[inline(always)]
fn conv_f64(b: &[u8]) -> f32 {
    f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]) as f32
}

/// Decode interleaved frames to mono (channel average). `bytes.len()` must be a multiple of
/// `N * channels`; `out` must have room for all frames. Returns frames written.
#[inline(always)]
fn run<const N: usize>(bytes: &[u8], channels: usize, out: &mut [f32], conv: impl Fn(&[u8]) -> f32) -> usize {
    if channels == 1 {
        let mut n = 0;
        for (o, b) in out.iter_mut().zip(bytes.chunks_exact(N)) {
            *o = conv(b);
            n += 1;
        }
        n
    } else {
        let inv = 1.0 / channels as f32;
        let mut n = 0;
        for (o, frame) in out.iter_mut().zip(bytes.chunks_exact(N * channels)) {
            let mut sum = 0.0f32;
            for b in frame.chunks_exact(N) {
                sum += conv(b);
            }
            *o = sum * inv;
            n += 1;
        }
        n
    }
}

/// Decode whole frames of `fmt` from `bytes` into mono samples in `out`.
pub(crate) fn decode_mono(fmt: SampleFormat, channels: usize, bytes: &[u8], out: &mut [f32]) -> usize {
    match fmt {
        SampleFormat::U8 => run::<1>(bytes, channels, out, conv_u8),
        SampleFormat::I16 => run::<2>(bytes, channels, out, conv_i16),
        SampleFormat::I24 => run::<3>(bytes, channels, out, conv_i24),
        SampleFormat::I32 => run::<4>(bytes, channels, out, conv_i32),
        SampleFormat::F32 => run::<4>(bytes, channels, out, conv_f32),
        SampleFormat::F64 => run::<8>(bytes, channels, out, conv_f64),
    }
}

/// Decode one single sample (slow path, used to locate a bad value).
fn decode_one(fmt: SampleFormat, b: &[u8]) -> f64 {
    match fmt {
        SampleFormat::F64 if b.len() >= 8 => f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]),
        SampleFormat::F32 if b.len() >= 4 => conv_f32(b) as f64,
        _ => 0.0,
    }
}

/// Block-wise reader state: a fixed byte buffer (allocated once), the carried-over bytes of
/// an incomplete frame, counters and warnings.
pub(crate) struct Decoder {
    pub path: PathBuf,
    pub fmt: SampleFormat,
    pub channels: usize,
    pub frame_bytes: usize,
    pub sample_rate: u32,
    buf: Vec<u8>,
    /// Bytes of `buf` holding data not yet decoded (always < `frame_bytes` between calls).
    filled: usize,
    /// Byte offset in the source of the first audio byte.
    pub data_offset: u64,
    /// Bytes still to read from the source; `None` = until EOF.
    remaining: Option<u64>,
    /// Declared data length (for the truncation warning), if one was declared and not
    /// already found short at open time.
    pub declared_bytes: Option<u64>,
    pub frames_done: u64,
    eof: bool,
    pub warnings: Vec<Warning>,
    range_warned: bool,
    /// Return as soon as at least one frame is decoded (live streams) instead of filling
    /// the caller's buffer.
    pub low_latency: bool,
}

impl std::fmt::Debug for Decoder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Decoder")
            .field("path", &self.path)
            .field("fmt", &self.fmt)
            .field("channels", &self.channels)
            .field("sample_rate", &self.sample_rate)
            .field("block_bytes", &self.buf.len())
            .field("frames_done", &self.frames_done)
            .field("remaining", &self.remaining)
            .field("eof", &self.eof)
            .field("warnings", &self.warnings.len())
            .finish()
    }
}

/// Byte budget of the internal block buffer.
const BLOCK_BYTES: usize = 64 * 1024;

impl Decoder {
    pub fn new(
        path: PathBuf,
        fmt: SampleFormat,
        channels: usize,
        sample_rate: u32,
        data_offset: u64,
        remaining: Option<u64>,
    ) -> Self {
        let frame_bytes = fmt.bytes() * channels.max(1);
        let cap = (BLOCK_BYTES / frame_bytes).max(1) * frame_bytes;
        Decoder {
            path,
            fmt,
            channels: channels.max(1),
            frame_bytes,
            sample_rate,
            buf: vec![0u8; cap],
            filled: 0,
            data_offset,
            remaining,
            declared_bytes: None,
            frames_done: 0,
            eof: false,
            warnings: Vec::new(),
            range_warned: false,
            low_latency: false,
        }
    }

    fn io_err(&self, e: io::Error) -> AudioError {
        AudioError::Io {
            path: self.path.clone(),
            offset: Some(self.data_offset + self.frames_done * self.frame_bytes as u64 + self.filled as u64),
            source: e,
        }
    }

    /// Read and decode up to `out.len()` mono samples. Returns 0 only at the end of the
    /// audio; errors with [`AudioError::NoSamples`] if the audio ended without any frame.
    pub fn read_mono<R: Read>(&mut self, src: &mut R, out: &mut [f32]) -> Result<usize, AudioError> {
        let fb = self.frame_bytes;
        let max_frames = self.buf.len() / fb;
        let mut written = 0usize;
        while written < out.len() && !self.eof {
            let want_frames = (out.len() - written).min(max_frames);
            let want_bytes = want_frames * fb;
            // Read until at least one whole frame is buffered (low latency) or the block is
            // full, or the source/data chunk ends.
            let mut hit_end = false;
            while self.filled < want_bytes {
                let mut limit = want_bytes - self.filled;
                if let Some(rem) = self.remaining {
                    if rem == 0 {
                        hit_end = true;
                        break;
                    }
                    limit = limit.min(usize::try_from(rem).unwrap_or(usize::MAX));
                }
                let dst = &mut self.buf[self.filled..self.filled + limit];
                match src.read(dst) {
                    Ok(0) => {
                        hit_end = true;
                        if let (Some(rem), Some(declared)) = (self.remaining, self.declared_bytes) {
                            if rem > 0 {
                                let actual = declared.saturating_sub(rem);
                                self.warnings.push(Warning::TruncatedData {
                                    path: self.path.clone(),
                                    data_offset: self.data_offset,
                                    declared_bytes: declared,
                                    actual_bytes: actual,
                                    declared_frames: declared / fb as u64,
                                    actual_frames: actual / fb as u64,
                                });
                            }
                        }
                        break;
                    }
                    Ok(n) => {
                        self.filled += n;
                        if let Some(rem) = self.remaining.as_mut() {
                            *rem -= n as u64;
                        }
                        if self.low_latency && self.filled >= fb && written == 0 {
                            break;
                        }
                    }
                    Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                    Err(e) => return Err(self.io_err(e)),
                }
            }
            let frames = self.filled / fb;
            if frames > 0 {
                let nbytes = frames * fb;
                let dst = &mut out[written..written + frames];
                let n = decode_mono(self.fmt, self.channels, &self.buf[..nbytes], dst);
                if self.fmt.is_float() {
                    self.check_float(written, n, out)?;
                }
                self.frames_done += n as u64;
                written += n;
                self.buf.copy_within(nbytes..self.filled, 0);
                self.filled -= nbytes;
            }
            if hit_end {
                self.eof = true;
                if self.filled > 0 {
                    self.warnings.push(Warning::PartialFrame {
                        path: self.path.clone(),
                        offset: self.data_offset + self.frames_done * fb as u64,
                        bytes: self.filled,
                        frame_bytes: fb,
                    });
                    self.filled = 0;
                }
                if self.frames_done == 0 {
                    return Err(AudioError::NoSamples {
                        path: self.path.clone(),
                        detail: format!(
                            "the audio data starting at byte {} ended before one complete {}-byte frame",
                            self.data_offset, fb
                        ),
                    });
                }
            }
            if self.low_latency && written > 0 {
                break;
            }
        }
        Ok(written)
    }

    /// Check freshly decoded float output `out[start..start+n]` for NaN/Inf (error) and
    /// values beyond ±1 (one warning). Values come from the averaged output; on a hit the
    /// frame's raw samples are re-read to name the channel.
    fn check_float(&mut self, start: usize, n: usize, out: &[f32]) -> Result<(), AudioError> {
        for (i, &v) in out[start..start + n].iter().enumerate() {
            // True for NaN, ±Inf and out-of-range values.
            if v.is_nan() || v.abs() > 1.0 {
                if v.is_finite() {
                    if !self.range_warned {
                        self.range_warned = true;
                        self.warnings.push(Warning::FloatOutOfRange {
                            path: self.path.clone(),
                            frame: self.frames_done + i as u64,
                            value: v,
                        });
                    }
                    continue;
                }
                let w = self.fmt.bytes();
                let frame_start = i * self.frame_bytes;
                let mut channel = 0u16;
                let mut value = v as f64;
                for c in 0..self.channels {
                    let s = frame_start + c * w;
                    let x = decode_one(self.fmt, self.buf.get(s..s + w).unwrap_or(&[]));
                    if !x.is_finite() {
                        channel = c as u16;
                        value = x;
                        break;
                    }
                }
                let frame = self.frames_done + i as u64;
                return Err(AudioError::NonFinite {
                    path: self.path.clone(),
                    frame,
                    channel,
                    time: frame as f64 / self.sample_rate.max(1) as f64,
                    offset: self.data_offset + frame * self.frame_bytes as u64 + (channel as u64) * w as u64,
                    value,
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conversions_exact() {
        assert_eq!(conv_u8(&[0]), -1.0);
        assert_eq!(conv_u8(&[128]), 0.0);
        assert_eq!(conv_u8(&[255]), 127.0 / 128.0);
        assert_eq!(conv_i16(&(-32768i16).to_le_bytes()), -1.0);
        assert_eq!(conv_i16(&16384i16.to_le_bytes()), 0.5);
        assert_eq!(conv_i24(&[0x00, 0x00, 0x80]), -1.0);
        assert_eq!(conv_i24(&[0xFF, 0xFF, 0xFF]), -1.0 / 8_388_608.0);
        assert_eq!(conv_i24(&[0x00, 0x00, 0x40]), 0.5);
        assert_eq!(conv_i32(&i32::MIN.to_le_bytes()), -1.0);
        assert_eq!(conv_i32(&(1i32 << 30).to_le_bytes()), 0.5);
        assert_eq!(conv_f64(&0.25f64.to_le_bytes()), 0.25);
    }

    #[test]
    fn stereo_average() {
        let mut bytes = Vec::new();
        for (l, r) in [(16384i16, 0i16), (-32768, 32767)] {
            bytes.extend_from_slice(&l.to_le_bytes());
            bytes.extend_from_slice(&r.to_le_bytes());
        }
        let mut out = [0.0f32; 2];
        assert_eq!(decode_mono(SampleFormat::I16, 2, &bytes, &mut out), 2);
        assert_eq!(out[0], 0.25);
        assert_eq!(out[1], (-1.0 + 32767.0 / 32768.0) / 2.0);
    }
}
