//! Agreement of the voice LLDs with openSMILE 2.6 eGeMAPSv02 on the shared 16 kHz WAVs.
//! Runs only when the data is present (env `GGFLOW_DATA`, default /work/shared/data; the
//! reference CSVs are expected in `$GGFLOW_DATA/../reference/expected`).
//! `cargo test -p ggflow-features --release --test voice_data -- --nocapture` prints the table.
use ggflow_features::dsp::voice::{voice_lld, VOICE_COLUMNS};
use std::path::{Path, PathBuf};

fn read_wav(p: &Path) -> Option<Vec<f32>> {
    let mut r = hound::WavReader::open(p).ok()?;
    let spec = r.spec();
    if spec.sample_rate != 16000 || spec.channels != 1 {
        return None;
    }
    match spec.sample_format {
        hound::SampleFormat::Int => {
            let sc = (1u64 << (spec.bits_per_sample.max(1) - 1)) as f32;
            r.samples::<i32>().map(|s| s.ok().map(|v| v as f32 / sc)).collect()
        }
        hound::SampleFormat::Float => r.samples::<f32>().map(|s| s.ok()).collect(),
    }
}

fn read_ref(p: &Path) -> Option<(Vec<String>, Vec<Vec<f64>>)> {
    let txt = std::fs::read_to_string(p).ok()?;
    let mut lines = txt.lines();
    let head: Vec<String> = lines.next()?.split(',').map(|s| s.to_string()).collect();
    let rows = lines
        .filter(|l| !l.is_empty())
        .map(|l| l.split(',').map(|v| v.parse::<f64>().unwrap_or(f64::NAN)).collect())
        .collect();
    Some((head, rows))
}

fn pearson(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    if x.len() < 3 {
        return f64::NAN;
    }
    let mx = x.iter().sum::<f64>() / n;
    let my = y.iter().sum::<f64>() / n;
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx) * (a - mx);
        syy += (b - my) * (b - my);
    }
    sxy / (sxx * syy).sqrt()
}

/// Minimum r per column required on every 16 kHz file (achieved minimum minus a margin).
const MIN_R: [f64; 15] = [
    0.99, // F0semitone
    0.95, // jitterLocal
    0.95, // shimmerLocaldB
    0.99, // HNRdBACF
    0.99, // H1-H2
    0.99, // H1-A3
    0.98, // F1frequency
    0.95, // F1bandwidth
    0.98, // F1amplitude
    0.98, // F2frequency
    0.75, // F2bandwidth
    0.98, // F2amplitude
    0.98, // F3frequency
    0.85, // F3bandwidth
    0.98, // F3amplitude
];

#[test]
fn agrees_with_opensmile_egemaps() {
    let data = PathBuf::from(
        std::env::var("GGFLOW_DATA")
            .unwrap_or_else(|_| concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data").into()),
    );
    let refdir = data.join("../reference/expected");
    if !data.is_dir() || !refdir.is_dir() {
        eprintln!("voice_data: {} or {} missing, skipping", data.display(), refdir.display());
        return;
    }
    let files = [
        "paired/zeggs-067/067_Speech_2_x_1_0.wav",
        "speech/beat-scott/2_scott_0_1_1.wav",
        "speech/beat-scott/2_scott_0_2_2.wav",
        "speech/arctic/arctic_a0007.wav",
        "speech/librivox/sense_and_sensibility_01_austen_64kb-0870.wav",
        "speech/librivox/sense_and_sensibility_01_austen_64kb-0880.wav",
        "speech/librivox/sense_and_sensibility_01_austen_64kb-0890.wav",
        "speech/librivox/sense_and_sensibility_01_austen_64kb-0920.wav",
        "speech/librivox/sense_and_sensibility_01_austen_64kb-0930.wav",
    ];
    let mut failures = Vec::new();
    let mut tested = 0;
    for f in files {
        let wav = data.join(f);
        let stem = wav.file_stem().and_then(|s| s.to_str()).unwrap_or("").to_string();
        let Some(x) = read_wav(&wav) else {
            eprintln!("{stem}: cannot read as 16 kHz mono with hound, skipped");
            continue;
        };
        let Some((head, rows)) = read_ref(&refdir.join(format!("{stem}.egemaps.csv"))) else {
            eprintln!("{stem}: no reference CSV, skipped");
            continue;
        };
        tested += 1;
        let v = voice_lld(&x);
        let cols = v.columns();
        let n = rows.len().min(v.len());
        let f0_ref = head.iter().position(|h| h == VOICE_COLUMNS[0]);
        let mut agree = 0usize;
        if let Some(ci) = f0_ref {
            for (row, &ours) in rows.iter().zip(cols[0].1).take(n) {
                agree += ((row[ci] == 0.0) == (ours == 0.0)) as usize;
            }
        }
        let voicing = agree as f64 / n.max(1) as f64;
        if voicing < 0.99 {
            failures.push(format!("{stem}: voicing agreement {voicing:.3} < 0.99"));
        }
        let mut line = format!("{stem:44} voicing={voicing:.3}");
        for (c, (name, ours)) in cols.iter().enumerate() {
            let Some(ci) = head.iter().position(|h| h == name) else { continue };
            let (mut xs, mut ys) = (Vec::new(), Vec::new());
            for i in 0..n {
                let (a, b) = (ours[i] as f64, rows[i][ci]);
                if a == 0.0 || b == 0.0 {
                    continue;
                }
                xs.push(a);
                ys.push(b);
            }
            let r = pearson(&xs, &ys);
            line.push_str(&format!(" {:.3}", r));
            if r.is_nan() || r < MIN_R[c] {
                failures.push(format!("{stem} {name}: r={r:.3} < {}", MIN_R[c]));
            }
        }
        println!("{line}");
    }
    println!("columns: {}", VOICE_COLUMNS.join(" "));
    assert!(tested > 0 || !data.join("speech").is_dir(), "no file could be tested");
    assert!(failures.is_empty(), "{failures:#?}");
}
