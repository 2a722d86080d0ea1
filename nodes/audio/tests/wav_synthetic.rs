//! Synthetic WAV files covering every supported layout and the failure modes.

mod common;

use common::*;
use ggflow_audio::{decode_file_mono, AudioError, DetectedFormat, SampleFormat, Warning, WavReader};

fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().expect("tempdir")
}

fn open_bytes(dir: &tempfile::TempDir, name: &str, bytes: &[u8]) -> Result<WavReader, AudioError> {
    WavReader::open(write(dir, name, bytes))
}

#[test]
fn pcm16_mono_exact() {
    let d = tmp();
    let v = [0i16, 1, -1, 16384, -32768, 32767];
    let f = riff(&[(b"fmt ", fmt16(1, 1, 16000, 16)), (b"data", i16s(&v))]);
    let mut r = open_bytes(&d, "a.wav", &f).unwrap();
    let i = r.info().clone();
    assert_eq!((i.sample_rate, i.channels, i.bits, i.format, i.frames), (16000, 1, 16, SampleFormat::I16, 6));
    assert_eq!(i.data_offset, 44);
    assert!((i.duration - 6.0 / 16000.0).abs() < 1e-12);
    let s = read_all(&mut r, 4);
    let want: Vec<f32> = v.iter().map(|&x| x as f32 / 32768.0).collect();
    assert_eq!(s, want);
    assert!(r.warnings().is_empty(), "{:?}", r.warnings());
}

#[test]
fn u8_mono_exact() {
    let d = tmp();
    let f = riff(&[(b"fmt ", fmt16(1, 1, 8000, 8)), (b"data", vec![0u8, 64, 128, 192, 255])]);
    let mut r = open_bytes(&d, "u8.wav", &f).unwrap();
    assert_eq!(r.info().format, SampleFormat::U8);
    // 5 data bytes: odd chunk, pad byte follows.
    assert_eq!(read_all(&mut r, 100), vec![-1.0, -0.5, 0.0, 0.5, 127.0 / 128.0]);
    assert!(r.warnings().is_empty(), "{:?}", r.warnings());
}

#[test]
fn pcm24_stereo_average_exact() {
    let d = tmp();
    let v = [0x40_0000, 0, -0x80_0000, 0x7F_FFFF, 1, -1, 0x20_0000, 0x20_0000];
    let f = riff(&[(b"fmt ", fmt16(1, 2, 44100, 24)), (b"data", i24s(&v))]);
    let mut r = open_bytes(&d, "s24.wav", &f).unwrap();
    assert_eq!((r.info().channels, r.info().bits, r.info().block_align), (2, 24, 6));
    let s = read_all(&mut r, 3);
    let sc = |x: i32| x as f32 / 8_388_608.0;
    let want: Vec<f32> = v.chunks(2).map(|c| (sc(c[0]) + sc(c[1])) * 0.5).collect();
    assert_eq!(s, want);
    assert_eq!(s[0], 0.25);
    assert_eq!(s[3], 0.25);
}

#[test]
fn pcm32_exact() {
    let d = tmp();
    let v = [i32::MIN, 1 << 30, -(1 << 29), 0];
    let f = riff(&[(b"fmt ", fmt16(1, 1, 48000, 32)), (b"data", i32s(&v))]);
    let mut r = open_bytes(&d, "s32.wav", &f).unwrap();
    assert_eq!(read_all(&mut r, 16), vec![-1.0, 0.5, -0.25, 0.0]);
}

#[test]
fn float32_with_16_byte_fmt_and_with_cbsize() {
    let d = tmp();
    let v = [0.0f32, 0.5, -0.75, 1.0, -1.0, 1e-7];
    for (name, fmt) in [("f16.wav", fmt16(3, 1, 16000, 32)), ("f18.wav", fmt18(3, 1, 16000, 32))] {
        let f = riff(&[(b"fmt ", fmt), (b"fact", 6u32.to_le_bytes().to_vec()), (b"data", f32s(&v))]);
        let mut r = open_bytes(&d, name, &f).unwrap();
        assert_eq!((r.info().format, r.info().format_tag), (SampleFormat::F32, 3));
        assert_eq!(read_all(&mut r, 5), v.to_vec(), "{name}");
    }
}

#[test]
fn float64_stereo() {
    let d = tmp();
    let v = [0.5f64, -0.5, 0.25, 0.75];
    let f = riff(&[(b"fmt ", fmt18(3, 2, 22050, 64)), (b"data", f64s(&v))]);
    let mut r = open_bytes(&d, "f64.wav", &f).unwrap();
    assert_eq!(r.info().format, SampleFormat::F64);
    assert_eq!(read_all(&mut r, 8), vec![0.0, 0.5]);
}

#[test]
fn extensible_pcm_and_float() {
    let d = tmp();
    // 24 valid bits in 32-bit containers (left-justified), 2 channels.
    let v = [0x4000_0000i32, 0x4000_0000, -0x8000_0000, 0];
    let f = riff(&[(b"fmt ", fmt_ext(2, 96000, 32, 24, 0x3, 1)), (b"data", i32s(&v))]);
    let mut r = open_bytes(&d, "ext32.wav", &f).unwrap();
    let i = r.info().clone();
    assert!(i.extensible);
    assert_eq!((i.format, i.format_tag, i.bits, i.valid_bits, i.channel_mask), (SampleFormat::I32, 1, 32, 24, Some(3)));
    assert_eq!(read_all(&mut r, 8), vec![0.5, -0.5]);

    // Extensible 16-bit PCM, 1 channel.
    let f = riff(&[(b"fmt ", fmt_ext(1, 16000, 16, 16, 0x4, 1)), (b"data", i16s(&[16384, -16384]))]);
    let mut r = open_bytes(&d, "ext16.wav", &f).unwrap();
    assert_eq!(read_all(&mut r, 8), vec![0.5, -0.5]);

    // Extensible float subformat.
    let f = riff(&[(b"fmt ", fmt_ext(1, 16000, 32, 32, 0x4, 3)), (b"data", f32s(&[0.125, -0.5]))]);
    let mut r = open_bytes(&d, "extf.wav", &f).unwrap();
    assert_eq!(r.info().format, SampleFormat::F32);
    assert_eq!(read_all(&mut r, 8), vec![0.125, -0.5]);

    // Extensible A-law subformat: unsupported, named.
    let f = riff(&[(b"fmt ", fmt_ext(1, 8000, 8, 8, 0x4, 6)), (b"data", vec![0; 8])]);
    let e = open_bytes(&d, "exta.wav", &f).unwrap_err();
    assert!(matches!(e, AudioError::UnsupportedFormat { format_tag: 6, .. }), "{e}");
    assert!(e.to_string().contains("A-law"), "{e}");

    // Extensible fmt cut short.
    let mut short = fmt_ext(1, 8000, 16, 16, 0x4, 1);
    short.truncate(24);
    let f = riff(&[(b"fmt ", short), (b"data", vec![0; 8])]);
    let e = open_bytes(&d, "extshort.wav", &f).unwrap_err();
    assert!(matches!(e, AudioError::Malformed { .. }), "{e}");
}

#[test]
fn odd_and_unknown_chunks_are_skipped() {
    let d = tmp();
    let f = riff(&[
        (b"JUNK", vec![1, 2, 3]),
        (b"fmt ", fmt16(1, 1, 16000, 16)),
        (b"LIST", b"INFOISFT\x05\x00\x00\x00Lavf\x00".to_vec()),
        (b"bext", vec![7; 9]),
        (b"data", i16s(&[100, -100, 200])),
        (b"LIST", b"INFOtail".to_vec()),
    ]);
    let mut r = open_bytes(&d, "chunks.wav", &f).unwrap();
    assert_eq!(read_all(&mut r, 2), vec![100.0 / 32768.0, -100.0 / 32768.0, 200.0 / 32768.0]);
    assert!(r.warnings().is_empty(), "{:?}", r.warnings());
}

#[test]
fn missing_pad_byte_is_tolerated() {
    let d = tmp();
    let f = riff_opts(&[(b"fmt ", fmt16(1, 1, 16000, 16)), (b"JUNK", vec![9; 3]), (b"data", i16s(&[1, 2]))], false);
    let mut r = open_bytes(&d, "nopad.wav", &f).unwrap();
    assert_eq!(read_all(&mut r, 8), vec![1.0 / 32768.0, 2.0 / 32768.0]);
    assert!(r.warnings().iter().any(|w| matches!(w, Warning::MissingPadByte { .. })), "{:?}", r.warnings());
}

#[test]
fn data_before_fmt() {
    let d = tmp();
    let f = riff(&[(b"data", i16s(&[5, 6, 7])), (b"fmt ", fmt16(1, 1, 16000, 16))]);
    let mut r = open_bytes(&d, "datafirst.wav", &f).unwrap();
    assert_eq!(read_all(&mut r, 8), vec![5.0 / 32768.0, 6.0 / 32768.0, 7.0 / 32768.0]);
}

#[test]
fn truncated_data_decodes_what_is_there_and_warns() {
    let d = tmp();
    let mut f = riff(&[(b"fmt ", fmt16(1, 1, 16000, 16)), (b"data", i16s(&[1, 2, 3, 4]))]);
    set_chunk_size(&mut f, b"data", 2000);
    let p = write(&d, "trunc.wav", &f);
    let mut r = WavReader::open(&p).unwrap();
    assert_eq!(r.info().frames, 1000);
    assert_eq!(read_all(&mut r, 64).len(), 4);
    let w = r.warnings();
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(matches!(
        w[0],
        Warning::TruncatedData { declared_bytes: 2000, actual_bytes: 8, declared_frames: 1000, actual_frames: 4, .. }
    ));
    let msg = w[0].to_string();
    assert!(msg.contains("2000") && msg.contains("8 bytes") && msg.contains("trunc.wav"), "{msg}");

    // Cut in the middle of a frame: the partial frame is dropped with a warning too.
    let mut f2 = f.clone();
    f2.pop();
    let mut r = open_bytes(&d, "trunc2.wav", &f2).unwrap();
    assert_eq!(read_all(&mut r, 64).len(), 3);
    assert!(r.warnings().iter().any(|w| matches!(w, Warning::PartialFrame { bytes: 1, .. })), "{:?}", r.warnings());

    // Same truncation through a non-seekable stream: detected when EOF comes early.
    let mut r = WavReader::from_stream(std::io::Cursor::new(f.clone()), "<pipe>").unwrap();
    assert_eq!(read_all(&mut r, 3).len(), 4);
    assert!(matches!(r.warnings(), [Warning::TruncatedData { actual_bytes: 8, .. }]), "{:?}", r.warnings());
}

#[test]
fn odd_data_length_drops_partial_frame() {
    let d = tmp();
    let mut data = i16s(&[10, 20]);
    data.push(0x7f);
    let f = riff(&[(b"fmt ", fmt16(1, 1, 16000, 16)), (b"data", data)]);
    let mut r = open_bytes(&d, "odd.wav", &f).unwrap();
    assert_eq!(read_all(&mut r, 8).len(), 2);
    assert!(matches!(r.warnings(), [Warning::PartialFrame { bytes: 1, frame_bytes: 2, .. }]), "{:?}", r.warnings());
}

#[test]
fn zero_samples_is_an_error() {
    let d = tmp();
    let f = riff(&[(b"fmt ", fmt16(1, 1, 16000, 16)), (b"data", vec![])]);
    let e = open_bytes(&d, "empty-data.wav", &f).unwrap_err();
    assert!(matches!(e, AudioError::NoSamples { .. }), "{e}");
    assert!(e.to_string().contains("empty-data.wav"), "{e}");
    // Declared data but the file ends at the chunk header.
    let mut f = riff(&[(b"fmt ", fmt16(1, 1, 16000, 16)), (b"data", vec![])]);
    set_chunk_size(&mut f, b"data", 1000);
    assert!(matches!(open_bytes(&d, "cut.wav", &f), Err(AudioError::NoSamples { .. })));
    // No data chunk at all.
    let f = riff(&[(b"fmt ", fmt16(1, 1, 16000, 16)), (b"LIST", vec![0; 4])]);
    let e = open_bytes(&d, "nodata.wav", &f).unwrap_err();
    assert!(matches!(e, AudioError::MissingChunk { chunk: "data", .. }), "{e}");
    assert!(e.to_string().contains("LIST"), "{e}");
}

#[test]
fn nan_and_inf_are_errors_naming_the_sample() {
    let d = tmp();
    let mut v = vec![0.1f32; 20000];
    v[16001] = f32::NAN;
    let f = riff(&[(b"fmt ", fmt16(3, 1, 16000, 32)), (b"data", f32s(&v))]);
    let mut r = open_bytes(&d, "nan.wav", &f).unwrap();
    let mut buf = vec![0.0; 1000];
    let e = loop {
        match r.read_mono(&mut buf) {
            Ok(0) => panic!("no error"),
            Ok(_) => {}
            Err(e) => break e,
        }
    };
    match &e {
        AudioError::NonFinite { frame, channel, time, offset, .. } => {
            assert_eq!((*frame, *channel, *offset), (16001, 0, 44 + 16001 * 4));
            assert!((time - 16001.0 / 16000.0).abs() < 1e-9);
        }
        other => panic!("{other}"),
    }
    assert!(e.to_string().contains("frame 16001") && e.to_string().contains("nan.wav"), "{e}");

    // Inf on the second channel of a stereo f64 file.
    let v = [0.0f64, 0.0, 0.1, f64::INFINITY];
    let f = riff(&[(b"fmt ", fmt16(3, 2, 8000, 64)), (b"data", f64s(&v))]);
    let mut r = open_bytes(&d, "inf.wav", &f).unwrap();
    let e = r.read_mono(&mut buf).unwrap_err();
    assert!(matches!(e, AudioError::NonFinite { frame: 1, channel: 1, .. }), "{e}");
}

#[test]
fn float_beyond_unity_warns_but_passes() {
    let d = tmp();
    let f = riff(&[(b"fmt ", fmt16(3, 1, 16000, 32)), (b"data", f32s(&[0.5, 1.5, -2.0]))]);
    let mut r = open_bytes(&d, "loud.wav", &f).unwrap();
    assert_eq!(read_all(&mut r, 8), vec![0.5, 1.5, -2.0]);
    assert!(matches!(r.warnings(), [Warning::FloatOutOfRange { frame: 1, .. }]));
}

#[test]
fn unsupported_codecs_are_named() {
    let d = tmp();
    for (tag, name) in [
        (6u16, "A-law"),
        (7, "mu-law"),
        (0x11, "IMA/DVI ADPCM"),
        (2, "Microsoft ADPCM"),
        (0x55, "MP3"),
        (0x1234, "unknown codec"),
    ] {
        let f = riff(&[(b"fmt ", fmt18(tag, 1, 8000, 8)), (b"data", vec![0; 16])]);
        let e = open_bytes(&d, "codec.wav", &f).unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, AudioError::UnsupportedFormat { format_tag, .. } if format_tag == tag), "{msg}");
        assert!(
            msg.contains(name)
                && msg.contains(&format!("0x{tag:04X}"))
                && msg.contains("codec.wav")
                && msg.contains("byte 20"),
            "{msg}"
        );
    }
    // 64-bit integer PCM and 16-bit float.
    for (tag, bits) in [(1u16, 64u16), (3, 16)] {
        let f = riff(&[(b"fmt ", fmt16(tag, 1, 8000, bits)), (b"data", vec![0; 16])]);
        assert!(matches!(open_bytes(&d, "bits.wav", &f), Err(AudioError::UnsupportedFormat { .. })));
    }
}

#[test]
fn not_wav_is_identified_by_magic() {
    let d = tmp();
    let mut ogg = b"OggS".to_vec();
    ogg.resize(28, 0);
    ogg.extend_from_slice(b"\x01vorbis");
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("id3.wav", b"ID3\x04\x00\x00\x00\x00\x00\x23TSSE".to_vec(), "MP3"),
        ("sync.wav", vec![0xFF, 0xFB, 0x90, 0x64, 0, 0, 0, 0, 0, 0, 0, 0, 0], "MPEG frame sync"),
        ("flac.wav", b"fLaC\x00\x00\x00\x22\x10\x00\x10\x00\x00".to_vec(), "FLAC"),
        ("ogg.wav", ogg, "Ogg Vorbis"),
        ("m4a.wav", b"\x00\x00\x00\x20ftypM4A \x00\x00\x02\x00".to_vec(), "MP4/M4A"),
        ("aiff.wav", b"FORM\x00\x00\x10\x00AIFFCOMM\x00\x00".to_vec(), "AIFF"),
        ("empty.wav", vec![], "empty file"),
        ("text.wav", b"time,value\n0.0,1\n0.1,2\n".to_vec(), "text file"),
        ("short.wav", b"ab".to_vec(), "text file"),
        ("avi.wav", b"RIFF\x00\x10\x00\x00AVI LIST".to_vec(), "form 'AVI '"),
    ];
    for (name, bytes, want) in cases {
        let e = open_bytes(&d, name, &bytes).unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, AudioError::NotWav { .. }), "{name}: {msg}");
        assert!(msg.contains(want) && msg.contains(name), "{name}: {msg}");
    }
    let e = open_bytes(&d, "id3.wav", b"ID3\x04\x00").unwrap_err();
    assert!(matches!(&e, AudioError::NotWav { detected, .. } if detected.is_mp3()));
    assert!(matches!(&e, AudioError::NotWav { detected: DetectedFormat::Mp3Id3, .. }));
    let e = WavReader::open(d.path().join("does-not-exist.wav")).unwrap_err();
    assert!(matches!(e, AudioError::Io { .. }) && e.to_string().contains("does-not-exist.wav"), "{e}");
}

#[test]
fn many_channels_and_rates() {
    let d = tmp();
    // 6 channels: frame value = mean of 0..6 * 1000.
    let frame: Vec<i16> = (0..6).map(|c| c * 1000).collect();
    let data: Vec<i16> = frame.iter().cycle().take(6 * 3).copied().collect();
    let f = riff(&[(b"fmt ", fmt16(1, 6, 48000, 16)), (b"data", i16s(&data))]);
    let mut r = open_bytes(&d, "6ch.wav", &f).unwrap();
    let want = (0..6).map(|c| (c * 1000) as f32 / 32768.0).sum::<f32>() / 6.0;
    assert_eq!(read_all(&mut r, 2), vec![want; 3]);

    // 300 channels (frame bigger than usual block sizes).
    let data: Vec<i16> = vec![3000; 300 * 4];
    let f = riff(&[(b"fmt ", fmt16(1, 300, 16000, 16)), (b"data", i16s(&data))]);
    let mut r = open_bytes(&d, "300ch.wav", &f).unwrap();
    let s = read_all(&mut r, 3);
    assert_eq!(s.len(), 4);
    assert!(s.iter().all(|&x| (x - 3000.0 / 32768.0).abs() < 1e-6));

    for (rate, warn) in [(8000u32, false), (11025, false), (44100, false), (96000, false), (4000, true), (192000, true)]
    {
        let f = riff(&[(b"fmt ", fmt16(1, 1, rate, 16)), (b"data", i16s(&[1, 2, 3]))]);
        let r = open_bytes(&d, "rate.wav", &f).unwrap();
        assert_eq!(r.info().sample_rate, rate);
        assert_eq!(r.warnings().iter().any(|w| matches!(w, Warning::UnusualSampleRate { .. })), warn, "{rate}");
    }
    let f = riff(&[(b"fmt ", fmt16(1, 1, 0, 16)), (b"data", i16s(&[1]))]);
    assert!(matches!(open_bytes(&d, "rate0.wav", &f), Err(AudioError::Malformed { .. })));
    let f = riff(&[(b"fmt ", fmt16(1, 0, 8000, 16)), (b"data", i16s(&[1]))]);
    assert!(matches!(open_bytes(&d, "ch0.wav", &f), Err(AudioError::Malformed { .. })));
}

#[test]
fn wrong_block_align_is_corrected() {
    let d = tmp();
    // Float file claiming 8-byte frames for mono f32: the bits field wins.
    let f = riff(&[(b"fmt ", fmt16_align(3, 1, 16000, 32, 8)), (b"data", f32s(&[0.5, -0.5]))]);
    let mut r = open_bytes(&d, "align-f.wav", &f).unwrap();
    assert_eq!(read_all(&mut r, 8), vec![0.5, -0.5]);
    assert!(matches!(r.warnings(), [Warning::BlockAlignMismatch { declared: 8, used: 4, .. }]), "{:?}", r.warnings());
    // PCM with block align 0: computed from bits.
    let f = riff(&[(b"fmt ", fmt16_align(1, 2, 16000, 16, 0)), (b"data", i16s(&[16384, 16384]))]);
    let mut r = open_bytes(&d, "align0.wav", &f).unwrap();
    assert_eq!(read_all(&mut r, 8), vec![0.5]);
    // 24-bit samples in 4-byte containers without the extensible header.
    let f = riff(&[(b"fmt ", fmt16_align(1, 1, 16000, 24, 4)), (b"data", i32s(&[1 << 30]))]);
    let mut r = open_bytes(&d, "24in32.wav", &f).unwrap();
    assert_eq!((r.info().format, r.info().bits, r.info().valid_bits), (SampleFormat::I32, 32, 24));
    assert_eq!(read_all(&mut r, 8), vec![0.5]);
}

#[test]
fn block_size_does_not_change_output() {
    let d = tmp();
    let v: Vec<i16> = (0..100_000).map(|i| ((i * 7919) % 65536 - 32768) as i16).collect();
    let f = riff(&[(b"fmt ", fmt16(1, 2, 16000, 16)), (b"data", i16s(&v))]);
    let p = write(&d, "long.wav", &f);
    let a = read_all(&mut WavReader::open(&p).unwrap(), 1);
    let b = read_all(&mut WavReader::open(&p).unwrap(), 777);
    let c = read_all(&mut WavReader::open(&p).unwrap(), 1 << 20);
    assert_eq!(a.len(), 50_000);
    assert_eq!(a, b);
    assert_eq!(a, c);
}

#[test]
fn streamed_unknown_length_and_stream_reader() {
    let d = tmp();
    let mut f = riff(&[(b"fmt ", fmt16(1, 1, 16000, 16)), (b"LIST", vec![0; 5]), (b"data", i16s(&[1, 2, 3]))]);
    set_chunk_size(&mut f, b"data", u32::MAX);
    f[4..8].copy_from_slice(&u32::MAX.to_le_bytes());
    let mut r = open_bytes(&d, "streamed.wav", &f).unwrap();
    assert_eq!(r.info().data_bytes, None);
    assert_eq!(r.info().frames, 3);
    assert_eq!(read_all(&mut r, 2).len(), 3);
    assert!(matches!(r.warnings(), [Warning::UnknownDataLength { .. }]), "{:?}", r.warnings());

    // Same via a forward-only stream (chunk skipping by reading).
    let mut r = WavReader::from_stream(std::io::Cursor::new(f), "<stdin>").unwrap();
    assert_eq!(read_all(&mut r, 2), vec![1.0 / 32768.0, 2.0 / 32768.0, 3.0 / 32768.0]);
    // data before fmt cannot work on a stream: clear error, no panic.
    let f = riff(&[(b"data", i16s(&[5, 6, 7])), (b"fmt ", fmt16(1, 1, 16000, 16))]);
    let e = WavReader::from_stream(std::io::Cursor::new(f), "<stdin>").unwrap_err();
    assert!(e.to_string().contains("<stdin>"), "{e}");
}

#[test]
fn decode_file_mono_resamples() {
    let d = tmp();
    let v: Vec<i16> = (0..44100).map(|i| ((i as f64 * 0.05).sin() * 10000.0) as i16).collect();
    let f = riff(&[(b"fmt ", fmt16(1, 1, 44100, 16)), (b"data", i16s(&v))]);
    let p = write(&d, "44k.wav", &f);
    let (s, info, w) = decode_file_mono(&p, 16000).unwrap();
    assert_eq!(info.sample_rate, 44100);
    assert_eq!(s.len(), 16000);
    assert!(w.is_empty());
    let (s, _, _) = decode_file_mono(&p, 44100).unwrap();
    assert_eq!(s.len(), 44100);
    assert_eq!(s[100], v[100] as f32 / 32768.0);
    assert!(decode_file_mono(&p, 0).is_err());
}

/// Truncated and garbage headers must give errors (or decode), never panic.
#[test]
fn garbage_never_panics() {
    let good = riff(&[
        (b"fmt ", fmt_ext(2, 44100, 32, 24, 3, 1)),
        (b"LIST", vec![1, 2, 3]),
        (b"data", i32s(&[1, 2, 3, 4, 5, 6])),
    ]);
    let float = riff(&[(b"fmt ", fmt16(3, 1, 16000, 32)), (b"data", f32s(&[0.5, f32::NAN]))]);
    let mut inputs: Vec<Vec<u8>> = Vec::new();
    for base in [&good, &float] {
        for n in 0..=base.len() {
            inputs.push(base[..n].to_vec());
        }
    }
    // Random single-byte and multi-byte corruptions (deterministic LCG).
    let mut rng = ggflow_test_support::Lcg::new(0x1234_5678);
    let mut rnd = || (rng.next_u64() >> 33) as usize;
    for _ in 0..3000 {
        let mut b = if rnd() % 2 == 0 { good.clone() } else { float.clone() };
        for _ in 0..1 + rnd() % 4 {
            let i = rnd() % b.len();
            b[i] = rnd() as u8;
        }
        inputs.push(b);
    }
    for _ in 0..200 {
        let len = rnd() % 100;
        let mut b: Vec<u8> = (0..len).map(|_| rnd() as u8).collect();
        if len >= 12 && rnd() % 2 == 0 {
            b[..4].copy_from_slice(b"RIFF");
            b[8..12].copy_from_slice(b"WAVE");
        }
        inputs.push(b);
    }
    let mut buf = vec![0.0f32; 5];
    let mut ok = 0;
    for b in &inputs {
        // Seekable in-memory path and the forward-only stream path.
        if let Ok(mut r) = WavReader::new(std::io::Cursor::new(b.clone()), "fuzz.wav") {
            ok += 1;
            while let Ok(n) = r.read_mono(&mut buf) {
                if n == 0 {
                    break;
                }
            }
        }
        if let Ok(mut r) = WavReader::from_stream(&b[..], "fuzz-stream.wav") {
            while let Ok(n) = r.read_mono(&mut buf) {
                if n == 0 {
                    break;
                }
            }
        }
    }
    assert!(ok > 10);
}

/// `WavReader::open` on a FIFO (e.g. `/dev/stdin` fed by a pipe) cannot seek; chunks are
/// skipped by reading instead.
#[cfg(unix)]
#[test]
fn open_on_a_fifo_skips_chunks_by_reading() {
    let d = tmp();
    let fifo = d.path().join("pipe.wav");
    match std::process::Command::new("mkfifo").arg(&fifo).status() {
        Ok(s) if s.success() => {}
        _ => {
            eprintln!("SKIP: mkfifo not available");
            return;
        }
    }
    let f = riff(&[(b"fmt ", fmt16(1, 1, 16000, 16)), (b"LIST", vec![3; 4001]), (b"data", i16s(&[1, -2, 3]))]);
    let p = fifo.clone();
    let writer = std::thread::spawn(move || std::fs::write(p, f));
    let mut r = WavReader::open(&fifo).unwrap();
    assert_eq!(read_all(&mut r, 2), vec![1.0 / 32768.0, -2.0 / 32768.0, 3.0 / 32768.0]);
    assert!(r.warnings().is_empty(), "{:?}", r.warnings());
    writer.join().unwrap().unwrap();
}

#[test]
fn rf64_uses_ds64_length() {
    let d = tmp();
    let mut ds64 = Vec::new();
    ds64.extend_from_slice(&u64::MAX.to_le_bytes()); // riff size (unused)
    ds64.extend_from_slice(&6u64.to_le_bytes()); // data size: 3 frames
    ds64.extend_from_slice(&3u64.to_le_bytes()); // sample count
    ds64.extend_from_slice(&0u32.to_le_bytes()); // table length
    let mut f = riff(&[(b"ds64", ds64), (b"fmt ", fmt16(1, 1, 48000, 16)), (b"data", i16s(&[1, 2, 3, 4]))]);
    f[0..4].copy_from_slice(b"RF64");
    f[4..8].copy_from_slice(&u32::MAX.to_le_bytes());
    set_chunk_size(&mut f, b"data", u32::MAX);
    let mut r = open_bytes(&d, "rf64.wav", &f).unwrap();
    assert_eq!((r.info().data_bytes, r.info().frames), (Some(6), 3));
    // The 4th sample lies beyond the ds64 length and is not audio.
    assert_eq!(read_all(&mut r, 8), vec![1.0 / 32768.0, 2.0 / 32768.0, 3.0 / 32768.0]);
    assert!(r.warnings().is_empty(), "{:?}", r.warnings());
}
