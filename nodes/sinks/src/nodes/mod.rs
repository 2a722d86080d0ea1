//! The sink nodes (one file each): where streams leave the graph.

pub mod csv_sink;
mod live;
pub mod live_sink;
pub mod timeline_sink;

/// Registers this family's node kinds.
pub fn register(registry: &mut ggflow_core::Registry) {
    registry.add::<csv_sink::CsvSinkNode>("sinks");
    registry.add::<live_sink::LiveSinkNode>("sinks");
    registry.add::<timeline_sink::TimelineSinkNode>("sinks");
}
