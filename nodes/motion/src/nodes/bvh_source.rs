//! `bvh_source`: reads a BVH file and emits its frames as motion elements.
//!
//! Each [`MotionFrame`] names its skeleton by the BVH HIERARCHY text (shared, not copied), which
//! fixes the channel layout for any consumer.

use std::sync::Arc;

use ggflow_core::{
    BuildContext, ElementType, Emitter, Micros, MotionFrame, Node, NodeError, NodeKind, PortSpec, Ports, Produced, Rate,
};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::Bvh;

#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct BvhSourceParams {
    /// The BVH file to read (usually `"$input"`).
    pub path: String,
    /// Frames emitted per activation.
    #[schemars(range(min = 1, max = 100000))]
    pub chunk_frames: usize,
}

impl Default for BvhSourceParams {
    fn default() -> Self {
        BvhSourceParams { path: String::new(), chunk_frames: 30 }
    }
}

pub struct BvhSourceNode {
    bvh: Bvh,
    skeleton: Arc<str>,
    next: usize,
    chunk: usize,
}

impl BvhSourceNode {
    fn time(&self, frame: usize) -> Micros {
        (frame as f64 * self.bvh.frame_time * 1e6).round() as Micros
    }
}

impl NodeKind for BvhSourceNode {
    type Params = BvhSourceParams;
    const KIND: &'static str = "bvh_source";
    const DOC: &'static str = "Reads a BVH file (any channel order, 3 or 6 channels per joint) and emits its frames.";
    const INPUT_EXTENSIONS: &'static [&'static str] = &["bvh"];

    fn ports(_: &Self::Params) -> Ports {
        Ports {
            inputs: vec![],
            outputs: vec![PortSpec::new("motion", ElementType::Motion, Rate::AsInput, "BVH channel values per frame")],
        }
    }

    fn latency(_: &Self::Params) -> Micros {
        0
    }

    fn build(params: Self::Params, _: &BuildContext) -> Result<Self, NodeError> {
        let bvh = Bvh::read(&params.path).map_err(NodeError::other)?;
        if bvh.num_frames == 0 {
            return Err(NodeError::input(format!("{}: the BVH file has no frames", params.path)));
        }
        let skeleton: Arc<str> = Arc::from(bvh.hierarchy_text());
        Ok(BvhSourceNode { bvh, skeleton, next: 0, chunk: params.chunk_frames.max(1) })
    }
}

impl Node for BvhSourceNode {
    fn produce(&mut self, out: &mut Emitter) -> Result<Produced, NodeError> {
        let end = (self.next + self.chunk).min(self.bvh.num_frames);
        let fps = self.bvh.fps();
        for f in self.next..end {
            let channels = self.bvh.frame(f).to_vec();
            out.emit(
                0,
                self.time(f),
                MotionFrame { skeleton: Arc::clone(&self.skeleton), fps, index: f as u64, channels },
            );
        }
        self.next = end;
        out.advance_to(self.time(end));
        Ok(if end == self.bvh.num_frames { Produced::Done } else { Produced::More })
    }

    fn media_seconds(&self) -> Option<f64> {
        Some(self.next as f64 * self.bvh.frame_time)
    }
}
