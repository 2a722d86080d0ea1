//! The motion nodes (one file each).

pub mod bvh_sink;
pub mod bvh_source;
pub mod gesture_db_sink;

/// Registers this family's node kinds.
pub fn register(registry: &mut ggflow_core::Registry) {
    registry.add::<bvh_source::BvhSourceNode>("motion");
    registry.add::<bvh_sink::BvhSinkNode>("motion");
    registry.add::<gesture_db_sink::GestureDbSinkNode>("motion");
}
