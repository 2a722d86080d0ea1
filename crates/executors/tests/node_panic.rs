//! A node that panics fails the run (live) or its file (batch) with an error naming the node,
//! the input and the panic's message; nothing downstream commits its output, no thread is left
//! running, and under the batch executor the other files still complete.

mod common;
use common::resolved;

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::{mpsc, Arc};
use std::time::Duration;

use ggflow_core::time::ms;
use ggflow_core::{
    AudioBlock, BuildContext, ElementType, Emitter, GraphFile, Item, Micros, Node, NodeError, NodeKind, Payload,
    PortSpec, Ports, Produced, Rate, Registry, ResolvedGraph,
};
use ggflow_executors::batch::{run_batch, ClusterConfig, Status, WorkItem};
use ggflow_executors::inline::run_inline;
use ggflow_executors::live::{run_live, LiveOptions};
use ggflow_executors::{NodePanic, RunError};
use ggflow_test_support::pcm16;
use serde::{Deserialize, Serialize};

const PANIC_MESSAGE: &str = "deliberate test panic";

#[derive(Debug, Clone, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
struct PanicAfterParams {
    /// Panic on the first audio block that starts at or after this time.
    after_ms: f64,
    /// Panic while being built instead.
    at_build: bool,
}

impl Default for PanicAfterParams {
    fn default() -> Self {
        PanicAfterParams { after_ms: 1000.0, at_build: false }
    }
}

/// Passes audio through unchanged until its input time reaches `after_ms`, then panics.
struct PanicAfter {
    after: Micros,
}

impl NodeKind for PanicAfter {
    type Params = PanicAfterParams;
    const KIND: &'static str = "panic_after";
    const DOC: &'static str = "test: passes audio through, panics past a time";

    fn ports(_: &Self::Params) -> Ports {
        Ports {
            inputs: vec![PortSpec::new("audio", ElementType::Audio, Rate::AsInput, "")],
            outputs: vec![PortSpec::new("audio", ElementType::Audio, Rate::AsInput, "")],
        }
    }

    fn latency(_: &Self::Params) -> Micros {
        0
    }

    fn build(params: Self::Params, _: &BuildContext) -> Result<Self, NodeError> {
        if params.at_build {
            panic!("{PANIC_MESSAGE} while building");
        }
        Ok(PanicAfter { after: ms(params.after_ms) })
    }
}

impl Node for PanicAfter {
    fn on_item(&mut self, _port: usize, item: Item, out: &mut Emitter) -> Result<(), NodeError> {
        if item.time >= self.after {
            panic!("{PANIC_MESSAGE} at {} µs", item.time);
        }
        out.emit(0, item.time, item.payload);
        Ok(())
    }
}

#[derive(Debug, Clone, Default, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
struct NoParams {}

/// A source that never ends by itself (like a microphone): 10 ms blocks of silence at 16 kHz.
struct EndlessSource {
    next: u64,
}

impl NodeKind for EndlessSource {
    type Params = NoParams;
    const KIND: &'static str = "endless_source";
    const DOC: &'static str = "test: silence, forever";

    fn ports(_: &Self::Params) -> Ports {
        Ports { inputs: vec![], outputs: vec![PortSpec::new("audio", ElementType::Audio, Rate::AsInput, "")] }
    }

    fn latency(_: &Self::Params) -> Micros {
        0
    }

    fn build(_: Self::Params, _: &BuildContext) -> Result<Self, NodeError> {
        Ok(EndlessSource { next: 0 })
    }
}

impl Node for EndlessSource {
    fn produce(&mut self, out: &mut Emitter) -> Result<Produced, NodeError> {
        const RATE: u32 = 16_000;
        const BLOCK: u64 = 160;
        let time = ggflow_core::time::sample_time(self.next, f64::from(RATE));
        let samples = vec![0.0; BLOCK as usize];
        out.emit(
            0,
            time,
            Payload::Audio(AudioBlock { sample_rate: RATE, channels: 1, first_sample: self.next, samples }),
        );
        self.next += BLOCK;
        out.advance_to(ggflow_core::time::sample_time(self.next, f64::from(RATE)));
        Ok(Produced::More)
    }
}

fn registry() -> Registry {
    let mut registry = Registry::new();
    ggflow_audio::nodes::register(&mut registry);
    ggflow_features::nodes::register(&mut registry);
    ggflow_sinks::nodes::register(&mut registry);
    registry.add::<PanicAfter>("test");
    registry.add::<EndlessSource>("test");
    registry
}

#[derive(Clone, Copy)]
enum Source {
    Wav,
    Endless,
}

/// WAV → panic_after → framer → rms_energy → CSV. The sink is listed first so that it is built
/// (its temporary file created) before the panicking node, whatever the test makes it do.
fn graph(source: Source, panic_params: &str, overflow: &str) -> GraphFile {
    let source = match source {
        Source::Wav => r#"kind: "wav_source", params: (path: "$input", block_ms: 100.0)"#,
        Source::Endless => r#"kind: "endless_source""#,
    };
    let text = format!(
        r#"Graph(
    args: {{ "input": (), "output": "energy.csv" }},
    nodes: [
        Node(id: "csv", kind: "csv_sink", params: (path: "$output")),
        Node(id: "wav", {source}),
        Node(id: "boom", kind: "panic_after", params: ({panic_params})),
        Node(id: "frames", kind: "framer", params: (window_ms: 25.0, step_ms: 10.0)),
        Node(id: "energy", kind: "rms_energy", params: (db: true)),
    ],
    edges: [
        Edge(from: "wav.audio", to: "boom.audio", overflow: {overflow}, capacity: 4),
        "boom.audio -> frames.audio",
        "frames.frames -> energy.frames",
        "energy.features -> csv.features",
    ],
)"#
    );
    GraphFile::parse("test.ron", &text).unwrap_or_else(|e| panic!("test graph: {e:?}"))
}

fn write_wav(path: &Path, seconds: f32) {
    let rate = 16_000;
    let tone: Vec<i16> = (0..(seconds * rate as f32) as usize)
        .map(|i| pcm16((2.0 * std::f32::consts::PI * 220.0 * i as f32 / rate as f32).sin() * 0.5))
        .collect();
    ggflow_test_support::write_wav(path, rate, 1, &tone);
}

fn names_in(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .expect("read dir")
        .map(|e| e.expect("dir entry").file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

fn assert_is_the_panic(error: &RunError, input: &Path) {
    assert_eq!(error.node, "boom");
    assert_eq!(error.kind, "panic_after");
    let NodeError::Other(inner) = &error.error else { panic!("not a panic error: {error}") };
    let panic = inner.downcast_ref::<NodePanic>().unwrap_or_else(|| panic!("not a NodePanic: {error}"));
    assert!(panic.message.contains(PANIC_MESSAGE), "{panic:?}");
    let shown = error.to_string();
    assert!(shown.contains(&input.display().to_string()), "{shown}");
    assert!(shown.contains("node `boom` (panic_after): panicked: deliberate test panic"), "{shown}");
}

/// Runs `graph` live in another thread, so that a hang fails the test instead of blocking it.
fn run_live_within(graph: ResolvedGraph, limit: Duration) -> Result<ggflow_executors::stats::RunReport, RunError> {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(run_live(&graph, &LiveOptions::default(), Arc::new(AtomicBool::new(false))));
    });
    rx.recv_timeout(limit).unwrap_or_else(|_| panic!("the live run did not end within {limit:?}"))
}

#[test]
fn live_a_panicking_node_fails_the_run_and_nothing_downstream_commits() {
    let dir = tempfile::tempdir().expect("tempdir");
    let input = dir.path().join("long.wav");
    write_wav(&input, 1.5);
    let out_dir = dir.path().join("out");
    std::fs::create_dir(&out_dir).expect("out dir");
    let output = out_dir.join("energy.csv");
    let registry = registry();
    let graph = resolved(&graph(Source::Wav, "after_ms: 1000.0", "Block"), &registry, &input, &output);
    let error = run_live_within(graph, Duration::from_secs(60)).expect_err("the run must fail");
    assert_is_the_panic(&error, &input);
    assert!(error.to_string().contains("at 1000000 µs"), "{error}");
    // Neither the output nor the sink's temporary file is left behind.
    assert_eq!(names_in(&out_dir), Vec::<String>::new());
}

#[test]
fn live_a_panic_behind_a_drop_oldest_edge_still_stops_an_endless_source() {
    // The source never ends by itself and its edge never blocks, so only the failed consumer
    // being noticed ends it.
    let dir = tempfile::tempdir().expect("tempdir");
    let output = dir.path().join("energy.csv");
    let registry = registry();
    let graph =
        resolved(&graph(Source::Endless, "after_ms: 200.0", "DropOldest"), &registry, Path::new("mic"), &output);
    let error = run_live_within(graph, Duration::from_secs(60)).expect_err("the run must fail");
    assert_is_the_panic(&error, Path::new("mic"));
    assert_eq!(names_in(dir.path()), Vec::<String>::new());
}

#[test]
fn live_a_panic_while_building_is_an_error_too() {
    let dir = tempfile::tempdir().expect("tempdir");
    let input = dir.path().join("short.wav");
    write_wav(&input, 0.3);
    let out_dir = dir.path().join("out");
    std::fs::create_dir(&out_dir).expect("out dir");
    let registry = registry();
    let graph =
        resolved(&graph(Source::Wav, "at_build: true", "Block"), &registry, &input, &out_dir.join("energy.csv"));
    let error = run_live_within(graph, Duration::from_secs(60)).expect_err("the run must fail");
    assert_is_the_panic(&error, &input);
    assert!(error.to_string().contains("while building"), "{error}");
    assert_eq!(names_in(&out_dir), Vec::<String>::new());
}

#[test]
fn batch_a_panic_fails_its_file_only() {
    let dir = tempfile::tempdir().expect("tempdir");
    let in_dir = dir.path().join("in");
    let out_dir = dir.path().join("out");
    std::fs::create_dir(&in_dir).expect("in dir");
    std::fs::create_dir(&out_dir).expect("out dir");
    // Only the 1.5 s file reaches the 1 s at which the node panics.
    let lengths = [("a.wav", 0.5), ("b.wav", 1.5), ("c.wav", 0.6)];
    let items: Vec<WorkItem> = lengths
        .iter()
        .enumerate()
        .map(|(i, (name, seconds))| {
            let input = in_dir.join(name);
            write_wav(&input, *seconds);
            let output = out_dir.join(Path::new(name).with_extension("csv"));
            WorkItem { index: i as u64, input, output, args: Vec::new() }
        })
        .collect();
    let graph = graph(Source::Wav, "after_ms: 1000.0", "Block");
    let registry = Arc::new(registry());
    // What `ggflow run` does per file: resolve the graph for it and run it inline.
    let process = move |item: &WorkItem| {
        let resolved = resolved(&graph, &registry, &item.input, &item.output);
        run_inline(&resolved, None).map(|report| report.media_seconds).map_err(|e| e.to_string())
    };
    let summary = run_batch(items, &ClusterConfig { workers: 2, processes: None }, process).expect("batch run");
    assert_eq!((summary.done(), summary.failed(), summary.outcomes.len()), (2, 1, 3), "{:?}", summary.outcomes);
    let failed = &summary.outcomes[1];
    assert_eq!(failed.input, in_dir.join("b.wav"));
    let Status::Failed(message) = &failed.status else { panic!("b.wav did not fail: {failed:?}") };
    assert!(message.contains(&in_dir.join("b.wav").display().to_string()), "{message}");
    assert!(message.contains("node `boom` (panic_after): panicked: deliberate test panic at 1000000 µs"), "{message}");
    // The two good files are complete; the failed one left nothing, not even a temporary file.
    assert_eq!(names_in(&out_dir), vec!["a.csv".to_string(), "c.csv".to_string()]);
    for name in ["a.csv", "c.csv"] {
        let text = std::fs::read_to_string(out_dir.join(name)).expect("read output");
        assert!(text.starts_with("frameTime,"), "{name}: {text}");
        assert!(text.lines().count() > 40, "{name}: {} lines", text.lines().count());
    }
}

#[test]
fn batch_a_panic_outside_the_nodes_fails_its_item_only() {
    let items: Vec<WorkItem> = (0..3)
        .map(|i| {
            let input = PathBuf::from(format!("{i}.wav"));
            WorkItem { index: i, input, output: PathBuf::new(), args: Vec::new() }
        })
        .collect();
    let process = |item: &WorkItem| if item.index == 1 { panic!("{PANIC_MESSAGE} in the processor") } else { Ok(1.0) };
    let summary =
        run_batch::<_, String>(items, &ClusterConfig { workers: 2, processes: None }, process).expect("batch run");
    assert_eq!((summary.done(), summary.failed()), (2, 1), "{:?}", summary.outcomes);
    assert_eq!(summary.outcomes[1].status, Status::Failed(format!("panicked: {PANIC_MESSAGE} in the processor")));
}
