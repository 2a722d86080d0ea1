//! The UCI gesture-phase experiment (thesis Table 5.2/5.3 setting on Madeo et al.'s data):
//! train on user A (a1, a2, a3), test on user B (b1, b3), and the reverse, for the 1-class
//! stroke model and the 4-class model (UCI Preparation → preparation, Stroke → stroke,
//! Hold → hold, Rest and Retraction → other). Prints frame-wise F per class and the
//! support-weighted F, scored at the files' own (~30 Hz) frames.
//!
//! ```text
//! CARGO_TARGET_DIR=/work/target-phases cargo run -p ggflow-phases --release --example uci_experiment
//! ```
//!
//! Data: `$GGFLOW_DATA/phases/uci/raw` (default `/work/shared/data`). Options (for
//! exploring; the defaults, `TrainConfig::default()`, are the reported configuration):
//! `--epochs N`, `--hidden N`, `--dense N`, `--seed N`, `--lr X`, `--dropout X`, `--wd X`,
//! `--train-hop N`, `--window N`, `--velocities-only`, `--no-per-sequence`,
//! `--thesis-features` (velocities only), `--speeds`, `--acc`, `--smooth N`, `--rest`
//! (rest-pose-relative features), `--rest-q X`, `--class-weighting`, `--scale-augment X`,
//! `--mirror`, `--tempo X` (tempo augmentation, default 0.2; 0 = off), `--noise X` (input
//! noise), `--argmax` / `--viterbi` (decoding; default Viterbi), `--prior-power X`,
//! `--tasks stroke|four`, `--ensemble N` (default 3; the single seeds' scores are printed to
//! stderr too), `--within` (a1, a2 → a3 and b1 → b3), `--loto` (leave-one-take-out within
//! each direction's training user, for choosing settings without the test user), `--json`
//! (also print the full scores as JSON), `--verbose`.
//!
//! Result of the default run (deterministic; ~90 s on 2 shared cores), frame-wise F of the
//! 3-seed ensemble:
//!
//! | direction | model | preparation | stroke | hold | other | no_stroke | weighted F |
//! |---|---|---|---|---|---|---|---|
//! | A→B | stroke (1-class) | - | 0.609 | - | - | 0.756 | 0.716 |
//! | A→B | 4-class | 0.591 | 0.620 | 0.471 | 0.698 | - | 0.601 |
//! | B→A | stroke (1-class) | - | 0.761 | - | - | 0.883 | 0.842 |
//! | B→A | 4-class | 0.504 | 0.723 | 0.279 | 0.825 | - | 0.721 |
//!
//! The thesis targets (stroke F 0.79, weighted 4-class F 0.76) come from 220 minutes of one
//! speaker; here each user has 1.5–4 minutes and the users' phase statistics differ strongly
//! (B: 35 % preparation, 11 % rest; A: 13 % preparation, 38 % rest), so they are not met.
//! See `docs/phases.md` for the variants tried and how the settings were chosen.

#![allow(clippy::field_reassign_with_default)]

use ggflow_phases::labels::read_uci_raw;
use ggflow_phases::{train, Decode, FScores, PhaseModel, FeatureConfig, LabelledSequence, Task, TrainConfig};
use std::path::PathBuf;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // the matrices are small: one thread avoids candle's thread start-up/spin cost
    if std::env::var_os("RAYON_NUM_THREADS").is_none() {
        std::env::set_var("RAYON_NUM_THREADS", "1");
    }
    let root = std::env::var("GGFLOW_DATA").unwrap_or_else(|_| concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data").into());
    let dir = PathBuf::from(root).join("phases/uci/raw");
    if !dir.is_dir() {
        eprintln!("UCI data not found at {} (set GGFLOW_DATA)", dir.display());
        return Ok(());
    }
    let args: Vec<String> = std::env::args().skip(1).collect();
    let val = |k: &str| {
        args.iter()
            .position(|a| a == k)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let flag = |k: &str| args.iter().any(|a| a == k);
    // `--key VALUE` parsed into `dst` when given
    fn parse_into<T: std::str::FromStr>(value: Option<String>, dst: &mut T, key: &str) -> Result<(), String>
    where
        T::Err: std::fmt::Display,
    {
        if let Some(v) = value {
            *dst = v.parse().map_err(|e| format!("{key} {v}: {e}"))?;
        }
        Ok(())
    }
    macro_rules! set {
        ($dst:expr, $key:literal) => {
            parse_into(val($key), &mut $dst, $key)?
        };
    }
    // reported configuration (the library default): a small net (dense 16, BiLSTM 16 per
    // direction), 10 epochs, velocities + positions standardised per take, tempo augmentation,
    // Viterbi decoding; 3-seed ensemble
    let mut base = TrainConfig::default();
    if flag("--thesis-features") {
        base.features = FeatureConfig::thesis();
    }
    if flag("--velocities-only") {
        base.features.positions = false;
    }
    if flag("--no-per-sequence") {
        base.features.per_sequence = false;
    }
    base.class_weighting = flag("--class-weighting");
    base.verbose = flag("--verbose");
    set!(base.epochs, "--epochs");
    set!(base.hidden, "--hidden");
    set!(base.dense, "--dense");
    set!(base.seed, "--seed");
    set!(base.learning_rate, "--lr");
    set!(base.dropout, "--dropout");
    set!(base.scale_augment, "--scale-augment");
    base.mirror_augment = flag("--mirror");
    base.features.speeds = flag("--speeds");
    base.features.accelerations = flag("--acc");
    if flag("--rest") {
        base.features.rest_relative = true;
    }
    set!(base.features.rest_quantile, "--rest-q");
    if flag("--viterbi") {
        base.decode = Decode::Viterbi;
    }
    if flag("--argmax") {
        base.decode = Decode::Argmax;
    }
    set!(base.prior_power, "--prior-power");
    set!(base.tempo_augment, "--tempo");
    set!(base.input_noise, "--noise");
    set!(base.features.smooth, "--smooth");
    let ensemble: u64 = val("--ensemble")
        .map(|v| v.parse())
        .transpose()?
        .unwrap_or(3);
    set!(base.train_hop, "--train-hop");
    set!(base.window, "--window");
    set!(base.weight_decay, "--wd");
    let tasks: Vec<Task> = match val("--tasks").as_deref() {
        Some("stroke") => vec![Task::Stroke],
        Some("four") => vec![Task::FourClass],
        _ => vec![Task::Stroke, Task::FourClass],
    };
    let load = |names: &[&str]| -> Result<Vec<LabelledSequence>, ggflow_phases::PhasesError> {
        names
            .iter()
            .map(|n| read_uci_raw(dir.join(format!("{n}_raw.csv"))))
            .collect()
    };
    let (a, b, names) = if flag("--within") {
        // within-user check: a1, a2 → a3 and b1 → b3
        (load(&["a1", "a2"])?, load(&["a3"])?, ["A12->A3", "B1->B3"])
    } else {
        (
            load(&["a1", "a2", "a3"])?,
            load(&["b1", "b3"])?,
            ["A->B", "B->A"],
        )
    };
    let (b1, b3) = if flag("--within") {
        (load(&["b1"])?, load(&["b3"])?)
    } else {
        (b.clone(), a.clone())
    };
    println!("config: {}", serde_json::to_string(&base)?);
    let t_all = Instant::now();
    // (name, folds): each fold is (training takes, test takes). The cross-user experiment has
    // one fold per direction; `--loto` instead scores each direction's TRAINING user by
    // leave-one-take-out (train on the other takes, test on the held-out one, frames pooled
    // over folds), for choosing settings without the test user.
    type Fold = (Vec<LabelledSequence>, Vec<LabelledSequence>);
    let loto = |takes: &[LabelledSequence]| -> Vec<Fold> {
        (0..takes.len())
            .map(|i| {
                let tr = takes
                    .iter()
                    .enumerate()
                    .filter(|(k, _)| *k != i)
                    .map(|(_, t)| t.clone())
                    .collect();
                (tr, vec![takes[i].clone()])
            })
            .collect()
    };
    let runs: Vec<(String, Vec<Fold>)> = if flag("--loto") {
        vec![
            (format!("{} LOTO", names[0]), loto(&a)),
            (format!("{} LOTO", names[1]), loto(&b1)),
        ]
    } else {
        vec![
            (names[0].to_string(), vec![(a.clone(), b.clone())]),
            (names[1].to_string(), vec![(b1.clone(), b3.clone())]),
        ]
    };
    let mut table: Vec<(String, Task, FScores)> = Vec::new();
    for (dname, folds) in &runs {
        for &task in &tasks {
            let cfg = TrainConfig {
                task,
                ..base.clone()
            };
            let t0 = Instant::now();
            let classes = task.classes();
            // truth, ensemble prediction, single-seed predictions; pooled over folds
            let mut truth: Vec<String> = Vec::new();
            let mut pred: Vec<String> = Vec::new();
            let mut single: Vec<Vec<String>> = vec![Vec::new(); ensemble as usize];
            for (tr, te) in folds {
                let models = (0..ensemble)
                    .map(|k| {
                        train(
                            tr,
                            &TrainConfig {
                                seed: cfg.seed + 1000 * k,
                                ..cfg.clone()
                            },
                        )
                    })
                    .collect::<Result<Vec<_>, _>>()?;
                for s in te {
                    truth.extend(task.labels(&s.labels));
                    // mean model-rate class probabilities of the ensemble, then decoded
                    let idx = PhaseModel::predict_ensemble(&models, &s.seq)?;
                    pred.extend(idx.iter().map(|&i| classes[i].to_string()));
                    if models.len() > 1 {
                        for (k, m) in models.iter().enumerate() {
                            let idx = m.predict_indices(&s.seq)?;
                            single[k].extend(idx.iter().map(|&i| classes[i].to_string()));
                        }
                    }
                }
            }
            let f = FScores::compute(&truth, &pred)?;
            if ensemble > 1 {
                let key = if task == Task::Stroke { "stroke" } else { "weighted" };
                let v = single
                    .iter()
                    .map(|p| {
                        let f = FScores::compute(&truth, p)?;
                        Ok(if task == Task::Stroke {
                            f.f_scores.get("stroke").copied().unwrap_or(0.0)
                        } else {
                            f.weighted_f
                        })
                    })
                    .collect::<Result<Vec<f64>, ggflow_phases::PhasesError>>()?;
                eprintln!(
                    "{dname} {task:?}: single-seed {key} F {:?}, mean {:.3}",
                    v.iter().map(|x| (x * 1000.0).round() / 1000.0).collect::<Vec<_>>(),
                    v.iter().sum::<f64>() / v.len() as f64
                );
            }
            eprintln!(
                "{dname} {task:?}: trained+scored in {:.1} s",
                t0.elapsed().as_secs_f64()
            );
            table.push((dname.clone(), task, f));
        }
    }
    println!();
    println!("| direction | model | preparation | stroke | hold | other | no_stroke | weighted F | frames |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for (d, task, f) in &table {
        let g = |k: &str| {
            f.f_scores
                .get(k)
                .map(|v| format!("{v:.3}"))
                .unwrap_or_else(|| "-".into())
        };
        println!(
            "| {d} | {} | {} | {} | {} | {} | {} | {:.3} | {} |",
            match task {
                Task::Stroke => "stroke (1-class)",
                Task::FourClass => "4-class",
            },
            g("preparation"),
            g("stroke"),
            g("hold"),
            g("other"),
            g("no_stroke"),
            f.weighted_f,
            f.frames
        );
    }
    if flag("--json") {
        for (d, task, f) in &table {
            println!("{d} {task:?} {}", serde_json::to_string(f)?);
        }
    }
    println!("\ntotal {:.1} s", t_all.elapsed().as_secs_f64());
    Ok(())
}
