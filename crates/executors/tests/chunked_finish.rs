//! A node that emits its end-of-input output in chunks (`Node::more_to_finish`): every executor
//! calls its `finish` until it has no more, hands each chunk downstream before the next is
//! made (live: within the edges' bounded capacity), and the output is the same under all.

mod common;
use common::resolved;

use std::collections::HashMap;
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, OnceLock};

use ggflow_core::{
    BuildContext, ElementType, Emitter, FeatureFrame, GraphFile, Item, Micros, Node, NodeError, NodeKind, Payload,
    PortSpec, Ports, Rate, Registry, END,
};
use ggflow_executors::batch::{run_batch, ClusterConfig, WorkItem};
use ggflow_executors::inline::run_inline;
use ggflow_executors::live::{run_live, LiveOptions};
use serde::{Deserialize, Serialize};

const CHUNK: u64 = 100;
const CHUNKS: u64 = 30;

/// Per test run (`key`): rows emitted by the chunked node, rows seen downstream, and the most
/// rows that were ever emitted but not yet seen when a chunk was made.
#[derive(Default)]
struct Counters {
    emitted: AtomicU64,
    seen: AtomicU64,
    most_in_flight: AtomicU64,
    finish_calls: AtomicU64,
}

fn counters(key: &str) -> Arc<Counters> {
    static ALL: OnceLock<Mutex<HashMap<String, Arc<Counters>>>> = OnceLock::new();
    let mut all = ALL.get_or_init(Default::default).lock().unwrap_or_else(|e| e.into_inner());
    Arc::clone(all.entry(key.to_string()).or_default())
}

#[derive(Debug, Clone, Default, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
struct KeyParams {
    key: String,
}

/// Ignores its input; at the end emits CHUNKS × CHUNK rows, CHUNK per `finish` call.
struct AtTheEnd {
    counters: Arc<Counters>,
    columns: Arc<[String]>,
    next: u64,
}

impl NodeKind for AtTheEnd {
    type Params = KeyParams;
    const KIND: &'static str = "at_the_end";
    const DOC: &'static str = "test: rows at the end, in chunks";

    fn ports(_: &Self::Params) -> Ports {
        Ports {
            inputs: vec![PortSpec::new("audio", ElementType::Audio, Rate::AsInput, "")],
            outputs: vec![PortSpec::new("features", ElementType::Features, Rate::Hz(100.0), "")],
        }
    }

    fn latency(_: &Self::Params) -> Micros {
        END
    }

    fn build(params: Self::Params, _: &BuildContext) -> Result<Self, NodeError> {
        Ok(AtTheEnd { counters: counters(&params.key), columns: Arc::from(vec!["k".to_string()]), next: 0 })
    }
}

impl Node for AtTheEnd {
    fn finish(&mut self, out: &mut Emitter) -> Result<(), NodeError> {
        let c = &self.counters;
        c.finish_calls.fetch_add(1, Ordering::SeqCst);
        let in_flight = self.next - c.seen.load(Ordering::SeqCst);
        c.most_in_flight.fetch_max(in_flight, Ordering::SeqCst);
        for k in self.next..(self.next + CHUNK).min(CHUNK * CHUNKS) {
            out.emit(0, k * 10_000, FeatureFrame { columns: Arc::clone(&self.columns), values: vec![k as f32] });
        }
        self.next = (self.next + CHUNK).min(CHUNK * CHUNKS);
        c.emitted.store(self.next, Ordering::SeqCst);
        Ok(())
    }

    fn more_to_finish(&self) -> bool {
        self.next < CHUNK * CHUNKS
    }

    fn output_frontier(&self, _: Micros) -> Option<Micros> {
        Some(self.next * 10_000)
    }
}

/// Counts the rows that reach it and passes them on.
struct Seen {
    counters: Arc<Counters>,
}

impl NodeKind for Seen {
    type Params = KeyParams;
    const KIND: &'static str = "seen";
    const DOC: &'static str = "test: counts rows";

    fn ports(_: &Self::Params) -> Ports {
        let p = || PortSpec::new("features", ElementType::Features, Rate::AsInput, "");
        Ports { inputs: vec![p()], outputs: vec![p()] }
    }

    fn latency(_: &Self::Params) -> Micros {
        0
    }

    fn build(params: Self::Params, _: &BuildContext) -> Result<Self, NodeError> {
        Ok(Seen { counters: counters(&params.key) })
    }
}

impl Node for Seen {
    fn on_item(&mut self, _: usize, item: Item, out: &mut Emitter) -> Result<(), NodeError> {
        self.counters.seen.fetch_add(1, Ordering::SeqCst);
        if let Payload::Features(f) = item.payload {
            out.emit(0, item.time, f);
        }
        Ok(())
    }
}

fn registry() -> Registry {
    let mut registry = Registry::new();
    ggflow_audio::nodes::register(&mut registry);
    ggflow_sinks::nodes::register(&mut registry);
    registry.add::<AtTheEnd>("test");
    registry.add::<Seen>("test");
    registry
}

fn graph(key: &str) -> GraphFile {
    let text = format!(
        r#"Graph(
    args: {{ "input": (), "output": "rows.csv" }},
    nodes: [
        Node(id: "wav", kind: "wav_source", params: (path: "$input", block_ms: 100.0)),
        Node(id: "end", kind: "at_the_end", params: (key: "{key}")),
        Node(id: "seen", kind: "seen", params: (key: "{key}")),
        Node(id: "csv", kind: "csv_sink", params: (path: "$output")),
    ],
    edges: [
        "wav.audio -> end.audio",
        Edge(from: "end.features", to: "seen.features", overflow: Block, capacity: 4),
        "seen.features -> csv.features",
    ],
)"#
    );
    GraphFile::parse("test.ron", &text).unwrap_or_else(|e| panic!("test graph: {e:?}"))
}

fn check(key: &str, output: &Path, most_in_flight: u64) {
    let c = counters(key);
    assert_eq!(c.finish_calls.load(Ordering::SeqCst), CHUNKS, "{key}: one finish call per chunk");
    assert_eq!(c.seen.load(Ordering::SeqCst), CHUNK * CHUNKS, "{key}");
    let in_flight = c.most_in_flight.load(Ordering::SeqCst);
    assert!(in_flight <= most_in_flight, "{key}: {in_flight} rows were emitted but not yet seen");
    let text = std::fs::read_to_string(output).expect("the CSV");
    assert_eq!(text.lines().count() as u64, CHUNK * CHUNKS + 1, "{key}");
    let first = text.lines().nth(1).unwrap_or_default();
    assert_eq!(first, "0,0.0", "{key}");
}

#[test]
fn every_executor_calls_finish_until_the_node_has_no_more_and_passes_each_chunk_on() {
    let dir = tempfile::tempdir().expect("tempdir");
    let input = dir.path().join("in.wav");
    let tone: Vec<i16> = (0..8000).map(|i| ((i % 80) * 100) as i16).collect();
    ggflow_test_support::write_wav(&input, 16_000, 1, &tone);
    let registry = registry();

    // Inline: each chunk goes through the whole graph before the next is made.
    let out = dir.path().join("inline.csv");
    run_inline(&resolved(&graph("inline"), &registry, &input, &out), None).expect("inline run");
    check("inline", &out, CHUNK);
    let inline = std::fs::read(&out).expect("inline output");

    // Live: at most the edge's capacity (4 batches of one chunk each), the one or two taken
    // into the consumer's queue and the one being sent.
    let out = dir.path().join("live.csv");
    run_live(
        &resolved(&graph("live"), &registry, &input, &out),
        &LiveOptions::default(),
        Arc::new(AtomicBool::new(false)),
    )
    .expect("live run");
    check("live", &out, CHUNK * 7);
    assert_eq!(std::fs::read(&out).expect("live output"), inline);

    // Batch: each file's graph runs inline in its worker.
    let out = dir.path().join("batch.csv");
    let graph = graph("batch");
    let registry = Arc::new(registry);
    let item = WorkItem { index: 0, input: input.clone(), output: out.clone(), args: Vec::new() };
    let process = move |item: &WorkItem| {
        run_inline(&resolved(&graph, &registry, &item.input, &item.output), None)
            .map(|r| r.media_seconds)
            .map_err(|e| e.to_string())
    };
    let summary = run_batch(vec![item], &ClusterConfig { workers: 1, processes: None }, process).expect("batch run");
    assert_eq!(summary.done(), 1, "{:?}", summary.outcomes);
    check("batch", &out, CHUNK);
    assert_eq!(std::fs::read(&out).expect("batch output"), inline);
}
