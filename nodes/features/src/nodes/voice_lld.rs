//! `voice_lld`: the voice descriptors of eGeMAPS (F0 in semitones by subharmonic summation and
//! Viterbi smoothing, jitter, shimmer, HNR, H1–H2, H1–A3, F1–F3 frequency, bandwidth and
//! amplitude; `_sma3nz`), as openSMILE 2.6 computes them, every 10 ms, at the rate of the
//! audio it is given (openSMILE analyses a file at its own rate, and its voice descriptors
//! depend on that rate: graphs resample to 16 kHz unless asked for the file's own rate).

use std::sync::Arc;

use ggflow_core::{
    time::ms, BuildContext, ElementType, Emitter, FeatureFrame, Item, Micros, Node, NodeError, NodeKind, Payload,
    PortSpec, Ports, Rate,
};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::smooth::{Sma3, Smoother};
use crate::dsp::shs_pitch::VoiceGeometry;
use crate::dsp::voice::{VoiceAnalyzer, VoiceFrame, VOICE_COLUMNS};

/// Columns GeMAPSv01b keeps (it has no F2/F3 bandwidths).
const GEMAPS_KEEP: [usize; 13] = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 11, 12, 14];

#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct VoiceLldParams {
    /// `egemaps` (15 columns) or `gemaps` (13: without F2/F3 bandwidth).
    pub set: String,
    /// Also emit the unsmoothed F0 in Hz (`F0_Hz`, 0 = unvoiced), e.g. for pitch-peak detection.
    pub f0_hz: bool,
}

impl Default for VoiceLldParams {
    fn default() -> Self {
        VoiceLldParams { set: "egemaps".into(), f0_hz: false }
    }
}

pub struct VoiceLldNode {
    /// Built for the rate of the first block.
    analyzer: Option<VoiceAnalyzer>,
    keep: Vec<usize>,
    f0_hz: bool,
    columns: Arc<[String]>,
    frames: Vec<VoiceFrame>,
    smoother: Smoother,
    /// Index of the next frame to come out of the smoother.
    next_out: u64,
    raw_f0: std::collections::VecDeque<f32>,
}

const STEP_US: Micros = 10_000;

impl NodeKind for VoiceLldNode {
    type Params = VoiceLldParams;
    const KIND: &'static str = "voice_lld";
    const DOC: &'static str =
        "eGeMAPS/GeMAPS voice LLDs (openSMILE 2.6): F0 semitones (SHS + Viterbi), jitter, shimmer, HNR, H1-H2, H1-A3, formants.";

    fn ports(_: &Self::Params) -> Ports {
        Ports {
            inputs: vec![PortSpec::new(
                "audio",
                ElementType::Audio,
                Rate::AsInput,
                "mono audio, 8-192 kHz, a multiple of 100 Hz (16 kHz as a rule)",
            )],
            outputs: vec![PortSpec::new("features", ElementType::Features, Rate::Hz(100.0), "one row per 10 ms")],
        }
    }

    /// The 60 ms analysis window, the Viterbi smoother's decision lag, the pitch search's
    /// batch of four frames (up to 30 ms) and the 3-frame average.
    fn latency(_: &Self::Params) -> Micros {
        ms(60.0 + 400.0 + 30.0 + 10.0)
    }

    fn check(params: &Self::Params) -> Vec<(&'static str, String)> {
        if matches!(params.set.as_str(), "egemaps" | "gemaps") {
            Vec::new()
        } else {
            vec![("set", format!("`{}`: use `egemaps` or `gemaps`", params.set))]
        }
    }

    fn build(params: Self::Params, _: &BuildContext) -> Result<Self, NodeError> {
        let keep: Vec<usize> =
            if params.set == "gemaps" { GEMAPS_KEEP.to_vec() } else { (0..VOICE_COLUMNS.len()).collect() };
        let mut columns: Vec<String> = keep.iter().map(|&i| VOICE_COLUMNS[i].to_string()).collect();
        if params.f0_hz {
            columns.push("F0_Hz".into());
        }
        Ok(VoiceLldNode {
            analyzer: None,
            keep,
            f0_hz: params.f0_hz,
            columns: columns.into(),
            frames: Vec::new(),
            smoother: Smoother::new(Sma3::NonZero),
            next_out: 0,
            raw_f0: Default::default(),
        })
    }
}

impl VoiceLldNode {
    fn emit(&mut self, smoothed: Vec<f32>, out: &mut Emitter) {
        let mut values: Vec<f32> = self.keep.iter().map(|&i| smoothed[i]).collect();
        if self.f0_hz {
            values.push(self.raw_f0.pop_front().unwrap_or(0.0));
        }
        out.emit(0, self.next_out * STEP_US, FeatureFrame { columns: Arc::clone(&self.columns), values });
        self.next_out += 1;
    }

    fn drain(&mut self, out: &mut Emitter) {
        for frame in std::mem::take(&mut self.frames) {
            self.raw_f0.push_back(frame.f0_hz);
            if let Some(smoothed) = self.smoother.push(frame.values.to_vec()) {
                self.emit(smoothed, out);
            }
        }
    }
}

impl Node for VoiceLldNode {
    fn on_item(&mut self, _: usize, item: Item, out: &mut Emitter) -> Result<(), NodeError> {
        let Payload::Audio(block) = item.payload else { return Ok(()) };
        let rate = block.sample_rate as f64;
        if block.channels != 1 {
            return Err(NodeError::input(format!("voice_lld takes mono audio, got {} channels", block.channels)));
        }
        let analyzer = match &mut self.analyzer {
            Some(a) if a.geometry().fs == rate => a,
            Some(a) => {
                return Err(NodeError::input(format!(
                    "voice_lld: the sample rate changed from {} Hz to {} Hz within one stream",
                    a.geometry().fs,
                    rate
                )))
            }
            None => self.analyzer.insert(VoiceAnalyzer::with_rate(rate).ok_or_else(|| {
                NodeError::input(format!(
                    "voice_lld analyses audio at {}-{} Hz in 10 ms steps of whole samples (a multiple of 100 Hz), \
                     got {} Hz: set the source's sample_rate (e.g. 16000, or 44100 for the file's own rate)",
                    VoiceGeometry::MIN_RATE,
                    VoiceGeometry::MAX_RATE,
                    rate
                ))
            })?),
        };
        analyzer.push(&block.samples, &mut self.frames);
        self.drain(out);
        Ok(())
    }

    fn finish(&mut self, out: &mut Emitter) -> Result<(), NodeError> {
        if let Some(analyzer) = &mut self.analyzer {
            analyzer.finish(&mut self.frames);
        }
        self.drain(out);
        if let Some(last) = self.smoother.finish() {
            self.emit(last, out);
        }
        Ok(())
    }

    fn output_frontier(&self, _: Micros) -> Option<Micros> {
        Some(self.next_out * STEP_US)
    }
}
