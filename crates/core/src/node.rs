//! The node API: what a node declares (its kind, parameters, ports, latency) and what it does.
//!
//! A node is written once against [`Node`] and runs unchanged under every executor. The
//! executor delivers each node its input elements **in timestamp order across all inputs**
//! (ties broken by port number) and tells it when time has advanced ([`Node::on_frontier`]), so a
//! node's output is a pure function of its inputs, whatever thread scheduling happened.

use std::fmt;

use schemars::JsonSchema;
use serde::de::DeserializeOwned;
use serde::Serialize;

use crate::stream::{ElementType, Item, Payload, Rate};
use crate::time::{Micros, END};

/// One input or output port.
#[derive(Debug, Clone, PartialEq)]
pub struct PortSpec {
    pub name: &'static str,
    pub element: ElementType,
    pub rate: Rate,
    pub doc: &'static str,
    /// An optional input may be left unconnected.
    pub optional: bool,
}

impl PortSpec {
    pub fn new(name: &'static str, element: ElementType, rate: Rate, doc: &'static str) -> Self {
        PortSpec { name, element, rate, doc, optional: false }
    }

    pub fn optional(mut self) -> Self {
        self.optional = true;
        self
    }
}

/// A node's ports, fixed once its parameters are known.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Ports {
    pub inputs: Vec<PortSpec>,
    pub outputs: Vec<PortSpec>,
}

impl Ports {
    pub fn input_index(&self, name: &str) -> Option<usize> {
        self.inputs.iter().position(|p| p.name == name)
    }

    pub fn output_index(&self, name: &str) -> Option<usize> {
        self.outputs.iter().position(|p| p.name == name)
    }
}

/// Describes a node kind to the registry: its name, parameters, ports, latency, and how to build it.
///
/// `Params` is a serde struct with defaults (`#[serde(default, deny_unknown_fields)]`) and doc
/// comments; its JSON schema (from `schemars`) gives `ggflow nodes` the types, defaults and docs,
/// and the validator the ranges (`#[schemars(range(min = .., max = ..))]`).
pub trait NodeKind: Node + Sized + 'static {
    type Params: Serialize + DeserializeOwned + JsonSchema + Default + Clone + Send + Sync + 'static;

    /// The name graphs use in `kind: "..."`.
    const KIND: &'static str;
    /// One line on what the node does.
    const DOC: &'static str;
    /// For sinks that write a file: its extension (`csv`), used to name batch outputs.
    const OUTPUT_EXTENSION: Option<&'static str> = None;
    /// For sources that read files: the extensions a batch run picks from an input directory.
    const INPUT_EXTENSIONS: &'static [&'static str] = &[];

    fn ports(params: &Self::Params) -> Ports;

    /// Algorithmic latency: how much input past time `t` the node needs before emitting what
    /// concerns `t`. The engine holds the node to it: after each step its output frontier is at
    /// least the input frontier minus this, and an element emitted earlier stops the run.
    fn latency(params: &Self::Params) -> Micros;

    /// Checks beyond the schema's types and ranges: `(parameter, message)` for each problem.
    fn check(_params: &Self::Params) -> Vec<(&'static str, String)> {
        Vec::new()
    }

    fn build(params: Self::Params, ctx: &BuildContext) -> Result<Self, NodeError>;
}

/// What a node learns about its place in the run when it is built.
#[derive(Debug, Clone, Default)]
pub struct BuildContext {
    /// The node's id in the graph.
    pub node_id: String,
    /// True under the live executor (sources may pace themselves or read a device).
    pub live: bool,
    /// Pace file sources to real time (live executor only).
    pub realtime: bool,
    /// Set once the run is asked to stop early (Ctrl-C), so that a sink can say its output ends
    /// early; `None` where nothing can stop the run.
    pub stop: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
    /// The run's output files, committed together by the executor when the run succeeds; `None`
    /// where a sink commits its file itself (a node built alone, in a test).
    pub outputs: Option<std::sync::Arc<crate::atomic::CommitGroup>>,
}

impl BuildContext {
    /// How this node's output files are committed: with the run's other outputs.
    pub fn committer(&self) -> crate::atomic::Committer {
        crate::atomic::Committer::new(self.outputs.clone(), &self.node_id)
    }
}

/// What a source reports after [`Node::produce`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Produced {
    /// More may come; call again.
    More,
    /// The source is exhausted.
    Done,
}

/// The behaviour of a node. Every method has a default so a node implements only what it uses.
pub trait Node: Send {
    /// One element on input `port`. Elements arrive in `(time, port)` order.
    fn on_item(&mut self, port: usize, item: Item, out: &mut Emitter) -> Result<(), NodeError> {
        let _ = (port, item, out);
        Ok(())
    }

    /// No element earlier than `frontier` will arrive on any input.
    fn on_frontier(&mut self, frontier: Micros, out: &mut Emitter) -> Result<(), NodeError> {
        let _ = (frontier, out);
        Ok(())
    }

    /// Every input has ended: emit what is left, flush and close files.
    ///
    /// A node with much to emit at the end (a whole utterance's rows) may emit it in bounded
    /// chunks, so that the rows do not all sit in memory at once: it emits one chunk and returns
    /// true from [`more_to_finish`](Self::more_to_finish); every executor then hands that chunk
    /// downstream and calls `finish` again, until `more_to_finish` is false. Between calls the
    /// node's output frontier is what [`output_frontier`](Self::output_frontier) says (given
    /// [`END`]), or stays where it was. Sources emit through [`produce`](Self::produce) and are
    /// finished once.
    fn finish(&mut self, out: &mut Emitter) -> Result<(), NodeError> {
        let _ = out;
        Ok(())
    }

    /// After [`finish`](Self::finish): whether it has more to emit and wants to be called
    /// again. By default a node finishes in one call.
    fn more_to_finish(&self) -> bool {
        false
    }

    /// Sources only: emit the next chunk of elements (a bounded amount) and advance time.
    fn produce(&mut self, out: &mut Emitter) -> Result<Produced, NodeError> {
        let _ = out;
        Ok(Produced::Done)
    }

    /// The earliest time this node may still emit, given its input frontier. `None` keeps the
    /// default: the input frontier minus the declared latency.
    fn output_frontier(&self, input_frontier: Micros) -> Option<Micros> {
        let _ = input_frontier;
        None
    }

    /// For nodes that know it (sources, sinks): seconds of input audio handled so far, for
    /// progress reports.
    fn media_seconds(&self) -> Option<f64> {
        None
    }
}

/// Where a node puts its output elements.
#[derive(Debug)]
pub struct Emitter {
    outputs: Vec<Vec<Item>>,
    types: Vec<ElementType>,
    advanced: Micros,
    /// The first port emitted on that the node does not have: a contract error at the next take.
    missing_port: Option<usize>,
}

impl Emitter {
    pub fn new(types: Vec<ElementType>) -> Self {
        Emitter { outputs: types.iter().map(|_| Vec::new()).collect(), types, advanced: 0, missing_port: None }
    }

    /// Emits `item` on output `port`. Items on a port must be in non-decreasing time order, and
    /// the port must exist: emitting on one the node does not declare is a contract error (the
    /// next [`Emitter::take`] returns it), never a silent drop.
    pub fn emit(&mut self, port: usize, time: Micros, payload: impl Into<Payload>) {
        match self.outputs.get_mut(port) {
            Some(items) => items.push(Item { time, payload: payload.into() }),
            None => {
                self.missing_port.get_or_insert(port);
            }
        }
    }

    /// Sources: promise that nothing earlier than `time` will be emitted any more.
    pub fn advance_to(&mut self, time: Micros) {
        self.advanced = self.advanced.max(time);
    }

    /// The time passed to [`Emitter::advance_to`], for executors.
    pub fn advanced(&self) -> Micros {
        self.advanced
    }

    /// Takes the items emitted on `port` since the last call, checking their types.
    pub fn take(&mut self, port: usize, into: &mut Vec<Item>) -> Result<(), NodeError> {
        if let Some(missing) = self.missing_port {
            return Err(NodeError::Bug(format!(
                "emitted on output {missing}, which does not exist (the node declares {} output{})",
                self.outputs.len(),
                if self.outputs.len() == 1 { "" } else { "s" }
            )));
        }
        let Some(items) = self.outputs.get_mut(port) else { return Ok(()) };
        if let Some(bad) = items.iter().find(|i| i.payload.element_type() != self.types[port]) {
            return Err(NodeError::Bug(format!(
                "emitted {} on output {port}, which carries {}",
                bad.payload.element_type(),
                self.types[port]
            )));
        }
        into.append(items);
        Ok(())
    }

    pub(crate) fn finish_all(&mut self) {
        self.advanced = END;
    }
}

/// An error from a node. Libraries give typed errors; nodes wrap them here and the executor adds
/// the node id and the input file.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// The input data is wrong (a bad file, a malformed stream).
    #[error("{0}")]
    Input(String),
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io { path: String, source: std::io::Error },
    /// A node broke the node contract (wrong element type, time going backwards).
    #[error("internal error: {0}")]
    Bug(String),
    /// Any other error from a library.
    #[error(transparent)]
    Other(Box<dyn std::error::Error + Send + Sync>),
}

impl NodeError {
    pub fn input(message: impl fmt::Display) -> Self {
        NodeError::Input(message.to_string())
    }

    pub fn io(path: impl AsRef<std::path::Path>, source: std::io::Error) -> Self {
        NodeError::Io { path: path.as_ref().display().to_string(), source }
    }

    pub fn other(error: impl std::error::Error + Send + Sync + 'static) -> Self {
        NodeError::Other(Box::new(error))
    }
}
