//! The batch executor: a corpus of input files processed by timely dataflow workers.
//!
//! Work items (one per input file) enter on worker 0 and are exchanged by index across all
//! workers of all processes (`--workers N`, and timely's `--processes N --process I --hostfile F`);
//! each worker runs the whole node graph for a file in its own thread (see [`crate::inline`]) and
//! sends the outcome to worker 0, which reports progress and the summary. A failing file (a node
//! that returns an error or panics) is reported with its cause and the run goes on.

use std::cell::RefCell;
use std::io::IsTerminal;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;
use std::rc::Rc;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use serde::{Deserialize, Serialize};
use timely::dataflow::channels::pact::Exchange;
use timely::dataflow::operators::generic::Operator;
use timely::dataflow::operators::{Input, Inspect, Probe};
use timely::dataflow::{InputHandle, ProbeHandle};

use crate::NodePanic;

/// One input file to process.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct WorkItem {
    pub index: u64,
    pub input: PathBuf,
    pub output: PathBuf,
    /// Graph arguments for this item only (besides `input` and `output`).
    pub args: Vec<(String, String)>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Status {
    Done,
    Failed(String),
}

/// What happened to one work item.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    pub index: u64,
    pub input: PathBuf,
    pub output: PathBuf,
    pub status: Status,
    /// Seconds of audio (or other media) processed.
    pub media_seconds: f64,
    pub wall_seconds: f64,
}

/// How the timely computation is laid out.
#[derive(Debug, Clone, Default)]
pub struct ClusterConfig {
    pub workers: usize,
    /// `(processes, this process, hostfile)` for a multi-process run.
    pub processes: Option<(usize, usize, Option<PathBuf>)>,
}

impl ClusterConfig {
    /// The arguments timely reads its layout from (`-w`, `-n`, `-p`, `-h`).
    pub fn timely_args(&self) -> Vec<String> {
        let mut args = vec!["ggflow".to_string(), "-w".to_string(), self.workers.max(1).to_string()];
        if let Some((n, p, hosts)) = &self.processes {
            args.extend(["-n".to_string(), n.to_string(), "-p".to_string(), p.to_string()]);
            if let Some(h) = hosts {
                args.extend(["-h".to_string(), h.display().to_string()]);
            }
        }
        args
    }
}

/// The summary of a batch run as seen by this process (complete on process 0).
#[derive(Debug, Clone, Default)]
pub struct BatchSummary {
    pub outcomes: Vec<Outcome>,
    pub wall_seconds: f64,
}

impl BatchSummary {
    pub fn count(&self, f: impl Fn(&Status) -> bool) -> usize {
        self.outcomes.iter().filter(|o| f(&o.status)).count()
    }
    pub fn done(&self) -> usize {
        self.count(|s| matches!(s, Status::Done))
    }
    pub fn failed(&self) -> usize {
        self.count(|s| matches!(s, Status::Failed(_)))
    }
    pub fn media_seconds(&self) -> f64 {
        self.outcomes.iter().map(|o| o.media_seconds).sum()
    }
}

/// Why a batch run could not run at all (a file that fails is an [`Outcome`], not this).
#[derive(Debug, thiserror::Error)]
pub enum BatchError {
    /// Timely could not lay out or start the computation (bad worker or process settings, a
    /// hostfile it cannot read, peers it cannot reach); the text is timely's own message.
    #[error("{0}")]
    Cluster(String),
    /// The worker or process settings cannot describe a computation; checked before timely
    /// starts (timely panics on some of them and then waits for peers forever).
    #[error("{0}")]
    Layout(String),
}

impl ClusterConfig {
    /// Checks the layout: at least one worker; `process` below `processes`; a hostfile, when
    /// given, readable and naming at least `processes` hosts.
    pub fn check(&self) -> Result<(), BatchError> {
        let bad = |m: String| Err(BatchError::Layout(m));
        if self.workers == 0 {
            return bad("--workers must be at least 1".into());
        }
        let Some((n, p, hosts)) = &self.processes else { return Ok(()) };
        if *n == 0 {
            return bad("--processes must be at least 1".into());
        }
        if p >= n {
            return bad(format!("--process {p} is out of range: with --processes {n} it is 0 to {}", n - 1));
        }
        if let Some(path) = hosts {
            let text = std::fs::read_to_string(path)
                .map_err(|e| BatchError::Layout(format!("--hostfile {}: {e}", path.display())))?;
            let lines = text.lines().filter(|l| !l.trim().is_empty()).count();
            if lines < *n {
                return bad(format!(
                    "--hostfile {} names {lines} host{} but --processes is {n}: one `host:port` line per process",
                    path.display(),
                    if lines == 1 { "" } else { "s" }
                ));
            }
        }
        Ok(())
    }
}

/// Runs `process` for every item, spread over the timely workers. `process` runs a file's graph
/// and returns its media seconds, or an error that becomes the file's [`Status::Failed`] text
/// (outcomes travel between processes, so they carry the message, not the error); it is called
/// on worker threads.
pub fn run_batch<F, E>(items: Vec<WorkItem>, cluster: &ClusterConfig, process: F) -> Result<BatchSummary, BatchError>
where
    F: Fn(&WorkItem) -> Result<f64, E> + Send + Sync + 'static,
    E: std::fmt::Display,
{
    cluster.check()?;
    let started = Instant::now();
    let total = items.len();
    let collected: Arc<Mutex<Vec<Outcome>>> = Arc::new(Mutex::new(Vec::new()));
    let items = Arc::new(items);
    let process = Arc::new(process);
    let sink = Arc::clone(&collected);
    let guards = timely::execute_from_args(cluster.timely_args().into_iter(), move |worker| {
        let index = worker.index();
        let peers = worker.peers() as u64;
        let mut input: InputHandle<u64, timely::container::CapacityContainerBuilder<Vec<WorkItem>>> =
            InputHandle::new();
        let probe = ProbeHandle::new();
        let process = Arc::clone(&process);
        let sink = Arc::clone(&sink);
        let progress = Rc::new(RefCell::new(Progress::new(total, started)));
        worker.dataflow::<u64, _, _>(|scope| {
            let outcomes = scope.input_from(&mut input).unary(
                Exchange::new(move |item: &WorkItem| item.index % peers),
                "ProcessFile",
                move |_, info| {
                    // One file per activation, so outcomes (and worker 0's progress) flow while
                    // the rest of this worker's files wait.
                    let activator = scope.activator_for(info.address);
                    let mut queue = std::collections::VecDeque::new();
                    move |input, output| {
                        input.for_each(|time, data| {
                            if let Some(cap) = time.retain_least(0) {
                                queue.extend(data.drain(..).map(|item| (cap.clone(), item)));
                            }
                        });
                        if let Some((cap, item)) = queue.pop_front() {
                            let t0 = Instant::now();
                            // A node's panic is already an error of the file's graph (see
                            // `inline`); this catches one outside the nodes (resolving the graph,
                            // a node's drop). Uncaught, it would end this worker and with it the
                            // whole run, the files of other workers too.
                            let (status, media_seconds) = match catch_unwind(AssertUnwindSafe(|| process(&item))) {
                                Ok(Ok(seconds)) => (Status::Done, seconds),
                                Ok(Err(error)) => (Status::Failed(error.to_string()), 0.0),
                                Err(payload) => (Status::Failed(NodePanic::from_payload(&*payload).to_string()), 0.0),
                            };
                            output.session(&cap).give(Outcome {
                                index: item.index,
                                input: item.input,
                                output: item.output,
                                status,
                                media_seconds,
                                wall_seconds: t0.elapsed().as_secs_f64(),
                            });
                        }
                        if !queue.is_empty() {
                            activator.activate();
                        }
                    }
                },
            );
            outcomes
                .unary(Exchange::new(|_: &Outcome| 0), "Collect", |_, _| {
                    move |input, output| {
                        input.for_each(|time, data| {
                            output.session(&time).give_container(data);
                        });
                    }
                })
                .inspect(move |outcome: &Outcome| {
                    progress.borrow_mut().update(outcome);
                    if let Ok(mut all) = sink.lock() {
                        all.push(outcome.clone());
                    }
                })
                .probe_with(&probe);
        });
        if index == 0 {
            // One timestamp per item lets outcomes flow (and progress show) while later items run.
            for (t, item) in items.iter().enumerate() {
                input.advance_to(t as u64);
                input.send(item.clone());
            }
        }
        input.close();
        while worker.step_or_park(None) {}
    })
    .map_err(BatchError::Cluster)?;
    drop(guards);
    let mut outcomes = collected.lock().map(|v| v.clone()).unwrap_or_default();
    outcomes.sort_by_key(|o| o.index);
    Ok(BatchSummary { outcomes, wall_seconds: started.elapsed().as_secs_f64() })
}

/// A one-line progress bar on a terminal (files, audio hours, rate); silent otherwise.
struct Progress {
    total: usize,
    done: usize,
    failed: usize,
    media: f64,
    started: Instant,
    tty: bool,
}

impl Progress {
    fn new(total: usize, started: Instant) -> Self {
        Progress { total, done: 0, failed: 0, media: 0.0, started, tty: std::io::stderr().is_terminal() }
    }

    fn update(&mut self, outcome: &Outcome) {
        self.done += 1;
        self.media += outcome.media_seconds;
        if let Status::Failed(message) = &outcome.status {
            self.failed += 1;
            let input = outcome.input.display().to_string();
            // a node's error already names the file (see `RunError`)
            let prefix = if message.contains(&input) { String::new() } else { format!("{input}: ") };
            eprintln!("{}error: {prefix}{message}", if self.tty { "\r\x1b[K" } else { "" });
        }
        if self.tty {
            let wall = self.started.elapsed().as_secs_f64().max(1e-9);
            let width = 24;
            let filled = (self.done * width) / self.total.max(1);
            eprint!(
                "\r\x1b[K[{}{}] {}/{} files  {:.3} h audio  {:.0}× real time{}",
                "#".repeat(filled),
                " ".repeat(width - filled),
                self.done,
                self.total,
                self.media / 3600.0,
                self.media / wall,
                if self.failed > 0 { format!("  {} failed", self.failed) } else { String::new() }
            );
            if self.done == self.total {
                eprintln!();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layout(workers: usize, processes: Option<(usize, usize, Option<PathBuf>)>) -> Result<(), String> {
        ClusterConfig { workers, processes }.check().map_err(|e| e.to_string())
    }

    #[test]
    fn impossible_layouts_are_refused_before_timely_starts() {
        assert_eq!(layout(2, None), Ok(()));
        assert_eq!(layout(1, Some((2, 1, None))), Ok(()));
        assert_eq!(layout(0, None), Err("--workers must be at least 1".into()));
        assert_eq!(layout(1, Some((0, 0, None))), Err("--processes must be at least 1".into()));
        assert_eq!(
            layout(1, Some((2, 5, None))),
            Err("--process 5 is out of range: with --processes 2 it is 0 to 1".into())
        );
        assert_eq!(
            layout(1, Some((2, 2, None))),
            Err("--process 2 is out of range: with --processes 2 it is 0 to 1".into())
        );
        let dir = tempfile::tempdir().unwrap();
        let hosts = dir.path().join("hosts");
        std::fs::write(&hosts, "127.0.0.1:2101\n").unwrap();
        let e = layout(1, Some((2, 0, Some(hosts.clone())))).unwrap_err();
        assert!(e.contains("names 1 host but --processes is 2"), "{e}");
        let e = layout(1, Some((2, 0, Some(dir.path().join("missing"))))).unwrap_err();
        assert!(e.starts_with("--hostfile ") && e.contains("missing"), "{e}");
        std::fs::write(&hosts, "127.0.0.1:2101\n127.0.0.1:2102\n").unwrap();
        assert_eq!(layout(1, Some((2, 0, Some(hosts)))), Ok(()));
    }

    #[test]
    fn run_batch_checks_the_layout_first() {
        let items = vec![WorkItem { index: 0, input: "a.wav".into(), output: PathBuf::new(), args: Vec::new() }];
        let cluster = ClusterConfig { workers: 1, processes: Some((2, 5, None)) };
        let e = run_batch(items, &cluster, |_| Ok::<f64, String>(1.0)).unwrap_err();
        assert!(matches!(e, BatchError::Layout(_)), "{e}");
    }
}
