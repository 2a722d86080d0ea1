//! The ggflow graph model.
//!
//! - [`stream`]: element types on edges; [`time`]: timestamps (integer microseconds).
//! - [`node`]: the one node API every executor runs; [`registry`]: node kinds by name.
//! - [`graph`]: RON graph files; [`validate`]: checking a graph before it runs, and its latency.
//! - [`host`]: input ordering and frontier tracking, shared by the executors.
//! - [`lookahead`]: bounded lookahead for live runs, and its share per gesture stage.
//! - [`atomic`]: output files that only appear complete.
//! - [`spill`]: values kept in an anonymous temporary file instead of memory.

pub mod atomic;
pub mod checksum;
pub mod graph;
pub mod host;
pub mod lookahead;
pub mod node;
mod queue;
pub mod registry;
pub mod rng;
pub mod ron_spanned;
pub mod spill;
pub mod stream;
pub mod time;
pub mod validate;

pub use atomic::{remove_pending, replace_protected_files, AtomicFile, CommitGroup, Committer};
pub use checksum::Fnv1a;
pub use graph::{Diagnostic, GraphFile, Overflow};
pub use host::NodeHost;
pub use lookahead::{GestureBudget, Lookahead};
pub use node::{BuildContext, Emitter, Node, NodeError, NodeKind, PortSpec, Ports, Produced};
pub use registry::{Configured, NodeDescriptor, NodeFactory, ParamInfo, Registry};
pub use spill::{Spill, SpillError, SpillValue};
pub use stream::*;
pub use time::{Micros, END};
pub use validate::{resolve, ArgValues, ResolvedGraph};
