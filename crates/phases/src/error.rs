//! Typed errors. Every input-derived failure names its file (the `source` name given to the
//! parser, usually the path) and, for text formats, the line.

use thiserror::Error;

/// Errors of the phases crate.
#[derive(Debug, Error)]
pub enum PhasesError {
    /// I/O failure on a named file.
    #[error("{file}: {source}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
    /// Malformed input at a line of a text file (CSV, EAF).
    #[error("{file}:{line}: {msg}")]
    Parse { file: String, line: usize, msg: String },
    /// A phase label that no known phase name matches.
    #[error("{file}:{line}: unknown gesture phase label {label:?}")]
    UnknownPhase { file: String, line: usize, label: String },
    /// An interval (1-based `index` in its file) whose label no known phase name matches.
    #[error("{file}: interval {index}: unknown gesture phase label {label:?}")]
    UnknownIntervalPhase { file: String, index: usize, label: String },
    /// Input that is well-formed but unusable (empty, mismatched lengths, wrong joints...).
    #[error("{0}")]
    Invalid(String),
    /// A model file that cannot be read as a phase model.
    #[error("model {file}: {msg}")]
    ModelFile { file: String, msg: String },
    /// Tensor computation failure.
    #[error("tensor: {0}")]
    Candle(#[from] candle_core::Error),
    /// Motion (BVH) failure.
    #[error(transparent)]
    Motion(#[from] ggflow_motion::MotionError),
}

/// Result alias of the crate.
pub type Result<T> = std::result::Result<T, PhasesError>;

pub(crate) fn io_err(file: &std::path::Path, source: std::io::Error) -> PhasesError {
    PhasesError::Io { file: file.display().to_string(), source }
}

pub(crate) fn parse_err(file: &str, line: usize, msg: impl Into<String>) -> PhasesError {
    PhasesError::Parse { file: file.to_string(), line, msg: msg.into() }
}
