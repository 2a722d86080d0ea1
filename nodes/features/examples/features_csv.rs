//! Writes a feature CSV for a WAV file.
//!
//! usage: cargo run --release -p ggflow-features --example features_csv -- IN.wav OUT.csv [--set spectral,mfcc,mel,f0]
//! Compare with openSMILE: python3 ../shared/reference/compare.py OUT.csv REF.egemaps.csv
//! F0 only (`--set f0`) writes Praat's grid (`time` = frame centre, `f0_hz`):
//!   python3 ../shared/reference/compare.py OUT.csv REF.praat_f0.csv --time-col time --nz
use ggflow_audio::{decode_file_mono, WavReader};
use ggflow_features::dsp::gemaps::{compute_features, FeatureSet};
use ggflow_test_support::thread_cpu_seconds;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 3 {
        eprintln!("usage: features_csv IN.wav OUT.csv [--set spectral,mfcc,mel,f0]");
        std::process::exit(2);
    }
    let mut sets = vec![FeatureSet::Spectral];
    if let Some(i) = args.iter().position(|a| a == "--set") {
        let spec = args.get(i + 1).ok_or("--set needs a value")?;
        sets = spec.split(',').map(|s| s.trim().parse()).collect::<Result<_, _>>()?;
    }
    let (x, info, _) = decode_file_mono(&args[1], WavReader::open(&args[1])?.info().sample_rate)?;
    let sr = info.sample_rate;
    let c0 = thread_cpu_seconds();
    let t0 = std::time::Instant::now();
    let table = compute_features(&x, sr as f64, &sets)?;
    let cpu = thread_cpu_seconds() - c0;
    let el = if cpu > 0.0 { cpu } else { t0.elapsed().as_secs_f64() };
    eprintln!("{} rows, {:.0}x real time (thread CPU)", table.times.len(), x.len() as f64 / sr as f64 / el);
    table.write_csv(std::io::BufWriter::new(std::fs::File::create(&args[2])?))?;
    Ok(())
}
