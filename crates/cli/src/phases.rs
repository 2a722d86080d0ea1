//! `ggflow segment` and `ggflow train-phases`: gesture phases of motion, kinematic or learned.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Args, ValueEnum};
use ggflow_motion::segment::{segment, SegmenterParams};
use ggflow_motion::skeleton::{detect, RolePositions, SkeletonMap};
use ggflow_motion::Bvh;
use ggflow_phases::labels::label_sequence;
use ggflow_phases::labels::{
    frames_to_intervals, intervals_to_phases, read_elan, read_interval_csv, read_uci_raw, write_interval_csv, Interval,
};
use ggflow_phases::Phase;
use ggflow_phases::{train_ensemble, FScores, LabelledSequence, PhaseEnsemble, Sequence, Task, TrainConfig};

use crate::error::CliError;

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TaskArg {
    /// 1-class stroke detector.
    Stroke,
    /// preparation / stroke / hold / other.
    Four,
}

#[derive(Args)]
pub struct TrainPhasesArgs {
    /// Labelled motion: UCI gesture-phase CSVs (`*_raw.csv`), or BVH files each with a label file
    /// of the same stem (`TAKE.phases.csv` with `start,end,label` in seconds, or `TAKE.eaf`).
    #[arg(required = true)]
    labelled: Vec<PathBuf>,
    /// The model to write (safetensors: weights, normalisation, configuration).
    #[arg(short, long)]
    output: PathBuf,
    /// Which classifier.
    #[arg(long, value_enum, default_value = "four")]
    task: TaskArg,
    /// Training epochs (default: the library's).
    #[arg(long)]
    epochs: Option<usize>,
    /// A skeleton map (RON, as in `nodes/motion/skeletons/`) for BVH takes of a skeleton the
    /// built-in maps do not know; tried first.
    #[arg(long, value_name = "FILE")]
    skeleton_map: Option<PathBuf>,
    /// Random seed (training is deterministic for a seed); ensemble member k uses seed + 1000·k.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Models trained with different seeds and stored in one file; their probabilities are
    /// averaged (the reported UCI figures are of 3). 1 writes a single model.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u64).range(1..=32))]
    ensemble: u64,
    /// Training settings to change, as RON (or JSON): the library's `TrainConfig` fields, e.g.
    /// `'(decode: "hsmm", tempo_augment: 0.3, features: (accelerations: true))'`. Fields not
    /// named keep their defaults; task and seed come from `--task` / `--seed`, and `--epochs`,
    /// when given, wins over `epochs` here.
    #[arg(long, value_name = "RON")]
    config: Option<String>,
}

/// `base` with the fields named in `text` (RON or JSON) replaced; a field `base` lacks is an
/// error naming the ones it has. Objects merge field by field (e.g. `features`).
fn config_with(base: &TrainConfig, text: &str) -> Result<TrainConfig, CliError> {
    fn merge(into: &mut serde_json::Value, given: serde_json::Value, path: &str) -> Result<(), CliError> {
        match (into, given) {
            (serde_json::Value::Object(into), serde_json::Value::Object(given)) => {
                for (k, v) in given {
                    let here = if path.is_empty() { k.clone() } else { format!("{path}.{k}") };
                    let Some(slot) = into.get_mut(&k) else {
                        let known: Vec<&str> = into.keys().map(String::as_str).collect();
                        let known = known.join(", ");
                        return Err(CliError::Usage(format!("--config: no setting `{here}` (there are: {known})")));
                    };
                    merge(slot, v, &here)?;
                }
                Ok(())
            }
            (slot, v) => {
                *slot = v;
                Ok(())
            }
        }
    }
    let given: serde_json::Value = ron::from_str(text).map_err(CliError::setting("--config", text))?;
    if !given.is_object() {
        return Err(CliError::Usage(format!("--config {text:?}: expected named settings, e.g. \"(epochs: 20)\"")));
    }
    for fixed in ["task", "seed"] {
        if given.get(fixed).is_some() {
            return Err(CliError::Usage(format!("--config: give `{fixed}` with --{fixed}")));
        }
    }
    let mut value = serde_json::to_value(base).map_err(CliError::json("the default training settings"))?;
    merge(&mut value, given, "")?;
    let config: TrainConfig = serde_json::from_value(value).map_err(|e| {
        // RON reads a bare name (`decode: hsmm`) as a unit value
        let hint = if e.to_string().contains("null") { " (names go in quotes: decode: \"hsmm\")" } else { "" };
        CliError::Usage(format!("--config: {e}{hint}"))
    })?;
    config.check_architecture().map_err(|e| CliError::Usage(format!("--config: {e}")))?;
    Ok(config)
}

#[derive(Args)]
pub struct SegmentArgs {
    /// BVH files or UCI gesture-phase CSVs. With several, the F-scores are pooled over all
    /// their frames (each file's own are in the JSON too).
    #[arg(required = true)]
    motion: Vec<PathBuf>,
    /// A phase model (or ensemble) from `ggflow train-phases` (default: the kinematic segmenter).
    #[arg(long)]
    model: Option<PathBuf>,
    /// True phases to score against: `start,end,label` CSV or ELAN `.eaf` (UCI files carry
    /// theirs). Given once per motion file, in the same order.
    #[arg(long)]
    labels: Vec<PathBuf>,
    /// Write the phases (`start,end,label` CSV) here instead of standard output; with several
    /// motion files, a directory that receives `<stem>.phases.csv` for each.
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Print the F-scores as JSON: `{"f_scores": {..}, "weighted_f": f, "frames": n}` (with
    /// several files pooled, plus `"files": [{"file": .., "f_scores": .., ..}]`).
    #[arg(long)]
    json: bool,
    /// A skeleton map (RON, as in `nodes/motion/skeletons/`) for BVH takes of a skeleton the
    /// built-in maps do not know; tried first.
    #[arg(long, value_name = "FILE")]
    skeleton_map: Option<PathBuf>,
    /// Kinematic segmenter settings as RON, the fields to change (the others keep their
    /// defaults), e.g. `"(hold_speed: 0.05, min_stroke_s: 0.3)"`. Fields and defaults:
    /// `ggflow nodes gesture_db_sink` (its `segmenter`); what they mean: docs/motion.md.
    #[arg(long, value_name = "RON", conflicts_with = "model")]
    segmenter: Option<String>,
}

fn read_labels(path: &Path) -> Result<Vec<Interval>, CliError> {
    if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("eaf")) {
        let doc = read_elan(path)?;
        // The tier whose name speaks of phases, else the only tier with annotations.
        if let Some(tier) = doc.tiers.iter().find(|t| t.id.to_lowercase().contains("phase")) {
            return Ok(tier.intervals.clone());
        }
        let annotated: Vec<&str> =
            doc.tiers.iter().filter(|t| !t.intervals.is_empty()).map(|t| t.id.as_str()).collect();
        match annotated[..] {
            [one] => Ok(doc.tiers.iter().find(|t| t.id == one).map(|t| t.intervals.clone()).unwrap_or_default()),
            [] => Err(CliError::Input { file: path.to_path_buf(), msg: "no tier has annotations".into() }),
            _ => Err(CliError::Input {
                file: path.to_path_buf(),
                msg: format!(
                    "no tier is named for phases and {} have annotations ({}); name the phase tier `phases`",
                    annotated.len(),
                    annotated.join(", ")
                ),
            }),
        }
    } else {
        Ok(read_interval_csv(path)?)
    }
}

/// The label file beside a BVH take: `TAKE.phases.csv` or `TAKE.eaf`, whichever exists first.
/// Where a take's label file may be, in the order they are looked for: `TAKE.phases.csv`, `TAKE.eaf`.
pub(crate) fn label_file_candidates(path: &Path) -> [PathBuf; 2] {
    let stem = path.with_extension("");
    [stem.with_extension("phases.csv"), stem.with_extension("eaf")]
}

fn label_file_beside(path: &Path) -> Result<PathBuf, CliError> {
    let candidates = label_file_candidates(path);
    candidates.iter().find(|c| c.is_file()).cloned().ok_or_else(|| {
        let (csv, eaf) = (candidates[0].display(), candidates[1].display());
        CliError::Input { file: path.to_path_buf(), msg: format!("no label file beside it (expected {csv} or {eaf})") }
    })
}

/// Only the stroke intervals, labelled `stroke`.
fn strokes_only(intervals: Vec<Interval>, source: &str) -> Result<Vec<Interval>, CliError> {
    let phases = intervals_to_phases(&intervals, source)?;
    let strokes = phases.into_iter().filter(|(_, _, p)| *p == Phase::Stroke);
    Ok(strokes.map(|(start, end, _)| Interval { start, end, label: Phase::Stroke.name().to_string() }).collect())
}

/// The stroke intervals of the label file beside a BVH take (see [`label_file_beside`]).
pub(crate) fn stroke_labels_beside(path: &Path) -> Result<Vec<Interval>, CliError> {
    let labels = label_file_beside(path)?;
    let strokes = strokes_only(read_labels(&labels)?, &labels.display().to_string())?;
    if strokes.is_empty() {
        eprintln!("warning: {}: no stroke intervals", labels.display());
    }
    Ok(strokes)
}

/// The intervals a phase model labels `stroke` in a BVH take, in the take's seconds; those
/// of a single frame are left out (a stroke needs two frames for its parameters).
pub(crate) fn predicted_strokes(
    path: &Path,
    model: &PhaseEnsemble,
    maps: &[SkeletonMap],
) -> Result<Vec<Interval>, CliError> {
    let seq = Sequence::from_bvh_with_maps(path, maps)?;
    let predicted = model.predict(&seq).map_err(CliError::phases_in(path))?;
    let fps = sequence_fps(&seq.times);
    let intervals = frames_to_intervals(&predicted, fps);
    let long_enough = |i: &Interval| ((i.end - i.start) * fps).round() >= 2.0;
    Ok(intervals.into_iter().filter(|i| i.label == Phase::Stroke.name() && long_enough(i)).collect())
}

/// The skeleton maps to detect among: the user's map (first), then the built-in ones.
pub(crate) fn skeleton_maps(path: Option<&Path>) -> Result<Vec<SkeletonMap>, CliError> {
    Ok(SkeletonMap::builtin_and(path)?)
}

/// Frames per second of a sequence's frame times (30 for fewer than two frames).
fn sequence_fps(times: &[f64]) -> f64 {
    match times {
        [first, .., last] => (times.len() - 1) as f64 / (last - first).max(1e-9),
        _ => 30.0,
    }
}

fn is_uci(path: &Path) -> bool {
    path.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv"))
}

fn labelled(path: &Path, maps: &[SkeletonMap]) -> Result<LabelledSequence, CliError> {
    if is_uci(path) {
        return Ok(read_uci_raw(path)?);
    }
    let labels = label_file_beside(path)?;
    let seq = Sequence::from_bvh_with_maps(path, maps)?;
    Ok(label_sequence(seq, &read_labels(&labels)?, &labels.display().to_string())?)
}

pub fn train_phases(args: TrainPhasesArgs) -> ExitCode {
    let run = || -> Result<(), CliError> {
        let maps = skeleton_maps(args.skeleton_map.as_deref())?;
        let data = args.labelled.iter().map(|p| labelled(p, &maps)).collect::<Result<Vec<_>, _>>()?;
        let task = match args.task {
            TaskArg::Stroke => Task::Stroke,
            TaskArg::Four => Task::FourClass,
        };
        let mut config = match &args.config {
            Some(text) => config_with(&TrainConfig::new(task), text)?,
            None => TrainConfig::new(task),
        };
        config.seed = args.seed;
        if let Some(e) = args.epochs {
            config.epochs = e;
        }
        let started = std::time::Instant::now();
        let model = train_ensemble(&data, &config, args.ensemble as usize)?;
        model.save(&args.output)?;
        let frames: usize = data.iter().map(|d| d.labels.len()).sum();
        let (out, n, secs) = (args.output.display(), args.ensemble, started.elapsed().as_secs_f64());
        eprintln!("{out}: {n} model(s) trained on {} sequences ({frames} frames) in {secs:.1} s", data.len());
        Ok(())
    };
    crate::error::exit_code(run())
}

/// Kinematic segmentation of a BVH take: per-frame phase names at the take's frame rate.
fn kinematic(path: &Path, maps: &[SkeletonMap], params: &SegmenterParams) -> Result<(Vec<String>, f64), CliError> {
    let bvh = Bvh::read(path)?;
    if bvh.num_frames == 0 {
        return Err(CliError::Input {
            file: path.to_path_buf(),
            msg: "the take has no frames (MOTION says Frames: 0)".into(),
        });
    }
    let (map, skel) = detect(&bvh, maps)?;
    let (roles, _) = RolePositions::from_bvh(&bvh, &skel, map.units)?;
    let (left, right) = (roles.left.wrist.as_deref(), roles.right.wrist.as_deref());
    if left.is_none() && right.is_none() {
        return Err(CliError::Input { file: path.to_path_buf(), msg: "the skeleton has no wrists".into() });
    }
    let fps = bvh.fps();
    let seg = segment(left, right, fps, params);
    // Named as the label readers name phases, so the two can be scored against each other.
    let name = |p: &ggflow_motion::segment::Phase| {
        use ggflow_motion::segment::Phase as K;
        match p {
            K::Rest => "none",
            K::Preparation => "preparation",
            K::Stroke => "stroke",
            K::Hold => "hold",
            K::Retraction => "retract",
        }
    };
    Ok((seg.phases.iter().map(|p| name(p).to_string()).collect(), fps))
}

/// One motion file's predicted phases, their intervals and (where known) the true phases.
struct Segmented {
    predicted: Vec<String>,
    intervals: Vec<Interval>,
    truth: Option<Vec<String>>,
}

fn segment_file(
    path: &Path,
    model: Option<&PhaseEnsemble>,
    labels: Option<&Path>,
    maps: &[SkeletonMap],
    segmenter: &SegmenterParams,
) -> Result<Segmented, CliError> {
    let uci = is_uci(path);
    let truth_seq = if uci { Some(read_uci_raw(path)?) } else { None };
    let (predicted, times, task): (Vec<String>, Vec<f64>, Option<Task>) = match model {
        Some(model) => {
            let seq = match &truth_seq {
                Some(l) => l.seq.clone(),
                None => Sequence::from_bvh_with_maps(path, maps)?,
            };
            let predicted = model.predict(&seq).map_err(CliError::phases_in(path))?;
            (predicted, seq.times.clone(), Some(model.task()))
        }
        None if uci => {
            return Err(CliError::Input {
                file: path.to_path_buf(),
                msg: "the kinematic segmenter needs a BVH take; give --model for UCI files".into(),
            })
        }
        None => {
            let (phases, fps) = kinematic(path, maps, segmenter)?;
            let times = (0..phases.len()).map(|i| i as f64 / fps).collect();
            (phases, times, None)
        }
    };
    let fps = sequence_fps(&times);
    let intervals = frames_to_intervals(&predicted, fps);
    let name = |p: Phase| task.map_or(p.name().to_string(), |t| t.label(p).to_string());
    // Ground truth: given, or inside a UCI file.
    let truth = match (labels, &truth_seq) {
        (Some(lpath), _) => {
            let intervals = read_labels(lpath)?;
            let seq = Sequence::uniform("truth", fps, vec!["t".into()], vec![[0.0; 3]; times.len()])?;
            let l = label_sequence(seq, &intervals, &lpath.display().to_string())?;
            Some(l.labels.iter().map(|&p| name(p)).collect())
        }
        (None, Some(l)) => Some(l.labels.iter().map(|&p| name(p)).collect()),
        (None, None) => None,
    };
    Ok(Segmented { predicted, intervals, truth })
}

fn print_scores(scores: &FScores) {
    eprintln!("frames: {}", scores.frames);
    for (class, f) in &scores.f_scores {
        eprintln!("  F {class:<12} {f:.3}");
    }
    eprintln!("  weighted F   {:.3}", scores.weighted_f);
}

fn intervals_json(intervals: &[Interval]) -> serde_json::Value {
    intervals.iter().map(|i| serde_json::json!({"start": i.start, "end": i.end, "label": i.label})).collect()
}

pub fn segment_command(args: SegmentArgs) -> ExitCode {
    let run = || -> Result<(), CliError> {
        if !args.labels.is_empty() && args.labels.len() != args.motion.len() {
            let (l, m) = (args.labels.len(), args.motion.len());
            let message = format!("{l} --labels for {m} motion files: give one per motion file, in the same order");
            return Err(CliError::Usage(message));
        }
        let model = args.model.as_deref().map(PhaseEnsemble::load).transpose()?;
        let maps = skeleton_maps(args.skeleton_map.as_deref())?;
        let segmenter: SegmenterParams = match &args.segmenter {
            Some(text) => ron::from_str(text).map_err(CliError::setting("--segmenter", text))?,
            None => SegmenterParams::default(),
        };
        if let Some((field, msg)) = segmenter.problems().into_iter().next() {
            return Err(CliError::Usage(format!("--segmenter: `{field}`: {msg}")));
        }
        let several = args.motion.len() > 1;
        if let (true, Some(dir)) = (several, &args.output) {
            std::fs::create_dir_all(dir).map_err(CliError::io(dir))?;
        }
        let mut files = Vec::with_capacity(args.motion.len());
        // With several files a bad one is reported and the others go on (scored without it).
        let mut failed: Vec<String> = Vec::new();
        let mut header_done = false;
        for (i, path) in args.motion.iter().enumerate() {
            let seg =
                match segment_file(path, model.as_ref(), args.labels.get(i).map(PathBuf::as_path), &maps, &segmenter) {
                    Ok(seg) => seg,
                    Err(e) if several => {
                        eprintln!("error: {e}");
                        failed.push(path.display().to_string());
                        continue;
                    }
                    Err(e) => return Err(e),
                };
            let csv = write_interval_csv(&seg.intervals);
            let target = match &args.output {
                Some(dir) if several => {
                    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
                    Some(dir.join(format!("{stem}.phases.csv")))
                }
                other => other.clone(),
            };
            match target {
                Some(o) => write_atomic(&o, &csv)?,
                None if args.json => {}
                // several files on standard output: one table with a file column
                None if several => {
                    let file = path.display().to_string().replace(',', "_");
                    for (k, line) in csv.lines().enumerate() {
                        if k > 0 {
                            println!("{file},{line}");
                        } else if !header_done {
                            println!("file,{line}");
                            header_done = true;
                        }
                    }
                }
                None => print!("{csv}"),
            }
            files.push((path, seg));
        }
        let outcome = || match failed.len() {
            0 => Ok(()),
            _ => Err(CliError::FilesFailed { failed: failed.clone(), total: args.motion.len() }),
        };
        if files.is_empty() {
            return outcome();
        }
        let scored: Vec<&(&PathBuf, Segmented)> = files.iter().filter(|(_, s)| s.truth.is_some()).collect();
        if !scored.is_empty() && scored.len() < files.len() {
            let missing: Vec<String> =
                files.iter().filter(|(_, s)| s.truth.is_none()).map(|(p, _)| p.display().to_string()).collect();
            return Err(CliError::Usage(format!(
                "no true phases for {} (give --labels for every BVH take to score)",
                missing.join(", ")
            )));
        }
        if scored.is_empty() {
            if args.json {
                let value = if several {
                    let per: Vec<serde_json::Value> = files
                        .iter()
                        .map(|(p, s)| serde_json::json!({"file": p.display().to_string(), "phases": intervals_json(&s.intervals)}))
                        .collect();
                    serde_json::json!({ "files": per })
                } else {
                    serde_json::json!({ "phases": intervals_json(&files[0].1.intervals) })
                };
                println!("{value}");
            }
            return outcome();
        }
        let mut per_file = Vec::with_capacity(files.len());
        let (mut all_truth, mut all_pred) = (Vec::new(), Vec::new());
        for (path, seg) in &files {
            let truth = seg.truth.as_deref().unwrap_or_default();
            let scores = FScores::compute(truth, &seg.predicted).map_err(CliError::phases_in(path))?;
            all_truth.extend_from_slice(truth);
            all_pred.extend_from_slice(&seg.predicted);
            per_file.push((path, scores));
        }
        let pooled = FScores::compute(&all_truth, &all_pred)?;
        if args.json && !several {
            println!("{}", pooled.to_json());
        } else if args.json {
            let mut value = serde_json::to_value(&pooled).map_err(CliError::json("the F-scores"))?;
            {
                let per: Vec<serde_json::Value> = per_file
                    .iter()
                    .map(|(p, f)| {
                        let mut v = serde_json::to_value(f).unwrap_or_default();
                        v["file"] = serde_json::Value::String(p.display().to_string());
                        v
                    })
                    .collect();
                value["files"] = serde_json::Value::Array(per);
            }
            println!("{}", serde_json::to_string_pretty(&value).map_err(CliError::json("the F-scores"))?);
        } else {
            if several {
                for (path, scores) in &per_file {
                    eprintln!("{}:", path.display());
                    print_scores(scores);
                }
                eprintln!("{} files pooled:", per_file.len());
            }
            print_scores(&pooled);
        }
        outcome()
    };
    crate::error::exit_code(run())
}

/// Writes `text` to `path` so that it appears only when complete.
fn write_atomic(path: &Path, text: &str) -> Result<(), CliError> {
    let mut file = ggflow_core::AtomicFile::create(path)?;
    std::io::Write::write_all(file.writer(), text.as_bytes()).map_err(CliError::io(path))?;
    Ok(file.commit()?)
}
