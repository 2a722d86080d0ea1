//! The audio source nodes (one file each).

mod blocks;
pub mod pcm_source;
pub mod resample;
pub mod wav_source;

/// Registers this family's node kinds.
pub fn register(registry: &mut ggflow_core::Registry) {
    registry.add::<wav_source::WavSourceNode>("audio");
    registry.add::<pcm_source::PcmSourceNode>("audio");
    registry.add::<resample::ResampleNode>("audio");
}
