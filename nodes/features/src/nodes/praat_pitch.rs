//! `praat_pitch`: F0 by Praat's autocorrelation method (`To Pitch (ac)`: floor 75 Hz, ceiling
//! 600 Hz, 10 ms), one row per 10 ms with `F0_Hz` (0 = unvoiced). Praat's silence threshold is
//! relative to the whole signal's peak, so this node decides at the end of its input (offline).

use std::sync::Arc;

use ggflow_core::{
    BuildContext, ElementType, Emitter, FeatureFrame, Item, Micros, Node, NodeError, NodeKind, Payload, PortSpec, Ports,
    Rate, END,
};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::dsp::praat_pitch::{PraatPitch, PraatPitchConfig};

#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct PraatPitchParams {
    /// Lowest F0 considered (Hz).
    #[schemars(range(min = 20.0, max = 1000.0))]
    pub floor_hz: f64,
    /// Highest F0 considered (Hz).
    #[schemars(range(min = 40.0, max = 5000.0))]
    pub ceiling_hz: f64,
}

impl Default for PraatPitchParams {
    fn default() -> Self {
        PraatPitchParams { floor_hz: 75.0, ceiling_hz: 600.0 }
    }
}

pub struct PraatPitchNode {
    params: PraatPitchParams,
    rate: u32,
    samples: Vec<f32>,
    columns: Arc<[String]>,
}

const STEP_US: Micros = 10_000;

impl NodeKind for PraatPitchNode {
    type Params = PraatPitchParams;
    const KIND: &'static str = "praat_pitch";
    const DOC: &'static str = "F0 by Praat's autocorrelation method (75–600 Hz), every 10 ms; decides at the end of the input.";

    fn ports(_: &Self::Params) -> Ports {
        Ports {
            inputs: vec![PortSpec::new("audio", ElementType::Audio, Rate::AsInput, "mono audio")],
            outputs: vec![PortSpec::new("features", ElementType::Features, Rate::Hz(100.0), "F0_Hz per 10 ms")],
        }
    }

    fn latency(_: &Self::Params) -> Micros {
        END
    }

    fn check(params: &Self::Params) -> Vec<(&'static str, String)> {
        if params.ceiling_hz <= params.floor_hz {
            vec![("ceiling_hz", format!("must be above floor_hz ({})", params.floor_hz))]
        } else {
            Vec::new()
        }
    }

    fn build(params: Self::Params, _: &BuildContext) -> Result<Self, NodeError> {
        Ok(PraatPitchNode { params, rate: 0, samples: Vec::new(), columns: Arc::from(vec!["F0_Hz".to_string()]) })
    }
}

impl Node for PraatPitchNode {
    fn on_item(&mut self, _: usize, item: Item, _: &mut Emitter) -> Result<(), NodeError> {
        let Payload::Audio(block) = item.payload else { return Ok(()) };
        if block.channels != 1 {
            return Err(NodeError::input("praat_pitch takes mono audio"));
        }
        self.rate = block.sample_rate;
        if self.samples.capacity() == 0 {
            // Address space for ten minutes up front: the pages are only committed as the
            // samples arrive, and a long input is not copied at every doubling.
            self.samples.reserve(block.sample_rate as usize * 600);
        }
        self.samples.extend_from_slice(&block.samples);
        Ok(())
    }

    fn finish(&mut self, out: &mut Emitter) -> Result<(), NodeError> {
        if self.samples.is_empty() {
            return Ok(());
        }
        let cfg = PraatPitchConfig { pitch_floor: self.params.floor_hz, pitch_ceiling: self.params.ceiling_hz, ..Default::default() };
        let mut pitch = PraatPitch::new(f64::from(self.rate), cfg).map_err(NodeError::other)?;
        let track = pitch.compute(&self.samples);
        let duration = self.samples.len() as f64 / f64::from(self.rate);
        let rows = (duration / 0.01).floor() as usize;
        let mut j = 0;
        for k in 0..rows {
            let t = k as f64 * 0.01;
            while j + 1 < track.times.len() && (track.times[j + 1] - t).abs() <= (track.times[j] - t).abs() {
                j += 1;
            }
            let f0 = match track.times.get(j) {
                Some(&tj) if (tj - t).abs() <= 0.005 + 1e-9 => track.f0[j] as f32,
                _ => 0.0,
            };
            out.emit(0, k as Micros * STEP_US, FeatureFrame { columns: Arc::clone(&self.columns), values: vec![f0] });
        }
        Ok(())
    }

    fn output_frontier(&self, _: Micros) -> Option<Micros> {
        Some(0)
    }
}
