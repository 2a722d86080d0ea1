//! `wav_source`: reads a WAV file in blocks, downmixed to mono, optionally resampled.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use ggflow_core::{
    time::sample_time, AudioBlock, BuildContext, ElementType, Emitter, Micros, Node, NodeError, NodeKind, PortSpec,
    Ports, Produced, Rate,
};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::{Resampler, WavReader};

#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct WavSourceParams {
    /// The WAV file to read (usually `"$input"`).
    pub path: String,
    /// Length of the emitted blocks in milliseconds.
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

pub struct WavSource {
    path: PathBuf,
    reader: WavReader,
    resampler: Option<Resampler>,
    rate: u32,
    block: Vec<f32>,
    resampled: Vec<f32>,
    emitted_samples: u64,
    pace: Option<Instant>,
    eof: bool,
}

impl NodeKind for WavSource {
    type Params = WavSourceParams;
    const KIND: &'static str = "wav_source";
    const DOC: &'static str = "Reads a WAV file (PCM 8–32 bit, float, extensible) in blocks, mono, optionally resampled.";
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
        let path = PathBuf::from(&params.path);
        let reader = WavReader::open(&path).map_err(NodeError::other)?;
        let file_rate = reader.info().sample_rate;
        let rate = if params.sample_rate == 0 { file_rate } else { params.sample_rate };
        let resampler = if rate != file_rate { Some(Resampler::new(file_rate, rate).map_err(NodeError::other)?) } else { None };
        let block_len = ((params.block_ms / 1000.0) * f64::from(file_rate)).round().max(1.0) as usize;
        Ok(WavSource {
            path,
            reader,
            resampler,
            rate,
            block: vec![0.0; block_len],
            resampled: Vec::with_capacity(block_len * 2 + 64),
            emitted_samples: 0,
            pace: (ctx.live && ctx.realtime).then(Instant::now),
            eof: false,
        })
    }
}

impl WavSource {
    fn emit(&mut self, out: &mut Emitter) {
        if self.resampled.is_empty() {
            return;
        }
        let time = sample_time(self.emitted_samples, f64::from(self.rate));
        let samples = std::mem::replace(&mut self.resampled, Vec::with_capacity(self.block.len() * 2 + 64));
        let count = samples.len() as u64;
        out.emit(0, time, AudioBlock { sample_rate: self.rate, channels: 1, first_sample: self.emitted_samples, samples });
        self.emitted_samples += count;
        out.advance_to(sample_time(self.emitted_samples, f64::from(self.rate)));
    }
}

impl Node for WavSource {
    fn produce(&mut self, out: &mut Emitter) -> Result<Produced, NodeError> {
        if self.eof {
            return Ok(Produced::Done);
        }
        if let Some(start) = self.pace {
            let due = Duration::from_secs_f64(self.emitted_samples as f64 / f64::from(self.rate));
            if let Some(wait) = due.checked_sub(start.elapsed()) {
                std::thread::sleep(wait);
            }
        }
        let n = self.reader.read_mono(&mut self.block).map_err(NodeError::other)?;
        for warning in self.reader.take_warnings() {
            eprintln!("warning: {}: {warning}", self.path.display());
        }
        if n == 0 {
            self.eof = true;
            if let Some(resampler) = self.resampler.as_mut() {
                resampler.flush(&mut self.resampled).map_err(NodeError::other)?;
            }
            self.emit(out);
            return Ok(Produced::Done);
        }
        match self.resampler.as_mut() {
            Some(resampler) => resampler.process(&self.block[..n], &mut self.resampled).map_err(NodeError::other)?,
            None => self.resampled.extend_from_slice(&self.block[..n]),
        }
        self.emit(out);
        Ok(Produced::More)
    }

    fn media_seconds(&self) -> Option<f64> {
        Some(self.emitted_samples as f64 / f64::from(self.rate.max(1)))
    }
}
