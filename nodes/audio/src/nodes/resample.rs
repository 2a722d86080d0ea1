//! `resample`: converts an audio stream to another sample rate (band-limited, delay
//! compensated), so that one source can feed analyses that run at different rates — e.g. the
//! voice descriptors at a file's own rate and the spectral ones at 16 kHz. A stream already at
//! the target rate passes through untouched.

use ggflow_core::{
    time::ms, BuildContext, ElementType, Emitter, Item, Micros, Node, NodeError, NodeKind, Payload, PortSpec, Ports,
    Rate,
};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::blocks::BlockEmitter;

#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct ResampleParams {
    /// Output rate in Hz.
    #[schemars(range(min = 1, max = 384000))]
    pub sample_rate: u32,
}

impl Default for ResampleParams {
    fn default() -> Self {
        ResampleParams { sample_rate: crate::resample::ANALYSIS_RATE }
    }
}

pub struct ResampleNode {
    to: u32,
    /// Built for the rate of the first block that needs converting.
    converter: Option<(u32, BlockEmitter)>,
}

impl NodeKind for ResampleNode {
    type Params = ResampleParams;
    const KIND: &'static str = "resample";
    const DOC: &'static str =
        "Converts mono audio to another sample rate (band-limited); passes a stream at that rate through.";

    fn ports(params: &Self::Params) -> Ports {
        Ports {
            inputs: vec![PortSpec::new("audio", ElementType::Audio, Rate::AsInput, "mono sample blocks")],
            outputs: vec![PortSpec::new(
                "audio",
                ElementType::Audio,
                Rate::Hz(params.sample_rate as f64),
                "mono sample blocks",
            )],
        }
    }

    /// Typical rates: one internal block of input (up to 1,024 samples: 128 ms at 8 kHz, 16 ms
    /// at 48 kHz) plus the filter's half block. Rates with a large ratio (8001 Hz to 16 kHz)
    /// buffer more; the node's frontier always follows what it has emitted.
    fn latency(_: &Self::Params) -> Micros {
        ms(150.0)
    }

    fn check(params: &Self::Params) -> Vec<(&'static str, String)> {
        if params.sample_rate == 0 {
            vec![("sample_rate", "must be > 0".into())]
        } else {
            Vec::new()
        }
    }

    fn build(params: Self::Params, _: &BuildContext) -> Result<Self, NodeError> {
        Ok(ResampleNode { to: params.sample_rate, converter: None })
    }
}

impl Node for ResampleNode {
    fn on_item(&mut self, _: usize, item: Item, out: &mut Emitter) -> Result<(), NodeError> {
        let Payload::Audio(block) = &item.payload else { return Ok(()) };
        if block.channels != 1 {
            return Err(NodeError::input(format!("resample takes mono audio, got {} channels", block.channels)));
        }
        if block.sample_rate == self.to && self.converter.is_none() {
            out.emit(0, item.time, item.payload);
            return Ok(());
        }
        let (from, converter) = match &mut self.converter {
            Some(c) => c,
            None => self
                .converter
                .insert((block.sample_rate, BlockEmitter::new(block.sample_rate, self.to, block.samples.len())?)),
        };
        if block.sample_rate != *from {
            return Err(NodeError::input(format!(
                "resample: the sample rate changed from {from} Hz to {} Hz within one stream",
                block.sample_rate
            )));
        }
        converter.push(&block.samples, out)
    }

    fn finish(&mut self, out: &mut Emitter) -> Result<(), NodeError> {
        match &mut self.converter {
            Some((_, converter)) => converter.finish(out),
            None => Ok(()),
        }
    }

    fn output_frontier(&self, input_frontier: Micros) -> Option<Micros> {
        Some(match &self.converter {
            Some((_, converter)) => converter.next_time(),
            None => input_frontier,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ggflow_core::{time::sample_time, AudioBlock, NodeHost, Registry};

    fn run(rate: u32, to: u32, samples: Vec<f32>) -> Vec<AudioBlock> {
        let mut registry = Registry::new();
        registry.add::<ResampleNode>("audio");
        let configured =
            registry.get("resample").unwrap().configure(&serde_json::json!({ "sample_rate": to })).unwrap();
        let node = configured.build(&BuildContext::default()).unwrap();
        let mut host = NodeHost::new(node, &configured);
        let mut out = vec![Vec::new()];
        for (k, chunk) in samples.chunks(480).enumerate() {
            let first = (k * 480) as u64;
            let block = AudioBlock { sample_rate: rate, channels: 1, first_sample: first, samples: chunk.to_vec() };
            let item = Item::new(sample_time(first, rate as f64), block);
            host.push(0, [item], sample_time(first + chunk.len() as u64, rate as f64)).unwrap();
            host.step(&mut out).unwrap();
        }
        host.close(0);
        host.step(&mut out).unwrap();
        out.remove(0)
            .into_iter()
            .map(|i| match i.payload {
                Payload::Audio(b) => b,
                _ => unreachable!(),
            })
            .collect()
    }

    #[test]
    fn converts_48k_to_16k_and_keeps_a_tone() {
        let x: Vec<f32> = (0..48000).map(|i| (2.0 * std::f32::consts::PI * 440.0 * i as f32 / 48000.0).sin()).collect();
        let blocks = run(48000, 16000, x);
        assert!(blocks.iter().all(|b| b.sample_rate == 16000));
        let y: Vec<f32> = blocks.into_iter().flat_map(|b| b.samples).collect();
        assert_eq!(y.len(), 16000);
        for (i, &v) in y.iter().enumerate().skip(200).take(15000) {
            let want = (2.0 * std::f32::consts::PI * 440.0 * i as f32 / 16000.0).sin();
            assert!((v - want).abs() < 2e-3, "sample {i}: {v} vs {want}");
        }
    }

    #[test]
    fn passes_the_target_rate_through() {
        let x: Vec<f32> = (0..1000).map(|i| i as f32 * 1e-3).collect();
        let blocks = run(16000, 16000, x.clone());
        let y: Vec<f32> = blocks.into_iter().flat_map(|b| b.samples).collect();
        assert_eq!(y, x);
    }
}
