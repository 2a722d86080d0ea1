//! Model file, column selection, determinism and the split/baseline arithmetic.

mod common;

use ggflow_features::dsp::gemaps::EGEMAPS_SPECTRAL_COLUMNS;
use ggflow_features::dsp::voice::VOICE_COLUMNS;
use ggflow_param_model::{train, ModelError, ParamModel, Split, TrainConfig, TrainReport};

fn quick_cfg() -> TrainConfig {
    TrainConfig { epochs: 2, frame_pool: 10, hidden: 16, dense: 16, seed: 5, ..TrainConfig::default() }
}

fn quick_model() -> (ParamModel, TrainReport, ggflow_param_model::TrainingSet) {
    let set = common::planted_set(40, 11, 4);
    let (m, r) = train(&set, &quick_cfg()).expect("train");
    (m, r, set)
}

#[test]
fn save_load_round_trip_is_exact() {
    let (m, _, set) = quick_model();
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("m.safetensors");
    m.save(&path).expect("save");
    let back = ParamModel::load(&path).expect("load");
    assert_eq!(back.columns(), m.columns());
    assert_eq!(back.config(), m.config());
    for ex in set.examples.iter().take(5) {
        let a = m.predict(&set.columns, &ex.frames, ex.duration_s).expect("predict");
        let b = back.predict(&set.columns, &ex.frames, ex.duration_s).expect("predict");
        assert_eq!(a.map(f32::to_bits), b.map(f32::to_bits));
        assert!(a.iter().all(|v| (0.0..=1.0).contains(v)));
    }
}

#[test]
fn foreign_and_corrupted_files_are_refused() {
    let (m, _, _) = quick_model();
    let bytes = m.to_bytes().expect("bytes");
    // flip one byte in the tensor data (the last byte of the file)
    let mut bad = bytes.clone();
    let n = bad.len();
    bad[n - 1] ^= 0x55;
    let e = ParamModel::from_bytes(&bad, "flipped.safetensors").expect_err("corrupt");
    assert!(
        matches!(&e, ModelError::ModelFile { file, msg } if file == "flipped.safetensors" && msg.contains("checksum")),
        "{e}"
    );
    // truncated
    let e = ParamModel::from_bytes(&bytes[..bytes.len() / 2], "half").expect_err("truncated");
    assert!(e.to_string().contains("half") && e.to_string().contains("safetensors"), "{e}");
    // not safetensors at all
    let e = ParamModel::from_bytes(b"RIFF....WAVEfmt ", "x.wav").expect_err("wav");
    assert!(matches!(e, ModelError::ModelFile { .. }), "{e}");
    // a valid safetensors file of someone else's
    let data = [0u8; 16];
    let view = safetensors::tensor::TensorView::new(safetensors::Dtype::F32, vec![4], &data).expect("view");
    let foreign = safetensors::serialize(vec![("w".to_string(), view)], None).expect("ser");
    let e = ParamModel::from_bytes(&foreign, "other.safetensors").expect_err("foreign");
    assert!(e.to_string().contains("not a \"ggflow-param-model\" file"), "{e}");
    // missing file
    let e = ParamModel::load("/nonexistent/m.safetensors").expect_err("missing");
    assert!(matches!(e, ModelError::Io { .. }), "{e}");
}

#[test]
fn columns_are_selected_by_name() {
    let (m, _, set) = quick_model();
    let ex = &set.examples[3];
    let want = m.predict(&set.columns, &ex.frames, ex.duration_s).expect("gemaps");
    // the same frames laid out as eGeMAPS (25 columns, another order, extra columns)
    let eg: Vec<String> = EGEMAPS_SPECTRAL_COLUMNS.iter().chain(VOICE_COLUMNS.iter()).map(|s| s.to_string()).collect();
    assert_eq!(eg.len(), 25);
    let nc = set.columns.len();
    let t = ex.frames.len() / nc;
    let mut frames = vec![7.0f32; t * eg.len()];
    for r in 0..t {
        for (j, c) in eg.iter().enumerate() {
            if let Some(k) = set.columns.iter().position(|g| g == c) {
                frames[r * eg.len() + j] = ex.frames[r * nc + k];
            }
        }
    }
    let got = m.predict(&eg, &frames, ex.duration_s).expect("egemaps");
    for (a, b) in want.iter().zip(&got) {
        assert!((a - b).abs() < 1e-6, "{want:?} vs {got:?}");
    }
    // a column the model needs is absent
    let mut cols = set.columns.clone();
    cols[5] = "pitch".into();
    let e = m.predict(&cols, &ex.frames, ex.duration_s).expect_err("missing");
    assert!(matches!(&e, ModelError::MissingColumn { column, .. } if column == "F0semitoneFrom27.5Hz_sma3nz"), "{e}");
    assert!(e.to_string().contains("F0semitoneFrom27.5Hz_sma3nz"));
    // ragged frames, a window shorter than the stroke, non-finite values
    assert!(m.predict(&set.columns, &ex.frames[..ex.frames.len() - 1], ex.duration_s).is_err());
    assert!(m.predict(&set.columns, &ex.frames[..nc * 10], 1.0).is_err());
    let mut nan = ex.frames.clone();
    nan[0] = f32::NAN;
    assert!(m.predict(&set.columns, &nan, ex.duration_s).is_err());
    // longer than 5.5 s: cropped, not refused
    let long: Vec<f32> = ex.frames.iter().cycle().take(nc * 700).copied().collect();
    assert!(m.predict(&set.columns, &long, ex.duration_s).is_ok());
}

#[test]
fn training_is_deterministic_per_seed() {
    let (_, a, set) = quick_model();
    let (_, b) = train(&set, &quick_cfg()).expect("train");
    assert_eq!(serde_json::to_string(&a.params).ok(), serde_json::to_string(&b.params).ok());
    assert_eq!(a.epoch_loss, b.epoch_loss);
}

#[test]
fn take_split_and_exact_random_baseline() {
    let set = common::planted_set(40, 11, 4);
    let cfg = TrainConfig { split: Split::Takes(vec![2]), validation_fraction: 0.0, ..quick_cfg() };
    let (_, rep) = train(&set, &cfg).expect("train");
    let held: Vec<_> = set.examples.iter().filter(|e| e.take == 2).collect();
    let tr: Vec<_> = set.examples.iter().filter(|e| e.take != 2).collect();
    assert_eq!(rep.heldout_examples, held.len());
    assert_eq!(rep.train_examples, tr.len());
    assert_eq!(rep.validation_examples, 0);
    assert_eq!(rep.params.len(), 12);
    // random sampling: mean over held-out y of mean over training v of |v − y|
    for k in [0usize, 4, 5, 11] {
        let vals: Vec<f64> = tr.iter().map(|e| e.targets[k]).filter(|v| !v.is_nan()).map(f64::from).collect();
        let ys: Vec<f64> = held.iter().map(|e| e.targets[k]).filter(|v| !v.is_nan()).map(f64::from).collect();
        let want = ys.iter().map(|y| vals.iter().map(|v| (v - y).abs()).sum::<f64>() / vals.len() as f64).sum::<f64>()
            / ys.len() as f64;
        let p = &rep.params[k];
        assert_eq!(p.heldout, ys.len());
        assert!((p.random_mae.expect("random") - want).abs() < 1e-9, "slot {k}: {:?} vs {want}", p.random_mae);
        let m = p.model_mae.expect("model");
        assert!((p.reduction_vs_random_pct.expect("red") - 100.0 * (1.0 - m / want)).abs() < 1e-9);
    }
    // an empty training split is refused with a reason
    let cfg = TrainConfig { split: Split::Takes(vec![0, 1, 2, 3]), ..quick_cfg() };
    let e = train(&set, &cfg).expect_err("nothing to train on");
    assert!(e.to_string().contains("training examples"), "{e}");
}

#[test]
fn a_file_of_the_old_version_says_how_to_rebuild_it() {
    let mut old = ggflow_model_file::ModelFile::new("ggflow-param-model", 1);
    old.set_metadata("columns", "[]");
    let e = ParamModel::from_bytes(&old.to_bytes().expect("bytes"), "old.safetensors").expect_err("old");
    let text = e.to_string();
    assert!(text.contains("old.safetensors"), "{text}");
    assert!(
        text.contains("version 1, but this build reads version 2; rebuild it: train it again with `ggflow train"),
        "{text}"
    );
}
