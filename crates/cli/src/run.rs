//! `ggflow run`: one file under the live executor, or a directory under the batch executor.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use ggflow_core::{resolve, ArgValues, GraphFile, ResolvedGraph};
use ggflow_executors::batch::{run_batch, ClusterConfig, Status, WorkItem};
use ggflow_executors::inline::run_inline;
use ggflow_executors::live::{run_live, LiveOptions};

use crate::error::CliError;
use crate::{ExecutorKind, RunArgs};
use ggflow_corpus::{graph_hash, written_outputs, Corpus, Entry, Input, Journal, Manifest, Report, ReportFile};

fn print_diagnostics(errors: &[ggflow_core::Diagnostic]) {
    for e in errors {
        eprintln!("error: {e}");
    }
}

/// How long a run may take to stop after Ctrl-C (or SIGTERM) before the process ends anyway: a
/// source blocked on a FIFO nobody writes to, or on peers that never connect, would otherwise
/// keep it waiting forever.
const STOP_GRACE: std::time::Duration = std::time::Duration::from_secs(1);

/// Ctrl-C or SIGTERM once: stop cleanly (sources end, sinks flush), or, if the run has not ended
/// a second later, exit with code 130 leaving no temporary file. Twice: exit at once, the same way.
pub fn install_interrupt() -> Arc<AtomicBool> {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    let _ = ctrlc::set_handler(move || {
        if flag.swap(true, Ordering::SeqCst) {
            eprintln!("\ninterrupted twice: exiting without flushing");
            ggflow_core::remove_pending();
            std::process::exit(130);
        }
        eprintln!("\ninterrupt: finishing the run and flushing outputs (Ctrl-C again to abort)");
        std::thread::spawn(|| {
            std::thread::sleep(STOP_GRACE);
            eprintln!("stopped: the run did not end within a second of the interrupt (blocked on input?); unfinished outputs were not written");
            ggflow_core::remove_pending();
            std::process::exit(130);
        });
    });
    stop
}

/// Ctrl-C or SIGTERM abandons the command at once: for one offline file, whose output cut short
/// would only be wrong, no output is better; the temporary files go too. Exit code 130.
pub fn install_abandon() {
    let _ = ctrlc::set_handler(|| {
        eprintln!("\ninterrupted: nothing was written");
        ggflow_core::remove_pending();
        std::process::exit(130);
    });
}

pub fn run(args: RunArgs) -> ExitCode {
    let given = match args.values.values() {
        Ok(v) => v,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let registry = Arc::new(ggflow::registry());
    let graph = match GraphFile::load(&args.graph) {
        Ok(g) => g,
        Err(errors) => {
            print_diagnostics(&errors);
            return ExitCode::from(2);
        }
    };
    // Validate before anything runs (with the given values; a directory input is checked per file).
    let checked = match resolve(&graph, &registry, &ArgValues { given: given.clone(), allow_missing: false }) {
        Ok(g) => g,
        Err(errors) => {
            print_diagnostics(&errors);
            return ExitCode::from(2);
        }
    };
    let input_is_dir = given.get("input").is_some_and(|i| Path::new(i).is_dir());
    let executor = args.executor.unwrap_or(if input_is_dir { ExecutorKind::Batch } else { ExecutorKind::Live });
    let stop = install_interrupt();
    match executor {
        ExecutorKind::Live => {
            if input_is_dir {
                eprintln!(
                    "error: the live executor runs one input; `{}` is a directory (use --executor batch)",
                    given["input"]
                );
                return ExitCode::from(2);
            }
            // A live input (paced, standard input, a device or a pipe) keeps what it recorded when
            // stopped; a file run cut short writes nothing.
            let live_input = args.realtime || given.get("input").is_none_or(|i| i == "-" || !Path::new(i).is_file());
            let options = LiveOptions { realtime: args.realtime, commit_on_interrupt: live_input };
            match run_live(&checked, &options, stop) {
                Ok(report) => {
                    if !args.quiet {
                        eprintln!("{}", report.summary());
                    }
                    if report.interrupted {
                        if live_input {
                            eprintln!(
                                "run interrupted after {:.1} s of input: the outputs were flushed and end there",
                                report.media_seconds
                            );
                        } else {
                            eprintln!(
                                "run interrupted after {:.1} s of input: no output was written (an offline output cut short would be wrong)",
                                report.media_seconds
                            );
                        }
                        return ExitCode::from(130);
                    }
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::FAILURE
                }
            }
        }
        ExecutorKind::Batch => run_batch_command(&args, graph, registry, given, &checked, stop),
    }
}

/// The extension batch outputs get: from the sink writing `$output`, else the default output's.
fn output_extension(graph: &GraphFile, checked: &ResolvedGraph, registry: &ggflow_core::Registry) -> Option<String> {
    checked
        .nodes_using("output")
        .filter_map(|n| registry.get(&n.kind).and_then(|f| f.descriptor().output_extension))
        .map(str::to_string)
        .next()
        .or_else(|| {
            graph
                .arg("output")
                .and_then(|a| a.default.as_ref())
                .and_then(|d| d.as_str())
                .and_then(|s| Path::new(s).extension().map(|e| e.to_string_lossy().into_owned()))
        })
}

fn run_batch_command(
    args: &RunArgs,
    graph: GraphFile,
    registry: Arc<ggflow_core::Registry>,
    given: BTreeMap<String, String>,
    checked: &ResolvedGraph,
    stop: Arc<AtomicBool>,
) -> ExitCode {
    let Some(input) = given.get("input").map(PathBuf::from) else {
        eprintln!("error: a batch run needs -i FILE_OR_DIR");
        return ExitCode::from(2);
    };
    let extensions: Vec<&str> = checked
        .nodes_using("input")
        .filter_map(|n| registry.get(&n.kind))
        .flat_map(|f| f.descriptor().input_extensions.iter().copied())
        .collect();
    let output = given.get("output").map(PathBuf::from);
    let ext = output_extension(&graph, checked, &registry).unwrap_or_else(|| "out".to_string());
    let cluster = args.cluster.config(args.workers);
    let process_index = args.cluster.process.unwrap_or(0);
    let is_main = process_index == 0;
    let started = std::time::Instant::now();
    let mut report = Report {
        graph: args.graph.clone(),
        input: input.clone(),
        output: output.clone().unwrap_or_default(),
        args: given
            .iter()
            .filter(|(k, _)| *k != "input" && *k != "output")
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect(),
        workers: cluster.workers,
        processes: cluster.processes.as_ref().map_or(1, |p| p.0),
        ..Report::default()
    };

    // A directory into a directory: the corpus run that remembers (manifest, journal, resume).
    let corpus_run = match (&output, input.is_dir()) {
        (Some(out_dir), true) => {
            let prepared = Manifest::load(out_dir).and_then(|manifest| {
                let corpus = Corpus::scan(&input, &extensions, out_dir, &ext, Some(&manifest))?;
                Ok((manifest, corpus))
            });
            match prepared {
                Ok((manifest, corpus)) => Some((out_dir.clone(), manifest, corpus)),
                Err(e) => {
                    eprintln!("error: {e}");
                    return ExitCode::from(2);
                }
            }
        }
        (None, true) => {
            eprintln!("error: a directory input needs -o DIR for its outputs (they mirror the input tree)");
            return ExitCode::from(2);
        }
        _ => None,
    };
    let graph_text = std::fs::read_to_string(&args.graph).unwrap_or_default();
    let hash = graph_hash(&graph_text, &given);

    let (items, corpus_state) = match corpus_run {
        Some((out_dir, manifest, corpus)) => {
            let (current, todo): (Vec<&Input>, Vec<&Input>) =
                corpus.inputs.iter().partition(|i| manifest.is_current(i, &hash, &out_dir));
            if is_main {
                for left in &corpus.left_out {
                    eprintln!("left out: {} ({})", left.path.display(), left.reason);
                }
                for path in &corpus.other {
                    eprintln!("skipped: {} (not a {} file)", path.display(), extensions.join("/"));
                }
                if !current.is_empty() {
                    eprintln!(
                        "{} of {} input{} already done and current (manifest {}); {} to do",
                        current.len(),
                        corpus.inputs.len(),
                        if corpus.inputs.len() == 1 { "" } else { "s" },
                        out_dir.join(ggflow_corpus::MANIFEST).display(),
                        todo.len()
                    );
                }
            }
            if corpus.inputs.is_empty() {
                if is_main {
                    eprintln!("error: {} holds no {} file to run", input.display(), extensions.join("/"));
                }
                return ExitCode::FAILURE;
            }
            for i in &current {
                let e = &manifest.entries[&i.key];
                report.files.push(ReportFile {
                    input: i.path.clone(),
                    status: "current".into(),
                    outputs: e.outputs.clone(),
                    seconds: 0.0,
                    media_seconds: e.media_seconds,
                    error: None,
                });
            }
            for left in &corpus.left_out {
                report.files.push(ReportFile {
                    input: left.path.clone(),
                    status: "left out".into(),
                    outputs: Vec::new(),
                    seconds: 0.0,
                    media_seconds: 0.0,
                    error: Some(left.reason.clone()),
                });
            }
            let items: Vec<WorkItem> = todo
                .iter()
                .enumerate()
                .map(|(k, i)| WorkItem {
                    index: k as u64,
                    input: i.path.clone(),
                    output: i.output.clone(),
                    args: Vec::new(),
                })
                .collect();
            if items.is_empty() {
                if is_main {
                    eprintln!("nothing to do: every output in {} is complete and current", out_dir.display());
                }
                return finish_report(args, &mut report, started, ExitCode::SUCCESS);
            }
            if let Err(e) = std::fs::create_dir_all(&out_dir) {
                eprintln!("error: cannot create output directory {}: {e}", out_dir.display());
                return ExitCode::FAILURE;
            }
            let journal = match Journal::open(&out_dir, process_index) {
                Ok(j) => j,
                Err(e) => {
                    eprintln!("error: {e}");
                    return ExitCode::FAILURE;
                }
            };
            (items, Some((out_dir, corpus, journal)))
        }
        None => {
            let out = output.clone().unwrap_or_default();
            (vec![WorkItem { index: 0, input: input.clone(), output: out, args: Vec::new() }], None)
        }
    };
    let skipped = corpus_state.as_ref().map_or(0, |(_, c, _)| c.other.len() + c.left_out.len());
    let run_one = file_processor(graph, registry, given, Arc::clone(&stop));
    // Each finished file finds its manifest key here, not by a scan of the corpus per file.
    let by_path: std::collections::HashMap<PathBuf, usize> = corpus_state
        .as_ref()
        .map(|(_, c, _)| c.inputs.iter().enumerate().map(|(k, i)| (i.path.clone(), k)).collect())
        .unwrap_or_default();
    let shared = corpus_state.map(Arc::new);
    let bookkeeping = shared.clone();
    let hash_for_items = hash.clone();
    let process = move |item: &WorkItem| -> Result<f64, CliError> {
        let Some(state) = &bookkeeping else { return run_one(item) };
        let (out_dir, corpus, journal) = &**state;
        if let Some(parent) = item.output.parent() {
            std::fs::create_dir_all(parent).map_err(CliError::io(parent))?;
        }
        let t0 = std::time::Instant::now();
        let result = run_one(item);
        if matches!(result, Err(CliError::Interrupted)) {
            return result;
        }
        if let Some(input) = by_path.get(&item.input).map(|&k| &corpus.inputs[k]) {
            let entry = Entry {
                input: input.fingerprint.clone(),
                graph_hash: hash_for_items.clone(),
                outputs: if result.is_ok() { written_outputs(&item.output, out_dir) } else { Vec::new() },
                error: result.as_ref().err().map(ToString::to_string),
                seconds: t0.elapsed().as_secs_f64(),
                media_seconds: *result.as_ref().unwrap_or(&0.0),
            };
            journal.record(&input.key, &entry)?;
        }
        result
    };
    let summary = match run_batch(items, &cluster, process) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {}", CliError::from(e));
            return ExitCode::FAILURE;
        }
    };
    let interrupted_text = CliError::Interrupted.to_string();
    let not_started = summary.count(|s| matches!(s, Status::Failed(m) if *m == interrupted_text));
    if let Some(state) = &shared {
        let (out_dir, corpus, _) = &**state;
        // Process 0 folds every journal into the manifest once all outcomes are in.
        if is_main {
            let folded = Manifest::load(out_dir).and_then(|mut m| {
                m.retain(corpus);
                m.save(out_dir)
            });
            if let Err(e) = folded {
                eprintln!("error: {e}");
                return ExitCode::FAILURE;
            }
        }
    }
    if is_main {
        for o in &summary.outcomes {
            if let Status::Failed(m) = &o.status {
                if *m != interrupted_text {
                    eprintln!("failed: {}", o.input.display());
                }
            }
        }
        let rt = summary.media_seconds() / summary.wall_seconds.max(1e-9);
        eprintln!(
            "summary: {} done, {} failed, {} skipped{}; {:.1} s of audio in {:.2} s ({:.0}× real time, {} worker{}{})",
            summary.done(),
            summary.failed() - not_started,
            skipped,
            if not_started > 0 { format!(", {not_started} not started (interrupted)") } else { String::new() },
            summary.media_seconds(),
            summary.wall_seconds,
            rt,
            cluster.workers,
            if cluster.workers == 1 { "" } else { "s" },
            cluster.processes.as_ref().map(|(n, _, _)| format!(" × {n} processes")).unwrap_or_default()
        );
        if stop.load(Ordering::Relaxed) {
            eprintln!("interrupted: the files in flight were finished; run the same command again to resume");
        }
    }
    for o in &summary.outcomes {
        let (status, error) = match &o.status {
            Status::Done => ("done", None),
            Status::Failed(m) if *m == interrupted_text => ("interrupted", None),
            Status::Failed(m) => ("failed", Some(m.clone())),
        };
        let outputs = match (&shared, &o.status) {
            (Some(state), Status::Done) => written_outputs(&o.output, &state.0),
            _ => Vec::new(),
        };
        report.files.push(ReportFile {
            input: o.input.clone(),
            status: status.into(),
            outputs,
            seconds: o.wall_seconds,
            media_seconds: o.media_seconds,
            error,
        });
    }
    let code = if stop.load(Ordering::Relaxed) {
        ExitCode::from(130)
    } else if summary.failed() > 0 {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    };
    if is_main {
        finish_report(args, &mut report, started, code)
    } else {
        code
    }
}

/// Writes `--report` (sorted by input), then returns `code` (or failure if it cannot be written).
fn finish_report(args: &RunArgs, report: &mut Report, started: std::time::Instant, code: ExitCode) -> ExitCode {
    let Some(path) = &args.report else { return code };
    report.wall_seconds = started.elapsed().as_secs_f64();
    report.files.sort_by(|a, b| a.input.cmp(&b.input));
    match report.write(path) {
        Ok(()) => code,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Runs `graph` on one work item with the inline scheduler: the item's input, output and own
/// arguments override `given`. Returns the seconds of media processed.
pub fn file_processor(
    graph: GraphFile,
    registry: Arc<ggflow_core::Registry>,
    given: BTreeMap<String, String>,
    stop: Arc<AtomicBool>,
) -> impl Fn(&WorkItem) -> Result<f64, CliError> + Send + Sync + 'static {
    move |item: &WorkItem| {
        if stop.load(Ordering::Relaxed) {
            return Err(CliError::Interrupted);
        }
        let mut values = given.clone();
        values.insert("input".into(), item.input.display().to_string());
        if !item.output.as_os_str().is_empty() {
            values.insert("output".into(), item.output.display().to_string());
        }
        values.extend(item.args.iter().cloned());
        let resolved = resolve(&graph, &registry, &ArgValues { given: values, allow_missing: false })
            .map_err(CliError::FileGraph)?;
        let report = run_inline(&resolved, None)?;
        Ok(report.media_seconds)
    }
}

/// The process layout of a batch command, as timely takes it.
#[derive(clap::Args)]
pub struct ClusterArgs {
    /// Batch: number of processes (timely's -n); every process runs the same command.
    #[arg(long)]
    pub processes: Option<usize>,
    /// Batch: this process's index, 0-based (timely's -p).
    #[arg(long)]
    pub process: Option<usize>,
    /// Batch: a file of `host:port` lines, one per process (timely's -h).
    #[arg(long)]
    pub hostfile: Option<PathBuf>,
}

impl ClusterArgs {
    pub fn config(&self, workers: usize) -> ClusterConfig {
        ClusterConfig {
            workers: workers.max(1),
            processes: self.processes.map(|n| (n, self.process.unwrap_or(0), self.hostfile.clone())),
        }
    }
}

/// Files of `dir` (sorted, not recursive) with one of `extensions`; the rest are skipped.
pub fn list_inputs(dir: &Path, extensions: &[&str]) -> std::io::Result<(Vec<PathBuf>, Vec<PathBuf>)> {
    let mut files = Vec::new();
    let mut skipped = Vec::new();
    for entry in std::fs::read_dir(dir)? {
        let path = entry?.path();
        if !path.is_file() {
            continue;
        }
        let ext = path.extension().map(|e| e.to_string_lossy().to_lowercase()).unwrap_or_default();
        if extensions.is_empty() || extensions.iter().any(|e| *e == ext) {
            files.push(path);
        } else {
            skipped.push(path);
        }
    }
    files.sort();
    skipped.sort();
    Ok((files, skipped))
}
