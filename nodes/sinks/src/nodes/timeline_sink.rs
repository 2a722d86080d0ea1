//! `timeline_sink`: writes the gesture events as JSON, for game engines that trigger clips
//! themselves: per gesture its slot, placement, stroke, source take, and the predicted and
//! matched parameters (normalised 0–1). Written atomically beside the BVH as
//! `<output stem>.timeline.json` unless `path` names the file.

use std::io::Write;
use std::path::{Path, PathBuf};

use ggflow_core::{
    AtomicFile, BuildContext, ChosenGesture, Committer, ElementType, Emitter, Item, Micros, Node, NodeError, NodeKind,
    Payload, PortSpec, Ports, Rate,
};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use serde_json::{json, Map, Value};

#[derive(Debug, Clone, Default, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct TimelineSinkParams {
    /// The file to write; empty: beside `beside` as `<stem>.timeline.json`.
    pub path: String,
    /// The main output (usually `"$output"`) the timeline goes beside.
    pub beside: String,
}

/// Where the timeline goes.
pub fn timeline_path(params: &TimelineSinkParams) -> Option<PathBuf> {
    if !params.path.is_empty() {
        return Some(PathBuf::from(&params.path));
    }
    if params.beside.is_empty() {
        return None;
    }
    let beside = Path::new(&params.beside);
    let stem = beside.file_stem()?.to_string_lossy().into_owned();
    Some(beside.with_file_name(format!("{stem}.timeline.json")))
}

pub struct TimelineSinkNode {
    recording: Option<TimelineRecording>,
    last_time: Micros,
    committer: Committer,
}

/// A timeline file being recorded: the events in arrival order, written atomically by
/// [`TimelineRecording::commit`]. `live_sink` records its timeline with it too, so a live run's
/// timeline and an offline run's are byte-identical.
pub struct TimelineRecording {
    file: AtomicFile,
    events: Vec<Value>,
}

impl TimelineRecording {
    /// Opens the temporary file now, so that a bad path fails when the graph is built.
    pub fn create(path: impl AsRef<Path>) -> Result<Self, NodeError> {
        Ok(TimelineRecording { file: AtomicFile::create(path)?, events: Vec::new() })
    }

    /// The final path.
    pub fn path(&self) -> &Path {
        self.file.path()
    }

    /// Adds one event, as made by [`gesture_event`].
    pub fn push(&mut self, event: Value) {
        self.events.push(event);
    }

    pub fn len(&self) -> usize {
        self.events.len()
    }

    pub fn is_empty(&self) -> bool {
        self.events.is_empty()
    }

    /// Writes the document and commits it through `committer` (with the run's other outputs).
    pub fn commit(self, committer: &Committer) -> Result<(), NodeError> {
        let TimelineRecording { mut file, events } = self;
        let doc = json!({ "format": "ggflow-timeline", "version": 1, "gestures": events });
        let path = file.path().to_path_buf();
        let text = serde_json::to_string_pretty(&doc).map_err(NodeError::other)?;
        file.writer().write_all(text.as_bytes()).map_err(|e| NodeError::io(&path, e))?;
        committer.commit(file)
    }
}

impl NodeKind for TimelineSinkNode {
    type Params = TimelineSinkParams;
    const KIND: &'static str = "timeline_sink";
    const DOC: &'static str =
        "Writes gesture events (slot, placement, stroke, take, parameters) as a JSON timeline, atomically.";

    fn ports(_: &Self::Params) -> Ports {
        Ports {
            inputs: vec![PortSpec::new("gestures", ElementType::ChosenGestures, Rate::Irregular, "placed gestures")],
            outputs: vec![],
        }
    }

    fn latency(_: &Self::Params) -> Micros {
        0
    }

    fn build(params: Self::Params, ctx: &BuildContext) -> Result<Self, NodeError> {
        let path = timeline_path(&params).ok_or_else(|| {
            NodeError::input("timeline_sink: give `path`, or `beside` with the main output's file name")
        })?;
        Ok(TimelineSinkNode {
            recording: Some(TimelineRecording::create(path)?),
            last_time: 0,
            committer: ctx.committer(),
        })
    }
}

fn seconds(t: Micros) -> f64 {
    t as f64 / 1e6
}

fn named(names: &[String], values: &[f32]) -> Value {
    let mut m = Map::new();
    for (n, v) in names.iter().zip(values) {
        m.insert(n.clone(), if v.is_finite() { json!(v) } else { Value::Null });
    }
    Value::Object(m)
}

/// The JSON of one gesture event, as the timeline lists it; `live_sink` streams the same
/// object (plus `"type": "gesture"`), so the two never disagree.
pub fn gesture_event(g: &ChosenGesture) -> Value {
    json!({
        "slot": { "anchor_s": seconds(g.slot.anchor), "start_s": seconds(g.slot.start), "end_s": seconds(g.slot.end) },
        "start_s": seconds(g.start),
        "end_s": seconds(g.end),
        "duration_s": seconds(g.end.saturating_sub(g.start)),
        "stroke_id": g.stroke_id,
        "take": g.take,
        "speaker": g.speaker,
        "predicted": g.predicted.as_ref().map(|p| json!({ "left": named(&p.names, &p.left), "right": named(&p.names, &p.right) })),
        "matched": { "left": named(&g.names, &g.matched_left), "right": named(&g.names, &g.matched_right) },
    })
}

impl Node for TimelineSinkNode {
    fn on_item(&mut self, _: usize, item: Item, _: &mut Emitter) -> Result<(), NodeError> {
        if let Payload::ChosenGesture(g) = &item.payload {
            if let Some(recording) = self.recording.as_mut() {
                recording.push(gesture_event(g));
            }
            self.last_time = item.time;
        }
        Ok(())
    }

    fn finish(&mut self, _: &mut Emitter) -> Result<(), NodeError> {
        let Some(recording) = self.recording.take() else { return Ok(()) };
        recording.commit(&self.committer)
    }

    fn media_seconds(&self) -> Option<f64> {
        Some(seconds(self.last_time))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_timeline_goes_beside_the_output() {
        let p = TimelineSinkParams { path: String::new(), beside: "out/take.bvh".into() };
        assert_eq!(timeline_path(&p), Some(PathBuf::from("out/take.timeline.json")));
        let p = TimelineSinkParams { path: "t.json".into(), beside: "out/take.bvh".into() };
        assert_eq!(timeline_path(&p), Some(PathBuf::from("t.json")));
        assert!(timeline_path(&TimelineSinkParams::default()).is_none());
    }
}
