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

use ggflow_core::NodeError;

/// A node failed; the run stopped.
#[derive(Debug, thiserror::Error)]
#[error("node `{node}` ({kind}): {error}")]
pub struct RunError {
    pub node: String,
    pub kind: String,
    pub error: NodeError,
}
