//! Sink nodes: where streams leave the graph (CSV, timeline JSON, the live stream).

pub mod nodes;
