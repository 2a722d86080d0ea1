//! Fidelity of the speech front end against openSMILE 2.6 and Praat on every WAV of the shared
//! data (`GGFLOW_DATA`, default `../shared/data`; skipped with a reason when absent).
//!
//! Prints the table in docs/fidelity.md:
//! `cargo test --release -p ggflow --test fidelity -- --nocapture`

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use ggflow_core::{resolve, ArgValues, GraphFile};
use ggflow_test_support::{shared_data, wav_files, workspace_root, write_wav};

struct Table {
    times: Vec<f64>,
    columns: BTreeMap<String, Vec<f64>>,
}

fn read_csv(path: &Path) -> Table {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(str::to_string).collect();
    let mut times = Vec::new();
    let mut columns: BTreeMap<String, Vec<f64>> = header[1..].iter().map(|h| (h.clone(), Vec::new())).collect();
    for line in lines {
        let fields: Vec<f64> = line.split(',').map(|f| f.parse().unwrap()).collect();
        times.push(fields[0]);
        for (h, v) in header[1..].iter().zip(&fields[1..]) {
            columns.get_mut(h).unwrap().push(*v);
        }
    }
    Table { times, columns }
}

/// Row pairs (ours, reference) whose times agree within 5 ms.
fn align(ours: &[f64], reference: &[f64]) -> Vec<(usize, usize)> {
    let mut pairs = Vec::new();
    let mut i = 0;
    for (j, &t) in reference.iter().enumerate() {
        while i + 1 < ours.len() && (ours[i + 1] - t).abs() <= (ours[i] - t).abs() {
            i += 1;
        }
        if !ours.is_empty() && (ours[i] - t).abs() <= 0.005 + 1e-9 {
            pairs.push((i, j));
        }
    }
    pairs
}

fn pearson(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sx = x.iter().map(|a| (a - mx).powi(2)).sum::<f64>().sqrt();
    let sy = y.iter().map(|b| (b - my).powi(2)).sum::<f64>().sqrt();
    sxy / (sx * sy)
}

/// Runs a graph on `input`; `rate` sets the graph's analysis-rate argument where given.
fn run_graph(graph: &str, input: &Path, output: &Path, rate: Option<u32>) {
    let graph = GraphFile::load(&workspace_root().join(graph)).unwrap();
    let mut given: BTreeMap<String, String> =
        [("input".to_string(), input.display().to_string()), ("output".to_string(), output.display().to_string())]
            .into();
    if let Some(rate) = rate {
        given.insert("rate".into(), rate.to_string());
    }
    let resolved = resolve(&graph, &ggflow::registry(), &ArgValues { given, allow_missing: false }).unwrap();
    ggflow_executors::inline::run_inline(&resolved, None).unwrap_or_else(|e| panic!("{}: {e}", input.display()));
}

/// The floors per column (Pearson r against openSMILE).
fn floor(column: &str) -> f64 {
    let c = column.split('_').next().unwrap_or(column);
    match c {
        "Loudness"
        | "mfcc1"
        | "mfcc2"
        | "mfcc3"
        | "mfcc4"
        | "spectralFlux"
        | "alphaRatio"
        | "hammarbergIndex"
        | "slope0-500"
        | "slope500-1500"
        | "F0semitoneFrom27.5Hz" => 0.95,
        "F1frequency" | "F2frequency" | "F3frequency" | "HNRdBACF" | "logRelF0-H1-H2" | "logRelF0-H1-A3" => 0.80,
        _ => 0.60,
    }
}

/// Every WAV under `speech/` and `paired/` of the shared data, sorted.
fn wavs(data: &Path) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = ["speech", "paired"].iter().flat_map(|sub| wav_files(&data.join(sub))).collect();
    out.sort();
    out
}

#[test]
fn egemaps_and_praat_f0_match_the_reference_tools_on_every_wav() {
    let Some(data) = shared_data(&["speech", "../reference/expected"]) else { return };
    let expected = data.join("../reference/expected");
    let dir = tempfile::tempdir().unwrap();
    let mut failures = Vec::new();
    let mut table: BTreeMap<String, BTreeMap<String, f64>> = BTreeMap::new();
    let mut f0_rows = Vec::new();
    for wav in wavs(&data) {
        let stem = wav.file_stem().unwrap().to_string_lossy().into_owned();
        let rate = ggflow_audio::WavReader::open(&wav).map(|r| r.info().sample_rate).unwrap_or(0);
        // openSMILE analyses each file at its own rate and its voice descriptors depend on it
        // (formant band limit, pitch-scale resolution): files not at 16 kHz are compared with
        // ggflow's voice analysis at the file's rate (`rate` 0), the spectral part stays at 16 kHz.
        let analysis_rate = if rate == 16000 { None } else { Some(0) };
        for (graph, set) in [("graphs/features.ron", "egemaps"), ("graphs/gemaps.ron", "gemaps")] {
            let ours_path = dir.path().join(format!("{stem}.{set}.csv"));
            run_graph(graph, &wav, &ours_path, analysis_rate);
            let ours = read_csv(&ours_path);
            let reference = read_csv(&expected.join(format!("{stem}.{set}.csv")));
            let pairs = align(&ours.times, &reference.times);
            assert!(
                pairs.len() + 2 >= reference.times.len(),
                "{stem} {set}: {} of {} rows aligned",
                pairs.len(),
                reference.times.len()
            );
            for (column, ref_values) in &reference.columns {
                let Some(our_values) = ours.columns.get(column) else {
                    failures.push(format!("{stem} {set}: column {column} missing"));
                    continue;
                };
                let nz = column.ends_with("nz");
                let (x, y): (Vec<f64>, Vec<f64>) = pairs
                    .iter()
                    .map(|&(i, j)| (our_values[i], ref_values[j]))
                    .filter(|(a, b)| !nz || (*a != 0.0 && *b != 0.0))
                    .unzip();
                if x.len() < 10 {
                    continue;
                }
                let r = pearson(&x, &y);
                if set == "egemaps" {
                    table.entry(column.clone()).or_default().insert(stem.clone(), r);
                }
                let required = floor(column);
                if r.is_nan() || r < required {
                    failures.push(format!("{stem} {set} {column}: r = {r:.4} < {required}"));
                }
            }
        }
        // F0 against Praat: voicing agreement and gross pitch errors.
        let f0_path = dir.path().join(format!("{stem}.f0.csv"));
        run_graph("graphs/f0.ron", &wav, &f0_path, None);
        let ours = read_csv(&f0_path);
        let praat = read_csv(&expected.join(format!("{stem}.praat_f0.csv")));
        let pairs = align(&ours.times, &praat.times);
        let (a, b) = (&ours.columns["F0_Hz"], &praat.columns["f0_hz"]);
        let agree = pairs.iter().filter(|&&(i, j)| (a[i] > 0.0) == (b[j] > 0.0)).count() as f64 / pairs.len() as f64;
        let both: Vec<(f64, f64)> =
            pairs.iter().map(|&(i, j)| (a[i], b[j])).filter(|(x, y)| *x > 0.0 && *y > 0.0).collect();
        let gross = both.iter().filter(|(x, y)| (x - y).abs() > 0.2 * y).count() as f64 / both.len().max(1) as f64;
        if agree < 0.90 || gross > 0.02 {
            failures.push(format!("{stem} f0: voicing agreement {agree:.3}, gross errors {:.2} %", gross * 100.0));
        }
        f0_rows.push((stem, agree, gross));
    }
    let stems: Vec<String> = f0_rows.iter().map(|r| r.0.clone()).collect();
    println!("| column (Pearson r vs openSMILE) | {} |", stems.join(" | "));
    println!("|---|{}", "---|".repeat(stems.len()));
    for (column, per_file) in &table {
        let cells: Vec<String> =
            stems.iter().map(|s| per_file.get(s).map_or("–".into(), |r| format!("{r:.3}"))).collect();
        println!("| {column} | {} |", cells.join(" | "));
    }
    println!();
    println!("| file | F0 voicing agreement vs Praat | gross pitch errors (>20 %) |");
    println!("|---|---|---|");
    for (stem, agree, gross) in &f0_rows {
        println!("| {stem} | {agree:.3} | {:.2} % |", gross * 100.0);
    }
    assert!(failures.is_empty(), "below the fidelity targets:\n{}", failures.join("\n"));
}

/// 44.1 kHz stereo speech gives the same features as the same speech at 16 kHz mono (fixture,
/// no shared data needed).
#[test]
fn a_44k_stereo_copy_gives_the_same_features_as_16k_mono() {
    let dir = tempfile::tempdir().unwrap();
    let mono = workspace_root().join("tests/fixtures/arctic_a0007.wav");
    let (samples, info, _) = ggflow_audio::decode_file_mono(&mono, 16000).unwrap();
    assert_eq!(info.sample_rate, 16000);
    let up = ggflow_audio::Resampler::resample_all(16000, 44100, &samples).unwrap();
    let stereo = dir.path().join("stereo44k.wav");
    let both: Vec<i16> = up.iter().flat_map(|&x| [(x.clamp(-1.0, 1.0) * 32767.0).round() as i16; 2]).collect();
    write_wav(&stereo, 44100, 2, &both);
    let (a, b) = (dir.path().join("mono.csv"), dir.path().join("stereo.csv"));
    run_graph("graphs/features.ron", &mono, &a, None);
    run_graph("graphs/features.ron", &stereo, &b, None);
    let (ta, tb) = (read_csv(&a), read_csv(&b));
    let pairs = align(&ta.times, &tb.times);
    assert!(pairs.len() + 2 >= ta.times.len());
    let mut failures = Vec::new();
    for (column, x_all) in &ta.columns {
        let y_all = &tb.columns[column];
        let nz = column.ends_with("nz");
        let (x, y): (Vec<f64>, Vec<f64>) =
            pairs.iter().map(|&(i, j)| (x_all[i], y_all[j])).filter(|(p, q)| !nz || (*p != 0.0 && *q != 0.0)).unzip();
        let r = pearson(&x, &y);
        if r.is_nan() || r < floor(column) {
            failures.push(format!("{column}: r = {r:.4}"));
        }
    }
    assert!(failures.is_empty(), "44.1 kHz stereo differs from 16 kHz mono:\n{}", failures.join("\n"));
}
