//! Typed errors of the evaluation. Every variant that comes from an input names its file, so
//! `ggflow eval` can print the error as is.

use std::path::PathBuf;

use ggflow_audio::AudioError;
use ggflow_motion::MotionError;
use thiserror::Error;

/// What can go wrong while evaluating.
#[derive(Debug, Error)]
pub enum EvalError {
    /// The file could not be read at all (missing, permissions, ...).
    #[error("{}: cannot read: {source}", file.display())]
    Io {
        file: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The file is not BVH text (binary data, or text that does not start with `HIERARCHY`).
    #[error("{}: not a BVH file: {reason}", file.display())]
    NotBvh { file: PathBuf, reason: String },
    /// BVH text with a structural error; the source names the file and line.
    #[error("malformed BVH: {source}")]
    Bvh {
        file: PathBuf,
        #[source]
        source: MotionError,
    },
    /// None of the skeleton maps recognises the joint names.
    #[error(
        "{}: no recognisable skeleton (best map: {best}, score {score:.2}, needs {min:.2}); \
         built in: zeggs, genea2023, mixamo, mocapbank, cmu, trinity, beat; for another, \
         describe it in a skeleton map (RON) and pass that with --skeleton-map",
        file.display()
    )]
    UnknownSkeleton { file: PathBuf, best: String, score: f64, min: f64 },
    /// The skeleton was recognised but lacks a wrist.
    #[error("{}: skeleton map {map} finds no joint for {}; both wrists are needed", file.display(), missing.join(" and "))]
    MissingWrists { file: PathBuf, map: String, missing: Vec<String> },
    /// The length unit cannot be told from the skeleton's height.
    #[error("{}: cannot tell the length unit from the skeleton height {height} (file units); expected 0.3–3 m, 30–300 cm or 300–3000 mm", file.display())]
    Units { file: PathBuf, height: f64 },
    /// Frame time outside what any motion file uses.
    #[error("{}: implausible frame rate {fps} fps (Frame Time {frame_time} s); expected 1–1000 fps", file.display())]
    FrameRate { file: PathBuf, fps: f64, frame_time: f64 },
    /// Forward kinematics gave a non-finite wrist position (absurdly large channel values).
    #[error("{}: non-finite wrist position at frame {frame}", file.display())]
    NonFinite { file: PathBuf, frame: usize },
    /// Too little motion or audio to measure anything.
    #[error("{}: too short: {found}, at least {needed} needed", file.display())]
    TooShort { file: PathBuf, found: String, needed: String },
    /// The audio could not be decoded; the source names the file and the place.
    #[error("unreadable audio: {source}")]
    Audio {
        file: PathBuf,
        #[source]
        source: AudioError,
    },
    /// Pitch analysis or peak calibration refused the audio or the settings.
    #[error("{}: pitch analysis failed: {msg}", file.display())]
    Pitch { file: PathBuf, msg: String },
    /// Invalid [`crate::EvalOptions`].
    #[error("invalid evaluation options: {0}")]
    Options(String),
}

impl EvalError {
    /// The file the error is about (`None` for invalid options).
    pub fn file(&self) -> Option<&std::path::Path> {
        match self {
            EvalError::Io { file, .. }
            | EvalError::NotBvh { file, .. }
            | EvalError::Bvh { file, .. }
            | EvalError::UnknownSkeleton { file, .. }
            | EvalError::MissingWrists { file, .. }
            | EvalError::Units { file, .. }
            | EvalError::FrameRate { file, .. }
            | EvalError::NonFinite { file, .. }
            | EvalError::TooShort { file, .. }
            | EvalError::Audio { file, .. }
            | EvalError::Pitch { file, .. } => Some(file),
            EvalError::Options(_) => None,
        }
    }
}
