use std::path::PathBuf;

/// What can go wrong before or while the page is served. Each names the file or address.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    #[error("{}: {source}", file.display())]
    Io {
        file: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Motion(#[from] ggflow_motion::MotionError),
    #[error("{}: {source}", file.display())]
    Audio {
        file: PathBuf,
        #[source]
        source: ggflow_audio::AudioError,
    },
    /// A timeline that is not ggflow's (`format: "ggflow-timeline"`, `gestures: [...]`).
    #[error("{}: {msg}", file.display())]
    Timeline { file: PathBuf, msg: String },
    /// A `--live` address that is not `ws://127.0.0.1:PORT` (or another host and port).
    #[error("--live {0}: expected ws://HOST:PORT")]
    LiveAddress(String),
    /// The pitch lane's nodes refused the audio.
    #[error("{}: pitch lane: {msg}", file.display())]
    Pitch { file: PathBuf, msg: String },
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        addr: String,
        #[source]
        source: std::io::Error,
    },
}
