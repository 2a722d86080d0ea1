//! Writer threads of `live_sink` for byte streams: JSON lines (standard output or a `.jsonl`
//! file) and raw audio (`audio_out`). Each takes batches from its [`Outbox`] and writes them
//! with one flush, so the node never waits on a pipe or a disk.

use std::fs::File;
use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use ggflow_core::{AtomicFile, NodeError};

use super::outbox::{Msg, Outbox, Taken};

/// A writer with nothing to do wakes this often (it only needs to notice a close, which also
/// wakes it; this bounds a missed wake-up).
const IDLE_WAKE: Duration = Duration::from_millis(200);

/// Where JSON lines go.
pub(crate) enum LineTarget {
    Stdout,
    /// Committed by the node after the thread ends; an error aborts the recording.
    File(AtomicFile),
}

/// Where the audio goes.
pub(crate) enum AudioTarget {
    Stdout,
    /// Opened when the node was built (a regular file: errors show at once).
    File(File),
    /// Opened by the writer thread: a named pipe's open waits for its reader, which must not
    /// hold up the graph.
    Open(PathBuf),
}

/// How a writer thread ended.
pub(crate) struct Ended {
    /// The `.jsonl` file, to commit (when it was written without error).
    pub(crate) file: Option<AtomicFile>,
    pub(crate) error: Option<String>,
}

/// A consumer thread with its queue.
pub(crate) struct Writer {
    pub(crate) name: String,
    pub(crate) outbox: Arc<Outbox>,
    thread: Option<JoinHandle<Ended>>,
}

impl Writer {
    pub(crate) fn lines(name: String, capacity: usize, mut target: LineTarget) -> Result<Writer, NodeError> {
        let outbox = Arc::new(Outbox::new(capacity));
        let queue = Arc::clone(&outbox);
        let thread = std::thread::Builder::new()
            .name("live_sink:lines".into())
            .spawn(move || {
                let mut batch = Vec::new();
                let mut bytes = Vec::with_capacity(1 << 16);
                loop {
                    let taken = queue.take(&mut batch, IDLE_WAKE);
                    bytes.clear();
                    for m in batch.drain(..) {
                        if let Msg::Pose(text) | Msg::Control(text) = m {
                            bytes.extend_from_slice(text.as_bytes());
                            bytes.push(b'\n');
                        }
                    }
                    if !bytes.is_empty() {
                        let written = match &mut target {
                            // Locked per batch, not for the thread's life: others may print too.
                            LineTarget::Stdout => {
                                let mut out = std::io::stdout().lock();
                                out.write_all(&bytes).and_then(|_| out.flush())
                            }
                            LineTarget::File(file) => file.writer().write_all(&bytes),
                        };
                        if let Err(e) = written {
                            queue.set_gone();
                            // The file is dropped uncommitted: its temporary is removed.
                            return Ended { file: None, error: Some(e.to_string()) };
                        }
                    }
                    if taken == Taken::Closed {
                        break;
                    }
                }
                let file = match target {
                    LineTarget::File(f) => Some(f),
                    LineTarget::Stdout => None,
                };
                Ended { file, error: None }
            })
            .map_err(|e| NodeError::io("live_sink writer thread", e))?;
        Ok(Writer { name, outbox, thread: Some(thread) })
    }

    pub(crate) fn audio(name: String, capacity: usize, target: AudioTarget) -> Result<Writer, NodeError> {
        let outbox = Arc::new(Outbox::new(capacity));
        let queue = Arc::clone(&outbox);
        let thread = std::thread::Builder::new()
            .name("live_sink:audio".into())
            .spawn(move || {
                let mut out: Box<dyn Write> = match target {
                    AudioTarget::Stdout => Box::new(std::io::stdout()),
                    AudioTarget::File(f) => Box::new(f),
                    AudioTarget::Open(path) => match File::create(&path) {
                        Ok(f) => Box::new(f),
                        Err(e) => {
                            queue.set_gone();
                            return Ended { file: None, error: Some(format!("{}: {e}", path.display())) };
                        }
                    },
                };
                let mut batch = Vec::new();
                loop {
                    let taken = queue.take(&mut batch, IDLE_WAKE);
                    let mut written = Ok(());
                    for m in batch.drain(..) {
                        if let (Msg::Audio(bytes), Ok(())) = (m, &written) {
                            written = out.write_all(&bytes);
                        }
                    }
                    if let Err(e) = written.and_then(|_| out.flush()) {
                        // The player went away: the graph goes on without audio.
                        queue.set_gone();
                        return Ended { file: None, error: Some(e.to_string()) };
                    }
                    if taken == Taken::Closed {
                        break;
                    }
                }
                Ended { file: None, error: None }
            })
            .map_err(|e| NodeError::io("live_sink audio thread", e))?;
        Ok(Writer { name, outbox, thread: Some(thread) })
    }

    /// Closes the queue and waits for the thread until `deadline` (`None`: as long as it
    /// takes, for files). A thread still writing then is left behind, detached: a stuck reader
    /// must not hang the exit. `None` when it did not end in time.
    pub(crate) fn finish(&mut self, deadline: Option<Instant>) -> Option<Ended> {
        self.outbox.close();
        let thread = self.thread.take()?;
        if let Some(deadline) = deadline {
            while !thread.is_finished() && Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(5));
            }
            if !thread.is_finished() {
                return None;
            }
        }
        // A writer thread that panicked ends like one that failed.
        Some(thread.join().unwrap_or(Ended { file: None, error: Some("the writer thread panicked".into()) }))
    }
}

impl Drop for Writer {
    /// Without [`Writer::finish`] (the run failed): the thread discards the rest and ends; a
    /// `.jsonl` file is dropped uncommitted.
    fn drop(&mut self) {
        self.outbox.set_gone();
        self.outbox.close();
    }
}
