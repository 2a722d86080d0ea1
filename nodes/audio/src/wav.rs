//! RIFF/WAVE reader with its own chunk walker.
//!
//! Handles: PCM integer 8 (unsigned)/16/24/32-bit (any valid-bits count in those
//! containers), IEEE float 32/64-bit, `WAVE_FORMAT_EXTENSIBLE` (the subformat GUID decides),
//! 16-byte `fmt ` chunks without `cbSize` (common for float files), odd-sized chunks with
//! their pad byte (and writers that forget it), unknown chunks (`LIST`, `JUNK`, `bext`, ...)
//! skipped, `data` before `fmt `, streamed files whose data length is 0xFFFFFFFF, RF64/BW64
//! (64-bit lengths from the `ds64` chunk), and
//! truncated data chunks (decoded up to where the file ends, with a [`Warning`]).
//!
//! Audio is read block by block through a fixed internal buffer (64 KiB), so memory does
//! not grow with the file length.

use std::fs::File;
use std::io::{self, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::decode::{Decoder, SampleFormat};
use crate::error::{AudioError, Warning};
use crate::sniff::{detect, SNIFF_LEN};

/// Lowest / highest sample rate considered normal; outside this a
/// [`Warning::UnusualSampleRate`] is recorded, but the file is still decoded.
pub const NORMAL_RATE_RANGE: (u32, u32) = (8_000, 96_000);

/// What the header of a WAV file says.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WavInfo {
    /// Frames (samples per channel) per second.
    pub sample_rate: u32,
    /// Number of interleaved channels (any count ≥ 1).
    pub channels: u16,
    /// Bits per sample of the container (8, 16, 24, 32 or 64).
    pub bits: u16,
    /// Significant bits per sample (`wValidBitsPerSample` for extensible files, else the
    /// `fmt ` bits field).
    pub valid_bits: u16,
    /// Container encoding used for decoding.
    pub format: SampleFormat,
    /// Effective format tag: 0x0001 (PCM) or 0x0003 (IEEE float); for extensible files the
    /// subformat's tag.
    pub format_tag: u16,
    /// The `fmt ` chunk was `WAVE_FORMAT_EXTENSIBLE` (0xFFFE).
    pub extensible: bool,
    /// Speaker mask of an extensible file.
    pub channel_mask: Option<u32>,
    /// Bytes per frame used for decoding.
    pub block_align: u16,
    /// Byte offset of the first audio byte.
    pub data_offset: u64,
    /// Data chunk length as declared by its header; `None` for streamed files whose length
    /// is unknown (0xFFFFFFFF).
    pub data_bytes: Option<u64>,
    /// Frames as declared by the data chunk header (for unknown-length files: estimated from
    /// the file size when known, else 0). A truncated file holds fewer; see the warnings.
    pub frames: u64,
    /// `frames / sample_rate`, in seconds.
    pub duration: f64,
}

const KSDATAFORMAT_TAIL: [u8; 14] =
    [0x00, 0x00, 0x00, 0x00, 0x10, 0x00, 0x80, 0x00, 0x00, 0xAA, 0x00, 0x38, 0x9B, 0x71];

/// Name of a WAV format tag, for error messages.
pub fn format_tag_name(tag: u16) -> &'static str {
    match tag {
        0x0000 => "unknown (0)",
        0x0001 => "PCM",
        0x0002 => "Microsoft ADPCM",
        0x0003 => "IEEE float",
        0x0006 => "A-law",
        0x0007 => "mu-law",
        0x0010 => "OKI ADPCM",
        0x0011 => "IMA/DVI ADPCM",
        0x0014 => "G.723 ADPCM",
        0x0020 => "Yamaha ADPCM",
        0x0022 => "DSP Group TrueSpeech",
        0x0031 => "GSM 6.10",
        0x0040 => "G.721 ADPCM",
        0x0042 => "G.723.1",
        0x0045 => "G.726 ADPCM",
        0x0050 => "MPEG audio",
        0x0055 => "MP3",
        0x0064 => "G.726 ADPCM (APICOM)",
        0x0065 => "G.722 ADPCM",
        0x0092 => "Dolby AC-3 SPDIF",
        0x00FF => "AAC",
        0x0160 | 0x0161 => "Windows Media Audio",
        0x0162 => "Windows Media Audio Pro",
        0x0163 => "Windows Media Audio Lossless",
        0x1600 | 0x1602 | 0x1610 => "AAC/HE-AAC",
        0x2000 => "Dolby AC-3",
        0x2001 => "DTS",
        0x674F | 0x6750 | 0x6751 | 0x676F | 0x6770 | 0x6771 => "Ogg Vorbis",
        0xF1AC => "FLAC",
        0xFFFE => "WAVE_FORMAT_EXTENSIBLE",
        _ => "unknown codec",
    }
}

/// Adapts a non-seekable `Read` (stdin, a pipe, a socket) so [`WavReader::new`] can use it:
/// forward relative seeks are done by reading and discarding; anything else fails.
#[derive(Debug)]
pub struct ForwardOnly<R> {
    inner: R,
    pos: u64,
}

impl<R: Read> ForwardOnly<R> {
    pub fn new(inner: R) -> Self {
        ForwardOnly { inner, pos: 0 }
    }
    pub fn into_inner(self) -> R {
        self.inner
    }
}

impl<R: Read> Read for ForwardOnly<R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.pos += n as u64;
        Ok(n)
    }
}

impl<R: Read> Seek for ForwardOnly<R> {
    fn seek(&mut self, to: SeekFrom) -> io::Result<u64> {
        let skip = match to {
            SeekFrom::Current(n) if n >= 0 => n as u64,
            SeekFrom::Start(p) if p >= self.pos => p - self.pos,
            _ => {
                return Err(io::Error::new(
                    io::ErrorKind::Unsupported,
                    "backward or end-relative seek on a non-seekable stream",
                ))
            }
        };
        let copied = io::copy(&mut (&mut self.inner).take(skip), &mut io::sink())?;
        self.pos += copied;
        Ok(self.pos)
    }
}

/// Streaming WAV decoder producing mono `f32` samples in [-1, 1].
///
/// Multi-channel audio is downmixed to mono by **averaging** all channels with equal
/// weight (`(c0 + c1 + ... + cN-1) / N`), so a full-scale signal on one channel of a stereo
/// file comes out at half scale. Float samples are passed through unclipped (a warning is
/// recorded for values beyond ±1); NaN or ±Inf is an error ([`AudioError::NonFinite`]).
///
/// ```no_run
/// # fn main() -> Result<(), ggflow_audio::AudioError> {
/// let mut r = ggflow_audio::WavReader::open("speech.wav")?;
/// println!("{} Hz, {} ch, {:.2} s", r.info().sample_rate, r.info().channels, r.info().duration);
/// let mut block = vec![0.0f32; 4096];
/// loop {
///     let n = r.read_mono(&mut block)?;
///     if n == 0 { break; }
///     // use &block[..n]
/// }
/// for w in r.warnings() { eprintln!("warning: {w}"); }
/// # Ok(()) }
/// ```
#[derive(Debug)]
pub struct WavReader<R: Read = File> {
    src: R,
    info: WavInfo,
    dec: Decoder,
    frames_available: Option<u64>,
}

impl WavReader<File> {
    /// Open and parse a WAV file. Fails with a typed error naming the file: not a WAV
    /// (with what it looks like), unsupported codec, malformed header, no samples.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, AudioError> {
        let path = path.as_ref();
        let file =
            File::open(path).map_err(|e| AudioError::Io { path: path.to_path_buf(), offset: None, source: e })?;
        let len = file.metadata().ok().filter(|m| m.is_file()).map(|m| m.len());
        Self::parse(file, path.to_path_buf(), len)
    }
}

impl<R: Read> WavReader<ForwardOnly<R>> {
    /// Read a WAV from a non-seekable stream (e.g. `arecord -f S16_LE` piped to stdin).
    /// `name` labels the stream in errors (e.g. `"<stdin>"`). A `data` chunk before the
    /// `fmt ` chunk cannot be handled here.
    pub fn from_stream(src: R, name: impl Into<PathBuf>) -> Result<Self, AudioError> {
        WavReader::parse(ForwardOnly::new(src), name.into(), None)
    }
}

impl<R: Read + Seek> WavReader<R> {
    /// Parse a WAV from any seekable reader (e.g. `io::Cursor<Vec<u8>>`); `name` labels it
    /// in errors.
    pub fn new(mut src: R, name: impl Into<PathBuf>) -> Result<Self, AudioError> {
        let len = stream_len(&mut src);
        Self::parse(src, name.into(), len)
    }
}

fn stream_len<R: Seek>(src: &mut R) -> Option<u64> {
    let cur = src.stream_position().ok()?;
    let end = src.seek(SeekFrom::End(0)).ok()?;
    src.seek(SeekFrom::Start(cur)).ok()?;
    end.checked_sub(cur)
}

/// Read until `buf` is full or EOF; returns bytes read.
fn read_full<R: Read>(src: &mut R, buf: &mut [u8]) -> io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match src.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

fn le16(b: &[u8], at: usize) -> u16 {
    match b.get(at..at + 2) {
        Some(s) => u16::from_le_bytes([s[0], s[1]]),
        None => 0,
    }
}
fn le32(b: &[u8], at: usize) -> u32 {
    match b.get(at..at + 4) {
        Some(s) => u32::from_le_bytes([s[0], s[1], s[2], s[3]]),
        None => 0,
    }
}

fn is_chunk_id(id: &[u8]) -> bool {
    id.len() == 4 && id.iter().all(|&c| (0x20..0x7f).contains(&c))
}

fn id_str(id: &[u8]) -> String {
    id.iter().map(|&c| if (0x20..0x7f).contains(&c) { c as char } else { '?' }).collect()
}

/// Parsed `fmt ` chunk.
struct Fmt {
    channels: u16,
    sample_rate: u32,
    bits: u16,
    valid_bits: u16,
    format: SampleFormat,
    format_tag: u16,
    extensible: bool,
    channel_mask: Option<u32>,
    block_align: u16,
}

struct Parser<'a, R> {
    src: &'a mut R,
    path: &'a Path,
    pos: u64,
    warnings: Vec<Warning>,
}

impl<R: Read + Seek> Parser<'_, R> {
    fn io(&self, e: io::Error) -> AudioError {
        AudioError::Io { path: self.path.to_path_buf(), offset: Some(self.pos), source: e }
    }
    fn malformed(&self, offset: u64, chunk: Option<&str>, reason: impl Into<String>) -> AudioError {
        AudioError::Malformed {
            path: self.path.to_path_buf(),
            offset,
            chunk: chunk.map(str::to_string),
            reason: reason.into(),
        }
    }
    fn seek_to(&mut self, target: u64) -> Result<(), AudioError> {
        if target != self.pos {
            let res = if target > self.pos && target - self.pos <= i64::MAX as u64 {
                self.src.seek(SeekFrom::Current((target - self.pos) as i64))
            } else {
                self.src.seek(SeekFrom::Start(target))
            };
            if let Err(e) = res {
                // Pipes and FIFOs opened as files cannot seek: skip forward by reading.
                if target < self.pos || e.kind() == io::ErrorKind::Interrupted {
                    return Err(self.io(e));
                }
                let want = target - self.pos;
                let skipped = io::copy(&mut (&mut *self.src).take(want), &mut io::sink()).map_err(|e| self.io(e))?;
                self.pos += skipped;
                return Ok(());
            }
            self.pos = target;
        }
        Ok(())
    }
    fn read_bytes(&mut self, buf: &mut [u8]) -> Result<usize, AudioError> {
        let n = read_full(self.src, buf).map_err(|e| self.io(e))?;
        self.pos += n as u64;
        Ok(n)
    }

    fn parse_fmt(&mut self, offset: u64, b: &[u8]) -> Result<Fmt, AudioError> {
        let body = offset + 8;
        if b.len() < 16 {
            return Err(self.malformed(
                offset,
                Some("fmt "),
                format!("fmt chunk is {} bytes, needs at least 16", b.len()),
            ));
        }
        let tag = le16(b, 0);
        let channels = le16(b, 2);
        let sample_rate = le32(b, 4);
        let block_align_decl = le16(b, 12);
        let bits = le16(b, 14);
        if channels == 0 {
            return Err(self.malformed(body + 2, Some("fmt "), "channel count is 0"));
        }
        if sample_rate == 0 {
            return Err(self.malformed(body + 4, Some("fmt "), "sample rate is 0 Hz"));
        }
        let (mut eff_tag, mut valid_bits, mut channel_mask, extensible) = (tag, bits, None, tag == 0xFFFE);
        if extensible {
            let cb = le16(b, 16);
            if b.len() < 40 || cb < 22 {
                return Err(self.malformed(
                    offset,
                    Some("fmt "),
                    format!(
                        "WAVE_FORMAT_EXTENSIBLE fmt chunk is {} bytes (cbSize {cb}); needs 40 bytes (cbSize 22)",
                        b.len()
                    ),
                ));
            }
            valid_bits = le16(b, 18);
            channel_mask = Some(le32(b, 20));
            let guid = &b[24..40];
            eff_tag = le16(guid, 0);
            if guid[2..16] != KSDATAFORMAT_TAIL {
                let hex: String = guid.iter().map(|x| format!("{x:02x}")).collect();
                return Err(AudioError::UnsupportedFormat {
                    path: self.path.to_path_buf(),
                    offset: body + 24,
                    format_tag: tag,
                    name: format!("WAVE_FORMAT_EXTENSIBLE with non-standard subformat GUID {hex}"),
                    bits,
                });
            }
            if valid_bits == 0 {
                valid_bits = bits;
            }
        }
        let unsupported = |name: String| AudioError::UnsupportedFormat {
            path: self.path.to_path_buf(),
            offset: body,
            format_tag: eff_tag,
            name,
            bits,
        };
        let name = if extensible {
            format!("{} (WAVE_FORMAT_EXTENSIBLE subformat)", format_tag_name(eff_tag))
        } else {
            format_tag_name(eff_tag).to_string()
        };
        if eff_tag != 0x0001 && eff_tag != 0x0003 {
            return Err(unsupported(name));
        }
        if bits == 0 {
            return Err(self.malformed(body + 14, Some("fmt "), "bits per sample is 0"));
        }
        let min_bytes = bits.div_ceil(8);
        // Container size: from block align when it is consistent, else from the bits field.
        let from_align =
            if block_align_decl.checked_rem(channels) == Some(0) { block_align_decl / channels } else { 0 };
        let container = if eff_tag == 3 && (bits == 32 || bits == 64) {
            // Float: the bits field is unambiguous.
            bits / 8
        } else if from_align >= min_bytes && from_align <= 8 {
            from_align
        } else {
            min_bytes
        };
        let format = match (eff_tag, container) {
            (1, 1) => SampleFormat::U8,
            (1, 2) => SampleFormat::I16,
            (1, 3) => SampleFormat::I24,
            (1, 4) => SampleFormat::I32,
            (3, 4) if bits <= 32 => SampleFormat::F32,
            (3, 8) => SampleFormat::F64,
            _ => {
                return Err(unsupported(format!("{name} with {bits}-bit samples in {container}-byte containers")));
            }
        };
        if valid_bits > container * 8 {
            return Err(self.malformed(
                body + 18,
                Some("fmt "),
                format!("valid bits {valid_bits} exceed the {}-bit container", container * 8),
            ));
        }
        let block_align = u16::try_from(container as u32 * channels as u32).map_err(|_| {
            self.malformed(
                body + 2,
                Some("fmt "),
                format!("{channels} channels x {container} bytes overflows the frame size"),
            )
        })?;
        if block_align != block_align_decl {
            self.warnings.push(Warning::BlockAlignMismatch {
                path: self.path.to_path_buf(),
                declared: block_align_decl,
                used: block_align,
            });
        }
        if sample_rate < NORMAL_RATE_RANGE.0 || sample_rate > NORMAL_RATE_RANGE.1 {
            self.warnings.push(Warning::UnusualSampleRate { path: self.path.to_path_buf(), sample_rate });
        }
        Ok(Fmt {
            channels,
            sample_rate,
            bits: container * 8,
            valid_bits,
            format,
            format_tag: eff_tag,
            extensible,
            channel_mask,
            block_align,
        })
    }
}

impl<R: Read + Seek> WavReader<R> {
    fn parse(mut src: R, path: PathBuf, file_len: Option<u64>) -> Result<Self, AudioError> {
        let mut p = Parser { src: &mut src, path: &path, pos: 0, warnings: Vec::new() };
        let mut head = [0u8; SNIFF_LEN];
        let n = p.read_bytes(&mut head[..12])?;
        let rf64 = n >= 12 && (&head[0..4] == b"RF64" || &head[0..4] == b"BW64");
        if n < 12 || (&head[0..4] != b"RIFF" && !rf64) || &head[8..12] != b"WAVE" {
            if n == 12 {
                let more = p.read_bytes(&mut head[12..])?;
                return Err(AudioError::NotWav { path: path.clone(), detected: detect(&head[..12 + more]) });
            }
            if n >= 4 && &head[0..4] == b"RIFF" {
                return Err(p.malformed(
                    0,
                    Some("RIFF"),
                    format!("file is only {n} bytes; a RIFF/WAVE header needs 12"),
                ));
            }
            return Err(AudioError::NotWav { path: path.clone(), detected: detect(&head[..n]) });
        }
        let riff_size = le32(&head, 4);
        let mut fmt: Option<Fmt> = None;
        let mut data: Option<(u64, u32)> = None;
        // RF64: the real (64-bit) data length from the ds64 chunk.
        let mut ds64_data: Option<u64> = None;
        let mut seen: Vec<String> = Vec::new();
        let mut prev_odd = false;
        loop {
            if let Some(len) = file_len {
                if p.pos + 8 > len {
                    break;
                }
            }
            let chunk_off = p.pos;
            let mut hdr = [0u8; 8];
            let got = p.read_bytes(&mut hdr)?;
            if got < 8 {
                break;
            }
            let mut id = [hdr[0], hdr[1], hdr[2], hdr[3]];
            let mut size = le32(&hdr, 4);
            let mut chunk_off = chunk_off;
            if !is_chunk_id(&id) {
                // A writer that forgot the pad byte after an odd chunk: the real header
                // starts one byte earlier.
                let mut recovered = false;
                if prev_odd {
                    // Re-read one byte earlier (needs a seekable source; fails cleanly otherwise).
                    if p.src.seek(SeekFrom::Current(-9)).is_ok() {
                        p.pos -= 9;
                        let mut h2 = [0u8; 8];
                        let got2 = p.read_bytes(&mut h2)?;
                        if got2 == 8 && is_chunk_id(&h2[0..4]) {
                            id = [h2[0], h2[1], h2[2], h2[3]];
                            size = le32(&h2, 4);
                            chunk_off -= 1;
                            recovered = true;
                            p.warnings.push(Warning::MissingPadByte {
                                path: path.clone(),
                                chunk: id_str(&id),
                                offset: chunk_off,
                            });
                        }
                    }
                }
                if !recovered {
                    if fmt.is_some() && data.is_some() {
                        break;
                    }
                    return Err(p.malformed(chunk_off, None, format!(
                        "invalid chunk id bytes {:02x} {:02x} {:02x} {:02x} (RIFF structure broken; chunks before it: {})",
                        hdr[0], hdr[1], hdr[2], hdr[3],
                        if seen.is_empty() { "none".to_string() } else { seen.join(", ") }
                    )));
                }
            }
            seen.push(format!("'{}'", id_str(&id)));
            let body = chunk_off + 8;
            let next = body + size as u64 + (size as u64 & 1);
            prev_odd = size & 1 == 1;
            match &id {
                b"fmt " => {
                    if fmt.is_some() {
                        p.warnings.push(Warning::Other {
                            path: path.clone(),
                            message: format!("second 'fmt ' chunk at byte {chunk_off} ignored"),
                        });
                    } else {
                        let take = (size as usize).min(4096);
                        let mut b = vec![0u8; take];
                        let got = p.read_bytes(&mut b)?;
                        if got < take {
                            return Err(p.malformed(
                                chunk_off,
                                Some("fmt "),
                                format!("fmt chunk declares {size} bytes but the file ends after {got}"),
                            ));
                        }
                        fmt = Some(p.parse_fmt(chunk_off, &b)?);
                    }
                }
                b"ds64" if rf64 => {
                    let mut b = [0u8; 16];
                    let want = (size as usize).min(16);
                    let got = p.read_bytes(&mut b[..want])?;
                    if got < 16 {
                        return Err(p.malformed(
                            chunk_off,
                            Some("ds64"),
                            format!("ds64 chunk has {got} bytes, needs 16"),
                        ));
                    }
                    ds64_data = Some(u64::from(le32(&b, 8)) | (u64::from(le32(&b, 12)) << 32));
                }
                b"data" => {
                    if data.is_none() {
                        data = Some((body, size));
                    }
                    if fmt.is_some() {
                        break;
                    }
                }
                _ => {}
            }
            if fmt.is_some() && data.is_some() {
                break;
            }
            p.seek_to(next)?;
        }
        let seen_list = if seen.is_empty() { "none".to_string() } else { seen.join(", ") };
        let fmt = fmt.ok_or_else(|| AudioError::MissingChunk {
            path: path.clone(),
            chunk: "fmt ",
            scanned_to: p.pos,
            seen: seen_list.clone(),
        })?;
        let (data_offset, data_size) = data.ok_or_else(|| AudioError::MissingChunk {
            path: path.clone(),
            chunk: "data",
            scanned_to: p.pos,
            seen: seen_list,
        })?;
        // Position the source at the first audio byte (the data chunk may have come before fmt).
        if p.pos != data_offset {
            if p.pos > data_offset {
                p.src.seek(SeekFrom::Start(data_offset)).map_err(|e| AudioError::Malformed {
                    path: path.clone(),
                    offset: data_offset,
                    chunk: Some("data".into()),
                    reason: format!("data chunk comes before the fmt chunk and the source cannot seek back: {e}"),
                })?;
                p.pos = data_offset;
            } else {
                p.seek_to(data_offset)?;
            }
        }
        let fb = fmt.block_align as u64;
        let available = file_len.map(|l| l.saturating_sub(data_offset));
        let rf64_size = if rf64 && data_size == u32::MAX { ds64_data } else { None };
        let unknown_len = rf64_size.is_none()
            && (data_size == u32::MAX || (data_size == 0 && (riff_size == 0 || riff_size == u32::MAX)));
        let mut warnings = std::mem::take(&mut p.warnings);
        let (declared, remaining, frames) = if unknown_len {
            warnings.push(Warning::UnknownDataLength { path: path.clone(), data_offset });
            (None, available, available.map(|a| a / fb).unwrap_or(0))
        } else {
            let declared = rf64_size.unwrap_or(data_size as u64);
            let mut remaining = declared;
            if let Some(avail) = available {
                if avail < declared {
                    warnings.push(Warning::TruncatedData {
                        path: path.clone(),
                        data_offset,
                        declared_bytes: declared,
                        actual_bytes: avail,
                        declared_frames: declared / fb,
                        actual_frames: avail / fb,
                    });
                    remaining = avail;
                }
            }
            if remaining / fb == 0 {
                return Err(AudioError::NoSamples {
                    path: path.clone(),
                    detail: if declared / fb == 0 {
                        format!(
                            "the data chunk at byte {} declares {declared} bytes, less than one {fb}-byte frame",
                            data_offset - 8
                        )
                    } else {
                        format!(
                            "the data chunk at byte {} declares {declared} bytes but the file ends at byte {}",
                            data_offset - 8,
                            data_offset + remaining
                        )
                    },
                });
            }
            (Some(declared), Some(remaining), declared / fb)
        };
        if unknown_len && remaining == Some(0) {
            return Err(AudioError::NoSamples {
                path: path.clone(),
                detail: format!("the file ends at the start of the data chunk (byte {data_offset})"),
            });
        }
        let info = WavInfo {
            sample_rate: fmt.sample_rate,
            channels: fmt.channels,
            bits: fmt.bits,
            valid_bits: fmt.valid_bits,
            format: fmt.format,
            format_tag: fmt.format_tag,
            extensible: fmt.extensible,
            channel_mask: fmt.channel_mask,
            block_align: fmt.block_align,
            data_offset,
            data_bytes: declared,
            frames,
            duration: frames as f64 / fmt.sample_rate as f64,
        };
        let mut dec = Decoder::new(path, fmt.format, fmt.channels as usize, fmt.sample_rate, data_offset, remaining);
        // Truncation not visible from the file size (pipes) is reported when EOF comes early.
        if available.is_none() {
            dec.declared_bytes = declared;
        }
        dec.warnings = warnings;
        let frames_available = remaining.map(|r| r / fb);
        Ok(WavReader { src, info, dec, frames_available })
    }
}

impl<R: Read> WavReader<R> {
    /// Header information.
    pub fn info(&self) -> &WavInfo {
        &self.info
    }

    /// The path (or stream label) this reader was opened with.
    pub fn path(&self) -> &Path {
        &self.dec.path
    }

    /// Decode up to `buf.len()` mono samples (channel average, f32 in [-1, 1]) into `buf`.
    /// Fills the whole buffer unless the audio ends; returns the number written, 0 at the
    /// end (and for an empty `buf`). No allocation per call.
    ///
    /// Errors: I/O failure, NaN/Inf in a float file ([`AudioError::NonFinite`]). After an
    /// error the reader should be dropped.
    pub fn read_mono(&mut self, buf: &mut [f32]) -> Result<usize, AudioError> {
        self.dec.read_mono(&mut self.src, buf)
    }

    /// Frames decoded so far.
    pub fn frames_read(&self) -> u64 {
        self.dec.frames_done
    }

    /// Complete frames actually present in the file (declared length clipped to the file
    /// size), when the size is known (regular files, seekable readers); `None` for streams.
    pub fn frames_available(&self) -> Option<u64> {
        self.frames_available
    }

    /// Non-fatal problems found so far (header problems right after opening; truncation
    /// and partial frames once the end is reached).
    pub fn warnings(&self) -> &[Warning] {
        &self.dec.warnings
    }

    /// Take the warnings collected so far, leaving the list empty.
    pub fn take_warnings(&mut self) -> Vec<Warning> {
        std::mem::take(&mut self.dec.warnings)
    }

    /// Give back the underlying reader.
    pub fn into_inner(self) -> R {
        self.src
    }
}
