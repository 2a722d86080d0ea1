//! `ggflow view`: a page on 127.0.0.1 that shows BVH motion as a lit 3-D figure, in sync with its
//! audio, with the gesture timeline and the pitch lane beneath, several takes side by side, or a
//! live run's stream.
//!
//! The page (`assets/`) is plain HTML and JavaScript over three.js, which comes from npm pinned in
//! `web/package-lock.json` and is bundled into `assets/vendor.js` by `web/build.sh`. Everything is
//! embedded in the binary: building needs no Node.js and the page needs no network.
//!
//! The server checks every input before it listens (a BVH that does not parse, a WAV that does
//! not decode or a timeline that is not ggflow's is an error naming the file), then answers GET
//! requests from memory:
//!
//! | path | what |
//! |---|---|
//! | `/` , `/app.js`, `/style.css`, `/vendor.js` | the page |
//! | `/session` | JSON: the motions (name, path), whether audio, timeline and pitch exist, the live address |
//! | `/motion/N` | the N-th BVH as given |
//! | `/audio` | the WAV as given |
//! | `/timeline` | the timeline JSON as given |
//! | `/pitch` | the pitch lane ([`pitch::PitchLane::to_json`]) |

mod error;
mod http;
pub mod pitch;
pub mod plot;
pub mod render;

use std::net::{SocketAddr, TcpListener};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

pub use error::ViewError;
use serde_json::{json, Value};

/// What to show.
#[derive(Debug, Clone, Default)]
pub struct ViewConfig {
    /// The BVH files: the first is the main one, the others are shown beside it (`--compare`).
    pub motions: Vec<PathBuf>,
    pub audio: Option<PathBuf>,
    pub timeline: Option<PathBuf>,
    /// A live run's WebSocket (`ws://127.0.0.1:PORT`), which the page attaches to.
    pub live: Option<String>,
    /// 0 = any free port.
    pub port: u16,
}

/// The checked inputs, held in memory while the page is served.
pub struct Session {
    motions: Vec<(String, String)>,
    audio: Option<Vec<u8>>,
    timeline: Option<String>,
    pitch: Option<String>,
    live: Option<String>,
}

impl Session {
    /// Reads and checks every input of `config`; computes the pitch lane when there is audio.
    pub fn load(config: &ViewConfig) -> Result<Session, ViewError> {
        let mut motions = Vec::new();
        for path in &config.motions {
            let text = read_text(path)?;
            ggflow_motion::Bvh::parse(&text, &path.display().to_string())?;
            motions.push((display_name(path), text));
        }
        let audio = match &config.audio {
            Some(path) => Some(std::fs::read(path).map_err(|source| ViewError::Io { file: path.clone(), source })?),
            None => None,
        };
        let pitch = match &config.audio {
            Some(path) => Some(pitch::pitch_lane(path)?.to_json().to_string()),
            None => None,
        };
        let timeline = match &config.timeline {
            Some(path) => Some(check_timeline(path, read_text(path)?)?),
            None => None,
        };
        let live = match &config.live {
            Some(url) => Some(check_live(url)?),
            None => None,
        };
        Ok(Session { motions, audio, timeline, pitch, live })
    }

    fn describe(&self) -> Value {
        json!({
            "motions": self.motions.iter().enumerate().map(|(i, (name, _))| json!({"name": name, "url": format!("/motion/{i}")})).collect::<Vec<_>>(),
            "audio": self.audio.as_ref().map(|_| "/audio"),
            "timeline": self.timeline.as_ref().map(|_| "/timeline"),
            "pitch": self.pitch.as_ref().map(|_| "/pitch"),
            "live": self.live,
        })
    }

    /// The answer to a GET of `path`: content type and body, or `None` (404).
    fn answer(&self, path: &str) -> Option<(&'static str, Vec<u8>)> {
        let path = path.split('?').next().unwrap_or(path);
        let json = "application/json";
        Some(match path {
            "/" | "/index.html" => ("text/html; charset=utf-8", INDEX_HTML.as_bytes().to_vec()),
            "/app.js" => ("text/javascript; charset=utf-8", APP_JS.as_bytes().to_vec()),
            "/vendor.js" => ("text/javascript; charset=utf-8", VENDOR_JS.as_bytes().to_vec()),
            "/style.css" => ("text/css; charset=utf-8", STYLE_CSS.as_bytes().to_vec()),
            "/three.LICENSE" => ("text/plain; charset=utf-8", THREE_LICENSE.as_bytes().to_vec()),
            "/session" => (json, self.describe().to_string().into_bytes()),
            "/audio" => ("audio/wav", self.audio.clone()?),
            "/timeline" => (json, self.timeline.clone()?.into_bytes()),
            "/pitch" => (json, self.pitch.clone()?.into_bytes()),
            _ => {
                let index: usize = path.strip_prefix("/motion/")?.parse().ok()?;
                ("text/plain; charset=utf-8", self.motions.get(index)?.1.clone().into_bytes())
            }
        })
    }
}

const INDEX_HTML: &str = include_str!("../assets/index.html");
const APP_JS: &str = include_str!("../assets/app.js");
const STYLE_CSS: &str = include_str!("../assets/style.css");
const VENDOR_JS: &str = include_str!("../assets/vendor.js");
const THREE_LICENSE: &str = include_str!("../assets/three.LICENSE");

/// A bound server: where it listens, and [`Server::run`] to answer until `stop` is set.
pub struct Server {
    listener: TcpListener,
    session: Arc<Session>,
}

impl Server {
    /// Checks the inputs and binds 127.0.0.1 at `config.port`.
    pub fn bind(config: &ViewConfig) -> Result<Server, ViewError> {
        let session = Arc::new(Session::load(config)?);
        let addr = format!("127.0.0.1:{}", config.port);
        let listener = TcpListener::bind(&addr).map_err(|source| ViewError::Bind { addr: addr.clone(), source })?;
        Ok(Server { listener, session })
    }

    pub fn local_addr(&self) -> Result<SocketAddr, ViewError> {
        self.listener.local_addr().map_err(|source| ViewError::Bind { addr: "127.0.0.1".into(), source })
    }

    /// Answers requests until `stop` is set (checked every 50 ms).
    pub fn run(self, stop: &AtomicBool) -> Result<(), ViewError> {
        let session = self.session;
        http::serve(&self.listener, stop, move |path| session.answer(path))
            .map_err(|source| ViewError::Bind { addr: "127.0.0.1".into(), source })
    }
}

fn read_text(path: &Path) -> Result<String, ViewError> {
    std::fs::read_to_string(path).map_err(|source| ViewError::Io { file: path.to_path_buf(), source })
}

fn display_name(path: &Path) -> String {
    path.file_name().map_or_else(|| path.display().to_string(), |n| n.to_string_lossy().into_owned())
}

/// The timeline as given, once it is known to be ggflow's.
fn check_timeline(path: &Path, text: String) -> Result<String, ViewError> {
    let bad = |msg: String| ViewError::Timeline { file: path.to_path_buf(), msg };
    let value: Value = serde_json::from_str(&text).map_err(|e| bad(format!("not JSON: {e}")))?;
    if value.get("format").and_then(Value::as_str) != Some("ggflow-timeline") {
        return Err(bad("not a ggflow timeline (no \"format\": \"ggflow-timeline\")".into()));
    }
    let Some(gestures) = value.get("gestures").and_then(Value::as_array) else {
        return Err(bad("no \"gestures\" list".into()));
    };
    for (i, g) in gestures.iter().enumerate() {
        for key in ["start_s", "end_s"] {
            if !g.get(key).is_some_and(Value::is_number) {
                return Err(bad(format!("gestures[{i}] has no number \"{key}\"")));
            }
        }
    }
    Ok(text)
}

/// The placed strokes of a ggflow timeline: `(start_s, end_s)` of each gesture.
pub fn placed_strokes(timeline: &Path) -> Result<Vec<(f64, f64)>, ViewError> {
    let text = check_timeline(timeline, read_text(timeline)?)?;
    let value: Value = serde_json::from_str(&text)
        .map_err(|e| ViewError::Timeline { file: timeline.to_path_buf(), msg: e.to_string() })?;
    let gestures = value.get("gestures").and_then(Value::as_array).map_or(&[][..], Vec::as_slice);
    Ok(gestures.iter().filter_map(|g| Some((g.get("start_s")?.as_f64()?, g.get("end_s")?.as_f64()?))).collect())
}

fn check_live(url: &str) -> Result<String, ViewError> {
    let rest = url.strip_prefix("ws://").ok_or_else(|| ViewError::LiveAddress(url.into()))?;
    let (host, port) = rest.trim_end_matches('/').rsplit_once(':').ok_or_else(|| ViewError::LiveAddress(url.into()))?;
    if host.is_empty() || port.parse::<u16>().is_err() {
        return Err(ViewError::LiveAddress(url.into()));
    }
    Ok(url.to_string())
}
