//! `bvh_sink`: writes motion frames as a BVH file (the skeleton's hierarchy, then one line of
//! channel values per frame), atomically: the file appears only once complete.
//!
//! The recording itself is [`BvhRecording`], which `live_sink` uses too: one writer, so a live
//! run's recording and an offline run's file are byte-identical for the same motion.

use std::path::Path;
use std::sync::Arc;

use ggflow_core::{
    AtomicFile, BuildContext, Committer, ElementType, Emitter, Item, Micros, MotionFrame, Node, NodeError, NodeKind,
    Payload, PortSpec, Ports, Rate,
};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::bvh::BvhWriter;

#[derive(Debug, Clone, Default, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct BvhSinkParams {
    /// The file to write (usually `"$output"`).
    pub path: String,
}

/// Checks that `frame` has its stream's skeleton and frame rate; the first frame sets them
/// (a BVH file, and a live client, have one layout).
pub fn check_layout(layout: &mut Option<(Arc<str>, f64)>, frame: &MotionFrame) -> Result<(), NodeError> {
    match layout {
        None => *layout = Some((frame.skeleton.clone(), frame.fps)),
        Some((skeleton, fps))
            if !Arc::ptr_eq(skeleton, &frame.skeleton) && **skeleton != *frame.skeleton || *fps != frame.fps =>
        {
            return Err(NodeError::input(format!("the skeleton or frame rate changed at frame {}", frame.index)));
        }
        Some(_) => {}
    }
    Ok(())
}

/// A BVH file being recorded from a motion stream: each frame is checked (one skeleton and
/// frame rate, finite values) and kept as a formatted row; [`BvhRecording::commit`] writes the
/// file atomically.
pub struct BvhRecording {
    file: AtomicFile,
    layout: Option<(Arc<str>, f64)>,
    writer: BvhWriter,
}

impl BvhRecording {
    /// Opens the temporary file now, so that a bad path fails when the graph is built.
    pub fn create(path: impl AsRef<Path>) -> Result<Self, NodeError> {
        Ok(BvhRecording { file: AtomicFile::create(path)?, layout: None, writer: BvhWriter::new() })
    }

    /// The final path.
    pub fn path(&self) -> &Path {
        self.file.path()
    }

    pub fn frames(&self) -> u64 {
        self.writer.frames()
    }

    pub fn push(&mut self, frame: &MotionFrame) -> Result<(), NodeError> {
        check_layout(&mut self.layout, frame)?;
        if frame.channels.iter().any(|v| !v.is_finite()) {
            return Err(NodeError::Bug(format!("frame {} has a non-finite channel value", frame.index)));
        }
        self.writer.push_row(&frame.channels).map_err(|e| NodeError::io(self.file.path(), std::io::Error::other(e)))
    }

    /// Writes the file and commits it through `committer` (with the run's other outputs).
    /// Without a frame there is no skeleton to write: an error that names `sink`.
    pub fn commit(self, sink: &str, committer: &Committer) -> Result<(), NodeError> {
        let BvhRecording { mut file, layout, mut writer } = self;
        let Some((skeleton, fps)) = &layout else {
            return Err(NodeError::input(format!("no motion frames reached the {sink}: nothing to write")));
        };
        let path = file.path().to_path_buf();
        writer.write_to(skeleton, *fps, file.writer()).map_err(|e| NodeError::io(&path, e))?;
        committer.commit(file)
    }
}

pub struct BvhSinkNode {
    recording: Option<BvhRecording>,
    last_time: Micros,
    committer: Committer,
}

impl NodeKind for BvhSinkNode {
    type Params = BvhSinkParams;
    const KIND: &'static str = "bvh_sink";
    const DOC: &'static str = "Writes motion frames to a BVH file, atomically.";
    const OUTPUT_EXTENSION: Option<&'static str> = Some("bvh");

    fn ports(_: &Self::Params) -> Ports {
        Ports {
            inputs: vec![PortSpec::new("motion", ElementType::Motion, Rate::AsInput, "frames to write")],
            outputs: vec![],
        }
    }

    fn latency(_: &Self::Params) -> Micros {
        0
    }

    fn build(params: Self::Params, ctx: &BuildContext) -> Result<Self, NodeError> {
        if params.path.is_empty() {
            return Err(NodeError::input("bvh_sink: `path` must name the file to write"));
        }
        Ok(BvhSinkNode {
            recording: Some(BvhRecording::create(&params.path)?),
            last_time: 0,
            committer: ctx.committer(),
        })
    }
}

impl Node for BvhSinkNode {
    fn on_item(&mut self, _: usize, item: Item, _: &mut Emitter) -> Result<(), NodeError> {
        let Payload::Motion(frame) = &item.payload else { return Ok(()) };
        if let Some(recording) = self.recording.as_mut() {
            recording.push(frame)?;
        }
        self.last_time = item.time;
        Ok(())
    }

    fn finish(&mut self, _: &mut Emitter) -> Result<(), NodeError> {
        let Some(recording) = self.recording.take() else { return Ok(()) };
        recording.commit("BVH sink", &self.committer)
    }

    fn media_seconds(&self) -> Option<f64> {
        Some(self.last_time as f64 / 1e6)
    }
}
