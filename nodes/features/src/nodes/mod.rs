//! The feature nodes (one file each).

pub mod framer;
pub mod merge_features;
pub mod praat_pitch;
pub mod rms_energy;
mod smooth;
pub mod spectral_lld;
pub mod voice_lld;

/// Registers this family's node kinds.
pub fn register(registry: &mut ggflow_core::Registry) {
    registry.add::<framer::FramerNode>("features");
    registry.add::<rms_energy::RmsEnergyNode>("features");
    registry.add::<spectral_lld::SpectralLldNode>("features");
    registry.add::<voice_lld::VoiceLldNode>("features");
    registry.add::<merge_features::MergeFeaturesNode>("features");
    registry.add::<praat_pitch::PraatPitchNode>("features");
}
