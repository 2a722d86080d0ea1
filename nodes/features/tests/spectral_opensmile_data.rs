//! Fidelity of the eGeMAPS spectral LLDs against openSMILE 2.6 reference CSVs, on every 16 kHz
//! WAV of the shared data (env `GGFLOW_DATA`, default `../shared/data` beside the workspace;
//! the references are in `../reference/expected` beside it). Skips with a message when the
//! data is absent.
use ggflow_features::dsp::gemaps::{compute_features, FeatureSet, EGEMAPS_SPECTRAL_COLUMNS};

#[path = "common/data.rs"]
mod data;
use data::{read_csv, read_mono, wavs};

/// Minimum Pearson r per column reached on every 16 kHz file (see the features report).
const MIN_R: [(&str, f64); 10] = [
    ("Loudness_sma3", 0.999),
    ("alphaRatio_sma3", 0.999),
    ("hammarbergIndex_sma3", 0.999),
    ("slope0-500_sma3", 0.85),
    ("slope500-1500_sma3", 0.76),
    ("spectralFlux_sma3", 0.99),
    ("mfcc1_sma3", 0.999),
    ("mfcc2_sma3", 0.998),
    ("mfcc3_sma3", 0.998),
    ("mfcc4_sma3", 0.998),
];

pub fn pearson(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len()) as f64;
    let ma = a.iter().sum::<f64>() / n;
    let mb = b.iter().sum::<f64>() / n;
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma).powi(2);
        sbb += (y - mb).powi(2);
    }
    sab / (saa * sbb).sqrt()
}

#[test]
fn egemaps_spectral_matches_opensmile_on_16k_wavs() {
    let Some(dir) = ggflow_test_support::shared_data(&["../reference/expected"]) else { return };
    let refdir = dir.join("../reference/expected");
    let mut checked = 0;
    let mut failures = Vec::new();
    for w in wavs(&dir) {
        let stem = w.file_stem().and_then(|s| s.to_str()).unwrap_or_default().to_string();
        let Some((hdr, rows)) = read_csv(&refdir.join(format!("{stem}.egemaps.csv"))) else { continue };
        let Ok((x, sr)) = read_mono(&w) else {
            eprintln!("skipping unreadable {}", w.display());
            continue;
        };
        if sr != 16000 {
            continue;
        }
        let t = compute_features(&x, sr as f64, &[FeatureSet::Spectral]).expect("features");
        // frameTime = k * 10 ms on both sides
        let n = rows.len().min(t.times.len());
        for (col, min_r) in MIN_R {
            let ci = hdr.iter().position(|h| h == col).expect("reference column");
            let ours: Vec<f64> = t.column(col).expect("our column")[..n].iter().map(|&v| v as f64).collect();
            let theirs: Vec<f64> = rows[..n].iter().map(|r| r[ci]).collect();
            let r = pearson(&ours, &theirs);
            eprintln!("{stem:45} {col:22} r={r:.4}");
            if r.is_nan() || r < min_r {
                failures.push(format!("{stem} {col}: r={r:.4} < {min_r}"));
            }
        }
        assert_eq!(t.columns.len(), EGEMAPS_SPECTRAL_COLUMNS.len());
        checked += 1;
    }
    assert!(failures.is_empty(), "{failures:#?}");
    eprintln!("checked {checked} files");
}
