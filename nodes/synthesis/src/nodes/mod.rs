//! The synthesis nodes (one file each).

pub mod transition_synth;

/// Registers this family's node kinds (family `synthesis`).
pub fn register(registry: &mut ggflow_core::Registry) {
    registry.add::<transition_synth::TransitionSynthNode>("synthesis");
}
