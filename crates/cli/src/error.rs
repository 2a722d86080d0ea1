//! The one error type of the `ggflow` command. The libraries' typed errors pass through as they
//! are (they name their file and place); the command adds what only it knows: the path it was
//! reading or writing, the flag whose value cannot be used. `main` prints it as `error: {e}`.

use std::path::{Path, PathBuf};

use ggflow_core::registry::ParamProblem;
use ggflow_core::{Diagnostic, NodeError};
use ggflow_eval::EvalError;
use ggflow_executors::batch::BatchError;
use ggflow_executors::RunError;
use ggflow_motion::MotionError;
use ggflow_param_model::ModelError;
use ggflow_phases::PhasesError;

#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// A command-line value that cannot be used: the flag or argument, and what is wrong.
    #[error("{0}")]
    Usage(String),
    /// A command-line setting in RON that does not parse (`--segmenter`, `--config`).
    #[error("{flag} {text:?}: {source}")]
    Setting {
        flag: &'static str,
        text: String,
        #[source]
        source: Box<ron::error::SpannedError>,
    },
    /// Reading or writing a file or directory failed.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The scratch directory of a run could not be created.
    #[error("cannot create a temporary directory: {0}")]
    TempDir(#[source] std::io::Error),
    /// Something could not be written as JSON; `what` says what it was.
    #[error("{what}: {source}")]
    Json {
        what: &'static str,
        #[source]
        source: serde_json::Error,
    },
    /// A file that was read but cannot be used as it is (no label tier, no wrists, …).
    #[error("{}: {msg}", file.display())]
    Input { file: PathBuf, msg: String },
    /// The problems of a graph file, one per line.
    #[error("{}", lines(.0, "\n"))]
    Graph(Vec<Diagnostic>),
    /// The problems of a graph resolved for one file of a batch run, on one line (a file's
    /// outcome is one line of the run's report).
    #[error("{}", lines(.0, "; "))]
    FileGraph(Vec<Diagnostic>),
    /// A node kind whose default parameters do not validate.
    #[error("{kind}: defaults do not validate: {problems:?}")]
    Defaults { kind: String, problems: Vec<ParamProblem> },
    /// A file of a batch run that was not started because the run was interrupted.
    #[error("not started: the run was interrupted")]
    Interrupted,
    /// The corpus bookkeeping of a batch run (its manifest or journal) failed.
    #[error(transparent)]
    Corpus(#[from] ggflow_corpus::CorpusError),
    /// Every take of `ggflow db build` / `db add` failed before its graph ran.
    #[error("no take left to build: every take failed, and an existing database was left as it was")]
    NoTakeLeft,
    /// `ggflow train`: no take of the database has speech.
    #[error(
        "no speech for any take of {}: no WAV in the corpus is named after one, and none was beside its BVH (takes: {})",
        db.display(),
        takes.join(", ")
    )]
    NoSpeech { db: PathBuf, takes: Vec<String> },
    /// Some files of a several-file command failed (each was reported as it failed).
    #[error("{} of {total} files failed: {}", failed.len(), failed.join(", "))]
    FilesFailed { failed: Vec<String>, total: usize },
    /// A phases error about a file whose name the error itself does not carry.
    #[error("{}: {source}", file.display())]
    PhasesIn {
        file: PathBuf,
        #[source]
        source: PhasesError,
    },
    #[error(transparent)]
    Node(#[from] NodeError),
    #[error(transparent)]
    Run(#[from] RunError),
    #[error("batch executor: {0}")]
    Batch(#[from] BatchError),
    #[error(transparent)]
    Motion(#[from] MotionError),
    #[error(transparent)]
    Sync(#[from] ggflow_db_sync::SyncError),
    #[error(transparent)]
    Phases(#[from] PhasesError),
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error(transparent)]
    Eval(#[from] EvalError),
}

impl CliError {
    /// For `map_err`: an I/O error on `path`.
    pub fn io(path: impl AsRef<Path>) -> impl FnOnce(std::io::Error) -> CliError {
        let path = path.as_ref().to_path_buf();
        move |source| CliError::Io { path, source }
    }

    /// For `map_err`: a serde_json error while writing `what`.
    pub fn json(what: &'static str) -> impl FnOnce(serde_json::Error) -> CliError {
        move |source| CliError::Json { what, source }
    }

    /// For `map_err`: a phases error about `file`.
    pub fn phases_in(file: impl AsRef<Path>) -> impl FnOnce(PhasesError) -> CliError {
        let file = file.as_ref().to_path_buf();
        move |source| CliError::PhasesIn { file, source }
    }

    /// For `map_err`: the RON value `text` of `flag` does not parse.
    pub fn setting(flag: &'static str, text: &str) -> impl FnOnce(ron::error::SpannedError) -> CliError {
        let text = text.to_string();
        move |source| CliError::Setting { flag, text, source: Box::new(source) }
    }
}

fn lines(diagnostics: &[Diagnostic], separator: &str) -> String {
    diagnostics.iter().map(ToString::to_string).collect::<Vec<_>>().join(separator)
}

/// Success, or the error printed as `error: …` and exit code 1: how every subcommand ends.
pub fn exit_code<E: std::fmt::Display>(result: Result<(), E>) -> std::process::ExitCode {
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}
