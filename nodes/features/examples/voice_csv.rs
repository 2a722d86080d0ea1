//! Writes frameTime + the 15 voice LLD columns (openSMILE names) as CSV.
//! usage: cargo run --release -p ggflow-features --example voice_csv -- IN.wav OUT.csv
use ggflow_audio::{decode_file_mono, WavReader};
use ggflow_features::dsp::voice::voice_lld;
use std::io::Write;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 3 {
        eprintln!("usage: voice_csv IN.wav OUT.csv");
        std::process::exit(2);
    }
    let decoded = WavReader::open(&args[1]).and_then(|r| decode_file_mono(&args[1], r.info().sample_rate));
    let (x, sr) = match decoded {
        Ok((x, info, _)) => (x, info.sample_rate),
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(1);
        }
    };
    if sr != 16000 {
        eprintln!("warning: sample rate {sr} Hz, voice features assume 16 kHz");
    }
    let t = std::time::Instant::now();
    let v = voice_lld(&x);
    let el = t.elapsed().as_secs_f64();
    let dur = x.len() as f64 / sr as f64;
    eprintln!("{:.1} s audio in {:.4} s: {:.0}x real time", dur, el, dur / el);
    let mut f = std::io::BufWriter::new(std::fs::File::create(&args[2]).expect("create output"));
    let cols = v.columns();
    let mut line = String::from("frameTime");
    for (n, _) in cols.iter() {
        line.push(',');
        line.push_str(n);
    }
    writeln!(f, "{line}").expect("write");
    for i in 0..v.len() {
        let mut line = format!("{}", v.frame_time[i]);
        for (_, c) in cols.iter() {
            line.push_str(&format!(",{}", c[i]));
        }
        writeln!(f, "{line}").expect("write");
    }
}
