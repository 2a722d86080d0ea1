//! Checks against the shared real data set. It is not part of the repository: the data
//! folder is `$GGFLOW_DATA`, else `../shared/data` relative to the workspace root
//! (`ggflow_test_support::shared_data`). When absent these tests print why and pass.

use std::path::{Path, PathBuf};

use ggflow_audio::{decode_file_mono, AudioError, SampleFormat, WavReader};
use ggflow_test_support::{shared_data, shared_file, wav_files};

fn is_bad_input(p: &Path) -> bool {
    p.components().any(|c| c.as_os_str() == "bad-inputs")
}

/// Expected (sample rate, duration range in s) by folder, from data/README.md.
fn expectations(p: &Path) -> Option<(u32, f64, f64)> {
    let s = p.to_string_lossy();
    if s.contains("/alsa/") {
        Some((48000, 1.3, 1.6))
    } else if s.contains("/librivox/") {
        Some((16000, 2.5, 7.5))
    } else if s.contains("/arctic/") {
        Some((16000, 3.5, 4.5))
    } else if s.contains("2_scott_0_1_1") {
        Some((16000, 63.0, 65.0))
    } else if s.contains("2_scott_0_2_2") {
        Some((16000, 61.0, 63.0))
    } else if s.contains("zeggs-067") {
        Some((16000, 68.7, 68.9))
    } else {
        None
    }
}

#[test]
fn every_real_wav_decodes() {
    let Some(dir) = shared_data(&[]) else { return };
    let files = wav_files(&dir);
    let good: Vec<&PathBuf> = files.iter().filter(|p| !is_bad_input(p)).collect();
    assert!(!good.is_empty(), "no WAV files under {}", dir.display());
    let mut buf = vec![0.0f32; 4096];
    for p in good {
        let mut r = WavReader::open(p).unwrap_or_else(|e| panic!("{e}"));
        let info = r.info().clone();
        let file_len = std::fs::metadata(p).unwrap().len();
        assert_eq!(info.channels, 1, "{}", p.display());
        // The header's length agrees with the file: no truncation, nothing missing.
        assert_eq!(info.data_bytes, Some(file_len - info.data_offset), "{}", p.display());
        let (mut n, mut sum2, mut peak) = (0u64, 0.0f64, 0.0f32);
        // Independent reference where hound can read the file (it rejects the 16-byte
        // float fmt header, for instance).
        let reference: Option<Vec<f32>> = hound::WavReader::open(p).ok().and_then(|h| {
            let spec = h.spec();
            match (spec.sample_format, spec.bits_per_sample) {
                (hound::SampleFormat::Int, 16) => {
                    h.into_samples::<i16>().map(|s| s.map(|v| v as f32 / 32768.0)).collect::<Result<_, _>>().ok()
                }
                (hound::SampleFormat::Float, 32) => h.into_samples::<f32>().collect::<Result<_, _>>().ok(),
                _ => None,
            }
        });
        loop {
            let k = r.read_mono(&mut buf).unwrap_or_else(|e| panic!("{e}"));
            if k == 0 {
                break;
            }
            if let Some(refs) = &reference {
                assert_eq!(&buf[..k], &refs[n as usize..n as usize + k], "{} differs from hound", p.display());
            }
            for &x in &buf[..k] {
                sum2 += (x as f64) * (x as f64);
                peak = peak.max(x.abs());
            }
            n += k as u64;
        }
        if let Some(refs) = &reference {
            assert_eq!(refs.len() as u64, n);
        }
        assert_eq!(n, info.frames, "{}", p.display());
        assert!(r.warnings().is_empty(), "{}: {:?}", p.display(), r.warnings());
        let rms = (sum2 / n as f64).sqrt();
        assert!(rms > 1e-4 && peak <= 1.0, "{}: rms {rms} peak {peak}", p.display());
        if let Some((rate, lo, hi)) = expectations(p) {
            assert_eq!(info.sample_rate, rate, "{}", p.display());
            assert!(info.duration >= lo && info.duration <= hi, "{}: {} s", p.display(), info.duration);
        }
        println!(
            "{}: {} Hz, {} ch, {:?}, {} frames, {:.3} s, rms {rms:.4}, hound cross-check: {}",
            p.display(),
            info.sample_rate,
            info.channels,
            info.format,
            info.frames,
            info.duration,
            reference.is_some()
        );
    }
}

#[test]
fn float_wav_with_16_byte_fmt() {
    let Some(p) = shared_file("speech/beat-scott/2_scott_0_1_1.wav") else { return };
    let r = WavReader::open(&p).unwrap();
    assert_eq!((r.info().format, r.info().format_tag, r.info().extensible), (SampleFormat::F32, 3, false));
    assert_eq!(r.info().data_offset, 44);
}

#[test]
fn resampled_decode_of_48k_file() {
    let Some(p) = shared_file("speech/alsa/Front_Center.wav") else { return };
    let (s, info, w) = decode_file_mono(&p, 16000).unwrap();
    assert_eq!(info.sample_rate, 48000);
    assert!(w.is_empty());
    assert_eq!(s.len() as u64, (info.frames + 1) / 3);
}

#[test]
fn mp3_named_wav_is_reported_as_mp3() {
    let Some(p) = shared_file("bad-inputs/mp3-named-as.wav") else { return };
    let e = WavReader::open(&p).unwrap_err();
    let msg = e.to_string();
    println!("{msg}");
    assert!(matches!(&e, AudioError::NotWav { detected, .. } if detected.is_mp3()), "{msg}");
    assert!(msg.contains("MP3") && msg.contains("mp3-named-as.wav"), "{msg}");
    assert!(decode_file_mono(&p, 16000).is_err());
}
