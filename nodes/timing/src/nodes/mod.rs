//! The timing nodes (one file each).

pub mod gesture_slots;
pub mod pitch_peaks;
pub mod reference_slots;

/// Registers this family's node kinds (family `timing`).
pub fn register(registry: &mut ggflow_core::Registry) {
    registry.add::<pitch_peaks::PitchPeaksNode>("timing");
    registry.add::<gesture_slots::GestureSlotsNode>("timing");
    registry.add::<reference_slots::ReferenceSlotsNode>("timing");
}

#[cfg(test)]
mod tests {
    #[test]
    fn register_adds_every_kind() {
        let mut registry = ggflow_core::Registry::default();
        super::register(&mut registry);
        assert!(registry.get("pitch_peaks").is_some());
        assert!(registry.get("gesture_slots").is_some());
        assert!(registry.get("reference_slots").is_some());
    }
}
