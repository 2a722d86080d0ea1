//! `ggflow`: run, validate and inspect node graphs.

mod db;
mod error;
mod eval;
mod features;
mod nodes;
mod phases;
mod plot;
mod run;
mod train;
mod validate;
mod view;

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand, ValueEnum};

use crate::error::CliError;

#[derive(Parser)]
#[command(name = "ggflow", version, about = "Speech-driven gesture generation on a dataflow engine of pluggable nodes")]
struct Cli {
    /// Replace output files even where they are write-protected (each keeps its mode).
    #[arg(long, global = true)]
    force: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a graph on an input file, or on every file of a directory.
    Run(RunArgs),
    /// Check a graph without running it; prints its end-to-end latency.
    Validate(ValidateArgs),
    /// List the registered node kinds, or show one.
    Nodes(NodesArgs),
    /// Speech features as openSMILE-style CSV: egemaps, gemaps, mfcc, mel, f0.
    Features(features::FeaturesArgs),
    /// Gesture phases of a take (kinematic segmenter or a learned model), scored against labels.
    Segment(phases::SegmentArgs),
    /// Train the learned phase classifier from labelled motion.
    TrainPhases(phases::TrainPhasesArgs),
    /// Train the learned gesture-parameter predictor (thesis Fig. 6.1) from paired takes.
    Train(train::TrainArgs),
    /// Objective measures of generated motion: wrist velocity, mean pose, gesture rate, beat alignment.
    Eval(eval::EvalArgs),
    /// The gesture database: build, add, info.
    #[command(subcommand)]
    Db(db::DbCommand),
    /// See the motion: a page on 127.0.0.1 with the figure, its audio, timeline and pitch (or a live run).
    View(view::ViewArgs),
    /// Figures: pitch, peaks and slots of a WAV; velocity against a real take; a contact sheet of poses.
    Plot(plot::PlotArgs),
    /// A video (MP4, with its sound) of a BVH; needs ffmpeg on the PATH.
    Render(plot::RenderArgs),
}

/// Values for the graph's declared arguments.
#[derive(Args, Clone, Default)]
pub struct GraphArgs {
    /// Sets the graph argument `input` (a file, or a directory for a batch run).
    #[arg(short, long)]
    input: Option<String>,
    /// Sets the graph argument `output` (a file, or a directory for a batch run).
    #[arg(short, long)]
    output: Option<String>,
    /// Sets any other graph argument: `--arg key=value` (repeatable).
    #[arg(long = "arg", value_name = "KEY=VALUE")]
    args: Vec<String>,
}

impl GraphArgs {
    fn values(&self) -> Result<BTreeMap<String, String>, CliError> {
        let mut values = BTreeMap::new();
        for kv in &self.args {
            let Some((k, v)) = kv.split_once('=') else {
                return Err(CliError::Usage(format!("--arg `{kv}`: write KEY=VALUE")));
            };
            values.insert(k.trim().to_string(), v.to_string());
        }
        if let Some(i) = &self.input {
            values.insert("input".into(), i.clone());
        }
        if let Some(o) = &self.output {
            values.insert("output".into(), o.clone());
        }
        Ok(values)
    }
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum ExecutorKind {
    /// One thread per node, bounded channels; the default for one input file.
    Live,
    /// Timely dataflow workers over a set of files; the default for a directory.
    Batch,
}

#[derive(Args)]
struct RunArgs {
    /// The graph file (RON).
    graph: PathBuf,
    #[command(flatten)]
    values: GraphArgs,
    /// Which executor runs the graph (default: live for a file, batch for a directory).
    #[arg(long, value_enum)]
    executor: Option<ExecutorKind>,
    /// Batch: worker threads per process.
    #[arg(short, long, default_value_t = 1)]
    workers: usize,
    #[command(flatten)]
    cluster: run::ClusterArgs,
    /// Live: pace file sources to real time.
    #[arg(long)]
    realtime: bool,
    /// Do not print the latency report at the end of a live run.
    #[arg(short, long)]
    quiet: bool,
    /// Batch: write a JSON run report here (every file: status, outputs, time, media seconds, error).
    #[arg(long, value_name = "FILE")]
    report: Option<PathBuf>,
}

#[derive(Args)]
struct ValidateArgs {
    /// The graph file (RON).
    graph: PathBuf,
    #[command(flatten)]
    values: GraphArgs,
    /// Print `{"ok", "errors", "latency_ms"}` as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct NodesArgs {
    /// Show only this kind.
    kind: Option<String>,
    /// Print as JSON.
    #[arg(long)]
    json: bool,
}

fn main() -> ExitCode {
    // Rust ignores SIGPIPE, which turns a closed pipe (`ggflow db info x | head`) into a panic in
    // `println!`; the default action ends the process quietly instead.
    #[cfg(unix)]
    // SAFETY: called first thing in main, before any thread exists; SIG_DFL is a valid handler.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    // glibc gives each thread that allocates an arena of its own and keeps in every arena what
    // was freed there. With a thread per node, the end of an hour-long offline run (every stage
    // finishing at once) left 54 MB resident for 28 MB of heap; two arenas give 37-40 MB at the
    // same speed (docs/reliability.md, memory). MALLOC_ARENA_MAX in the environment wins.
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    if std::env::var_os("MALLOC_ARENA_MAX").is_none() {
        // SAFETY: before any thread exists; mallopt only sets an allocator tunable.
        unsafe {
            libc::mallopt(libc::M_ARENA_MAX, 2);
        }
    }
    let cli = Cli::parse();
    ggflow_core::replace_protected_files(cli.force);
    match cli.command {
        Command::Run(args) => run::run(args),
        Command::Validate(args) => validate::validate(args),
        Command::Nodes(args) => nodes::nodes(args),
        Command::Db(command) => db::db(command),
        Command::View(args) => view::view(args),
        Command::Plot(args) => plot::plot(args),
        Command::Render(args) => plot::render(args),
        Command::Eval(args) => eval::eval(args),
        Command::Train(args) => train::train_command(args),
        Command::Features(args) => features::features(args),
        Command::Segment(args) => phases::segment_command(args),
        Command::TrainPhases(args) => phases::train_phases(args),
    }
}
