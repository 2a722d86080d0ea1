//! Agreement of the voice LLDs with openSMILE 2.6 eGeMAPSv02 on the shared 16 kHz WAVs.
//! Runs only when the data is present (env `GGFLOW_DATA`, default `../shared/data` beside the
//! workspace; the reference CSVs are expected in `$GGFLOW_DATA/../reference/expected`).
//! `cargo test -p ggflow-features --release --test voice_data -- --nocapture` prints the table.
use ggflow_features::dsp::voice::{voice_lld, VOICE_COLUMNS};

#[path = "common/data.rs"]
mod data;
use data::{read_csv, read_mono};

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
    let Some(data) = ggflow_test_support::shared_data(&["../reference/expected"]) else { return };
    let refdir = data.join("../reference/expected");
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
        let x = match read_mono(&wav) {
            Ok((x, 16000)) => x,
            Ok((_, rate)) => {
                eprintln!("{stem}: {rate} Hz, not 16 kHz, skipped");
                continue;
            }
            Err(e) => {
                eprintln!("{stem}: unreadable ({e}), skipped");
                continue;
            }
        };
        let Some((head, rows)) = read_csv(&refdir.join(format!("{stem}.egemaps.csv"))) else {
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
