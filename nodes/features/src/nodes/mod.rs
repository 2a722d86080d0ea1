//! The feature nodes (one file each).

pub mod framer;
pub mod rms_energy;

/// Registers this family's node kinds.
pub fn register(registry: &mut ggflow_core::Registry) {
    registry.add::<framer::Framer>("features");
    registry.add::<rms_energy::RmsEnergy>("features");
}
