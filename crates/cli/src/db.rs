//! `ggflow db build | add | info`: the gesture database.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;

use clap::{Args, Subcommand};
use ggflow_core::GraphFile;
use ggflow_db_sync::{Job, SyncRequest};
use ggflow_executors::batch::{run_batch, ClusterConfig, Status, WorkItem};
use ggflow_motion::db::Database;

use ggflow_phases::labels::write_interval_csv;
use ggflow_phases::PhaseEnsemble;

use crate::error::CliError;
use crate::phases;
use crate::run::{file_processor, install_interrupt, list_inputs, ClusterArgs};

/// The graph `db build` and `db add` run on every take (overridable with `--graph`).
const BUILD_GRAPH: &str = include_str!("../../../graphs/build-db.ron");

#[derive(Subcommand)]
pub enum DbCommand {
    /// Build a database from BVH takes (files or directories).
    Build(BuildArgs),
    /// Add takes to an existing database (cost proportional to what is added).
    Add(AddArgs),
    /// Make a database equal to what `db build CORPUS_DIR` would write, rebuilding only the
    /// takes added, changed or removed since the last sync (state in DB.sync.json beside DB).
    Sync(SyncArgs),
    /// Counts, strokes per minute and per-parameter statistics (Table 6.1's shape).
    Info(InfoArgs),
}

#[derive(Args, Clone)]
pub struct TakeOptions {
    /// Speaker of the takes (default: the name of each file's directory).
    #[arg(long)]
    speaker: Option<String>,
    /// Wrist speed: `l1` (thesis Eq. 6.1) or `euclidean`.
    #[arg(long, default_value = "l1")]
    speed: String,
    /// Worker threads.
    #[arg(short, long, default_value_t = 2)]
    workers: usize,
    /// The per-take graph (default: the built-in graphs/build-db.ron).
    #[arg(long)]
    graph: Option<PathBuf>,
    /// Augmentation: also add a left/right mirrored copy of every take.
    #[arg(long)]
    mirror: bool,
    /// Augmentation: also add copies stretched in time by this factor (above 1 slower, below 1
    /// faster; repeatable, e.g. 0.9 1.1).
    #[arg(long = "time-warp", value_name = "FACTOR")]
    time_warp: Vec<f64>,
    /// Augmentation: also add copies scaled spatially by this factor (repeatable).
    #[arg(long, value_name = "FACTOR")]
    scale: Vec<f64>,
    /// Strokes from a label file beside each take instead of the kinematic segmenter:
    /// `TAKE.phases.csv` (`start,end,label`, seconds) or `TAKE.eaf` (ELAN: the tier whose name
    /// speaks of phases, else the only tier with annotations); its stroke intervals are the
    /// strokes. A take without one is reported as failed.
    #[arg(long, conflicts_with = "phase_model")]
    labels: bool,
    /// Strokes from a learned phase model or ensemble (`ggflow train-phases`) instead of the
    /// kinematic segmenter: the frames it labels `stroke`, as intervals (thesis ch. 5).
    #[arg(long, value_name = "MODEL")]
    phase_model: Option<PathBuf>,
    /// A skeleton map (RON, as in `nodes/motion/skeletons/`) for takes of a skeleton the
    /// built-in maps do not know, detected along with them (tried first).
    #[arg(long, value_name = "FILE")]
    skeleton_map: Option<PathBuf>,
    /// Kinematic segmenter settings as RON, the fields to change, e.g.
    /// `"(hold_speed: 0.05, min_stroke_s: 0.3)"` (docs/motion.md lists them).
    #[arg(long, value_name = "RON", conflicts_with_all = ["labels", "phase_model"])]
    segmenter: Option<String>,
}

impl TakeOptions {
    /// The variants every take is built in: as recorded, then each requested augmentation
    /// (take-name suffix, graph arguments).
    fn variants(&self) -> Vec<(String, Vec<(String, String)>)> {
        let mut v = vec![(String::new(), Vec::new())];
        if self.mirror {
            v.push(("+mirror".into(), vec![("mirror".into(), "true".into())]));
        }
        for w in &self.time_warp {
            v.push((format!("+warp{w}"), vec![("time_warp".into(), w.to_string())]));
        }
        for s in &self.scale {
            v.push((format!("+scale{s}"), vec![("scale".into(), s.to_string())]));
        }
        v
    }
}

#[derive(Args)]
pub struct BuildArgs {
    /// BVH files or directories of them.
    #[arg(required = true)]
    corpus: Vec<PathBuf>,
    /// The database to write (safetensors).
    #[arg(short, long)]
    output: PathBuf,
    #[command(flatten)]
    options: TakeOptions,
}

#[derive(Args)]
pub struct AddArgs {
    /// The database to extend (rewritten in place, atomically).
    db: PathBuf,
    /// BVH files or directories of them.
    #[arg(required = true)]
    files: Vec<PathBuf>,
    #[command(flatten)]
    options: TakeOptions,
}

#[derive(Args)]
pub struct SyncArgs {
    /// The corpus: a directory of BVH takes (searched recursively).
    corpus: PathBuf,
    /// The database to keep current (safetensors).
    #[arg(short, long)]
    output: PathBuf,
    #[command(flatten)]
    options: TakeOptions,
    /// Process 0 writes the database.
    #[command(flatten)]
    cluster: ClusterArgs,
}

#[derive(Args)]
pub struct InfoArgs {
    db: PathBuf,
    /// Print as JSON.
    #[arg(long)]
    json: bool,
}

pub fn db(command: DbCommand) -> ExitCode {
    let result = match command {
        DbCommand::Build(a) => build(&a.corpus, &a.output, Database::new(), &a.options),
        DbCommand::Add(a) => match Database::load(&a.db) {
            Ok(existing) => build(&a.files, &a.db, existing, &a.options),
            Err(e) => Err(e.into()),
        },
        DbCommand::Sync(a) => sync(&a),
        DbCommand::Info(a) => info(&a.db, a.json),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// The BVH files among `paths`, searching directories recursively (sorted per directory).
fn bvh_files(paths: &[PathBuf]) -> Result<Vec<PathBuf>, CliError> {
    let mut files = Vec::new();
    for p in paths {
        if p.is_dir() {
            let (found, _) = list_inputs(p, &["bvh"]).map_err(CliError::io(p))?;
            files.extend(found);
            let mut subdirs: Vec<PathBuf> = std::fs::read_dir(p)
                .map_err(CliError::io(p))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|e| e.is_dir())
                .collect();
            subdirs.sort();
            files.extend(bvh_files(&subdirs)?);
        } else if p.is_file() {
            files.push(p.clone());
        } else if p.exists() {
            return Err(CliError::Usage(format!(
                "{}: not a BVH file or a directory of them (a device or a pipe?)",
                p.display()
            )));
        } else {
            return Err(CliError::Usage(format!("{}: no such file or directory", p.display())));
        }
    }
    Ok(files)
}

/// What every take of a build is run with: the per-take graph, the stroke source and the
/// skeleton maps, from the options.
struct TakeBuild {
    graph_text: String,
    graph: GraphFile,
    model: Option<PhaseEnsemble>,
    maps: Vec<ggflow_motion::skeleton::SkeletonMap>,
}

impl TakeBuild {
    fn new(options: &TakeOptions) -> Result<TakeBuild, CliError> {
        let (name, graph_text) = match &options.graph {
            Some(g) => (g.display().to_string(), std::fs::read_to_string(g).map_err(CliError::io(g))?),
            None => ("graphs/build-db.ron".to_string(), BUILD_GRAPH.to_string()),
        };
        let graph = GraphFile::parse(&name, &graph_text).map_err(CliError::Graph)?;
        if let Some(text) = &options.segmenter {
            // checked once here rather than reported by every take
            ron::from_str::<ggflow_motion::segment::SegmenterParams>(text)
                .map_err(CliError::setting("--segmenter", text))?;
        }
        let model = options.phase_model.as_deref().map(PhaseEnsemble::load).transpose()?;
        let maps = phases::skeleton_maps(options.skeleton_map.as_deref())?;
        Ok(TakeBuild { graph_text, graph, model, maps })
    }

    /// Stroke intervals from labels or a phase model, as a CSV in `scratch` for the graph's
    /// `labels` (`None`: the kinematic segmenter).
    fn labels(&self, f: &Path, i: usize, options: &TakeOptions, scratch: &Path) -> Result<Option<PathBuf>, CliError> {
        let strokes = if options.labels {
            phases::stroke_labels_beside(f).map(Some)
        } else if let Some(model) = &self.model {
            phases::predicted_strokes(f, model, &self.maps).map(Some)
        } else {
            Ok(None)
        };
        strokes.and_then(|s| {
            s.map(|s| {
                let path = scratch.join(format!("{i}.strokes.csv"));
                std::fs::write(&path, write_interval_csv(&s)).map_err(CliError::io(&path))?;
                Ok(path)
            })
            .transpose()
        })
    }
}

/// The work item that builds take `f` in one variant into the one-take database `output`.
fn take_item(
    index: u64,
    f: &Path,
    labels: Option<&Path>,
    (suffix, extra): &(String, Vec<(String, String)>),
    options: &TakeOptions,
    output: PathBuf,
) -> WorkItem {
    let speaker = options.speaker.clone().unwrap_or_else(|| {
        f.parent()
            .and_then(|p| p.file_name())
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "speaker".into())
    });
    let stem = f.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let mut args = vec![("speaker".to_string(), speaker), ("take".to_string(), format!("{stem}{suffix}"))];
    args.extend(extra.iter().cloned());
    if let Some(l) = labels {
        args.push(("labels".to_string(), l.display().to_string()));
    }
    if let Some(m) = &options.skeleton_map {
        args.push(("skeleton_map".to_string(), m.display().to_string()));
    }
    if let Some(text) = &options.segmenter {
        args.push(("segmenter".to_string(), text.clone()));
    }
    WorkItem { index, input: f.to_path_buf(), output, args }
}

/// Builds every take into its own one-take database (in parallel), then adds them to `db`.
fn build(paths: &[PathBuf], output: &Path, mut db: Database, options: &TakeOptions) -> Result<ExitCode, CliError> {
    let files = bvh_files(paths)?;
    if files.is_empty() {
        return Err(CliError::Usage("no BVH files given".into()));
    }
    let builder = TakeBuild::new(options)?;
    let scratch = tempfile::tempdir().map_err(CliError::TempDir)?;
    // A take whose strokes cannot be had is reported and left out, the others go on.
    let mut unlabelled: Vec<(PathBuf, CliError)> = Vec::new();
    let mut takes: Vec<(PathBuf, Option<PathBuf>)> = Vec::with_capacity(files.len());
    for (i, f) in files.iter().enumerate() {
        match builder.labels(f, i, options, scratch.path()) {
            Ok(csv) => takes.push((f.clone(), csv)),
            Err(e) => unlabelled.push((f.clone(), e)),
        }
    }
    for (f, e) in &unlabelled {
        report_failure(f, &e.to_string());
    }
    if takes.is_empty() {
        return Err(CliError::NoTakeLeft);
    }
    let variants = options.variants();
    let items: Vec<WorkItem> = takes
        .iter()
        .flat_map(|t| variants.iter().map(move |v| (t, v)))
        .enumerate()
        .map(|(i, ((f, labels), variant))| {
            let output = scratch.path().join(format!("{i}.safetensors"));
            take_item(i as u64, f, labels.as_deref(), variant, options, output)
        })
        .collect();
    let given: BTreeMap<String, String> = [("speed".to_string(), options.speed.clone())].into();
    let process = file_processor(builder.graph, Arc::new(ggflow::registry()), given, install_interrupt());
    let cluster = ClusterConfig { workers: options.workers.max(1), processes: None };
    let summary = run_batch(items.clone(), &cluster, process)?;
    let mut added = 0;
    for outcome in &summary.outcomes {
        if outcome.status != Status::Done {
            continue;
        }
        let take = Database::load(&outcome.output)?;
        added += take.len();
        db.merge(take);
    }
    if summary.done() == 0 {
        // Nothing was built: a database already there stays as it was, not emptied.
        for o in summary.outcomes.iter().filter(|o| matches!(o.status, Status::Failed(_))) {
            eprintln!("failed: {}", o.input.display());
        }
        return Err(CliError::NoTakeLeft);
    }
    db.save(output)?;
    let failed = summary.failed() + unlabelled.len();
    for o in summary.outcomes.iter().filter(|o| matches!(o.status, Status::Failed(_))) {
        eprintln!("failed: {}", o.input.display());
    }
    let minutes = summary.media_seconds() / 60.0;
    eprintln!(
        "{}: {} takes done, {failed} failed; {added} strokes from {:.1} min of motion in {:.2} s ({:.0}× real time); database now {} strokes",
        output.display(),
        summary.done(),
        minutes,
        summary.wall_seconds,
        summary.media_seconds() / summary.wall_seconds.max(1e-9),
        db.len()
    );
    Ok(if failed > 0 { ExitCode::FAILURE } else { ExitCode::SUCCESS })
}

/// `failed: FILE: why`, without naming the file twice when the message already does.
fn report_failure(f: &Path, e: &str) {
    let file = f.display().to_string();
    if e.contains(&file) {
        eprintln!("failed: {e}");
    } else {
        eprintln!("failed: {file}: {e}");
    }
}

/// The hash of everything besides the BVH files that a take's strokes depend on: the graph and
/// the options (a skeleton map's and a phase model's contents included).
fn options_hash(builder: &TakeBuild, options: &TakeOptions) -> Result<String, CliError> {
    let mut args: BTreeMap<String, String> = BTreeMap::new();
    args.insert("speed".into(), options.speed.clone());
    args.insert("speaker".into(), format!("{:?}", options.speaker));
    args.insert("variants".into(), format!("{:?}", options.variants()));
    args.insert("labels".into(), options.labels.to_string());
    args.insert("segmenter".into(), format!("{:?}", options.segmenter));
    for (name, file) in [("phase_model", &options.phase_model), ("skeleton_map", &options.skeleton_map)] {
        if let Some(f) = file {
            args.insert(name.into(), format!("{} {}", f.display(), ggflow_corpus::checksum(f)?));
        }
    }
    Ok(ggflow_corpus::graph_hash(&builder.graph_text, &args))
}

fn sync(a: &SyncArgs) -> Result<ExitCode, CliError> {
    let options = &a.options;
    if !a.corpus.is_dir() {
        let what = if a.corpus.exists() { "not a directory" } else { "no such directory" };
        return Err(CliError::Usage(format!("{}: {what} (db sync takes a corpus directory)", a.corpus.display())));
    }
    let files = bvh_files(std::slice::from_ref(&a.corpus))?;
    if files.is_empty() {
        return Err(CliError::Usage(format!("{}: no BVH files", a.corpus.display())));
    }
    let builder = TakeBuild::new(options)?;
    let variants = options.variants();
    // With --labels a take is also built from the label file beside it.
    let companions = if options.labels {
        let beside = |f: &PathBuf| phases::label_file_candidates(f).into_iter().filter(|c| c.is_file()).collect();
        files.iter().map(|f| (f.clone(), beside(f))).collect()
    } else {
        BTreeMap::new()
    };
    let request = SyncRequest {
        corpus: a.corpus.clone(),
        files,
        companions,
        variants: variants.len() as u32,
        options: options_hash(&builder, options)?,
        output: a.output.clone(),
        stop: install_interrupt(),
    };
    let scratch = tempfile::tempdir().map_err(CliError::TempDir)?;
    let given: BTreeMap<String, String> = [("speed".to_string(), options.speed.clone())].into();
    let scratch_dir = scratch.path().to_path_buf();
    let owned = options.clone();
    let graph = builder.graph.clone();
    let process = file_processor(graph, Arc::new(ggflow::registry()), given, Arc::clone(&request.stop));
    let builder = Arc::new(builder);
    let take = move |job: &Job| -> Result<Vec<u8>, String> {
        let variant = variants.get(job.variant as usize).ok_or("no such variant")?;
        let labels = builder.labels(&job.file, job.rank as usize, &owned, &scratch_dir).map_err(|e| e.to_string())?;
        let output = scratch_dir.join(format!("{}.safetensors", job.rank));
        let item = take_item(u64::from(job.rank), &job.file, labels.as_deref(), variant, &owned, output.clone());
        process(&item).map_err(|e| e.to_string())?;
        let bytes = std::fs::read(&output).map_err(|e| format!("{}: {e}", output.display()));
        let _ = std::fs::remove_file(&output);
        bytes
    };
    let cluster = a.cluster.config(options.workers);
    let r = match ggflow_db_sync::sync(request, &cluster, take) {
        Ok(Some(r)) => r,
        Ok(None) => return Ok(ExitCode::SUCCESS),
        Err(e @ ggflow_db_sync::SyncError::Interrupted(_)) => {
            eprintln!("{e}");
            return Ok(ExitCode::from(130));
        }
        Err(e) => return Err(e.into()),
    };
    if let Some(why) = &r.fresh {
        eprintln!("{}: no sync state to start from ({why}): every take is built", a.output.display());
    }
    for (f, e) in &r.failed {
        report_failure(f, e);
    }
    let counts = format!(
        "{} added, {} changed, {} removed, {} unchanged, {} failed",
        r.added,
        r.changed,
        r.removed,
        r.unchanged,
        r.failed.len()
    );
    if r.up_to_date {
        eprintln!("{}: up to date ({counts}); {} takes; nothing written", a.output.display(), r.takes);
    } else {
        eprintln!(
            "{}: synced ({counts}); database now {} takes, {} strokes (listing and state {:.3} s, reading the stored database {:.3} s, dataflow {:.3} s, assembling {:.3} s, writing {:.3} s)",
            a.output.display(),
            r.takes,
            r.strokes,
            r.plan_s,
            r.load_s,
            r.dataflow_s,
            r.assemble_s,
            r.write_s
        );
    }
    Ok(if r.failed.is_empty() { ExitCode::SUCCESS } else { ExitCode::FAILURE })
}

fn info(path: &Path, json: bool) -> Result<ExitCode, CliError> {
    let db = Database::load(path)?;
    let info = db.info();
    if json {
        println!("{}", serde_json::to_string_pretty(&info).map_err(CliError::json("the database info"))?);
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "{}: {} strokes in {} takes, {:.2} min of motion, {:.1} strokes/min",
        path.display(),
        info.strokes,
        info.takes,
        info.minutes,
        info.strokes_per_minute
    );
    let skeletons: Vec<String> = info.skeletons.iter().map(|(k, v)| format!("{k} ({v})")).collect();
    println!("skeletons: {}", skeletons.join(", "));
    let value = serde_json::to_value(&info).map_err(CliError::json("the database info"))?;
    if let Some(takes) = value.get("per_take").and_then(|t| t.as_array()) {
        for t in takes {
            println!(
                "  take {}: {} strokes/min, {} s of idle spans",
                t["name"].as_str().unwrap_or("?"),
                t["strokes_per_minute"].as_f64().map_or("?".into(), |v| format!("{v:.1}")),
                t["idle_s"].as_f64().map_or("?".into(), |v| format!("{v:.1}"))
            );
        }
    }
    println!("{:<22} {:>16} {:>16}", "parameter (mean ± sd)", "left", "right");
    for (name, stats) in &info.params {
        let cell = |v: &serde_json::Value| match (
            v.get("mean").and_then(|m| m.as_f64()),
            v.get("sd").and_then(|m| m.as_f64()),
        ) {
            (Some(m), Some(s)) => format!("{m:.3} ± {s:.3}"),
            _ => "n/a".to_string(),
        };
        let s = serde_json::to_value(stats).map_err(CliError::json("the parameter statistics"))?;
        println!("{:<22} {:>16} {:>16}", name, cell(&s["left"]), cell(&s["right"]));
    }
    Ok(ExitCode::SUCCESS)
}
