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
    /// An output name that is not `.svg` or `.png` (or `.mp4` for a video).
    #[error("{}: expected a .svg or .png file name", file.display())]
    Format { file: PathBuf },
    /// Drawing a figure or a frame failed.
    #[error("{}: drawing: {msg}", file.display())]
    Draw { file: PathBuf, msg: String },
    /// Writing an output failed (nothing is left under its name).
    #[error("{}: {msg}", file.display())]
    Write { file: PathBuf, msg: String },
    /// ffmpeg, which `ggflow render` needs to encode its video, is not on the PATH or failed.
    #[error("{}: {msg}", file.display())]
    Ffmpeg { file: PathBuf, msg: String },
}
