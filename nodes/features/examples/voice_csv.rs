//! Writes frameTime + the 15 voice LLD columns (openSMILE names) as CSV.
//! usage: cargo run --release -p ggflow-features --example voice_csv -- IN.wav OUT.csv
use ggflow_features::dsp::voice::voice_lld;
use std::io::Write;

fn read_wav(path: &str) -> Result<(Vec<f32>, u32), String> {
    let mut r = hound::WavReader::open(path).map_err(|e| format!("{path}: {e}"))?;
    let spec = r.spec();
    let ch = spec.channels.max(1) as usize;
    let raw: Vec<f32> = match spec.sample_format {
        hound::SampleFormat::Float => r.samples::<f32>().collect::<Result<_, _>>().map_err(|e| e.to_string())?,
        hound::SampleFormat::Int => {
            let scale = (1u64 << (spec.bits_per_sample.max(1) - 1)) as f32;
            r.samples::<i32>()
                .map(|s| s.map(|v| v as f32 / scale))
                .collect::<Result<_, _>>()
                .map_err(|e| e.to_string())?
        }
    };
    let mono = raw.chunks(ch).map(|c| c.iter().sum::<f32>() / ch as f32).collect();
    Ok((mono, spec.sample_rate))
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 3 {
        eprintln!("usage: voice_csv IN.wav OUT.csv");
        std::process::exit(2);
    }
    let (x, sr) = match read_wav(&args[1]) {
        Ok(v) => v,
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
