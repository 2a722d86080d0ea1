//! ggflow's executors. Both run nodes only through [`ggflow_core::NodeHost`], so a graph gives
//! byte-identical output under either.
//!
//! - [`live`]: one thread per node, bounded crossbeam channels with a per-edge overflow policy,
//!   latency measured per node and end to end, clean stop on Ctrl-C.
//! - [`batch`]: timely dataflow distributes input files over worker threads (and processes);
//!   each file's graph runs in its worker's thread with the [`inline`] scheduler.
//! - [`inline`]: the whole graph in the calling thread, in topological order.

pub mod batch;
pub mod inline;
pub mod live;
pub mod stats;

use ggflow_core::{NodeError, ResolvedGraph};

/// A node failed; the run stopped. Shown as `INPUT: node `id` (kind): error`, the input file
/// left out where the node's message already names it.
#[derive(Debug, thiserror::Error)]
pub struct RunError {
    pub node: String,
    pub kind: String,
    /// The graph's `input` argument, if it has one.
    pub input: Option<String>,
    pub error: NodeError,
}

impl RunError {
    /// Node `index` of `graph` failed with `error`.
    pub fn new(graph: &ResolvedGraph, index: usize, error: NodeError) -> Self {
        let node = &graph.nodes[index];
        RunError { node: node.id.clone(), kind: node.kind.clone(), input: graph.args.get("input").cloned(), error }
    }
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let message = self.error.to_string();
        match &self.input {
            Some(input) if !input.is_empty() && !message.contains(input.as_str()) => write!(f, "{input}: ")?,
            _ => {}
        }
        write!(f, "node `{}` ({}): {message}", self.node, self.kind)
    }
}
