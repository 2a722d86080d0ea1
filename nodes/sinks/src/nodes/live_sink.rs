//! `live_sink`: the sink of a live speech-to-gesture graph. It streams the skeleton, one pose
//! per motion frame and each gesture as soon as it is placed, as JSON messages (see
//! `docs/live.md`) to standard output, a `.jsonl` file and/or WebSocket clients; it can
//! record the same BVH and timeline files as `graphs/offline.ron` (with the same writers,
//! [`BvhRecording`] and [`TimelineRecording`]), and play the input audio along with the poses.
//!
//! A slow or absent consumer never blocks the pipeline: `on_item` formats a message and hands it
//! to each consumer's queue (module `live`), whose own thread does the I/O. A full queue drops
//! its oldest pose (gestures, the skeleton and the end are kept); every drop is counted, reported
//! on standard error at exit, and totalled in the `end` message.

use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

use ggflow_core::{
    AudioBlock, BuildContext, ChosenGesture, ElementType, Emitter, Item, Micros, MotionFrame, Node, NodeError,
    NodeKind, Payload, PortSpec, Ports, Rate,
};
use ggflow_motion::nodes::bvh_sink::{check_layout, BvhRecording};
use schemars::JsonSchema;
use serde::{Deserialize, Deserializer, Serialize};

use crate::nodes::live::messages::{self, Layout};
use crate::nodes::live::outbox::Msg;
use crate::nodes::live::writer::{AudioTarget, Ended, LineTarget, Writer};
use crate::nodes::live::ws::WsServer;
use crate::nodes::timeline_sink::{gesture_event, timeline_path, TimelineRecording, TimelineSinkParams};

/// At exit, how long live consumers (standard output, WebSocket clients, `audio_out`) get to
/// take their last messages before they are left behind.
const DRAIN_TIMEOUT: Duration = Duration::from_secs(2);
/// A gap in the audio stream longer than this is not filled with silence (a bogus sample index
/// must not allocate gigabytes).
const MAX_AUDIO_GAP_S: u64 = 10;

#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct LiveSinkParams {
    /// Where the message stream goes: `-` = JSON lines on standard output; a `.jsonl` or
    /// `.ndjson` path = JSON lines to that file (written atomically, complete: it drops
    /// nothing); a `.bvh` path = no message stream but a BVH recording there plus its timeline
    /// beside it (`<stem>.timeline.json`), the files `graphs/offline.ron` writes; empty = none.
    pub path: String,
    /// A BVH recording in parallel with the stream (`--arg record=out.bvh`), with its timeline
    /// beside it as `<stem>.timeline.json`; empty = none.
    pub record: String,
    /// A WebSocket server on 127.0.0.1 at this port (e.g. `9001`, text or number): every
    /// message as a text frame, to any number of clients; a client that connects late gets
    /// the skeleton first. Empty = off.
    #[serde(deserialize_with = "text_or_number")]
    #[schemars(with = "String")]
    pub ws: String,
    /// The input audio as raw s16le mono at its sample rate, written to this file or pipe up
    /// to the time of the latest pose (so that speech plays with the motion); `-` = standard
    /// output; empty = off.
    pub audio_out: String,
    /// Per live consumer (standard output, each WebSocket client, `audio_out`): how many pose
    /// messages (audio chunks) may wait; when full, the oldest is dropped and counted.
    #[schemars(range(min = 1, max = 1000000))]
    pub pose_queue: usize,
}

impl Default for LiveSinkParams {
    fn default() -> Self {
        LiveSinkParams {
            path: "-".into(),
            record: String::new(),
            ws: String::new(),
            audio_out: String::new(),
            pose_queue: 64,
        }
    }
}

/// `ws` as text or as a number: `--arg ws=9001` gives a number, `ws: "9001"` text.
fn text_or_number<'de, D: Deserializer<'de>>(d: D) -> Result<String, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum TextOrNumber {
        Text(String),
        Unsigned(u64),
        Signed(i64),
        Float(f64),
    }
    Ok(match TextOrNumber::deserialize(d)? {
        TextOrNumber::Text(s) => s,
        TextOrNumber::Unsigned(n) => n.to_string(),
        TextOrNumber::Signed(n) => n.to_string(),
        TextOrNumber::Float(x) => x.to_string(),
    })
}

/// Where the message stream goes.
#[derive(Debug, Clone, PartialEq)]
enum Stream {
    None,
    Stdout,
    Lines(PathBuf),
}

/// The parameters, checked and read.
#[derive(Debug, Clone, PartialEq)]
struct Plan {
    stream: Stream,
    recording: Option<PathBuf>,
    ws: Option<u16>,
    /// `Some(None)`: standard output.
    audio: Option<Option<PathBuf>>,
}

fn extension_is(path: &str, extensions: &[&str]) -> bool {
    Path::new(path)
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| extensions.iter().any(|x| e.eq_ignore_ascii_case(x)))
}

/// Reads the parameters; an error names the parameter and its value.
fn plan(p: &LiveSinkParams) -> Result<Plan, (&'static str, String)> {
    let (stream, mut recording) = match p.path.as_str() {
        "" => (Stream::None, None),
        "-" => (Stream::Stdout, None),
        path if extension_is(path, &["jsonl", "ndjson"]) => (Stream::Lines(PathBuf::from(path)), None),
        path if extension_is(path, &["bvh"]) => (Stream::None, Some(PathBuf::from(path))),
        path => {
            return Err((
                "path",
                format!(
                    "{path:?}: give `-` (JSON lines on standard output), a .jsonl or .ndjson file, a .bvh file \
                     (a BVH recording and its timeline), or leave it empty"
                ),
            ))
        }
    };
    if !p.record.is_empty() {
        if recording.is_some() {
            return Err((
                "record",
                format!("{:?}: `path` {:?} is a BVH recording already; leave `record` empty", p.record, p.path),
            ));
        }
        if !extension_is(&p.record, &["bvh"]) {
            return Err(("record", format!("{:?}: a BVH recording's file name must end in .bvh", p.record)));
        }
        recording = Some(PathBuf::from(&p.record));
    }
    let ws = match p.ws.trim() {
        "" => None,
        text => match text.parse::<u16>() {
            Ok(port) if port > 0 => Some(port),
            _ => {
                return Err(("ws", format!("{text:?} is not a port number (1 to 65535); leave it empty for no server")))
            }
        },
    };
    let audio = match p.audio_out.as_str() {
        "" => None,
        "-" if stream == Stream::Stdout => {
            return Err((
                "audio_out",
                "\"-\": `path` sends the message stream to standard output already; give the audio a file or pipe"
                    .into(),
            ))
        }
        "-" => Some(None),
        path => Some(Some(PathBuf::from(path))),
    };
    if p.pose_queue == 0 {
        return Err(("pose_queue", "0: a consumer needs room for at least one pose".into()));
    }
    Ok(Plan { stream, recording, ws, audio })
}

/// The BVH recording and its timeline.
struct Recording {
    bvh: BvhRecording,
    timeline: TimelineRecording,
}

/// The input audio on its way to `audio_out`: samples wait here until a pose reaches their time.
struct AudioOut {
    writer: Writer,
    rate: Option<u32>,
    /// Mono s16 samples not yet released, the first of which is sample `first`.
    pending: Vec<i16>,
    first: u64,
}

impl AudioOut {
    fn push(&mut self, block: &AudioBlock) {
        let rate = *self.rate.get_or_insert(block.sample_rate);
        if block.sample_rate != rate || block.channels == 0 {
            return; // One stream, one rate: a second rate cannot go into the same raw stream.
        }
        let channels = usize::from(block.channels);
        let mut start = block.first_sample;
        let expected = self.first + self.pending.len() as u64;
        if start > expected {
            // A gap: silence keeps the audio in step with the poses.
            let gap = (start - expected).min(u64::from(rate) * MAX_AUDIO_GAP_S);
            self.pending.resize(self.pending.len() + gap as usize, 0);
            start = self.first + self.pending.len() as u64;
        }
        // Samples already queued (an overlap) are skipped.
        let skip = (expected.saturating_sub(start) as usize).saturating_mul(channels);
        for frame in block.samples.get(skip..).unwrap_or(&[]).chunks_exact(channels) {
            let mono = frame.iter().sum::<f32>() / channels as f32;
            // The inverse of the decoders' `i16 / 32768`.
            self.pending.push((mono * 32768.0).round().clamp(-32768.0, 32767.0) as i16);
        }
    }

    /// Sends the samples before `time` (all with `None`).
    fn release(&mut self, time: Option<Micros>) {
        let Some(rate) = self.rate else { return };
        let upto = match time {
            Some(t) => (u128::from(t) * u128::from(rate) / 1_000_000) as u64,
            None => u64::MAX,
        };
        let n = (upto.saturating_sub(self.first) as usize).min(self.pending.len());
        if n == 0 {
            return;
        }
        let mut bytes = Vec::with_capacity(n * 2);
        for s in self.pending.drain(..n) {
            bytes.extend_from_slice(&s.to_le_bytes());
        }
        self.first += n as u64;
        self.writer.outbox.push(Msg::Audio(bytes));
    }
}

pub struct LiveSinkNode {
    /// Commits the recording and the `.jsonl` stream with the run's other outputs.
    committer: ggflow_core::Committer,
    /// The stream's skeleton and frame rate (the first frame's), and its parsed layout.
    layout_key: Option<(Arc<str>, f64)>,
    layout: Option<Layout>,
    stream: Option<Writer>,
    /// The stream goes to a file: nothing is dropped, nothing reported.
    stream_is_file: bool,
    ws: Option<WsServer>,
    audio: Option<AudioOut>,
    recording: Option<Recording>,
    /// Gestures that came before the first frame: they wait for the skeleton message, which
    /// every stream starts with.
    held: Vec<Msg>,
    /// The pose message being formatted (reused: no allocation per frame but the shared copy).
    line: String,
    number: ryu::Buffer,
    frames: u64,
    gestures: u64,
    last_time: Micros,
    /// The run's stop flag: the `end` message says whether Ctrl-C cut the stream short.
    stop: Option<Arc<std::sync::atomic::AtomicBool>>,
}

impl NodeKind for LiveSinkNode {
    type Params = LiveSinkParams;
    const KIND: &'static str = "live_sink";
    const DOC: &'static str = "Streams skeleton, poses and gestures as JSON (stdout, .jsonl, WebSocket) without ever blocking; records BVH + timeline; plays the audio along.";
    /// A batch run names its outputs `<input stem>.bvh`: the BVH recording and its timeline.
    const OUTPUT_EXTENSION: Option<&'static str> = Some("bvh");

    fn ports(_: &Self::Params) -> Ports {
        Ports {
            inputs: vec![
                PortSpec::new("motion", ElementType::Motion, Rate::AsInput, "frames to stream and record"),
                PortSpec::new(
                    "gestures",
                    ElementType::ChosenGestures,
                    Rate::Irregular,
                    "placed gestures, streamed as they come",
                )
                .optional(),
                PortSpec::new("audio", ElementType::Audio, Rate::AsInput, "the input speech, for `audio_out`")
                    .optional(),
            ],
            outputs: vec![],
        }
    }

    fn latency(_: &Self::Params) -> Micros {
        0
    }

    fn check(params: &Self::Params) -> Vec<(&'static str, String)> {
        plan(params).err().into_iter().collect()
    }

    fn build(params: Self::Params, ctx: &BuildContext) -> Result<Self, NodeError> {
        let plan =
            plan(&params).map_err(|(param, message)| NodeError::input(format!("live_sink: `{param}`: {message}")))?;
        let capacity = params.pose_queue;
        let recording = match &plan.recording {
            None => None,
            Some(bvh) => {
                let beside = TimelineSinkParams { path: String::new(), beside: bvh.to_string_lossy().into_owned() };
                let timeline = timeline_path(&beside).ok_or_else(|| {
                    NodeError::input(format!("live_sink: {}: no file name to put the timeline beside", bvh.display()))
                })?;
                Some(Recording { bvh: BvhRecording::create(bvh)?, timeline: TimelineRecording::create(timeline)? })
            }
        };
        let stream = match &plan.stream {
            Stream::None => None,
            Stream::Stdout => Some(Writer::lines("standard output".into(), capacity, LineTarget::Stdout)?),
            // A file is a record: its queue is unbounded (a disk keeps up with 30 poses a second).
            Stream::Lines(path) => Some(Writer::lines(
                path.display().to_string(),
                usize::MAX,
                LineTarget::File(ggflow_core::AtomicFile::create(path)?),
            )?),
        };
        let ws = match plan.ws {
            None => None,
            Some(port) => {
                let name = format!("`ws` 127.0.0.1:{port}");
                let listener = TcpListener::bind(("127.0.0.1", port)).map_err(|e| NodeError::io(&name, e))?;
                Some(WsServer::start(listener, capacity).map_err(|e| NodeError::io(&name, e))?)
            }
        };
        let audio = match plan.audio {
            None => None,
            Some(target) => {
                let (name, target) = match target {
                    None => ("audio_out standard output".to_string(), AudioTarget::Stdout),
                    Some(path) => {
                        let name = format!("audio_out {}", path.display());
                        // A pipe or device is opened by the writer thread (a FIFO's open waits
                        // for a reader); a file now, so that a bad path fails at build.
                        let special = std::fs::metadata(&path).is_ok_and(|m| !m.is_file());
                        let target = if special {
                            AudioTarget::Open(path)
                        } else {
                            AudioTarget::File(std::fs::File::create(&path).map_err(|e| NodeError::io(&path, e))?)
                        };
                        (name, target)
                    }
                };
                Some(AudioOut {
                    writer: Writer::audio(name, capacity, target)?,
                    rate: None,
                    pending: Vec::new(),
                    first: 0,
                })
            }
        };
        Ok(LiveSinkNode {
            committer: ctx.committer(),
            layout_key: None,
            layout: None,
            stream_is_file: matches!(plan.stream, Stream::Lines(_)),
            stream,
            ws,
            audio,
            recording,
            held: Vec::new(),
            line: String::new(),
            number: ryu::Buffer::new(),
            frames: 0,
            gestures: 0,
            last_time: 0,
            stop: ctx.stop.clone(),
        })
    }
}

impl LiveSinkNode {
    fn streaming(&self) -> bool {
        self.stream.is_some() || self.ws.is_some()
    }

    fn send(&self, msg: Msg) {
        if let Some(ws) = &self.ws {
            ws.broadcast(&msg);
        }
        if let Some(stream) = &self.stream {
            stream.outbox.push(msg);
        }
    }

    fn on_motion(&mut self, time: Micros, frame: &MotionFrame) -> Result<(), NodeError> {
        if let Some(r) = self.recording.as_mut() {
            r.bvh.push(frame)?;
        }
        if self.streaming() {
            let first = self.layout_key.is_none();
            check_layout(&mut self.layout_key, frame)?;
            if first {
                let layout = Layout::new(&frame.skeleton, frame.fps)?;
                let text: tungstenite::Utf8Bytes = layout.message.clone().into();
                if let Some(ws) = &self.ws {
                    ws.set_skeleton(text.clone());
                }
                if let Some(stream) = &self.stream {
                    stream.outbox.push(Msg::Control(text));
                }
                self.layout = Some(layout);
                for msg in std::mem::take(&mut self.held) {
                    self.send(msg);
                }
            }
            if let Some(layout) = &self.layout {
                if frame.channels.len() != layout.num_channels {
                    return Err(NodeError::input(format!(
                        "live_sink: frame {} has {} channel values; its skeleton declares {}",
                        frame.index,
                        frame.channels.len(),
                        layout.num_channels
                    )));
                }
                layout.pose(&mut self.line, &mut self.number, time, frame.index, &frame.channels);
                let msg = Msg::Pose(self.line.as_str().into());
                self.send(msg);
            }
        }
        if let Some(audio) = self.audio.as_mut() {
            audio.release(Some(time));
        }
        self.frames += 1;
        Ok(())
    }

    fn on_gesture(&mut self, g: &ChosenGesture) -> Result<(), NodeError> {
        let event = gesture_event(g);
        if self.streaming() {
            let msg = Msg::Control(messages::gesture(&event)?.into());
            if self.layout.is_some() {
                self.send(msg);
            } else {
                self.held.push(msg);
            }
        }
        if let Some(r) = self.recording.as_mut() {
            r.timeline.push(&event)?;
        }
        self.gestures += 1;
        Ok(())
    }
}

impl Node for LiveSinkNode {
    fn on_item(&mut self, _port: usize, item: Item, _: &mut Emitter) -> Result<(), NodeError> {
        match &item.payload {
            Payload::Motion(frame) => self.on_motion(item.time, frame)?,
            Payload::ChosenGesture(g) => self.on_gesture(g)?,
            Payload::Audio(block) => {
                if let Some(audio) = self.audio.as_mut() {
                    audio.push(block);
                }
            }
            _ => return Ok(()),
        }
        self.last_time = self.last_time.max(item.time);
        Ok(())
    }

    /// Sends `end`, commits the recordings and the `.jsonl` file, and waits (bounded) for the
    /// live consumers; reports drops on standard error.
    fn finish(&mut self, _: &mut Emitter) -> Result<(), NodeError> {
        let deadline = Instant::now() + DRAIN_TIMEOUT;
        let mut first_error: Option<NodeError> = None;
        let mut reports: Vec<String> = Vec::new();
        // The rest of the audio, and no more.
        if let Some(audio) = self.audio.as_mut() {
            audio.release(None);
            audio.writer.outbox.close();
        }
        // Every consumer's end carries the total and its own count, final now: after this
        // nothing more is pushed, so nothing more is dropped.
        let stream_dropped =
            if self.stream_is_file { 0 } else { self.stream.as_ref().map_or(0, |s| s.outbox.dropped().0) };
        let total = stream_dropped + self.ws.as_ref().map_or(0, WsServer::dropped);
        let (frames, gestures) = (self.frames, self.gestures);
        let interrupted = self.stop.as_ref().map(|s| s.load(std::sync::atomic::Ordering::Relaxed));
        // No motion came, so no skeleton: the held gestures go out before the end all the same.
        for msg in std::mem::take(&mut self.held) {
            self.send(msg);
        }
        if let Some(stream) = &self.stream {
            stream
                .outbox
                .push(Msg::Control(messages::end(frames, gestures, total, stream_dropped, interrupted).into()));
            stream.outbox.close();
        }
        if let Some(ws) = self.ws.as_mut() {
            ws.end(|own| messages::end(frames, gestures, total, own, interrupted));
        }
        // The recordings, while the consumers drain.
        if let Some(r) = self.recording.take() {
            let bvh = r.bvh.path().display().to_string();
            // The timeline first: a run without motion still has its (empty) timeline, as the
            // offline graph's timeline_sink writes it.
            if let Err(e) = r.timeline.commit(&self.committer) {
                first_error.get_or_insert(e);
            }
            if let Err(e) = r.bvh.commit(&format!("live_sink recording {bvh}"), &self.committer) {
                first_error.get_or_insert(e);
            }
        }
        if let Some(mut stream) = self.stream.take() {
            let wait = if self.stream_is_file { None } else { Some(deadline) };
            match stream.finish(wait) {
                None => {
                    reports.push(format!("{} did not take its last messages within {DRAIN_TIMEOUT:?}", stream.name))
                }
                Some(ended) => {
                    if let Some(error) = ended.error {
                        if self.stream_is_file {
                            first_error.get_or_insert(NodeError::io(&stream.name, std::io::Error::other(error)));
                        } else {
                            reports.push(format!("{}: {error}", stream.name));
                        }
                    }
                    if let Some(file) = ended.file {
                        if let Err(e) = self.committer.commit(file) {
                            first_error.get_or_insert(e);
                        }
                    }
                }
            }
            if stream_dropped > 0 {
                reports.push(format!("{} dropped {stream_dropped} pose messages", stream.name));
            }
        }
        if let Some(mut ws) = self.ws.take() {
            for (name, dropped) in ws.wait(deadline).clients.into_iter().filter(|c| c.1 > 0) {
                reports.push(format!("{name} dropped {dropped} pose messages"));
            }
        }
        if let Some(mut audio) = self.audio.take() {
            let (chunks, bytes) = audio.writer.outbox.dropped();
            match audio.writer.finish(Some(deadline)) {
                None => reports
                    .push(format!("{} did not take its last samples within {DRAIN_TIMEOUT:?}", audio.writer.name)),
                Some(Ended { error: Some(error), .. }) => reports.push(format!("{}: {error}", audio.writer.name)),
                Some(_) => {}
            }
            if chunks > 0 {
                reports.push(format!("{} dropped {} audio samples ({chunks} chunks)", audio.writer.name, bytes / 2));
            }
        }
        for r in reports {
            eprintln!("live_sink: {r}");
        }
        first_error.map_or(Ok(()), Err)
    }

    fn media_seconds(&self) -> Option<f64> {
        Some(self.last_time as f64 / 1e6)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(path: &str) -> LiveSinkParams {
        LiveSinkParams { path: path.into(), ..Default::default() }
    }

    #[test]
    fn the_path_decides_the_stream() {
        assert_eq!(plan(&params("-")).unwrap().stream, Stream::Stdout);
        assert_eq!(plan(&params("")).unwrap().stream, Stream::None);
        assert_eq!(plan(&params("a/b.JSONL")).unwrap().stream, Stream::Lines("a/b.JSONL".into()));
        let bvh = plan(&params("out.bvh")).unwrap();
        assert_eq!((bvh.stream, bvh.recording), (Stream::None, Some(PathBuf::from("out.bvh"))));
        let (param, message) = plan(&params("out.csv")).unwrap_err();
        assert_eq!(param, "path");
        assert!(message.starts_with("\"out.csv\""), "{message}");
    }

    #[test]
    fn bad_values_name_their_parameter() {
        let p = LiveSinkParams { record: "x.json".into(), ..Default::default() };
        assert_eq!(plan(&p).unwrap_err().0, "record");
        let p = LiveSinkParams { path: "a.bvh".into(), record: "b.bvh".into(), ..Default::default() };
        assert_eq!(plan(&p).unwrap_err().0, "record");
        for ws in ["abc", "0", "70000", "-1"] {
            let p = LiveSinkParams { ws: ws.into(), ..Default::default() };
            assert_eq!(plan(&p).unwrap_err().0, "ws", "{ws}");
        }
        let p = LiveSinkParams { audio_out: "-".into(), ..Default::default() };
        assert_eq!(plan(&p).unwrap_err().0, "audio_out");
    }

    #[test]
    fn ws_takes_a_number_or_text() {
        let p: LiveSinkParams = serde_json::from_value(serde_json::json!({ "ws": 9001 })).unwrap();
        assert_eq!(plan(&p).unwrap().ws, Some(9001));
        let p: LiveSinkParams = serde_json::from_value(serde_json::json!({ "ws": "9002" })).unwrap();
        assert_eq!(plan(&p).unwrap().ws, Some(9002));
        let p: LiveSinkParams = serde_json::from_value(serde_json::json!({})).unwrap();
        assert_eq!(plan(&p).unwrap().ws, None);
    }

    #[test]
    fn audio_is_released_up_to_the_pose_time() {
        let mut audio = AudioOut {
            writer: Writer::audio("test".into(), 8, AudioTarget::Open("/nonexistent-dir/x".into())).unwrap(),
            rate: None,
            pending: Vec::new(),
            first: 0,
        };
        let block = |first_sample, n: usize| AudioBlock {
            sample_rate: 1000,
            channels: 2,
            first_sample,
            samples: vec![0.5; 2 * n],
        };
        audio.push(&block(0, 100));
        audio.push(&block(150, 50)); // a gap of 50 samples: silence
        assert_eq!(audio.pending.len(), 200);
        assert_eq!(audio.pending[0], 16384);
        assert_eq!(audio.pending[120], 0);
        audio.release(Some(33_333)); // 33.3 ms at 1 kHz: 33 samples
        assert_eq!((audio.first, audio.pending.len()), (33, 167));
        audio.release(None);
        assert!(audio.pending.is_empty());
    }
}
