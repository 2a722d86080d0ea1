//! Test helpers shared by the modules' tests: synthetic takes, a small training
//! configuration, model files in temporary directories, and the data folder of the data tests.

use crate::config::{Task, TrainConfig};
use crate::model::PhaseModel;
use crate::phase::Phase;
use crate::sequence::{LabelledSequence, Sequence};
use ggflow_core::rng::SplitMix64 as Rng;
use std::path::PathBuf;

/// The shared data folder when present (`ggflow_test_support`); the data tests skip without it.
pub(crate) fn data_dir() -> Option<PathBuf> {
    ggflow_test_support::shared_data(&[])
}

/// Synthetic take at 30 fps: rest segments (still, tiny noise) alternate with strokes (fast
/// oscillation), preparations (slow drift up) and holds (still, raised).
pub(crate) fn synthetic(seed: u64, seconds: f64) -> LabelledSequence {
    let mut rng = Rng::seeded(seed);
    let fps = 30.0;
    let mut pos = Vec::new();
    let mut labels = Vec::new();
    let mut t = 0usize;
    let n = (seconds * fps) as usize;
    let mut y = 0f32;
    while t < n {
        let seg = [Phase::None, Phase::Preparation, Phase::Stroke, Phase::Hold][rng.below(4)];
        let len = 15 + rng.below(30);
        let amp = 0.2 + 0.2 * rng.uniform_f32();
        for k in 0..len {
            let ph = k as f32 / fps as f32;
            let (dx, dy) = match seg {
                Phase::Stroke => ((ph * 12.0).sin() * amp, (ph * 9.0).cos() * amp),
                Phase::Preparation => (0.0, 0.0),
                _ => (0.0, 0.0),
            };
            match seg {
                Phase::Preparation => y = (y + 0.01).min(0.5),
                Phase::None => y = 0.0,
                _ => {}
            }
            let noise = || 0.002 * (rng_noise(seed, t as u64) - 0.5);
            pos.push([dx + noise(), y + dy, 0.0]);
            pos.push([-dx, y - dy + noise(), 0.1]);
            labels.push(seg);
            t += 1;
        }
    }
    let seq = Sequence::uniform("syn", fps, vec!["l".into(), "r".into()], pos).expect("seq");
    LabelledSequence::new(seq, labels).expect("labelled")
}

fn rng_noise(seed: u64, t: u64) -> f32 {
    Rng::seeded(seed.wrapping_mul(1_000_003).wrapping_add(t)).uniform_f32()
}

/// Saves `model` as `<file>.safetensors` in a fresh per-process temporary directory
/// `ggflow-phases-<tag>-<pid>`; returns (directory, file).
pub(crate) fn saved_in_temp(model: &PhaseModel, tag: &str, file: &str) -> (std::path::PathBuf, std::path::PathBuf) {
    let dir = std::env::temp_dir().join(format!("ggflow-phases-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    let path = dir.join(format!("{file}.safetensors"));
    model.save(&path).expect("save");
    (dir, path)
}

pub(crate) fn tiny(task: Task) -> TrainConfig {
    TrainConfig {
        task,
        window: 40,
        train_hop: 10,
        dense: 16,
        hidden: 16,
        dropout: 0.0,
        epochs: 12,
        batch_size: 8,
        learning_rate: 1e-2,
        seed: 7,
        ..TrainConfig::default()
    }
}

/// Rewrites a model file: tensors in `drop` left out, `set` tensors added or replaced, `edit`
/// applied to the configuration JSON; written as a current model file (checksum and all).
pub(crate) fn rewrite_model(
    src: &std::path::Path,
    dst: &std::path::Path,
    drop: &[&str],
    set: &[(&str, Vec<usize>, Vec<f32>)],
    edit: impl Fn(&mut serde_json::Value),
) {
    let bytes = std::fs::read(src).expect("read");
    let old = crate::file::read_model_file(&bytes, "src").expect("a model file");
    let mut meta: serde_json::Value =
        serde_json::from_str(old.metadata_opt("ggflow_phases").expect("ggflow_phases metadata")).expect("json");
    edit(&mut meta);
    let mut blobs: Vec<(String, Vec<usize>, Vec<u8>)> = old
        .tensor_names()
        .filter(|k| !drop.contains(k) && !set.iter().any(|s| s.0 == *k))
        .map(|k| {
            let t = old.tensor_data(k).expect("listed");
            (k.to_string(), t.shape.clone(), t.bytes.clone())
        })
        .collect();
    for (k, shape, v) in set {
        blobs.push((k.to_string(), shape.clone(), v.iter().flat_map(|x| x.to_le_bytes()).collect()));
    }
    crate::file::write_safetensors(dst, blobs, "ggflow_phases", meta.to_string()).expect("write");
}
