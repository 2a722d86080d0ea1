//! `rms_energy`: root-mean-square energy of each frame (openSMILE's `pcm_RMSenergy`).

use std::sync::Arc;

use ggflow_core::{
    BuildContext, ElementType, Emitter, FeatureFrame, Item, Micros, Node, NodeError, NodeKind, Payload, PortSpec,
    Ports, Rate,
};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Default, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct RmsEnergyParams {
    /// Also emit the log energy in dB (`pcm_RMSenergy_dB`, floor −100 dB).
    pub db: bool,
}

pub struct RmsEnergyNode {
    columns: Arc<[String]>,
    db: bool,
}

impl NodeKind for RmsEnergyNode {
    type Params = RmsEnergyParams;
    const KIND: &'static str = "rms_energy";
    const DOC: &'static str = "Root-mean-square energy of each frame (`pcm_RMSenergy`, optionally in dB).";

    fn ports(_: &Self::Params) -> Ports {
        Ports {
            inputs: vec![PortSpec::new("frames", ElementType::AudioFrames, Rate::AsInput, "analysis frames")],
            outputs: vec![PortSpec::new("features", ElementType::Features, Rate::AsInput, "pcm_RMSenergy per frame")],
        }
    }

    fn latency(_: &Self::Params) -> Micros {
        0
    }

    fn build(params: Self::Params, _: &BuildContext) -> Result<Self, NodeError> {
        let mut columns = vec!["pcm_RMSenergy".to_string()];
        if params.db {
            columns.push("pcm_RMSenergy_dB".to_string());
        }
        Ok(RmsEnergyNode { columns: columns.into(), db: params.db })
    }
}

/// RMS of `samples` (0 for an empty slice).
pub fn rms(samples: &[f32]) -> f32 {
    if samples.is_empty() {
        return 0.0;
    }
    let sum: f64 = samples.iter().map(|&x| f64::from(x) * f64::from(x)).sum();
    (sum / samples.len() as f64).sqrt() as f32
}

impl Node for RmsEnergyNode {
    fn on_item(&mut self, _: usize, item: Item, out: &mut Emitter) -> Result<(), NodeError> {
        let Payload::AudioFrame(frame) = &item.payload else { return Ok(()) };
        let value = rms(&frame.samples);
        let mut values = vec![value];
        if self.db {
            values.push(if value > 1e-5 { 20.0 * value.log10() } else { -100.0 });
        }
        out.emit(0, item.time, FeatureFrame { columns: Arc::clone(&self.columns), values });
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::rms;

    #[test]
    fn rms_of_known_signals() {
        assert_eq!(rms(&[]), 0.0);
        assert!((rms(&[0.5; 100]) - 0.5).abs() < 1e-7);
        let sine: Vec<f32> =
            (0..1600).map(|i| (2.0 * std::f32::consts::PI * 100.0 * i as f32 / 16000.0).sin()).collect();
        assert!((rms(&sine) - std::f32::consts::FRAC_1_SQRT_2).abs() < 1e-4);
    }
}
