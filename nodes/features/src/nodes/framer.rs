//! `framer`: cuts a mono audio stream into overlapping analysis frames.

use ggflow_core::{
    time::{ms, sample_time},
    AudioFrame, BuildContext, ElementType, Emitter, Item, Micros, Node, NodeError, NodeKind, Payload, PortSpec, Ports,
    Rate,
};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct FramerParams {
    /// Frame (window) length in milliseconds.
    #[schemars(range(min = 0.1, max = 10000.0))]
    pub window_ms: f64,
    /// Step between frame starts in milliseconds.
    #[schemars(range(min = 0.1, max = 10000.0))]
    pub step_ms: f64,
    /// At the end of the input, also emit the frames that start inside it but run past its end,
    /// zero-padded (openSMILE emits frames only while a full window fits; `false` does that).
    pub pad_end: bool,
}

impl Default for FramerParams {
    fn default() -> Self {
        FramerParams { window_ms: 25.0, step_ms: 10.0, pad_end: false }
    }
}

pub struct FramerNode {
    params: FramerParams,
    rate: u32,
    window: usize,
    step: usize,
    /// Samples from `buffer_start` on.
    buffer: Vec<f32>,
    buffer_start: u64,
    received: u64,
    next_index: u64,
}

impl FramerNode {
    fn frame_start(&self, index: u64) -> u64 {
        index * self.step as u64
    }

    fn emit_ready(&mut self, out: &mut Emitter, pad: bool) {
        if self.rate == 0 {
            return;
        }
        loop {
            let start = self.frame_start(self.next_index);
            let full = start + self.window as u64 <= self.received;
            if !(full || (pad && start < self.received)) {
                break;
            }
            let offset = (start - self.buffer_start) as usize;
            let mut samples = vec![0.0f32; self.window];
            let available = self.buffer.len().saturating_sub(offset).min(self.window);
            samples[..available].copy_from_slice(&self.buffer[offset..offset + available]);
            out.emit(
                0,
                sample_time(start, f64::from(self.rate)),
                AudioFrame { sample_rate: self.rate, index: self.next_index, first_sample: start, samples },
            );
            self.next_index += 1;
        }
        // Keep only what later frames need.
        let keep_from = self.frame_start(self.next_index).min(self.received);
        let drop = (keep_from - self.buffer_start) as usize;
        if drop > 0 {
            self.buffer.drain(..drop.min(self.buffer.len()));
            self.buffer_start = keep_from;
        }
    }
}

impl NodeKind for FramerNode {
    type Params = FramerParams;
    const KIND: &'static str = "framer";
    const DOC: &'static str = "Cuts mono audio into frames of `window_ms` every `step_ms` (frame time = frame start).";

    fn ports(params: &Self::Params) -> Ports {
        Ports {
            inputs: vec![PortSpec::new("audio", ElementType::Audio, Rate::AsInput, "mono audio")],
            outputs: vec![PortSpec::new(
                "frames",
                ElementType::AudioFrames,
                Rate::Hz(1000.0 / params.step_ms),
                "analysis frames",
            )],
        }
    }

    fn latency(params: &Self::Params) -> Micros {
        ms(params.window_ms)
    }

    fn build(params: Self::Params, _: &BuildContext) -> Result<Self, NodeError> {
        Ok(FramerNode {
            params,
            rate: 0,
            window: 0,
            step: 0,
            buffer: Vec::new(),
            buffer_start: 0,
            received: 0,
            next_index: 0,
        })
    }
}

impl Node for FramerNode {
    fn on_item(&mut self, _: usize, item: Item, out: &mut Emitter) -> Result<(), NodeError> {
        let Payload::Audio(block) = item.payload else { return Ok(()) };
        if block.channels != 1 {
            return Err(NodeError::input(format!("framer takes mono audio, got {} channels", block.channels)));
        }
        if self.rate == 0 {
            self.rate = block.sample_rate;
            let per_ms = f64::from(self.rate) / 1000.0;
            self.window = (self.params.window_ms * per_ms).round().max(1.0) as usize;
            self.step = (self.params.step_ms * per_ms).round().max(1.0) as usize;
        } else if block.sample_rate != self.rate {
            return Err(NodeError::input(format!(
                "sample rate changed from {} to {} Hz mid-stream",
                self.rate, block.sample_rate
            )));
        }
        if block.first_sample != self.received {
            return Err(NodeError::input(format!(
                "audio is not contiguous: expected sample {}, got {}",
                self.received, block.first_sample
            )));
        }
        self.buffer.extend_from_slice(&block.samples);
        self.received += block.samples.len() as u64;
        self.emit_ready(out, false);
        Ok(())
    }

    fn finish(&mut self, out: &mut Emitter) -> Result<(), NodeError> {
        let pad = self.params.pad_end;
        self.emit_ready(out, pad);
        Ok(())
    }

    fn output_frontier(&self, input_frontier: Micros) -> Option<Micros> {
        if self.rate == 0 {
            return Some(input_frontier.saturating_sub(ms(self.params.window_ms)));
        }
        Some(sample_time(self.frame_start(self.next_index), f64::from(self.rate)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ggflow_core::{AudioBlock, NodeHost, Registry};

    fn run(samples: &[f32], block: usize, params: serde_json::Value) -> Vec<AudioFrame> {
        let mut registry = Registry::new();
        registry.add::<FramerNode>("features");
        let configured = registry.get("framer").unwrap().configure(&params).unwrap();
        let node = configured.build(&BuildContext::default()).unwrap();
        let mut host = NodeHost::new(node, &configured);
        let mut out = vec![Vec::new()];
        for (k, chunk) in samples.chunks(block).enumerate() {
            let first = (k * block) as u64;
            let item = Item::new(
                sample_time(first, 16000.0),
                AudioBlock { sample_rate: 16000, channels: 1, first_sample: first, samples: chunk.to_vec() },
            );
            host.push(0, [item], sample_time(first + chunk.len() as u64, 16000.0)).unwrap();
            host.step(&mut out).unwrap();
        }
        host.close(0);
        host.step(&mut out).unwrap();
        out.remove(0)
            .into_iter()
            .map(|i| match i.payload {
                Payload::AudioFrame(f) => f,
                _ => unreachable!(),
            })
            .collect()
    }

    #[test]
    fn frames_do_not_depend_on_block_size() {
        let samples: Vec<f32> = (0..16000).map(|i| (i as f32 * 0.01).sin()).collect();
        let params = serde_json::json!({"window_ms": 25.0, "step_ms": 10.0});
        let a = run(&samples, 160, params.clone());
        let b = run(&samples, 997, params);
        assert_eq!(a, b);
        // (16000 - 400) / 160 + 1 full frames.
        assert_eq!(a.len(), 98);
        assert_eq!(a[3].first_sample, 480);
        assert_eq!(&a[3].samples[..], &samples[480..880]);
    }

    #[test]
    fn pad_end_emits_the_partial_frames() {
        let samples = vec![1.0f32; 1000];
        let frames = run(&samples, 100, serde_json::json!({"window_ms": 25.0, "step_ms": 10.0, "pad_end": true}));
        assert_eq!(frames.len(), 7);
        assert_eq!(frames[6].samples[39], 1.0);
        assert_eq!(frames[6].samples[40], 0.0);
    }
}
