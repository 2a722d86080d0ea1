//! The prediction nodes (one file each).

pub mod learned_predictor;
pub mod prosody_predictor;

/// Registers this family's node kinds (family `prediction`).
pub fn register(registry: &mut ggflow_core::Registry) {
    registry.add::<prosody_predictor::ProsodyPredictorNode>("prediction");
    registry.add::<learned_predictor::LearnedPredictorNode>("prediction");
}
