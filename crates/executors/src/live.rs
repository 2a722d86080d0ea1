//! The live executor: one thread per node, bounded crossbeam channels on the edges.
//!
//! Each edge carries batches `(elements, frontier, origin)`. A full edge either blocks its
//! producer (`Block`, the default) or drops its oldest batch and counts it (`DropOldest`); drops
//! are reported at exit, never silent. A sink records end-to-end latency from the instant the
//! source emitted the newest element that reached it. Ctrl-C sets `stop`: sources finish early,
//! the graph drains, and every sink flushes a valid file; the run's outputs are then committed
//! together if [`LiveOptions::commit_on_interrupt`] (a live input), else abandoned. When a node
//! fails, its downstream threads see their channel close without an end-of-stream, and nothing is
//! committed.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Instant;

use crossbeam_channel::{bounded, Receiver, Select, Sender, TrySendError};
use ggflow_core::{Item, Micros, NodeError, NodeHost, Overflow, ResolvedGraph, END};

use crate::inline::build_hosts;
use crate::stats::{EdgeDrops, Latencies, NodeStats, RunReport};
use crate::{guarded, NodePanic, RunError};

struct Batch {
    items: Vec<Item>,
    frontier: Micros,
    /// When the source emitted the newest element behind this batch.
    origin: Option<Instant>,
}

struct EdgeSender {
    tx: Sender<Batch>,
    /// For `DropOldest`: the queue's own receiver, to take the oldest batch out.
    oldest: Option<Receiver<Batch>>,
    /// Set when the consuming thread has ended. `oldest` keeps the channel connected, so
    /// without it a `DropOldest` producer would never learn that its consumer failed and would
    /// run on (forever, on a live input) while the run is already lost.
    consumer_gone: Arc<AtomicBool>,
    dropped_batches: Arc<AtomicU64>,
    dropped_items: Arc<AtomicU64>,
}

impl EdgeSender {
    /// Sends; returns false when the receiver is gone.
    fn send(&self, mut batch: Batch) -> bool {
        let Some(oldest) = &self.oldest else { return self.tx.send(batch).is_ok() };
        if self.consumer_gone.load(Ordering::Acquire) {
            return false;
        }
        loop {
            match self.tx.try_send(batch) {
                Ok(()) => return true,
                Err(TrySendError::Disconnected(_)) => return false,
                Err(TrySendError::Full(back)) => {
                    batch = back;
                    if let Ok(old) = oldest.try_recv() {
                        self.dropped_batches.fetch_add(1, Ordering::Relaxed);
                        self.dropped_items.fetch_add(old.items.len() as u64, Ordering::Relaxed);
                        // The newest frontier still reaches the consumer with the next batch.
                        batch.frontier = batch.frontier.max(old.frontier);
                    }
                }
            }
        }
    }
}

/// Options of a live run.
#[derive(Debug, Clone, Default)]
pub struct LiveOptions {
    /// Pace file sources to real time (otherwise as fast as possible).
    pub realtime: bool,
    /// When the run is interrupted, commit its outputs all the same (a live recording that ends
    /// early is what the user asked for); otherwise an interrupted run writes nothing, as an
    /// offline output cut short would only be wrong.
    pub commit_on_interrupt: bool,
}

/// Held by a consuming thread for each of its input edges; dropping it (the thread ended,
/// also by unwinding) tells the producer, as a closed channel does for `Block` edges.
struct ConsumerAlive(Arc<AtomicBool>);

impl Drop for ConsumerAlive {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Release);
    }
}

enum Exit {
    Finished(NodeStats, Latencies),
    /// Upstream failed: this node stopped without finishing.
    Aborted,
}

/// Runs `graph` with one thread per node until every sink has finished.
pub fn run_live(graph: &ResolvedGraph, options: &LiveOptions, stop: Arc<AtomicBool>) -> Result<RunReport, RunError> {
    let started = Instant::now();
    let group = Arc::new(ggflow_core::CommitGroup::default());
    let hosts = build_hosts(graph, true, options.realtime, Some(&stop), &group)?;
    let mut senders: Vec<Vec<Vec<EdgeSender>>> =
        graph.nodes.iter().map(|n| n.outputs.iter().map(|_| Vec::new()).collect()).collect();
    let mut receivers: Vec<Vec<Option<Receiver<Batch>>>> =
        graph.nodes.iter().map(|n| n.inputs.iter().map(|_| None).collect()).collect();
    let mut alive: Vec<Vec<ConsumerAlive>> = graph.nodes.iter().map(|_| Vec::new()).collect();
    let mut drop_counters = Vec::new();
    for e in &graph.edges {
        let (tx, rx) = bounded(e.capacity);
        let consumer_gone = Arc::new(AtomicBool::new(false));
        alive[e.to_node].push(ConsumerAlive(Arc::clone(&consumer_gone)));
        let batches = Arc::new(AtomicU64::new(0));
        let items = Arc::new(AtomicU64::new(0));
        let oldest = (e.overflow == Overflow::DropOldest).then(|| rx.clone());
        if e.overflow == Overflow::DropOldest {
            let from = &graph.nodes[e.from_node];
            let to = &graph.nodes[e.to_node];
            let name = format!(
                "{}.{} -> {}.{}",
                from.id,
                from.configured.ports.outputs[e.from_port].name,
                to.id,
                to.configured.ports.inputs[e.to_port].name
            );
            drop_counters.push((name, Arc::clone(&batches), Arc::clone(&items)));
        }
        senders[e.from_node][e.from_port].push(EdgeSender {
            tx,
            oldest,
            consumer_gone,
            dropped_batches: batches,
            dropped_items: items,
        });
        receivers[e.to_node][e.to_port] = Some(rx);
    }
    let media = Arc::new(AtomicU64::new(0));
    let results: Vec<Result<Exit, RunError>> = std::thread::scope(|scope| {
        let handles: Vec<_> = hosts
            .into_iter()
            .zip(senders)
            .zip(receivers)
            .zip(alive)
            .enumerate()
            .map(|(i, (((host, outs), ins), alive))| {
                let node = &graph.nodes[i];
                let stop = Arc::clone(&stop);
                let media = Arc::clone(&media);
                std::thread::Builder::new()
                    .name(format!("ggflow:{}", node.id))
                    .spawn_scoped(scope, move || {
                        // Dropped when this thread ends, however it ends.
                        let _alive = alive;
                        // The panic is caught here, in the node's thread, so it reaches the run as
                        // this node's error with its message. Unwinding has dropped the node's
                        // channels by then: downstream sees its inputs close without an end of
                        // stream and aborts, upstream sees its outputs close and stops.
                        guarded(|| run_node(host, ins, outs, &stop, &media))
                            .map_err(|error| RunError::new(graph, i, error))
                    })
                    .expect("spawning a node thread")
            })
            .collect();
        handles
            .into_iter()
            .enumerate()
            .map(|(i, h)| {
                // Only a panic outside the node's own work gets here; it still fails the run.
                h.join().unwrap_or_else(|payload| {
                    Err(RunError::new(graph, i, NodeError::other(NodePanic::from_payload(&*payload))))
                })
            })
            .collect()
    });
    let mut report =
        RunReport { wall: started.elapsed(), interrupted: stop.load(Ordering::Relaxed), ..Default::default() };
    let mut first_error = None;
    for (i, result) in results.into_iter().enumerate() {
        match result {
            Ok(Exit::Finished(mut stats, sink_latency)) => {
                stats.id = graph.nodes[i].id.clone();
                stats.kind = graph.nodes[i].kind.clone();
                report.end_to_end.merge(&sink_latency);
                report.nodes.push(stats);
            }
            Ok(Exit::Aborted) => {}
            Err(e) => {
                first_error.get_or_insert(e);
            }
        }
    }
    if let Some(e) = first_error {
        return Err(e);
    }
    if report.interrupted && !options.commit_on_interrupt {
        group.abandon();
    } else {
        group.commit_all().map_err(|(node, error)| crate::inline::commit_error(graph, &node, error))?;
    }
    report.media_seconds = f64::from_bits(media.load(Ordering::Relaxed));
    report.drops = drop_counters
        .into_iter()
        .map(|(edge, b, i)| EdgeDrops { edge, batches: b.load(Ordering::Relaxed), items: i.load(Ordering::Relaxed) })
        .collect();
    Ok(report)
}

fn run_node(
    mut host: NodeHost,
    inputs: Vec<Option<Receiver<Batch>>>,
    outputs: Vec<Vec<EdgeSender>>,
    stop: &AtomicBool,
    media: &AtomicU64,
) -> Result<Exit, NodeError> {
    let mut stats = NodeStats::default();
    let mut sink_latency = Latencies::default();
    let mut buffers: Vec<Vec<Item>> = outputs.iter().map(|_| Vec::new()).collect();
    let mut sent_frontier: Micros = 0;
    let is_sink = outputs.is_empty();
    let send = |buffers: &mut Vec<Vec<Item>>, frontier: Micros, origin: Option<Instant>, sent: &mut Micros| -> bool {
        let any = buffers.iter().any(|b| !b.is_empty());
        if !any && frontier <= *sent {
            return true;
        }
        *sent = frontier;
        let mut alive = false;
        for (port, items) in buffers.iter_mut().enumerate() {
            let edges = &outputs[port];
            for (k, edge) in edges.iter().enumerate() {
                let batch_items = if k + 1 == edges.len() { std::mem::take(items) } else { items.clone() };
                alive |= edge.send(Batch { items: batch_items, frontier, origin });
            }
            items.clear();
        }
        alive || outputs.iter().all(Vec::is_empty)
    };

    if host.is_source() {
        loop {
            let t0 = Instant::now();
            let frontier =
                if stop.load(Ordering::Relaxed) { host.stop(&mut buffers)? } else { host.produce(&mut buffers)? };
            stats.processing.record(t0.elapsed());
            if let Some(seconds) = host.node().media_seconds() {
                let _ = media.fetch_max(seconds.to_bits(), Ordering::Relaxed);
            }
            if !send(&mut buffers, frontier, Some(Instant::now()), &mut sent_frontier) {
                return Ok(Exit::Aborted);
            }
            if frontier == END {
                return Ok(Exit::Finished(stats, sink_latency));
            }
        }
    }

    let mut open: Vec<Option<&Receiver<Batch>>> = inputs.iter().map(Option::as_ref).collect();
    let mut ended: Vec<bool> = inputs.iter().map(Option::is_none).collect();
    while !host.is_finished() {
        let mut select = Select::new();
        let mut ports = Vec::new();
        for (port, rx) in open.iter().enumerate() {
            if let Some(rx) = rx {
                select.recv(rx);
                ports.push(port);
            }
        }
        if ports.is_empty() {
            // Every input ended: let the node finish, chunk by chunk if it finishes in chunks
            // (the bounded channels hold it back while downstream catches up).
            loop {
                let frontier = host.step(&mut buffers)?;
                let alive = send(&mut buffers, frontier, None, &mut sent_frontier);
                if host.is_finished() {
                    break;
                }
                if !alive {
                    return Ok(Exit::Aborted);
                }
            }
            break;
        }
        let op = select.select();
        let port = ports[op.index()];
        let mut origin = None;
        let Some(rx) = open[port] else { continue };
        match op.recv(rx) {
            Ok(batch) => {
                origin = batch.origin.max(origin);
                let frontier = batch.frontier;
                host.push(port, batch.items, frontier)?;
                if frontier == END {
                    ended[port] = true;
                    open[port] = None;
                }
            }
            Err(_) => {
                if !ended[port] {
                    return Ok(Exit::Aborted);
                }
                open[port] = None;
            }
        }
        // Take what else is already queued before running the node, but at most one more
        // batch per input: a step's output is then about one input batch's worth, so a batch
        // sent on is never much larger than one received, and an edge's capacity (in batches)
        // bounds the memory it holds. Taking all that is queued made a node that had fallen
        // behind send the output of a whole channel as one batch, the next node the output
        // of a channel of those, and so on: a run's memory grew with its input until the
        // channels were full (a 10-minute file, 52 MB for the RMS graph; 1 minute, 15 MB).
        for (p, slot) in open.iter_mut().enumerate() {
            let Some(rx) = *slot else { continue };
            if let Ok(batch) = rx.try_recv() {
                origin = batch.origin.max(origin);
                let frontier = batch.frontier;
                host.push(p, batch.items, frontier)?;
                if frontier == END {
                    ended[p] = true;
                    *slot = None;
                }
            }
        }
        let t0 = Instant::now();
        let frontier = host.step(&mut buffers)?;
        stats.processing.record(t0.elapsed());
        // The last step of a sink flushes and syncs its file; that is not stream latency.
        if is_sink && !host.is_finished() {
            if let Some(origin) = origin {
                sink_latency.record(origin.elapsed());
            }
        }
        if let Some(seconds) = host.node().media_seconds() {
            let _ = media.fetch_max(seconds.to_bits(), Ordering::Relaxed);
        }
        if !send(&mut buffers, frontier, origin, &mut sent_frontier) {
            return Ok(Exit::Aborted);
        }
    }
    Ok(Exit::Finished(stats, sink_latency))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drop_oldest_counts_what_it_drops_and_keeps_the_newest_frontier() {
        let (tx, rx) = bounded(2);
        let sender = EdgeSender {
            tx,
            oldest: Some(rx.clone()),
            consumer_gone: Arc::new(AtomicBool::new(false)),
            dropped_batches: Arc::new(AtomicU64::new(0)),
            dropped_items: Arc::new(AtomicU64::new(0)),
        };
        for f in 1..=5u64 {
            let items = vec![Item::new(f, ggflow_core::PitchPeak { value: 0.0, prominence: 0.0 }); 3];
            assert!(sender.send(Batch { items, frontier: f, origin: None }));
        }
        assert_eq!(sender.dropped_batches.load(Ordering::Relaxed), 3);
        assert_eq!(sender.dropped_items.load(Ordering::Relaxed), 9);
        let kept: Vec<Micros> = rx.try_iter().map(|b| b.frontier).collect();
        assert_eq!(kept, vec![4, 5]);
    }

    #[test]
    fn block_loses_nothing() {
        let (tx, rx) = bounded(1);
        let sender = EdgeSender {
            tx,
            oldest: None,
            consumer_gone: Default::default(),
            dropped_batches: Default::default(),
            dropped_items: Default::default(),
        };
        let consumer = std::thread::spawn(move || rx.iter().map(|b: Batch| b.frontier).collect::<Vec<_>>());
        for f in 0..100 {
            assert!(sender.send(Batch { items: Vec::new(), frontier: f, origin: None }));
        }
        drop(sender);
        assert_eq!(consumer.join().unwrap(), (0..100).collect::<Vec<_>>());
    }

    #[test]
    fn drop_oldest_stops_sending_once_its_consumer_is_gone() {
        let (tx, rx) = bounded(2);
        let consumer_gone = Arc::new(AtomicBool::new(false));
        let sender = EdgeSender {
            tx,
            oldest: Some(rx.clone()),
            consumer_gone: Arc::clone(&consumer_gone),
            dropped_batches: Default::default(),
            dropped_items: Default::default(),
        };
        let consumer = ConsumerAlive(consumer_gone);
        assert!(sender.send(Batch { items: Vec::new(), frontier: 1, origin: None }));
        drop(consumer);
        drop(rx);
        assert!(!sender.send(Batch { items: Vec::new(), frontier: 2, origin: None }));
    }
}
