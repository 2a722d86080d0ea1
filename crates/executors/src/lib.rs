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

use std::any::Any;
use std::panic::{catch_unwind, AssertUnwindSafe};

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

/// A node panicked. The executors catch the panic in the thread where it happens, so that it
/// fails the run (live) or the file (batch) like any other node error instead of aborting the
/// process. It reaches [`RunError::error`] as [`NodeError::Other`], where callers can downcast it.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("panicked: {message}")]
pub struct NodePanic {
    /// The panic's message, or a note that its payload was not text.
    pub message: String,
}

impl NodePanic {
    /// Reads the message out of a payload from [`std::panic::catch_unwind`] or a thread join.
    pub fn from_payload(payload: &(dyn Any + Send)) -> Self {
        // `panic!("literal")` carries a `&str`, `panic!("{x}")` a `String`; `panic_any` anything.
        let message = if let Some(text) = payload.downcast_ref::<&str>() {
            (*text).to_string()
        } else if let Some(text) = payload.downcast_ref::<String>() {
            text.clone()
        } else {
            "a panic with a non-text payload".to_string()
        };
        NodePanic { message }
    }
}

/// Runs one call into a node (or its host), turning a panic into a [`NodePanic`] error.
/// Unwind safety is asserted because whoever gets the error drops the node: nothing observes
/// the state the panic left behind.
pub(crate) fn guarded<T>(call: impl FnOnce() -> Result<T, NodeError>) -> Result<T, NodeError> {
    catch_unwind(AssertUnwindSafe(call))
        .unwrap_or_else(|payload| Err(NodeError::other(NodePanic::from_payload(&*payload))))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panic_becomes_an_error_with_its_message() {
        let literal = guarded::<()>(|| panic!("literal text"));
        assert_eq!(literal.map_err(|e| e.to_string()), Err("panicked: literal text".to_string()));
        let n = 7;
        let formatted = guarded::<()>(|| panic!("formatted {n}"));
        assert_eq!(formatted.map_err(|e| e.to_string()), Err("panicked: formatted 7".to_string()));
        let opaque = guarded::<()>(|| std::panic::panic_any(42_u32));
        assert_eq!(opaque.map_err(|e| e.to_string()), Err("panicked: a panic with a non-text payload".to_string()));
        assert_eq!(guarded(|| Ok(3)).ok(), Some(3));
    }

    #[test]
    fn the_panic_can_be_told_apart_from_other_errors() {
        let Err(NodeError::Other(error)) = guarded::<()>(|| panic!("boom")) else { panic!("not an Other error") };
        assert_eq!(error.downcast_ref::<NodePanic>(), Some(&NodePanic { message: "boom".to_string() }));
    }
}
