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

/// A timeline file being recorded: each event is written to the temporary file as it comes
/// (an hour holds a few thousand, so they are not kept), and [`TimelineRecording::commit`]
/// closes the document and commits it. The bytes are those of `serde_json::to_string_pretty`
/// on the whole document `{"format", "gestures", "version"}`. `live_sink` records its timeline
/// with it too, so a live run's timeline and an offline run's are byte-identical.
pub struct TimelineRecording {
    file: AtomicFile,
    events: usize,
    scratch: String,
}

/// The document before its first event, and after its last (the keys in serde_json's order).
const HEAD: &str = "{\n  \"format\": \"ggflow-timeline\",\n  \"gestures\": [";
const TAIL: &str = "\n  ],\n  \"version\": 1\n}";
const EMPTY: &str = "{\n  \"format\": \"ggflow-timeline\",\n  \"gestures\": [],\n  \"version\": 1\n}";

impl TimelineRecording {
    /// Opens the temporary file now, so that a bad path fails when the graph is built.
    pub fn create(path: impl AsRef<Path>) -> Result<Self, NodeError> {
        Ok(TimelineRecording { file: AtomicFile::create(path)?, events: 0, scratch: String::new() })
    }

    /// The final path.
    pub fn path(&self) -> &Path {
        self.file.path()
    }

    /// Adds one event, as made by [`gesture_event`].
    pub fn push(&mut self, event: &Value) -> Result<(), NodeError> {
        let pretty = serde_json::to_string_pretty(event).map_err(NodeError::other)?;
        self.scratch.clear();
        self.scratch.push_str(if self.events == 0 { HEAD } else { "," });
        // One array level down: JSON text has no raw newline inside a string, so every line
        // break is the formatter's.
        for line in pretty.split('\n') {
            self.scratch.push_str("\n    ");
            self.scratch.push_str(line);
        }
        let path = self.file.path().to_path_buf();
        self.file.writer().write_all(self.scratch.as_bytes()).map_err(|e| NodeError::io(&path, e))?;
        self.events += 1;
        Ok(())
    }

    pub fn len(&self) -> usize {
        self.events
    }

    pub fn is_empty(&self) -> bool {
        self.events == 0
    }

    /// Closes the document and commits it through `committer` (with the run's other outputs).
    pub fn commit(self, committer: &Committer) -> Result<(), NodeError> {
        let TimelineRecording { mut file, events, .. } = self;
        let path = file.path().to_path_buf();
        let end = if events == 0 { EMPTY } else { TAIL };
        file.writer().write_all(end.as_bytes()).map_err(|e| NodeError::io(&path, e))?;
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
                recording.push(&gesture_event(g))?;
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
    use ggflow_core::GestureSlot;
    use std::sync::Arc;

    #[test]
    fn the_timeline_goes_beside_the_output() {
        let p = TimelineSinkParams { path: String::new(), beside: "out/take.bvh".into() };
        assert_eq!(timeline_path(&p), Some(PathBuf::from("out/take.timeline.json")));
        let p = TimelineSinkParams { path: "t.json".into(), beside: "out/take.bvh".into() };
        assert_eq!(timeline_path(&p), Some(PathBuf::from("t.json")));
        assert!(timeline_path(&TimelineSinkParams::default()).is_none());
    }

    #[test]
    fn the_streamed_document_is_the_pretty_printed_one() {
        let dir = tempfile::tempdir().unwrap();
        let names: Arc<[String]> = vec!["velocity".to_string(), "size".to_string()].into();
        let g = ChosenGesture {
            slot: GestureSlot { anchor: 1_500_000, start: 1_000_000, end: 2_000_000 },
            stroke_id: 0,
            take: "take \"one\"\nwith a newline".into(),
            speaker: "s".into(),
            start: 1_100_000,
            end: 1_800_000,
            predicted: None,
            names,
            matched_left: vec![0.25, f32::NAN],
            matched_right: vec![1.0, 0.0],
        };
        for n in [0usize, 1, 3] {
            let path = dir.path().join(format!("t{n}.json"));
            let mut recording = TimelineRecording::create(&path).unwrap();
            let mut events = Vec::new();
            for k in 0..n {
                let mut g = g.clone();
                g.stroke_id = k as u64;
                let event = gesture_event(&g);
                recording.push(&event).unwrap();
                events.push(event);
            }
            recording.commit(&Committer::default()).unwrap();
            let whole = json!({ "format": "ggflow-timeline", "version": 1, "gestures": events });
            assert_eq!(
                std::fs::read_to_string(&path).unwrap(),
                serde_json::to_string_pretty(&whole).unwrap(),
                "{n} events"
            );
        }
    }
}
