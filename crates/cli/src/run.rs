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

fn print_diagnostics(errors: &[ggflow_core::Diagnostic]) {
    for e in errors {
        eprintln!("error: {e}");
    }
}

/// Ctrl-C once: stop cleanly (sources end, sinks flush). Twice: exit at once.
pub fn install_interrupt() -> Arc<AtomicBool> {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    let _ = ctrlc::set_handler(move || {
        if flag.swap(true, Ordering::SeqCst) {
            eprintln!("\ninterrupted twice: exiting without flushing");
            std::process::exit(130);
        }
        eprintln!("\ninterrupt: finishing the run and flushing outputs (Ctrl-C again to abort)");
    });
    stop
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
            match run_live(&checked, &LiveOptions { realtime: args.realtime }, stop) {
                Ok(report) => {
                    if !args.quiet {
                        eprintln!("{}", report.summary());
                    }
                    if report.interrupted {
                        eprintln!("run interrupted; outputs were flushed");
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
    let (files, skipped) = if input.is_dir() {
        match list_inputs(&input, &extensions) {
            Ok(v) => v,
            Err(e) => {
                eprintln!("error: {}", CliError::io(&input)(e));
                return ExitCode::FAILURE;
            }
        }
    } else {
        (vec![input.clone()], Vec::new())
    };
    let output = given.get("output").map(PathBuf::from);
    let ext = output_extension(&graph, checked, &registry).unwrap_or_else(|| "out".to_string());
    let out_dir = match &output {
        Some(o) if input.is_dir() => {
            if let Err(e) = std::fs::create_dir_all(o) {
                eprintln!("error: cannot create output directory {}: {e}", o.display());
                return ExitCode::FAILURE;
            }
            Some(o.clone())
        }
        _ => None,
    };
    let items: Vec<WorkItem> = files
        .iter()
        .enumerate()
        .map(|(i, f)| {
            let out = match (&out_dir, &output) {
                (Some(dir), _) => {
                    let stem = f.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
                    dir.join(format!("{stem}.{ext}"))
                }
                (None, Some(o)) => o.clone(),
                (None, None) => PathBuf::new(),
            };
            WorkItem { index: i as u64, input: f.clone(), output: out, args: Vec::new() }
        })
        .collect();
    let cluster = ClusterConfig {
        workers: args.workers.max(1),
        processes: args.processes.map(|n| (n, args.process.unwrap_or(0), args.hostfile.clone())),
    };
    let process = file_processor(graph, registry, given, stop);
    let summary = match run_batch(items, &cluster, process) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {}", CliError::from(e));
            return ExitCode::FAILURE;
        }
    };
    let is_main = args.process.unwrap_or(0) == 0;
    if is_main {
        for path in &skipped {
            eprintln!("skipped: {} (not a {} file)", path.display(), extensions.join("/"));
        }
        for o in &summary.outcomes {
            if let Status::Failed(_) = &o.status {
                eprintln!("failed: {}", o.input.display());
            }
        }
        let rt = summary.media_seconds() / summary.wall_seconds.max(1e-9);
        eprintln!(
            "summary: {} done, {} failed, {} skipped; {:.1} s of audio in {:.2} s ({:.0}× real time, {} worker{}{})",
            summary.done(),
            summary.failed(),
            skipped.len(),
            summary.media_seconds(),
            summary.wall_seconds,
            rt,
            cluster.workers,
            if cluster.workers == 1 { "" } else { "s" },
            cluster.processes.as_ref().map(|(n, _, _)| format!(" × {n} processes")).unwrap_or_default()
        );
    }
    if summary.failed() > 0 {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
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
