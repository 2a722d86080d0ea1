//! What the audio sources share: resampling decoded mono samples and emitting them as blocks.

use ggflow_core::{time::sample_time, AudioBlock, Emitter, Micros, NodeError, Produced};

use crate::Resampler;

/// Turns decoded mono samples at `from` Hz into [`AudioBlock`]s at `to` Hz on output 0.
pub struct BlockEmitter {
    resampler: Option<Resampler>,
    rate: u32,
    pending: Vec<f32>,
    emitted: u64,
    capacity: usize,
}

impl BlockEmitter {
    pub fn new(from: u32, to: u32, block: usize) -> Result<Self, NodeError> {
        let resampler = if from != to { Some(Resampler::new(from, to).map_err(NodeError::other)?) } else { None };
        let capacity = block * (to as usize / from.max(1) as usize + 2) + 64;
        Ok(BlockEmitter { resampler, rate: to, pending: Vec::with_capacity(capacity), emitted: 0, capacity })
    }

    /// Seconds of output emitted so far.
    pub fn seconds(&self) -> f64 {
        self.emitted as f64 / f64::from(self.rate.max(1))
    }

    /// The time of the next output sample: nothing earlier will be emitted.
    pub fn next_time(&self) -> Micros {
        sample_time(self.emitted, f64::from(self.rate))
    }

    pub fn push(&mut self, samples: &[f32], out: &mut Emitter) -> Result<(), NodeError> {
        match self.resampler.as_mut() {
            Some(r) => r.process(samples, &mut self.pending).map_err(NodeError::other)?,
            None => self.pending.extend_from_slice(samples),
        }
        self.emit(out);
        Ok(())
    }

    /// Emits what a source just read; an empty read is the end of its input.
    pub fn deliver(&mut self, read: &[f32], out: &mut Emitter) -> Result<Produced, NodeError> {
        if read.is_empty() {
            self.finish(out)?;
            Ok(Produced::Done)
        } else {
            self.push(read, out)?;
            Ok(Produced::More)
        }
    }

    /// The end of the input: flushes the resampler's delayed tail.
    pub fn finish(&mut self, out: &mut Emitter) -> Result<(), NodeError> {
        if let Some(r) = self.resampler.as_mut() {
            r.flush(&mut self.pending).map_err(NodeError::other)?;
        }
        self.emit(out);
        Ok(())
    }

    fn emit(&mut self, out: &mut Emitter) {
        if self.pending.is_empty() {
            return;
        }
        let rate = f64::from(self.rate);
        let samples = std::mem::replace(&mut self.pending, Vec::with_capacity(self.capacity));
        let first = self.emitted;
        self.emitted += samples.len() as u64;
        out.emit(
            0,
            sample_time(first, rate),
            AudioBlock { sample_rate: self.rate, channels: 1, first_sample: first, samples },
        );
        out.advance_to(sample_time(self.emitted, rate));
    }
}
