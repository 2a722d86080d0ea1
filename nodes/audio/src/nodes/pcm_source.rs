//! `pcm_source`: headerless PCM from standard input (or a file) for live use:
//! `arecord -f S16_LE -r 16000 -c 1 -t raw | ggflow run graphs/live.ron`.

use std::io::Read;

use ggflow_core::{BuildContext, ElementType, Emitter, Micros, Node, NodeError, NodeKind, PortSpec, Ports, Produced, Rate};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::blocks::BlockEmitter;
use crate::{PcmFormat, PcmReader};

#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct PcmSourceParams {
    /// Where to read: `-` for standard input, or a file path.
    pub path: String,
    /// Sample format: `s16le`, `s24le`, `s32le`, `f32le`, `f64le` or `u8`.
    pub format: String,
    /// Sample rate of the input in Hz.
    #[schemars(range(min = 1000, max = 384000))]
    pub input_rate: u32,
    /// Interleaved channels of the input (downmixed to mono).
    #[schemars(range(min = 1, max = 64))]
    pub channels: u16,
    /// Resample to this rate in Hz; 0 keeps the input rate.
    #[schemars(range(min = 0, max = 384000))]
    pub sample_rate: u32,
    /// Longest block emitted, in milliseconds (shorter when less input is waiting).
    #[schemars(range(min = 1.0, max = 1000.0))]
    pub block_ms: f64,
}

impl Default for PcmSourceParams {
    fn default() -> Self {
        PcmSourceParams {
            path: "-".into(),
            format: "s16le".into(),
            input_rate: 16000,
            channels: 1,
            sample_rate: 0,
            block_ms: 10.0,
        }
    }
}

pub struct PcmSource {
    reader: PcmReader<Box<dyn Read + Send>>,
    blocks: BlockEmitter,
    block: Vec<f32>,
}

impl NodeKind for PcmSource {
    type Params = PcmSourceParams;
    const KIND: &'static str = "pcm_source";
    const DOC: &'static str = "Reads raw PCM (s16le, f32le, ...) from standard input or a file, downmixed to mono.";

    fn ports(_: &Self::Params) -> Ports {
        Ports {
            inputs: vec![],
            outputs: vec![PortSpec::new("audio", ElementType::Audio, Rate::AsInput, "mono sample blocks")],
        }
    }

    fn latency(_: &Self::Params) -> Micros {
        0
    }

    fn check(params: &Self::Params) -> Vec<(&'static str, String)> {
        match params.format.parse::<PcmFormat>() {
            Ok(_) => Vec::new(),
            Err(e) => vec![("format", e.to_string())],
        }
    }

    fn build(params: Self::Params, _: &BuildContext) -> Result<Self, NodeError> {
        let format = params.format.parse::<PcmFormat>().map_err(NodeError::other)?;
        let (source, name): (Box<dyn Read + Send>, String) = if params.path == "-" {
            (Box::new(std::io::stdin()), "<stdin>".into())
        } else {
            let file = std::fs::File::open(&params.path).map_err(|e| NodeError::io(&params.path, e))?;
            (Box::new(file), params.path.clone())
        };
        let reader = PcmReader::new(source, format, params.input_rate, params.channels).map_err(NodeError::other)?.with_name(name);
        let rate = if params.sample_rate == 0 { params.input_rate } else { params.sample_rate };
        let block_len = ((params.block_ms / 1000.0) * f64::from(params.input_rate)).round().max(1.0) as usize;
        Ok(PcmSource { reader, blocks: BlockEmitter::new(params.input_rate, rate, block_len)?, block: vec![0.0; block_len] })
    }
}

impl Node for PcmSource {
    fn produce(&mut self, out: &mut Emitter) -> Result<Produced, NodeError> {
        let n = self.reader.read_mono(&mut self.block).map_err(NodeError::other)?;
        for warning in self.reader.take_warnings() {
            eprintln!("warning: {warning}");
        }
        self.blocks.deliver(&self.block[..n], out)
    }

    fn media_seconds(&self) -> Option<f64> {
        Some(self.blocks.seconds())
    }
}
