//! Raw PCM reader: format parsing, partial reads, trailing partial frame.

use std::io::Read;

use ggflow_audio::{AudioError, PcmFormat, PcmReader, Warning};

/// A reader that hands out at most `step` bytes per call (like a pipe).
struct Trickle<'a> {
    data: &'a [u8],
    step: usize,
    interrupt: bool,
}

impl Read for Trickle<'_> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        self.interrupt = !self.interrupt;
        if self.interrupt {
            return Err(std::io::Error::new(std::io::ErrorKind::Interrupted, "signal"));
        }
        let n = self.step.min(buf.len()).min(self.data.len());
        buf[..n].copy_from_slice(&self.data[..n]);
        self.data = &self.data[n..];
        Ok(n)
    }
}

fn read_all<R: Read>(r: &mut PcmReader<R>, block: usize) -> Vec<f32> {
    let mut out = Vec::new();
    let mut buf = vec![0.0; block];
    loop {
        let n = r.read_mono(&mut buf).unwrap();
        if n == 0 {
            return out;
        }
        out.extend_from_slice(&buf[..n]);
    }
}

#[test]
fn parse_format_names() {
    for (s, f) in [
        ("s16le", PcmFormat::S16Le),
        ("S16_LE", PcmFormat::S16Le),
        ("pcm_s16le", PcmFormat::S16Le),
        ("s24le", PcmFormat::S24Le),
        ("S24_3LE", PcmFormat::S24Le),
        ("s32le", PcmFormat::S32Le),
        ("f32le", PcmFormat::F32Le),
        ("FLOAT_LE", PcmFormat::F32Le),
        ("f64le", PcmFormat::F64Le),
        ("u8", PcmFormat::U8),
        ("U8", PcmFormat::U8),
    ] {
        assert_eq!(s.parse::<PcmFormat>().unwrap(), f, "{s}");
    }
    for f in PcmFormat::ALL {
        assert_eq!(f.name().parse::<PcmFormat>().unwrap(), f);
        assert_eq!(f.to_string(), f.name());
    }
    let e = "s16be".parse::<PcmFormat>().unwrap_err();
    assert!(e.to_string().contains("big-endian") && e.to_string().contains("s16le"), "{e}");
    assert!(matches!("mp3".parse::<PcmFormat>(), Err(AudioError::InvalidParameter(_))));
}

#[test]
fn all_formats_decode_exactly() {
    let cases: Vec<(PcmFormat, Vec<u8>, Vec<f32>)> = vec![
        (PcmFormat::U8, vec![0, 128, 192], vec![-1.0, 0.0, 0.5]),
        (PcmFormat::S16Le, [16384i16, -32768].iter().flat_map(|x| x.to_le_bytes()).collect(), vec![0.5, -1.0]),
        (PcmFormat::S24Le, vec![0x00, 0x00, 0x40, 0x00, 0x00, 0xC0], vec![0.5, -0.5]),
        (PcmFormat::S32Le, [1i32 << 30, i32::MIN].iter().flat_map(|x| x.to_le_bytes()).collect(), vec![0.5, -1.0]),
        (PcmFormat::F32Le, [0.25f32, -0.125].iter().flat_map(|x| x.to_le_bytes()).collect(), vec![0.25, -0.125]),
        (PcmFormat::F64Le, [0.25f64, -0.125].iter().flat_map(|x| x.to_le_bytes()).collect(), vec![0.25, -0.125]),
    ];
    for (fmt, bytes, want) in cases {
        let mut r = PcmReader::new(&bytes[..], fmt, 16000, 1).unwrap();
        assert_eq!(read_all(&mut r, 16), want, "{fmt}");
        assert_eq!(r.frames_read(), want.len() as u64);
        assert!(r.warnings().is_empty());
    }
}

#[test]
fn partial_reads_and_trailing_partial_frame() {
    // Stereo s24le, 50 frames, then 4 stray bytes (an incomplete 6-byte frame).
    let mut bytes = Vec::new();
    let mut want = Vec::new();
    for i in 0..50i32 {
        let (l, r) = (i * 10_000, -i * 5_000);
        bytes.extend_from_slice(&l.to_le_bytes()[..3]);
        bytes.extend_from_slice(&r.to_le_bytes()[..3]);
        want.push((l as f32 / 8_388_608.0 + r as f32 / 8_388_608.0) * 0.5);
    }
    bytes.extend_from_slice(&[1, 2, 3, 4]);
    for step in [1usize, 2, 5, 7, 1000] {
        let src = Trickle { data: &bytes, step, interrupt: false };
        let mut r = PcmReader::new(src, PcmFormat::S24Le, 48000, 2).unwrap().with_name("<stdin>");
        let got = read_all(&mut r, 13);
        assert_eq!(got, want, "step {step}");
        assert!(
            matches!(r.warnings(), [Warning::PartialFrame { bytes: 4, frame_bytes: 6, offset: 300, .. }]),
            "{:?}",
            r.warnings()
        );
        assert!(r.warnings()[0].to_string().contains("<stdin>"));
        assert!((r.time() - 50.0 / 48000.0).abs() < 1e-12);
    }
    // Filling mode gives the same samples.
    let src = Trickle { data: &bytes, step: 3, interrupt: false };
    let mut r = PcmReader::new(src, PcmFormat::S24Le, 48000, 2).unwrap();
    r.set_low_latency(false);
    let mut buf = vec![0.0; 20];
    assert_eq!(r.read_mono(&mut buf).unwrap(), 20);
    assert_eq!(&buf[..], &want[..20]);
}

#[test]
fn empty_stream_and_bad_parameters() {
    let mut r = PcmReader::new(&[][..], PcmFormat::S16Le, 16000, 1).unwrap().with_name("<stdin>");
    let e = r.read_mono(&mut [0.0; 8]).unwrap_err();
    assert!(matches!(e, AudioError::NoSamples { .. }) && e.to_string().contains("<stdin>"), "{e}");
    // One byte of a 2-byte frame: still no samples.
    let mut r = PcmReader::new(&[7u8][..], PcmFormat::S16Le, 16000, 1).unwrap();
    assert!(matches!(r.read_mono(&mut [0.0; 8]), Err(AudioError::NoSamples { .. })));
    assert!(PcmReader::new(&[][..], PcmFormat::S16Le, 0, 1).is_err());
    assert!(PcmReader::new(&[][..], PcmFormat::S16Le, 16000, 0).is_err());
}

#[test]
fn nan_in_float_stream_is_an_error() {
    let bytes: Vec<u8> = [0.1f32, 0.2, f32::NAN].iter().flat_map(|x| x.to_le_bytes()).collect();
    let mut r = PcmReader::new(&bytes[..], PcmFormat::F32Le, 16000, 1).unwrap();
    r.set_low_latency(false);
    let e = r.read_mono(&mut [0.0; 8]).unwrap_err();
    assert!(matches!(e, AudioError::NonFinite { frame: 2, offset: 8, .. }), "{e}");
}
