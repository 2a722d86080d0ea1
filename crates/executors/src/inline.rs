//! The whole graph in the calling thread: sources produce a chunk, then every node runs once in
//! topological order; repeat until every node has finished.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use ggflow_core::{BuildContext, CommitGroup, Item, NodeHost, ResolvedGraph};

use crate::stats::{NodeStats, RunReport};
use crate::{guarded, RunError};

/// Builds every node of `graph` (in graph order) and wraps it in a host.
pub(crate) fn build_hosts(
    graph: &ResolvedGraph,
    live: bool,
    realtime: bool,
    stop: Option<&Arc<AtomicBool>>,
    outputs: &Arc<CommitGroup>,
) -> Result<Vec<NodeHost>, RunError> {
    graph
        .nodes
        .iter()
        .enumerate()
        .map(|(i, n)| {
            let ctx = BuildContext {
                node_id: n.id.clone(),
                live,
                realtime,
                stop: stop.cloned(),
                outputs: Some(Arc::clone(outputs)),
            };
            // Building runs the node's own code (opening files, loading models), so it may panic.
            let mut host = guarded(|| Ok(NodeHost::new(n.configured.build(&ctx)?, &n.configured)))
                .map_err(|error| RunError::new(graph, i, error))?;
            for (port, edge) in n.inputs.iter().enumerate() {
                if edge.is_none() {
                    host.close(port);
                }
            }
            Ok(host)
        })
        .collect()
}

/// Runs `graph` to completion in this thread; its outputs are committed together at the end.
/// `stop` (Ctrl-C) ends the sources early; the rest of the graph still drains, and the outputs
/// are abandoned: an offline run cut short writes nothing.
pub fn run_inline(graph: &ResolvedGraph, stop: Option<&AtomicBool>) -> Result<RunReport, RunError> {
    let started = Instant::now();
    let group = Arc::new(CommitGroup::default());
    let mut hosts = build_hosts(graph, false, false, None, &group)?;
    let mut outputs: Vec<Vec<Vec<Item>>> =
        graph.nodes.iter().map(|n| n.configured.ports.outputs.iter().map(|_| Vec::new()).collect()).collect();
    let mut stats: Vec<NodeStats> = graph
        .nodes
        .iter()
        .map(|n| NodeStats { id: n.id.clone(), kind: n.kind.clone(), ..Default::default() })
        .collect();
    let fail = |i: usize, error| RunError::new(graph, i, error);
    let mut interrupted = false;
    while hosts.iter().any(|h| !h.is_finished()) {
        let stopping = stop.is_some_and(|s| s.load(Ordering::Relaxed));
        for &i in &graph.order {
            if hosts[i].is_finished() {
                continue;
            }
            let t0 = Instant::now();
            // A panic here is node `i`'s: caught now, it fails the run with the node's name
            // instead of unwinding through the caller (a batch worker, which it would take down).
            let frontier = guarded(|| {
                if hosts[i].is_source() {
                    if stopping {
                        interrupted = true;
                        hosts[i].stop(&mut outputs[i])
                    } else {
                        hosts[i].produce(&mut outputs[i])
                    }
                } else {
                    hosts[i].step(&mut outputs[i])
                }
            })
            .map_err(|e| fail(i, e))?;
            stats[i].processing.record(t0.elapsed());
            for (port, items) in outputs[i].iter_mut().enumerate() {
                let edges = &graph.nodes[i].outputs[port];
                for (k, &e) in edges.iter().enumerate() {
                    let edge = graph.edges[e];
                    let batch: Vec<Item> = if k + 1 == edges.len() { std::mem::take(items) } else { items.clone() };
                    guarded(|| hosts[edge.to_node].push(edge.to_port, batch, frontier))
                        .map_err(|err| fail(edge.to_node, err))?;
                }
                items.clear();
            }
        }
    }
    let media_seconds = graph
        .nodes
        .iter()
        .zip(&hosts)
        .filter(|(n, _)| n.configured.ports.inputs.is_empty())
        .filter_map(|(_, h)| h.node().media_seconds())
        .fold(0.0, f64::max);
    // Dropped nodes have handed their files over; an error above returned before this, so the
    // group is dropped with its temporaries and nothing is committed.
    drop(hosts);
    if interrupted {
        group.abandon();
    } else {
        group.commit_all().map_err(|(node, error)| commit_error(graph, &node, error))?;
    }
    Ok(RunReport { nodes: stats, media_seconds, wall: started.elapsed(), interrupted, ..Default::default() })
}

/// A commit failure, as the failure of the node whose file it was.
pub(crate) fn commit_error(graph: &ResolvedGraph, node: &str, error: ggflow_core::NodeError) -> RunError {
    match graph.nodes.iter().position(|n| n.id == node) {
        Some(i) => RunError::new(graph, i, error),
        None => {
            RunError { node: node.to_string(), kind: String::new(), input: graph.args.get("input").cloned(), error }
        }
    }
}
