//! Writes Praat-style F0 (`time,f0_hz`, time = frame centre) for a WAV file.
//!
//! usage: cargo run --release -p ggflow-features --example praat_f0_csv -- IN.wav OUT.csv
use ggflow_audio::{decode_file_mono, WavReader};
use ggflow_features::dsp::praat_pitch::{PraatPitch, PraatPitchConfig};
use ggflow_test_support::thread_cpu_seconds;
use std::io::Write;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 3 {
        eprintln!("usage: praat_f0_csv IN.wav OUT.csv");
        std::process::exit(2);
    }
    let (x, info, _) = decode_file_mono(&args[1], WavReader::open(&args[1])?.info().sample_rate)?;
    let sr = info.sample_rate;
    let mut p = PraatPitch::new(sr as f64, PraatPitchConfig::default())?;
    // Best of 5 runs (the machine may be shared).
    let mut el = f64::INFINITY;
    let mut tr = Default::default();
    for _ in 0..5 {
        let (t0, c0) = (std::time::Instant::now(), thread_cpu_seconds());
        tr = p.compute(&x);
        let cpu = thread_cpu_seconds() - c0;
        el = el.min(if cpu > 0.0 { cpu } else { t0.elapsed().as_secs_f64() });
    }
    let tr: ggflow_features::dsp::praat_pitch::PitchTrack = tr;
    eprintln!("{:.0}x real time (thread CPU time, best of 5)", x.len() as f64 / sr as f64 / el);
    let mut f = std::io::BufWriter::new(std::fs::File::create(&args[2])?);
    writeln!(f, "time,f0_hz")?;
    for (t, v) in tr.times.iter().zip(&tr.f0) {
        writeln!(f, "{t:.5},{v:.4}")?;
    }
    Ok(())
}
