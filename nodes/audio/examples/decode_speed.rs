//! Decode speed: `cargo run --release -p ggflow-audio --example decode_speed [FILE.wav ...]`.
//! Without arguments, uses the longest WAV under `$GGFLOW_DATA` (default ../shared/data).

use std::path::PathBuf;
use std::time::Instant;

use ggflow_audio::{Resampler, WavReader};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut files: Vec<PathBuf> = std::env::args().skip(1).map(PathBuf::from).collect();
    if files.is_empty() {
        let dir = ggflow_test_support::data_dir();
        let mut all = ggflow_test_support::wav_files(&dir);
        all.retain(|p| !p.to_string_lossy().contains("bad-inputs"));
        all.sort_by_key(|p| std::fs::metadata(p).map(|m| m.len()).unwrap_or(0));
        files.extend(all.pop());
        if files.is_empty() {
            eprintln!("no WAV file given, and none under {} (set GGFLOW_DATA)", dir.display());
            return Ok(());
        }
    }
    let mut block = vec![0.0f32; 4096];
    for f in &files {
        let mut best = f64::MAX;
        let mut frames = 0;
        let mut info = None;
        for _ in 0..5 {
            let t = Instant::now();
            let mut r = WavReader::open(f)?;
            let mut n = 0u64;
            loop {
                let k = r.read_mono(&mut block)?;
                if k == 0 {
                    break;
                }
                n += k as u64;
            }
            best = best.min(t.elapsed().as_secs_f64());
            frames = n;
            info = Some(r.info().clone());
        }
        let info = info.ok_or("no run")?;
        println!(
            "{}: {:?} {} Hz {} ch, {} frames ({:.1} s audio): decode {:.2} ms = {:.1} M frames/s ({:.0}x real time)",
            f.display(),
            info.format,
            info.sample_rate,
            info.channels,
            frames,
            info.duration,
            best * 1e3,
            frames as f64 / best / 1e6,
            info.duration / best
        );
    }
    // Resampling throughput, 60 s of 44.1 kHz and 48 kHz to 16 kHz.
    for from in [44_100u32, 48_000] {
        let input: Vec<f32> = (0..from as usize * 60).map(|i| (i as f32 * 0.01).sin() * 0.5).collect();
        let mut r = Resampler::new(from, 16_000)?;
        let mut out = Vec::with_capacity(16_000 * 61);
        let t = Instant::now();
        for c in input.chunks(4096) {
            r.process(c, &mut out)?;
        }
        r.flush(&mut out)?;
        let dt = t.elapsed().as_secs_f64();
        println!(
            "resample {from} -> 16000: 60 s in {:.2} ms = {:.1} M input samples/s ({:.0}x real time), {} out",
            dt * 1e3,
            input.len() as f64 / dt / 1e6,
            60.0 / dt,
            out.len()
        );
    }
    Ok(())
}
