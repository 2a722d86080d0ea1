//! `spectral_lld`: the spectral descriptors of eGeMAPS (Loudness, alphaRatio, hammarbergIndex,
//! slopes, spectralFlux, mfcc1–4, `_sma3`), or 26 MFCCs, or 27 log-mel bands, from 20 ms Hamming
//! frames every 10 ms (frame time = frame start), as openSMILE computes them.

use std::sync::Arc;

use ggflow_core::{
    time::{ms, sample_time},
    BuildContext, ElementType, Emitter, FeatureFrame, Item, Micros, Node, NodeError, NodeKind, Payload, PortSpec,
    Ports, Rate,
};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::smooth::{Sma3, Smoother};
use crate::dsp::gemaps::{SpectralFrame, SpectralFrontEnd, EGEMAPS_SPECTRAL_COLUMNS, N_LOG_MEL, N_MFCC};

/// Which descriptors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum SpectralSet {
    /// The 10 eGeMAPSv02 spectral LLDs, smoothed (`_sma3`).
    Egemaps,
    /// The 5 GeMAPSv01b spectral LLDs (Loudness, alphaRatio, hammarbergIndex, slopes), `_sma3`.
    Gemaps,
    /// `mfcc0`..`mfcc25` (HTK mel, 26 bands, lifter 22), unsmoothed.
    Mfcc,
    /// `logMel0`..`logMel26` (natural log, 20–8000 Hz), unsmoothed.
    Mel,
}

#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct SpectralLldParams {
    /// `egemaps`, `gemaps`, `mfcc` or `mel`.
    pub set: SpectralSet,
}

impl Default for SpectralLldParams {
    fn default() -> Self {
        SpectralLldParams { set: SpectralSet::Egemaps }
    }
}

pub struct SpectralLldNode {
    set: SpectralSet,
    front: Option<SpectralFrontEnd>,
    rate: u32,
    columns: Arc<[String]>,
    buffer: Vec<f32>,
    buffer_start: u64,
    next_frame: u64,
    frame: SpectralFrame,
    smoother: Smoother,
}

impl SpectralLldNode {
    fn values(&self) -> Vec<f32> {
        match self.set {
            SpectralSet::Egemaps => self.frame.egemaps.to_vec(),
            SpectralSet::Gemaps => self.frame.egemaps[..5].to_vec(),
            SpectralSet::Mfcc => self.frame.mfcc.to_vec(),
            SpectralSet::Mel => self.frame.log_mel.to_vec(),
        }
    }

    fn emit(&self, index: u64, values: Vec<f32>, out: &mut Emitter) {
        let hop = self.front.as_ref().map_or(1, |f| f.hop()) as u64;
        out.emit(
            0,
            sample_time(index * hop, f64::from(self.rate)),
            FeatureFrame { columns: Arc::clone(&self.columns), values },
        );
    }
}

impl NodeKind for SpectralLldNode {
    type Params = SpectralLldParams;
    const KIND: &'static str = "spectral_lld";
    const DOC: &'static str =
        "eGeMAPS/GeMAPS spectral LLDs (openSMILE 2.6), 26 MFCCs or 27 log-mel bands; 20 ms frames every 10 ms.";

    fn ports(_: &Self::Params) -> Ports {
        Ports {
            inputs: vec![PortSpec::new(
                "audio",
                ElementType::Audio,
                Rate::AsInput,
                "mono audio (16 kHz for openSMILE parity)",
            )],
            outputs: vec![PortSpec::new("features", ElementType::Features, Rate::Hz(100.0), "one row per 10 ms")],
        }
    }

    fn latency(params: &Self::Params) -> Micros {
        // One 20 ms frame, plus the next frame for the 3-frame average.
        match params.set {
            SpectralSet::Egemaps | SpectralSet::Gemaps => ms(30.0),
            SpectralSet::Mfcc | SpectralSet::Mel => ms(20.0),
        }
    }

    fn build(params: Self::Params, _: &BuildContext) -> Result<Self, NodeError> {
        let columns: Vec<String> = match params.set {
            SpectralSet::Egemaps => EGEMAPS_SPECTRAL_COLUMNS.iter().map(|c| c.to_string()).collect(),
            SpectralSet::Gemaps => EGEMAPS_SPECTRAL_COLUMNS[..5].iter().map(|c| c.to_string()).collect(),
            SpectralSet::Mfcc => (0..N_MFCC).map(|i| format!("mfcc{i}")).collect(),
            SpectralSet::Mel => (0..N_LOG_MEL).map(|i| format!("logMel{i}")).collect(),
        };
        Ok(SpectralLldNode {
            set: params.set,
            front: None,
            rate: 0,
            columns: columns.into(),
            buffer: Vec::new(),
            buffer_start: 0,
            next_frame: 0,
            frame: SpectralFrame::default(),
            smoother: Smoother::new(Sma3::All),
        })
    }
}

impl Node for SpectralLldNode {
    fn on_item(&mut self, _: usize, item: Item, out: &mut Emitter) -> Result<(), NodeError> {
        let Payload::Audio(block) = item.payload else { return Ok(()) };
        if block.channels != 1 {
            return Err(NodeError::input(format!("spectral_lld takes mono audio, got {} channels", block.channels)));
        }
        if self.front.is_none() {
            let mut front = SpectralFrontEnd::new(f64::from(block.sample_rate)).map_err(NodeError::other)?;
            front.set_lld_only(matches!(self.set, SpectralSet::Egemaps | SpectralSet::Gemaps));
            self.front = Some(front);
            self.rate = block.sample_rate;
        } else if block.sample_rate != self.rate {
            return Err(NodeError::input(format!(
                "sample rate changed from {} to {} Hz",
                self.rate, block.sample_rate
            )));
        }
        self.buffer.extend_from_slice(&block.samples);
        let Some(front) = self.front.as_mut() else { return Ok(()) };
        let (len, hop) = (front.frame_len() as u64, front.hop() as u64);
        let smoothed = matches!(self.set, SpectralSet::Egemaps | SpectralSet::Gemaps);
        // openSMILE emits a frame only while a full window fits.
        while self.next_frame * hop + len <= self.buffer_start + self.buffer.len() as u64 {
            let start = (self.next_frame * hop - self.buffer_start) as usize;
            let Some(front) = self.front.as_mut() else { break };
            front.process(&self.buffer[start..start + len as usize], &mut self.frame);
            let values = self.values();
            let index = self.next_frame;
            self.next_frame += 1;
            if smoothed {
                if let Some(previous) = self.smoother.push(values) {
                    self.emit(index - 1, previous, out);
                }
            } else {
                self.emit(index, values, out);
            }
        }
        let keep_from = self.next_frame * hop;
        let drop = keep_from.saturating_sub(self.buffer_start).min(self.buffer.len() as u64) as usize;
        self.buffer.drain(..drop);
        self.buffer_start += drop as u64;
        Ok(())
    }

    fn finish(&mut self, out: &mut Emitter) -> Result<(), NodeError> {
        if let Some(last) = self.smoother.finish() {
            self.emit(self.next_frame - 1, last, out);
        }
        Ok(())
    }

    fn output_frontier(&self, input_frontier: Micros) -> Option<Micros> {
        let Some(front) = &self.front else { return Some(input_frontier.saturating_sub(ms(30.0))) };
        let pending = if matches!(self.set, SpectralSet::Egemaps | SpectralSet::Gemaps) { 1 } else { 0 };
        let next = self.next_frame.saturating_sub(pending) * front.hop() as u64;
        Some(sample_time(next, f64::from(self.rate)))
    }
}
