//! The audio source nodes (one file each).

pub mod wav_source;

/// Registers this family's node kinds.
pub fn register(registry: &mut ggflow_core::Registry) {
    registry.add::<wav_source::WavSource>("audio");
}
