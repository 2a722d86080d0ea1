//! Typed errors of the motion crate. Every input-derived failure names its file (the
//! `source` name given to the parser, usually the path) and, for text formats, the line.

use thiserror::Error;

/// Errors produced while reading, writing or processing motion.
#[derive(Debug, Error)]
pub enum MotionError {
    /// I/O failure on a named file.
    #[error("{file}: {source}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
    /// Malformed BVH structure (hierarchy keywords, braces, missing sections).
    #[error("{file}:{line}: {msg}")]
    Syntax { file: String, line: usize, msg: String },
    /// A token that should be a finite number is not.
    #[error("{file}:{line}: not a number: {token}")]
    NotANumber {
        file: String,
        line: usize,
        /// The token as quoted in the message (an excerpt of a long one).
        token: String,
    },
    /// A frame line holds the wrong number of channel values.
    #[error("{file}:{line}: frame {frame} has {found} values, the hierarchy declares {expected} channels")]
    ChannelCount { file: String, line: usize, frame: usize, found: usize, expected: usize },
    /// The MOTION section ends before the declared number of frames.
    #[error("{file}:{line}: file ends after {found} frames, but `Frames: {declared}` was declared")]
    MissingFrames { file: String, line: usize, found: usize, declared: usize },
    /// More frame lines than declared.
    #[error("{file}:{line}: more frame lines than the declared `Frames: {declared}`")]
    ExtraFrames { file: String, line: usize, declared: usize },
    /// Skeleton map could not be parsed.
    #[error("skeleton map {file}: {msg}")]
    SkeletonMap { file: String, msg: String },
    /// No skeleton map matches a file well enough.
    #[error("{file}: no skeleton map recognises this skeleton (best: {best} with score {score:.2}); describe it in a skeleton map (RON, as in nodes/motion/skeletons/) and pass that with --skeleton-map (node parameter `skeleton_map`)")]
    UnknownSkeleton { file: String, best: String, score: f64 },
    /// The skeleton height gives no plausible unit.
    #[error("{file}: cannot detect units from skeleton height {height}; declare them")]
    UnknownUnits { file: String, height: f64 },
    /// A role required for an operation is missing.
    #[error("{file}: skeleton map {map} has no joint for role {role}")]
    MissingRole { file: String, map: String, role: String },
    /// Invalid argument (e.g. a label interval outside the take).
    #[error("{file}: {msg}")]
    Invalid { file: String, msg: String },
    /// A database file is not a ggflow gesture database, is corrupted, or has a bad version.
    #[error("{file}: {msg}")]
    Database { file: String, msg: String },
    /// Another process is updating the database file (`ggflow db sync`).
    #[error(
        "{file}: another process has it open to update it (a `ggflow db sync` running?); try again when that has \
         finished"
    )]
    Busy { file: String },
}

impl MotionError {
    pub(crate) fn io(file: &str, source: std::io::Error) -> Self {
        MotionError::Io { file: file.to_string(), source }
    }
}

pub type Result<T> = std::result::Result<T, MotionError>;
