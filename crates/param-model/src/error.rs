//! Typed errors. Every input-derived failure names the take, file or column it is about.

use thiserror::Error;

/// Errors of the parameter model crate.
#[derive(Debug, Error)]
pub enum ModelError {
    /// I/O failure on a named file.
    #[error("{file}: {source}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
    /// A take's WAV could not be decoded (the audio error names the file and the place).
    #[error("take {take}: {source}")]
    Audio {
        take: usize,
        #[source]
        source: ggflow_audio::AudioError,
    },
    /// The low-level descriptors of a take's WAV could not be computed.
    #[error("take {take} ({file}): features: {msg}")]
    Features { take: usize, file: String, msg: String },
    /// A take that cannot be used as given (unknown index, audio that does not match the
    /// motion, a stroke outside the audio).
    #[error("take {take} ({name}): {msg}")]
    Take { take: usize, name: String, msg: String },
    /// The input frames lack a column the model was trained on.
    #[error("feature column `{column}` is missing: the model was trained on {expected:?}, the input has {given:?}")]
    MissingColumn { column: String, expected: Vec<String>, given: Vec<String> },
    /// Well-formed but unusable input (shapes, non-finite values, bad configuration).
    #[error("{0}")]
    Invalid(String),
    /// A file that cannot be read as a parameter model.
    #[error("model {file}: {msg}")]
    ModelFile { file: String, msg: String },
    /// Tensor computation failure.
    #[error("tensor: {0}")]
    Candle(#[from] candle_core::Error),
}

impl From<ggflow_model_file::ModelFileError> for ModelError {
    fn from(e: ggflow_model_file::ModelFileError) -> Self {
        match e {
            ggflow_model_file::ModelFileError::Io { file, source } => ModelError::Io { file, source },
            other => ModelError::ModelFile { file: other.file().to_string(), msg: other.message() },
        }
    }
}

/// Result alias of the crate.
pub type Result<T> = std::result::Result<T, ModelError>;
