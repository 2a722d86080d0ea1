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
//! Data: `$GGFLOW_DATA/phases/uci/raw` (default `../shared/data` beside the workspace). Options (for
//! exploring; the defaults, `TrainConfig::default()`, are the reported configuration; the
//! options of variants that lost set `TrainConfig::experimental`: `--rest`, `--rest-q`,
//! `--hand-invariant`, `--conv`, `--layers`, `--scale-augment`, `--noise`, `--tta`):
//! `--epochs N`, `--hidden N`, `--dense N`, `--seed N`, `--lr X`, `--dropout X`, `--wd X`,
//! `--train-hop N`, `--window N`, `--velocities-only`, `--no-per-sequence`,
//! `--thesis-features` (velocities only), `--speeds`, `--acc`, `--smooth N`, `--rest`
//! (rest-pose-relative features), `--rest-q X`, `--class-weighting`, `--scale-augment X`,
//! `--mirror`, `--tempo X` (tempo augmentation, default 0.2; 0 = off), `--noise X` (input
//! noise), `--argmax` / `--viterbi` / `--hsmm` (decoding; default Viterbi; `--hsmm`: explicit
//! segment durations learnt from the training labels), `--prior-power X`,
//! `--tasks stroke|four`, `--ensemble N` (default 3; the single seeds' scores are printed to
//! stderr too), `--within` (a1, a2 → a3 and b1 → b3), `--loto` (leave-one-take-out within
//! each direction's training user, for choosing settings without the test user), `--json`
//! (also print the full scores as JSON), `--verbose`; `--conv K` (input layer as a temporal
//! convolution over K steps), `--layers N` (stacked biLSTM layers), `--label-smoothing X`,
//! `--min-duration N` (Viterbi minimum segment length, model-rate steps), `--va3 add|only`
//! (Madeo's processed `*_va3.csv` features next to / instead of the raw joints),
//! `--self-train` (retrain on the training takes plus the TEST takes pseudo-labelled by the
//! first ensemble: uses the test user's unlabelled motion; off by default), `--per-user`
//! (per-user instead of per-take standardisation: the training takes standardised together,
//! the test takes together; in `--loto` the held-out take alone), `--tta X` (test-time tempo
//! augmentation: prediction also at 1 − X and 1 + X times the tempo, averaged),
//! `--hand-invariant` (left/right joint pairs as order-free sums and absolute differences),
//! `--with-test-takes` (a reference, not a result: each test take is predicted by a model that
//! also trained on the test user's other takes, labels included).
//!
//! Result of the default run (deterministic; ~3.5 min on one core), frame-wise F of the
//! 3-seed ensemble:
//!
//! | direction | model | preparation | stroke | hold | other | no_stroke | weighted F |
//! |---|---|---|---|---|---|---|---|
//! | A→B | stroke (1-class) | - | 0.628 | - | - | 0.751 | 0.718 |
//! | A→B | 4-class | 0.540 | 0.588 | 0.468 | 0.697 | - | 0.574 |
//! | B→A | stroke (1-class) | - | 0.774 | - | - | 0.879 | 0.844 |
//! | B→A | 4-class | 0.509 | 0.734 | 0.256 | 0.852 | - | 0.737 |
//!
//! The thesis targets (stroke F 0.79, weighted 4-class F 0.76) come from 220 minutes of one
//! speaker; here each user has 1.5–4 minutes and the users' phase statistics differ strongly
//! (B: 35 % preparation, 11 % rest; A: 13 % preparation, 38 % rest), so they are not met.
//! See `docs/phases.md` for the variants tried and how the settings were chosen.

use ggflow_phases::ensemble::SEED_STEP;
use ggflow_phases::labels::read_uci_raw;
use ggflow_phases::{
    train_ensemble, train_grouped, Decode, FScores, FeatureConfig, LabelledSequence, Phase, PhaseModel, Task,
    TrainConfig,
};
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // the matrices are small: one thread avoids candle's thread start-up/spin cost
    if std::env::var_os("RAYON_NUM_THREADS").is_none() {
        std::env::set_var("RAYON_NUM_THREADS", "1");
    }
    let dir = ggflow_test_support::data_dir().join("phases/uci/raw");
    if !dir.is_dir() {
        eprintln!("UCI data not found at {} (set GGFLOW_DATA)", dir.display());
        return Ok(());
    }
    let args: Vec<String> = std::env::args().skip(1).collect();
    let val = |k: &str| args.iter().position(|a| a == k).and_then(|i| args.get(i + 1)).cloned();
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
    // label smoothing 0.1, Viterbi decoding; 3-seed ensemble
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
    set!(base.experimental.scale_augment, "--scale-augment");
    base.mirror_augment = flag("--mirror");
    base.features.speeds = flag("--speeds");
    base.features.accelerations = flag("--acc");
    if flag("--rest") {
        base.experimental.rest_relative = true;
    }
    set!(base.experimental.rest_quantile, "--rest-q");
    if flag("--viterbi") {
        base.decode = Decode::Viterbi;
    }
    if flag("--argmax") {
        base.decode = Decode::Argmax;
    }
    if flag("--hsmm") {
        base.decode = Decode::Hsmm;
    }
    set!(base.prior_power, "--prior-power");
    set!(base.tempo_augment, "--tempo");
    set!(base.experimental.input_noise, "--noise");
    set!(base.features.smooth, "--smooth");
    set!(base.experimental.conv_kernel, "--conv");
    set!(base.experimental.lstm_layers, "--layers");
    set!(base.label_smoothing, "--label-smoothing");
    set!(base.min_duration, "--min-duration");
    // test-time tempo augmentation (prediction also at 1 - X and 1 + X times the tempo)
    set!(base.experimental.test_tempo, "--tta");
    // hand-swap-invariant features (left/right pairs → sum and |difference|)
    base.experimental.hand_invariant = flag("--hand-invariant");
    // Madeo's processed features (`processed/*_va3.csv`): `add` (extra pseudo-joints next to
    // the raw joints) or `only` (instead of them, used as they are: no differences taken)
    let va3 = val("--va3");
    match va3.as_deref() {
        None | Some("add") => {}
        Some("only") => base.features.velocities = false,
        Some(v) => return Err(format!("--va3 {v}: expected add or only").into()),
    }
    // self-training on the test takes' unlabelled motion (see `self_train`)
    let self_train = flag("--self-train");
    // per-user standardisation: the training takes (all of one user) standardised together,
    // and the test takes together (see `predict`)
    let per_user = flag("--per-user");
    if per_user && self_train {
        return Err("--per-user with --self-train is not supported".into());
    }
    let ensemble: u64 = val("--ensemble").map(|v| v.parse()).transpose()?.unwrap_or(3);
    set!(base.train_hop, "--train-hop");
    set!(base.window, "--window");
    set!(base.weight_decay, "--wd");
    let tasks: Vec<Task> = match val("--tasks").as_deref() {
        Some("stroke") => vec![Task::Stroke],
        Some("four") => vec![Task::FourClass],
        _ => vec![Task::Stroke, Task::FourClass],
    };
    let va3_dir = dir.join("../processed");
    let load = |names: &[&str]| -> Result<Vec<LabelledSequence>, Box<dyn std::error::Error>> {
        names
            .iter()
            .map(|n| {
                let ls = read_uci_raw(dir.join(format!("{n}_raw.csv")))?;
                match va3.as_deref() {
                    Some(mode) => {
                        let path = va3_dir.join(format!("{n}_va3.csv"));
                        with_va3(ls, &path, mode == "only")
                    }
                    None => Ok(ls),
                }
            })
            .collect()
    };
    let (a, b, names) = if flag("--within") {
        // within-user check: a1, a2 → a3 and b1 → b3
        (load(&["a1", "a2"])?, load(&["a3"])?, ["A12->A3", "B1->B3"])
    } else {
        (load(&["a1", "a2", "a3"])?, load(&["b1", "b3"])?, ["A->B", "B->A"])
    };
    let (b1, b3) = if flag("--within") { (load(&["b1"])?, load(&["b3"])?) } else { (b.clone(), a.clone()) };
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
                let tr = takes.iter().enumerate().filter(|(k, _)| *k != i).map(|(_, t)| t.clone()).collect();
                (tr, vec![takes[i].clone()])
            })
            .collect()
    };
    // `--with-test-takes`: a reference, not a result. Each of the test user's takes is held out
    // in turn and the model trains on the training user plus the test user's OTHER takes, with
    // their labels: how far the same model gets once it has seen the test user's own labelling.
    let with_test_takes = |train_user: &[LabelledSequence], test_user: &[LabelledSequence]| -> Vec<Fold> {
        (0..test_user.len())
            .map(|i| {
                let mut tr = train_user.to_vec();
                tr.extend(test_user.iter().enumerate().filter(|(k, _)| *k != i).map(|(_, t)| t.clone()));
                (tr, vec![test_user[i].clone()])
            })
            .collect()
    };
    let runs: Vec<(String, Vec<Fold>)> = if flag("--with-test-takes") {
        vec![
            (format!("{} +test user's other takes", names[0]), with_test_takes(&a, &b)),
            (format!("{} +test user's other takes", names[1]), with_test_takes(&b1, &b3)),
        ]
    } else if flag("--loto") {
        vec![(format!("{} LOTO", names[0]), loto(&a)), (format!("{} LOTO", names[1]), loto(&b1))]
    } else {
        vec![
            (names[0].to_string(), vec![(a.clone(), b.clone())]),
            (names[1].to_string(), vec![(b1.clone(), b3.clone())]),
        ]
    };
    let mut table: Vec<(String, Task, FScores)> = Vec::new();
    for (dname, folds) in &runs {
        for &task in &tasks {
            let cfg = TrainConfig { task, ..base.clone() };
            let t0 = Instant::now();
            let classes = task.classes();
            // truth, ensemble prediction, single-seed predictions; pooled over folds
            let mut truth: Vec<String> = Vec::new();
            let mut pred: Vec<String> = Vec::new();
            let mut single: Vec<Vec<String>> = vec![Vec::new(); ensemble as usize];
            for (tr, te) in folds {
                // the seeds of `ggflow train-phases`' ensembles
                let members = |data: &[LabelledSequence]| -> Result<Vec<PhaseModel>, ggflow_phases::PhasesError> {
                    if !per_user {
                        return Ok(train_ensemble(data, &cfg, ensemble as usize)?.into_members());
                    }
                    (0..ensemble)
                        .map(|k| {
                            let c = TrainConfig { seed: cfg.seed + SEED_STEP * k, ..cfg.clone() };
                            train_grouped(data, &vec![0; data.len()], &c)
                        })
                        .collect()
                };
                let mut models = members(tr)?;
                if self_train {
                    // uses the test takes' motion, never their labels
                    let mut data = tr.clone();
                    for s in te {
                        data.push(pseudo_labelled(&models, s, task)?);
                    }
                    models = members(&data)?;
                }
                for s in te {
                    truth.extend(task.labels(&s.labels));
                }
                // mean model-rate class probabilities of the ensemble, then decoded
                for idx in predict(&models, te, per_user)? {
                    pred.extend(idx.iter().map(|&i| classes[i].to_string()));
                }
                if models.len() > 1 {
                    for (k, m) in models.iter().enumerate() {
                        for idx in predict(std::slice::from_ref(m), te, per_user)? {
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
            eprintln!("{dname} {task:?}: trained+scored in {:.1} s", t0.elapsed().as_secs_f64());
            table.push((dname.clone(), task, f));
        }
    }
    println!();
    println!("| direction | model | preparation | stroke | hold | other | no_stroke | weighted F | frames |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for (d, task, f) in &table {
        let g = |k: &str| f.f_scores.get(k).map(|v| format!("{v:.3}")).unwrap_or_else(|| "-".into());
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

/// Per-frame class indices of the ensemble for each test take: each take standardised on
/// its own, or (`per_user`) all of them together, as one user's takes.
fn predict(
    models: &[PhaseModel],
    te: &[LabelledSequence],
    per_user: bool,
) -> Result<Vec<Vec<usize>>, ggflow_phases::PhasesError> {
    if per_user {
        let seqs: Vec<ggflow_phases::Sequence> = te.iter().map(|s| s.seq.clone()).collect();
        PhaseModel::predict_ensemble_grouped(models, &seqs)
    } else {
        te.iter().map(|s| PhaseModel::predict_ensemble(models, &s.seq)).collect()
    }
}

/// The take `s` labelled by the ensemble's decoded predictions (its own labels are not
/// read): classes mapped back to a representative phase (other → rest, no_stroke → rest).
fn pseudo_labelled(
    models: &[PhaseModel],
    s: &LabelledSequence,
    task: Task,
) -> Result<LabelledSequence, ggflow_phases::PhasesError> {
    let idx = PhaseModel::predict_ensemble(models, &s.seq)?;
    let phases: &[Phase] = match task {
        Task::Stroke => &[Phase::Stroke, Phase::None],
        Task::FourClass => &[Phase::Preparation, Phase::Stroke, Phase::Hold, Phase::None],
    };
    let labels = idx.iter().map(|&i| phases.get(i).copied().unwrap_or(Phase::None)).collect();
    let mut seq = s.seq.clone();
    seq.name = format!("{}-pseudo", seq.name);
    LabelledSequence::new(seq, labels)
}

/// Adds Madeo's processed features (`*_va3.csv`: 32 columns, vectorial velocities and
/// accelerations of the four joints at a 3-frame displacement, then their magnitudes) to a
/// raw take, as 11 pseudo-joints of 3 values each (the last padded with 0), next to the raw
/// joints or (`only`) instead of them. The file has 4 rows fewer than the raw file: its row
/// `i` is raw frame `i + 4` (checked on the phase letters); frames 0–3 repeat row 0.
fn with_va3(
    ls: LabelledSequence,
    path: &std::path::Path,
    only: bool,
) -> Result<LabelledSequence, Box<dyn std::error::Error>> {
    const SKIP: usize = 4;
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| format!("{file}: {e}"))?;
    // the files mix \r and \r\n line ends
    let rows: Vec<&str> = text.split(['\r', '\n']).filter(|l| !l.trim().is_empty()).skip(1).collect();
    ls.seq.validate()?;
    let n = ls.seq.num_frames();
    if rows.len() + SKIP != n {
        let (got, want) = (rows.len(), n.saturating_sub(SKIP));
        return Err(format!("{file}: {got} rows for {n} raw frames (expected {want})").into());
    }
    let letter = |p: Phase| match p {
        Phase::Preparation => "P",
        Phase::Stroke => "S",
        Phase::Hold => "H",
        Phase::Retract | Phase::PartialRetract => "R",
        Phase::None => "D",
    };
    let mut vals: Vec<[f32; 33]> = Vec::with_capacity(rows.len());
    for (i, r) in rows.iter().enumerate() {
        let cols: Vec<&str> = r.split(',').map(str::trim).collect();
        if cols.len() != 33 {
            let k = cols.len();
            return Err(format!("{file}: row {}: {k} columns, expected 33", i + 2).into());
        }
        if ls.labels.get(i + SKIP).map(|&p| letter(p)) != Some(cols[32]) {
            let (row, ph, fr) = (i + 2, cols[32], i + SKIP);
            return Err(format!("{file}: row {row}: phase {ph} does not match frame {fr}").into());
        }
        let mut v = [0f32; 33];
        for (k, c) in cols[..32].iter().enumerate() {
            v[k] = c
                .parse::<f32>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| format!("{file}: row {}: {c:?} is not a number", i + 2))?;
        }
        vals.push(v);
    }
    let nj_raw = if only { 0 } else { ls.seq.num_joints() };
    let mut names: Vec<String> = if only { vec![] } else { ls.seq.joint_names.clone() };
    names.extend((0..11).map(|k| format!("va3_{k}")));
    let mut positions = Vec::with_capacity(n * names.len());
    for t in 0..n {
        positions.extend_from_slice(&ls.seq.positions[t * ls.seq.num_joints()..][..nj_raw]);
        let v = &vals[t.saturating_sub(SKIP)];
        positions.extend(v.chunks(3).map(|c| [c[0], c[1], c[2]]));
    }
    let seq = ggflow_phases::Sequence { joint_names: names, positions, ..ls.seq };
    Ok(LabelledSequence::new(seq, ls.labels)?)
}
