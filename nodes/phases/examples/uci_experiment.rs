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
//! exploring; the defaults are the reported configuration): `--epochs N`, `--hidden N`,
//! `--dense N`, `--seed N`, `--lr X`, `--dropout X`, `--wd X`, `--train-hop N`, `--window N`,
//! `--velocities-only`, `--no-per-sequence`, `--thesis-features` (velocities only),
//! `--speeds`, `--acc`, `--smooth N`, `--class-weighting`, `--scale-augment X`, `--mirror`,
//! `--tasks stroke|four`, `--ensemble N` (default 3), `--within` (a1, a2 → a3 and
//! b1 → b3), `--json` (also print the full scores as JSON), `--verbose`.
//!
//! Result of the default run (deterministic; ~70 s on 2 shared cores), frame-wise F:
//!
//! | direction | model | preparation | stroke | hold | other | no_stroke | weighted F |
//! |---|---|---|---|---|---|---|---|
//! | A→B | stroke (1-class) | - | 0.633 | - | - | 0.809 | 0.761 |
//! | A→B | 4-class | 0.501 | 0.610 | 0.330 | 0.710 | - | 0.545 |
//! | B→A | stroke (1-class) | - | 0.663 | - | - | 0.861 | 0.795 |
//! | B→A | 4-class | 0.521 | 0.739 | 0.289 | 0.800 | - | 0.717 |
//!
//! The thesis targets (stroke F 0.79, weighted 4-class F 0.76) come from 220 minutes of one
//! speaker; here each user has 1.5–4 minutes and the users' phase statistics differ strongly
//! (B: 35 % preparation, 11 % rest; A: 13 % preparation, 38 % rest), so they are not met.
//! Variants tried (seeds move the scores by ±0.05): thesis velocity-only input (worse:
//! 4-class 0.43/0.39), no per-take standardisation (worse), larger nets (64 units, 30 epochs:
//! overfits, 0.57/0.70), mirroring, class weighting, scale augmentation, dropout 0.4–0.5,
//! smoothing, speeds and accelerations, 10 s windows, denser training windows (all within
//! noise), 3–5 seed ensembles (+0.01–0.03).

#![allow(clippy::field_reassign_with_default)]

use ggflow_phases::labels::read_uci_raw;
use ggflow_phases::{train, FScores, FeatureConfig, LabelledSequence, Task, TrainConfig};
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
    // reported configuration: a small net (dense 16, BiLSTM 16 per direction), 10 epochs,
    // velocities + positions standardised per take, mean of 3 seeds
    let mut base = TrainConfig {
        dense: 16,
        hidden: 16,
        ..TrainConfig::default()
    };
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
    if let Some(v) = val("--epochs") {
        base.epochs = v.parse()?;
    }
    if let Some(v) = val("--hidden") {
        base.hidden = v.parse()?;
    }
    if let Some(v) = val("--dense") {
        base.dense = v.parse()?;
    }
    if let Some(v) = val("--seed") {
        base.seed = v.parse()?;
    }
    if let Some(v) = val("--lr") {
        base.learning_rate = v.parse()?;
    }
    if let Some(v) = val("--dropout") {
        base.dropout = v.parse()?;
    }
    if let Some(v) = val("--scale-augment") {
        base.scale_augment = v.parse()?;
    }
    base.mirror_augment = flag("--mirror");
    base.features.speeds = flag("--speeds");
    base.features.accelerations = flag("--acc");
    if let Some(v) = val("--smooth") {
        base.features.smooth = v.parse()?;
    }
    let ensemble: u64 = val("--ensemble")
        .map(|v| v.parse())
        .transpose()?
        .unwrap_or(3);
    if let Some(v) = val("--train-hop") {
        base.train_hop = v.parse()?;
    }
    if let Some(v) = val("--window") {
        base.window = v.parse()?;
    }
    if let Some(v) = val("--wd") {
        base.weight_decay = v.parse()?;
    }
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
    let mut table: Vec<(String, Task, FScores)> = Vec::new();
    for (dname, tr, te) in [(names[0], &a, &b), (names[1], &b1, &b3)] {
        for &task in &tasks {
            let cfg = TrainConfig {
                task,
                ..base.clone()
            };
            let t0 = Instant::now();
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
            let mut truth = Vec::new();
            let mut pred = Vec::new();
            for s in te {
                truth.extend(task.labels(&s.labels));
                // mean class probabilities of the ensemble (one model by default)
                let mut acc: Vec<Vec<f32>> = Vec::new();
                for m in &models {
                    let p = m.predict_proba(&s.seq)?;
                    if acc.is_empty() {
                        acc = p;
                    } else {
                        for (r, q) in acc.iter_mut().zip(&p) {
                            r.iter_mut().zip(q).for_each(|(x, y)| *x += y);
                        }
                    }
                }
                let classes = task.classes();
                pred.extend(acc.iter().map(|r| {
                    let best = r
                        .iter()
                        .enumerate()
                        .fold((0, f32::MIN), |b, (i, &v)| if v > b.1 { (i, v) } else { b })
                        .0;
                    classes[best].to_string()
                }));
            }
            let f = FScores::compute(&truth, &pred)?;
            eprintln!(
                "{dname} {task:?}: trained+scored in {:.1} s",
                t0.elapsed().as_secs_f64()
            );
            table.push((dname.to_string(), task, f));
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
