//! `wav_source`: reads a WAV file in blocks, downmixed to mono, optionally resampled.

use std::time::{Duration, Instant};

use ggflow_core::{
    BuildContext, ElementType, Emitter, Micros, Node, NodeError, NodeKind, PortSpec, Ports, Produced, Rate,
};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::blocks::BlockEmitter;
use crate::WavReader;

#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct WavSourceParams {
    /// The WAV file to read (usually `"$input"`).
    pub path: String,
    /// Length of the blocks read, in milliseconds of input.
    #[schemars(range(min = 1.0, max = 10000.0))]
    pub block_ms: f64,
    /// Resample to this rate in Hz (band-limited); 0 keeps the file's rate.
    #[schemars(range(min = 0, max = 384000))]
    pub sample_rate: u32,
}

impl Default for WavSourceParams {
    fn default() -> Self {
        WavSourceParams { path: String::new(), block_ms: 10.0, sample_rate: 0 }
    }
}

pub struct WavSourceNode {
    reader: WavReader,
    blocks: BlockEmitter,
    block: Vec<f32>,
    pace: Option<Instant>,
}

impl NodeKind for WavSourceNode {
    type Params = WavSourceParams;
    const KIND: &'static str = "wav_source";
    const DOC: &'static str =
        "Reads a WAV file (PCM 8–32 bit, float, extensible) in blocks, downmixed to mono, optionally resampled.";
    const INPUT_EXTENSIONS: &'static [&'static str] = &["wav", "wave"];

    fn ports(_: &Self::Params) -> Ports {
        Ports {
            inputs: vec![],
            outputs: vec![PortSpec::new("audio", ElementType::Audio, Rate::AsInput, "mono sample blocks")],
        }
    }

    fn latency(_: &Self::Params) -> Micros {
        0
    }

    fn build(params: Self::Params, ctx: &BuildContext) -> Result<Self, NodeError> {
        let reader = WavReader::open(&params.path).map_err(NodeError::other)?;
        let file_rate = reader.info().sample_rate;
        let rate = if params.sample_rate == 0 { file_rate } else { params.sample_rate };
        let block_len = ((params.block_ms / 1000.0) * f64::from(file_rate)).round().max(1.0) as usize;
        Ok(WavSourceNode {
            reader,
            blocks: BlockEmitter::new(file_rate, rate, block_len)?,
            block: vec![0.0; block_len],
            pace: (ctx.live && ctx.realtime).then(Instant::now),
        })
    }
}

impl Node for WavSourceNode {
    fn produce(&mut self, out: &mut Emitter) -> Result<Produced, NodeError> {
        if let Some(start) = self.pace {
            if let Some(wait) = Duration::from_secs_f64(self.blocks.seconds()).checked_sub(start.elapsed()) {
                std::thread::sleep(wait);
            }
        }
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
