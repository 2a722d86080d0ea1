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
    registry.add::<framer::Framer>("features");
    registry.add::<rms_energy::RmsEnergy>("features");
    registry.add::<spectral_lld::SpectralLld>("features");
    registry.add::<voice_lld::VoiceLld>("features");
    registry.add::<merge_features::MergeFeatures>("features");
    registry.add::<praat_pitch::PraatPitchNode>("features");
}
