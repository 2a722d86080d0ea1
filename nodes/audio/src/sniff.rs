//! Guessing what a non-WAV file is from its first bytes, so errors can say
//! "this is an MP3" instead of "bad header".

use std::fmt;

/// How many leading bytes [`detect`] looks at (it works with fewer).
pub const SNIFF_LEN: usize = 64;

/// What a file looks like, judged by its magic bytes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DetectedFormat {
    /// Zero-length file.
    Empty,
    /// A RIFF/WAVE (or RF64/BW64 WAVE) header (only returned by [`detect`] itself; never
    /// inside an error).
    Wav,
    /// MP3 starting with an ID3v2 tag.
    Mp3Id3,
    /// MPEG audio (MP1/2/3) starting with a frame sync.
    MpegAudio,
    /// AAC in an ADTS stream.
    AacAdts,
    Flac,
    /// Ogg container; `codec` is "Vorbis", "Opus", "FLAC", "Speex" when recognised.
    Ogg {
        codec: Option<&'static str>,
    },
    /// ISO base media (MP4, M4A, MOV, 3GP); `brand` is the ftyp major brand.
    Mp4 {
        brand: String,
    },
    /// AIFF or AIFF-C.
    Aiff,
    /// Matroska / WebM.
    Matroska,
    /// RF64/BW64 without a WAVE form.
    Rf64,
    /// Big-endian RIFF ("RIFX"), not supported.
    Rifx,
    /// A RIFF file that is not WAVE (AVI, WEBP, ...).
    RiffOther {
        form: String,
    },
    /// Apple Core Audio Format.
    Caf,
    /// Sun/NeXT .au.
    SunAu,
    WavPack,
    Amr,
    /// A Git LFS pointer file instead of the real content.
    GitLfsPointer,
    /// HTML or XML text (e.g. an error page saved instead of the download).
    Markup,
    /// Plain text; `first_line` is a short excerpt.
    Text {
        first_line: String,
    },
    /// Unrecognised binary data; `head` holds the first bytes in hex.
    Unknown {
        head: String,
    },
}

impl DetectedFormat {
    /// True when the file is some (compressed or foreign) audio/video container.
    pub fn is_audio(&self) -> bool {
        matches!(
            self,
            DetectedFormat::Mp3Id3
                | DetectedFormat::MpegAudio
                | DetectedFormat::AacAdts
                | DetectedFormat::Flac
                | DetectedFormat::Ogg { .. }
                | DetectedFormat::Mp4 { .. }
                | DetectedFormat::Aiff
                | DetectedFormat::Matroska
                | DetectedFormat::Rf64
                | DetectedFormat::Rifx
                | DetectedFormat::Caf
                | DetectedFormat::SunAu
                | DetectedFormat::WavPack
                | DetectedFormat::Amr
        )
    }

    /// True for MP3 (with ID3 tag or bare MPEG frame sync).
    pub fn is_mp3(&self) -> bool {
        matches!(self, DetectedFormat::Mp3Id3 | DetectedFormat::MpegAudio)
    }
}

impl fmt::Display for DetectedFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DetectedFormat::Empty => write!(f, "an empty file (0 bytes)"),
            DetectedFormat::Wav => write!(f, "a RIFF/WAVE file"),
            DetectedFormat::Mp3Id3 => write!(f, "an MP3 file (starts with an ID3v2 tag)"),
            DetectedFormat::MpegAudio => {
                write!(f, "an MP3/MPEG audio file (starts with an MPEG frame sync)")
            }
            DetectedFormat::AacAdts => write!(f, "an AAC (ADTS) file"),
            DetectedFormat::Flac => write!(f, "a FLAC file (magic 'fLaC')"),
            DetectedFormat::Ogg { codec: Some(c) } => write!(f, "an Ogg {c} file (magic 'OggS')"),
            DetectedFormat::Ogg { codec: None } => write!(f, "an Ogg file (magic 'OggS')"),
            DetectedFormat::Mp4 { brand } => {
                write!(f, "an MP4/M4A (ISO media) file (ftyp brand '{brand}')")
            }
            DetectedFormat::Aiff => write!(f, "an AIFF file (magic 'FORM'/'AIFF')"),
            DetectedFormat::Matroska => write!(f, "a Matroska/WebM file"),
            DetectedFormat::Rf64 => write!(f, "an RF64/BW64 file without a WAVE form"),
            DetectedFormat::Rifx => write!(f, "a big-endian RIFX file, which is not supported"),
            DetectedFormat::RiffOther { form } => {
                write!(f, "a RIFF file of form '{form}', not 'WAVE'")
            }
            DetectedFormat::Caf => write!(f, "an Apple CAF file"),
            DetectedFormat::SunAu => write!(f, "a Sun/NeXT .au file"),
            DetectedFormat::WavPack => write!(f, "a WavPack file"),
            DetectedFormat::Amr => write!(f, "an AMR file"),
            DetectedFormat::GitLfsPointer => {
                write!(f, "a Git LFS pointer (text), not the audio itself; run `git lfs pull`")
            }
            DetectedFormat::Markup => write!(f, "an HTML/XML text file"),
            DetectedFormat::Text { first_line } => write!(f, "a text file (starts \"{first_line}\")"),
            DetectedFormat::Unknown { head } => {
                write!(f, "unrecognised binary data (first bytes: {head})")
            }
        }
    }
}

fn fourcc(b: &[u8]) -> String {
    b.iter().map(|&c| if (0x20..0x7f).contains(&c) { c as char } else { '?' }).collect()
}

/// Guess the format of a file from its first bytes (`head`, ideally [`SNIFF_LEN`] bytes).
pub fn detect(head: &[u8]) -> DetectedFormat {
    let h = head;
    if h.is_empty() {
        return DetectedFormat::Empty;
    }
    let starts = |m: &[u8]| h.starts_with(m);
    if h.len() >= 12 && starts(b"RIFF") {
        let form = &h[8..12];
        if form == b"WAVE" {
            return DetectedFormat::Wav;
        }
        return DetectedFormat::RiffOther { form: fourcc(form) };
    }
    if (starts(b"RF64") || starts(b"BW64")) && h.get(8..12) == Some(b"WAVE") {
        return DetectedFormat::Wav;
    }
    if starts(b"RF64") || starts(b"BW64") {
        return DetectedFormat::Rf64;
    }
    if starts(b"RIFX") {
        return DetectedFormat::Rifx;
    }
    if starts(b"ID3") {
        return DetectedFormat::Mp3Id3;
    }
    if starts(b"fLaC") {
        return DetectedFormat::Flac;
    }
    if starts(b"OggS") {
        let rest = h.get(28..).unwrap_or(&[]);
        let codec = if rest.starts_with(b"OpusHead") {
            Some("Opus")
        } else if rest.starts_with(b"\x01vorbis") {
            Some("Vorbis")
        } else if rest.starts_with(b"\x7fFLAC") {
            Some("FLAC")
        } else if rest.starts_with(b"Speex") {
            Some("Speex")
        } else {
            None
        };
        return DetectedFormat::Ogg { codec };
    }
    if h.len() >= 8 && &h[4..8] == b"ftyp" {
        let brand = h.get(8..12).map(fourcc).unwrap_or_default();
        return DetectedFormat::Mp4 { brand };
    }
    if starts(b"FORM") && h.len() >= 12 && (&h[8..12] == b"AIFF" || &h[8..12] == b"AIFC") {
        return DetectedFormat::Aiff;
    }
    if starts(&[0x1A, 0x45, 0xDF, 0xA3]) {
        return DetectedFormat::Matroska;
    }
    if starts(b"caff") {
        return DetectedFormat::Caf;
    }
    if starts(b".snd") {
        return DetectedFormat::SunAu;
    }
    if starts(b"wvpk") {
        return DetectedFormat::WavPack;
    }
    if starts(b"#!AMR") {
        return DetectedFormat::Amr;
    }
    if h.len() >= 2 && h[0] == 0xFF && (h[1] & 0xF0) == 0xF0 && (h[1] & 0x06) == 0 {
        return DetectedFormat::AacAdts;
    }
    if h.len() >= 2 && h[0] == 0xFF && (h[1] & 0xE0) == 0xE0 && (h[1] & 0x06) != 0 {
        return DetectedFormat::MpegAudio;
    }
    if starts(b"version https://git-lfs") {
        return DetectedFormat::GitLfsPointer;
    }
    // Text: valid UTF-8 (allowing a cut multi-byte char at the end) without control bytes
    // other than whitespace.
    let text_ok = match std::str::from_utf8(h) {
        Ok(_) => true,
        Err(e) => e.valid_up_to() + 4 > h.len() && e.error_len().is_none(),
    };
    let no_ctrl = h.iter().all(|&c| c >= 0x20 || c == b'\n' || c == b'\r' || c == b'\t');
    if text_ok && no_ctrl {
        let s = String::from_utf8_lossy(h);
        let trimmed = s.trim_start_matches('\u{feff}').trim_start();
        let lower: String = trimmed.chars().take(15).collect::<String>().to_ascii_lowercase();
        if lower.starts_with("<?xml") || lower.starts_with("<!doctype") || lower.starts_with("<html") {
            return DetectedFormat::Markup;
        }
        let first_line: String = trimmed.lines().next().unwrap_or("").chars().take(40).collect();
        return DetectedFormat::Text { first_line };
    }
    let head = h.iter().take(8).map(|b| format!("{b:02x}")).collect::<Vec<_>>().join(" ");
    DetectedFormat::Unknown { head }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn magic_bytes() {
        assert_eq!(detect(b""), DetectedFormat::Empty);
        assert_eq!(detect(b"ID3\x04\x00\x00"), DetectedFormat::Mp3Id3);
        assert_eq!(detect(&[0xFF, 0xFB, 0x90, 0x64]), DetectedFormat::MpegAudio);
        assert_eq!(detect(&[0xFF, 0xF1, 0x50, 0x80]), DetectedFormat::AacAdts);
        assert_eq!(detect(b"fLaC\x00\x00\x00\x22"), DetectedFormat::Flac);
        assert_eq!(detect(b"OggS\x00\x02"), DetectedFormat::Ogg { codec: None });
        let mut ogg = b"OggS".to_vec();
        ogg.resize(28, 0);
        ogg.extend_from_slice(b"OpusHead");
        assert_eq!(detect(&ogg), DetectedFormat::Ogg { codec: Some("Opus") });
        assert!(matches!(detect(b"\x00\x00\x00\x20ftypM4A \x00"), DetectedFormat::Mp4 { brand } if brand == "M4A "));
        assert_eq!(detect(b"FORM\x00\x00\x10\x00AIFFCOMM"), DetectedFormat::Aiff);
        assert_eq!(detect(b"RIFF\x00\x00\x00\x00WAVEfmt "), DetectedFormat::Wav);
        assert!(matches!(detect(b"RIFF\x00\x00\x00\x00AVI LIST"), DetectedFormat::RiffOther { .. }));
        assert!(
            matches!(detect(b"hello,world\n1,2\n"), DetectedFormat::Text { first_line } if first_line == "hello,world")
        );
        assert_eq!(detect(b"<!DOCTYPE html><html>"), DetectedFormat::Markup);
        assert_eq!(detect(b"version https://git-lfs.github.com/spec/v1\n"), DetectedFormat::GitLfsPointer);
        assert!(matches!(detect(&[0, 1, 2, 3, 200, 201]), DetectedFormat::Unknown { .. }));
    }
}
