//! `ggflow view`: serves the page of `ggflow-view` on 127.0.0.1 until Ctrl-C.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use ggflow_view::{Server, ViewConfig};

#[derive(Args)]
pub struct ViewArgs {
    /// The motion to show (BVH). Optional with --live.
    pub motion: Option<PathBuf>,
    /// The speech that goes with it (WAV): it drives the playback clock and the pitch lane.
    #[arg(long)]
    pub audio: Option<PathBuf>,
    /// The gesture timeline (`<stem>.timeline.json`); default: the one beside the BVH, if any.
    #[arg(long)]
    pub timeline: Option<PathBuf>,
    /// More motions on the same audio, side by side (a baseline, the real take). Repeatable.
    #[arg(long, value_name = "BVH")]
    pub compare: Vec<PathBuf>,
    /// Attach the page to a live run's WebSocket (`live.ron` with `--arg ws=PORT`).
    #[arg(long, value_name = "ws://127.0.0.1:PORT")]
    pub live: Option<String>,
    /// The port to listen on (127.0.0.1); 0 = any free port.
    #[arg(long, default_value_t = 8080)]
    pub port: u16,
}

pub fn view(args: ViewArgs) -> ExitCode {
    let ViewArgs { motion, audio, timeline, compare, live, port } = args;
    if motion.is_none() && live.is_none() {
        eprintln!("error: give a BVH to show, or --live ws://127.0.0.1:PORT");
        return ExitCode::from(2);
    }
    let timeline = timeline.or_else(|| {
        let beside = motion.as_ref()?.with_extension("timeline.json");
        beside.is_file().then_some(beside)
    });
    let config = ViewConfig { motions: motion.into_iter().chain(compare).collect(), audio, timeline, live, port };
    let server = match Server::bind(&config) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    match server.local_addr() {
        Ok(addr) => println!("http://{addr}/"),
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    }
    eprintln!("serving; Ctrl-C to stop");
    let stop = crate::run::install_interrupt();
    match server.run(&stop) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
