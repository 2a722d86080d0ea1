//! Sink nodes: where streams leave the graph.

pub mod bvh_sink;
pub mod csv_sink;
pub mod timeline_sink;

/// Registers this family's node kinds.
pub fn register(registry: &mut ggflow_core::Registry) {
    registry.add::<csv_sink::CsvSink>("sinks");
    registry.add::<bvh_sink::BvhSink>("sinks");
    registry.add::<timeline_sink::TimelineSink>("sinks");
}
