//! Praat pitch fidelity against `praat_f0.py` references (Praat via parselmouth) on every WAV
//! of the shared data (16 and 48 kHz). Env `GGFLOW_DATA` (default `../shared/data` beside the
//! workspace; the references in `../reference/expected` beside it).
use ggflow_features::dsp::praat_pitch::{PraatPitch, PraatPitchConfig};

#[path = "common/data.rs"]
mod data;
use data::{read_csv, read_mono, wavs};

#[test]
fn praat_pitch_matches_praat_on_every_wav() {
    let Some(dir) = ggflow_test_support::shared_data(&["../reference/expected"]) else { return };
    let refdir = dir.join("../reference/expected");
    let mut checked = 0;
    for w in wavs(&dir) {
        let stem = w.file_stem().and_then(|s| s.to_str()).unwrap_or_default().to_string();
        let Some((_, rows)) = read_csv(&refdir.join(format!("{stem}.praat_f0.csv"))) else { continue };
        let Ok((x, sr)) = read_mono(&w) else {
            eprintln!("skipping unreadable {}", w.display());
            continue;
        };
        let mut p = PraatPitch::new(sr as f64, PraatPitchConfig::default()).expect("pitch");
        let tr = p.compute(&x);
        assert_eq!(tr.f0.len(), rows.len(), "{stem}: frame count");
        let (mut agree, mut both, mut gross, mut max_err) = (0usize, 0usize, 0usize, 0.0f64);
        for (i, r) in rows.iter().enumerate() {
            assert!((tr.times[i] - r[0]).abs() < 1e-4, "{stem}: frame time {} vs {}", tr.times[i], r[0]);
            let (a, b) = (tr.f0[i], r[1]);
            agree += usize::from((a > 0.0) == (b > 0.0));
            if a > 0.0 && b > 0.0 {
                both += 1;
                gross += usize::from((a - b).abs() > 0.2 * b);
                max_err = max_err.max((a - b).abs());
            }
        }
        let va = agree as f64 / rows.len() as f64;
        let gpe = gross as f64 / both.max(1) as f64;
        eprintln!("{stem:45} voicing agreement {va:.4}  GPE {gpe:.4}  max |Δf| {max_err:.4} Hz ({both} voiced)");
        assert!(va >= 0.995, "{stem}: voicing agreement {va}");
        assert!(gpe <= 0.001, "{stem}: GPE {gpe}");
        checked += 1;
    }
    eprintln!("checked {checked} files");
}
