//! `bvh_sink`: writes motion frames as a BVH file (the skeleton's hierarchy, then one line of
//! channel values per frame), atomically: the file appears only once complete.

use std::io::Write;
use std::sync::Arc;

use ggflow_core::{AtomicFile, BuildContext, ElementType, Emitter, Item, Micros, Node, NodeError, NodeKind, Payload, PortSpec, Ports, Rate};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::bvh::push_num;

#[derive(Debug, Clone, Default, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct BvhSinkParams {
    /// The file to write (usually `"$output"`).
    pub path: String,
}

pub struct BvhSink {
    file: Option<AtomicFile>,
    skeleton: Option<(Arc<str>, f64)>,
    /// The MOTION rows so far (the header needs the frame count first).
    rows: String,
    frames: u64,
    last_time: Micros,
}

impl NodeKind for BvhSink {
    type Params = BvhSinkParams;
    const KIND: &'static str = "bvh_sink";
    const DOC: &'static str = "Writes motion frames to a BVH file, atomically.";
    const OUTPUT_EXTENSION: Option<&'static str> = Some("bvh");

    fn ports(_: &Self::Params) -> Ports {
        Ports { inputs: vec![PortSpec::new("motion", ElementType::Motion, Rate::AsInput, "frames to write")], outputs: vec![] }
    }

    fn latency(_: &Self::Params) -> Micros {
        0
    }

    fn build(params: Self::Params, _: &BuildContext) -> Result<Self, NodeError> {
        if params.path.is_empty() {
            return Err(NodeError::input("bvh_sink: `path` must name the file to write"));
        }
        let file = AtomicFile::create(&params.path)?;
        Ok(BvhSink { file: Some(file), skeleton: None, rows: String::new(), frames: 0, last_time: 0 })
    }
}

impl Node for BvhSink {
    fn on_item(&mut self, _: usize, item: Item, _: &mut Emitter) -> Result<(), NodeError> {
        let Payload::Motion(frame) = &item.payload else { return Ok(()) };
        match &self.skeleton {
            None => self.skeleton = Some((frame.skeleton.clone(), frame.fps)),
            Some((skeleton, fps)) if !Arc::ptr_eq(skeleton, &frame.skeleton) && **skeleton != *frame.skeleton || *fps != frame.fps => {
                return Err(NodeError::input(format!("the skeleton or frame rate changed at frame {}", frame.index)));
            }
            Some(_) => {}
        }
        if frame.channels.iter().any(|v| !v.is_finite()) {
            return Err(NodeError::Bug(format!("frame {} has a non-finite channel value", frame.index)));
        }
        for (k, &v) in frame.channels.iter().enumerate() {
            if k > 0 {
                self.rows.push(' ');
            }
            push_num(&mut self.rows, v);
        }
        self.rows.push('\n');
        self.frames += 1;
        self.last_time = item.time;
        Ok(())
    }

    fn finish(&mut self, _: &mut Emitter) -> Result<(), NodeError> {
        let Some(mut file) = self.file.take() else { return Ok(()) };
        let Some((skeleton, fps)) = &self.skeleton else {
            return Err(NodeError::input("no motion frames reached the BVH sink: nothing to write"));
        };
        let path = file.path().to_path_buf();
        let w = file.writer();
        // Nine decimals: tools derive the frame rate from this (Blender reads 30.000300 fps
        // from six).
        let header = format!("{skeleton}MOTION\nFrames: {}\nFrame Time: {:.9}\n", self.frames, 1.0 / fps);
        w.write_all(header.as_bytes()).and_then(|_| w.write_all(self.rows.as_bytes())).map_err(|e| NodeError::io(&path, e))?;
        file.commit()
    }

    fn media_seconds(&self) -> Option<f64> {
        Some(self.last_time as f64 / 1e6)
    }
}
