//! `gesture_db_sink`: turns a take's motion into gesture strokes with their five parameters per
//! hand and writes them as a one-take gesture database (safetensors + JSON metadata).
//! `ggflow db build` runs it on every file of a corpus and merges the takes.

use std::io::Write;

use ggflow_core::{
    AtomicFile, BuildContext, Committer, ElementType, Emitter, Item, Micros, Node, NodeError, NodeKind, Payload,
    PortSpec, Ports, Rate,
};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::augment::Augmentation;
use crate::db::{strokes_from_take, BuildConfig, Database, StrokeSource, TakeInfo};
use crate::params::SpeedNorm;
use crate::segment::SegmenterParams;
use crate::skeleton::{detect, SkeletonMap};
use crate::Bvh;

#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct GestureDbSinkParams {
    /// The database file to write (usually `"$output"`).
    pub path: String,
    /// The take's name; empty = the input file's stem (argument `input`).
    pub take: String,
    /// Source file of the take, used for its default name (usually `"$input"`).
    pub source: String,
    /// The speaker the take belongs to.
    pub speaker: String,
    /// A skeleton map file (RON), detected along with the built-in maps (tried first); empty =
    /// the built-in maps only.
    pub skeleton_map: String,
    /// Wrist speed measure: `l1` (|Δx|+|Δy|+|Δz|, the thesis's Eq. 6.1) or `euclidean`.
    pub speed: String,
    /// Kinematic segmenter settings: a struct, or the RON text of one (fields not named keep
    /// their defaults), so that a graph argument can carry them; `""` = the defaults.
    #[serde(deserialize_with = "segmenter_or_ron")]
    pub segmenter: SegmenterParams,
    /// A label file (CSV `start,end,label`, seconds of the take as recorded) whose `stroke`
    /// rows give the strokes instead of the segmenter; empty = segment.
    pub labels: String,
    /// Augmentation: mirror the take left/right before segmenting (recorded in the metadata).
    pub mirror: bool,
    /// Augmentation: stretch the take in time by this factor (every frame time × the factor:
    /// above 1 slower, below 1 faster; 1 = unchanged). Labels stay in the recording's seconds.
    #[schemars(range(min = 0.25, max = 4.0))]
    pub time_warp: f64,
    /// Augmentation: scale the skeleton's motion spatially (1 = unchanged).
    #[schemars(range(min = 0.1, max = 10.0))]
    pub scale: f64,
}

impl Default for GestureDbSinkParams {
    fn default() -> Self {
        GestureDbSinkParams {
            path: String::new(),
            take: String::new(),
            source: String::new(),
            speaker: "speaker".into(),
            skeleton_map: String::new(),
            speed: "l1".into(),
            segmenter: SegmenterParams::default(),
            labels: String::new(),
            mirror: false,
            time_warp: 1.0,
            scale: 1.0,
        }
    }
}

fn segmenter_or_ron<'de, D: serde::Deserializer<'de>>(d: D) -> Result<SegmenterParams, D::Error> {
    use serde::de::Error;
    match serde_json::Value::deserialize(d)? {
        serde_json::Value::String(text) if text.trim().is_empty() => Ok(SegmenterParams::default()),
        serde_json::Value::String(text) => ron::from_str(&text).map_err(|e| D::Error::custom(format!("{text:?}: {e}"))),
        value => serde_json::from_value(value).map_err(D::Error::custom),
    }
}

pub struct GestureDbSinkNode {
    committer: Committer,
    params: GestureDbSinkParams,
    maps: Vec<SkeletonMap>,
    file: Option<AtomicFile>,
    hierarchy: Option<std::sync::Arc<str>>,
    fps: f64,
    motion: Vec<f64>,
    frames: usize,
}

fn read_stroke_labels(path: &str) -> Result<Vec<(f64, f64)>, NodeError> {
    let text = std::fs::read_to_string(path).map_err(|e| NodeError::io(path, e))?;
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() < 3 || line.trim().is_empty() {
            continue;
        }
        let (Ok(start), Ok(end)) = (fields[0].parse::<f64>(), fields[1].parse::<f64>()) else {
            if n == 0 {
                continue; // header
            }
            return Err(NodeError::input(format!("{path}:{}: expected `start,end,label` in seconds", n + 1)));
        };
        if fields[2].eq_ignore_ascii_case("stroke") {
            if end <= start {
                return Err(NodeError::input(format!("{path}:{}: the stroke ends before it starts", n + 1)));
            }
            out.push((start, end));
        }
    }
    Ok(out)
}

impl NodeKind for GestureDbSinkNode {
    type Params = GestureDbSinkParams;
    const KIND: &'static str = "gesture_db_sink";
    const DOC: &'static str =
        "Segments a take into strokes, computes the five gesture parameters per hand, writes a gesture database.";
    const OUTPUT_EXTENSION: Option<&'static str> = Some("safetensors");

    fn ports(_: &Self::Params) -> Ports {
        Ports {
            inputs: vec![PortSpec::new("motion", ElementType::Motion, Rate::AsInput, "the take's frames")],
            outputs: vec![],
        }
    }

    fn latency(_: &Self::Params) -> Micros {
        0
    }

    fn check(params: &Self::Params) -> Vec<(&'static str, String)> {
        let mut problems: Vec<(&'static str, String)> =
            params.segmenter.problems().into_iter().map(|(f, m)| ("segmenter", format!("`{f}`: {m}"))).collect();
        if !matches!(params.speed.as_str(), "l1" | "euclidean") {
            problems.push(("speed", format!("`{}`: use `l1` or `euclidean`", params.speed)));
        }
        problems
    }

    fn build(params: Self::Params, ctx: &BuildContext) -> Result<Self, NodeError> {
        let user = (!params.skeleton_map.is_empty()).then(|| std::path::Path::new(&params.skeleton_map));
        let maps = SkeletonMap::builtin_and(user).map_err(NodeError::other)?;
        let file = AtomicFile::create(&params.path)?;
        Ok(GestureDbSinkNode {
            committer: ctx.committer(),
            params,
            maps,
            file: Some(file),
            hierarchy: None,
            fps: 0.0,
            motion: Vec::new(),
            frames: 0,
        })
    }
}

impl Node for GestureDbSinkNode {
    fn on_item(&mut self, _: usize, item: Item, _: &mut Emitter) -> Result<(), NodeError> {
        let Payload::Motion(frame) = item.payload else { return Ok(()) };
        match &self.hierarchy {
            None => {
                self.hierarchy = Some(frame.skeleton.clone());
                self.fps = frame.fps;
            }
            Some(h) if **h != *frame.skeleton => return Err(NodeError::input("the skeleton changed mid-take")),
            Some(_) => {}
        }
        self.motion.extend_from_slice(&frame.channels);
        self.frames += 1;
        Ok(())
    }

    fn finish(&mut self, _: &mut Emitter) -> Result<(), NodeError> {
        let Some(hierarchy) = &self.hierarchy else { return Err(NodeError::input("the take has no frames")) };
        let source = if self.params.source.is_empty() { "<stream>" } else { &self.params.source };
        let frame_time = 1.0 / self.fps;
        let mut bvh = Bvh::parse(&format!("{hierarchy}MOTION\nFrames: 0\nFrame Time: {frame_time}\n"), source)
            .map_err(NodeError::other)?;
        bvh.num_frames = self.frames;
        bvh.motion = std::mem::take(&mut self.motion);
        let (map, _) = detect(&bvh, &self.maps).map_err(NodeError::other)?;
        let mut cfg = BuildConfig::new();
        cfg.augmentation =
            Augmentation { mirror: self.params.mirror, time_warp: self.params.time_warp, scale: self.params.scale };
        if self.params.speed == "euclidean" {
            cfg.params.speed = SpeedNorm::Euclidean;
        }
        cfg.source = if self.params.labels.is_empty() {
            StrokeSource::Segment(self.params.segmenter)
        } else {
            StrokeSource::Labels(read_stroke_labels(&self.params.labels)?)
        };
        let name = if self.params.take.is_empty() {
            std::path::Path::new(source).file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default()
        } else {
            self.params.take.clone()
        };
        let mut take = strokes_from_take(&bvh, &TakeInfo { name, speaker: self.params.speaker.clone() }, map, &cfg)
            .map_err(NodeError::other)?;
        take.take.audio = paired_wav(std::path::Path::new(source));
        let bytes = Database::from_takes([take]).to_bytes().map_err(NodeError::other)?;
        if let Some(mut file) = self.file.take() {
            let path = file.path().to_path_buf();
            file.writer().write_all(&bytes).map_err(|e| NodeError::io(&path, e))?;
            self.committer.commit(file)?;
        }
        Ok(())
    }
}

/// The WAV of the same stem beside a BVH (`take.wav` or `take.WAV`), as an absolute path.
fn paired_wav(bvh: &std::path::Path) -> Option<String> {
    ["wav", "WAV"]
        .iter()
        .map(|e| bvh.with_extension(e))
        .find(|p| p.is_file())
        .map(|p| std::fs::canonicalize(&p).unwrap_or(p).display().to_string())
}
