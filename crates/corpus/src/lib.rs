//! Corpus bookkeeping for batch runs: which inputs a directory holds, where each one's outputs go
//! (a tree that mirrors the input tree, so `a/x.wav` and `b/x.wav` never collide), and what a
//! previous run already did (a manifest beside the outputs), so that a rerun redoes only the
//! missing, stale and failed outputs.
//!
//! - [`Corpus::scan`] walks the input directory recursively (sorted), keeps the files with the
//!   graph's input extensions, and reports — rather than processes twice — a symlink to a file
//!   already listed, two files with the same contents, and two inputs that would write the same
//!   output (`x.wav` and `x.wave`).
//! - [`Manifest`] (`.ggflow-manifest.json` in the output directory, written atomically) records
//!   per input its size, modification time and FNV-1a checksum, the run's graph hash (the graph
//!   file's text and the arguments other than `input` and `output`), the outputs written and the
//!   outcome. A file's size and time that match skip re-reading it; otherwise it is hashed again.
//! - While a run goes on, each finished file is appended as one JSON line to a journal
//!   (`.ggflow-journal-P.jsonl`, one per process). A run killed at any moment loses at most the
//!   files in flight: the next run reads the manifest and the journals (a torn last line is
//!   ignored), and folds them into a new manifest when it ends.
//! - [`Report`] is the JSON run report (`--report FILE`).

use std::collections::{BTreeMap, BTreeSet};
use std::fs::File;
use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::UNIX_EPOCH;

use ggflow_core::{AtomicFile, Fnv1a};
use serde::{Deserialize, Serialize};

pub const MANIFEST: &str = ".ggflow-manifest.json";
const FORMAT: &str = "ggflow-corpus-manifest";
const VERSION: u32 = 1;

#[derive(Debug, thiserror::Error)]
pub enum CorpusError {
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A manifest that is not one (or of a newer version): named, so the user can move it away.
    #[error("{}: {msg}", path.display())]
    Manifest { path: PathBuf, msg: String },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> CorpusError + '_ {
    move |source| CorpusError::Io { path: path.to_path_buf(), source }
}

/// An input file as found on disk.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Fingerprint {
    pub size: u64,
    /// Modification time, nanoseconds since the Unix epoch (0 where the system has none).
    pub modified_ns: u64,
    /// FNV-1a 64 of the contents, hex.
    pub checksum: String,
}

/// The FNV-1a 64 of a file's contents, hex.
pub fn checksum(path: &Path) -> Result<String, CorpusError> {
    let mut file = File::open(path).map_err(io(path))?;
    let mut hash = Fnv1a::new();
    let mut buf = vec![0u8; 1 << 16];
    loop {
        let n = file.read(&mut buf).map_err(io(path))?;
        if n == 0 {
            break;
        }
        hash.write(&buf[..n]);
    }
    Ok(format!("{:016x}", hash.finish()))
}

/// A file's size and modification time (ns since the Unix epoch, 0 where the system has none).
pub fn size_and_time(path: &Path) -> Result<(u64, u64), CorpusError> {
    let meta = std::fs::metadata(path).map_err(io(path))?;
    let modified = meta
        .modified()
        .ok()
        .and_then(|t| t.duration_since(UNIX_EPOCH).ok())
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX));
    Ok((meta.len(), modified))
}

/// The fingerprint of the file at `path`; `known` (what an earlier run recorded for it) is
/// taken as it is when the size and modification time still match, sparing a re-read.
pub fn fingerprint(path: &Path, known: Option<&Fingerprint>) -> Result<Fingerprint, CorpusError> {
    let (size, modified_ns) = size_and_time(path)?;
    let checksum = match known {
        Some(k) if k.size == size && k.modified_ns == modified_ns && modified_ns != 0 => k.checksum.clone(),
        _ => checksum(path)?,
    };
    Ok(Fingerprint { size, modified_ns, checksum })
}

/// One input of the corpus and the output it writes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Input {
    pub path: PathBuf,
    /// Relative to the input directory, `/`-separated: the manifest's key.
    pub key: String,
    /// The main output (the graph's `output` argument for this file).
    pub output: PathBuf,
    pub fingerprint: Fingerprint,
}

/// An input left out, and why.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct LeftOut {
    pub path: PathBuf,
    pub reason: String,
}

/// The inputs of a directory and where their outputs go.
#[derive(Debug, Clone, Default)]
pub struct Corpus {
    pub inputs: Vec<Input>,
    /// Files of another type.
    pub other: Vec<PathBuf>,
    /// Symlinks to listed files, duplicate contents, colliding outputs.
    pub left_out: Vec<LeftOut>,
}

impl Corpus {
    /// Scans `dir` for files ending in one of `extensions` (all files when empty); outputs go
    /// to `out_dir` under the same relative directory, named `<stem>.<ext>`. `known` (a previous
    /// manifest) spares re-hashing files whose size and time it already has.
    pub fn scan(
        dir: &Path,
        extensions: &[&str],
        out_dir: &Path,
        ext: &str,
        known: Option<&Manifest>,
    ) -> Result<Corpus, CorpusError> {
        let mut files = Vec::new();
        let mut other = Vec::new();
        walk(dir, dir, extensions, &mut files, &mut other)?;
        // Files before links, so that a link, not the file it points to, is the one left out.
        files.sort_by_key(|p| (p.is_symlink(), p.clone()));
        other.sort();
        let mut corpus = Corpus { other, ..Corpus::default() };
        let mut by_target: BTreeMap<PathBuf, PathBuf> = BTreeMap::new();
        let mut by_sum: BTreeMap<String, PathBuf> = BTreeMap::new();
        let mut outputs: BTreeMap<PathBuf, PathBuf> = BTreeMap::new();
        for path in files {
            let target = std::fs::canonicalize(&path).map_err(io(&path))?;
            if let Some(first) = by_target.get(&target) {
                corpus
                    .left_out
                    .push(LeftOut { reason: format!("the same file as {} (a link)", first.display()), path });
                continue;
            }
            by_target.insert(target, path.clone());
            let rel = path.strip_prefix(dir).unwrap_or(&path);
            let key = rel.components().map(|c| c.as_os_str().to_string_lossy()).collect::<Vec<_>>().join("/");
            let fingerprint = fingerprint(&path, known.and_then(|m| m.entries.get(&key)).map(|e| &e.input))?;
            let sum = fingerprint.checksum.clone();
            if let Some(first) = by_sum.get(&sum) {
                corpus.left_out.push(LeftOut { reason: format!("the same contents as {}", first.display()), path });
                continue;
            }
            by_sum.insert(sum.clone(), path.clone());
            let stem = rel.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
            let output = out_dir.join(rel.parent().unwrap_or(Path::new(""))).join(format!("{stem}.{ext}"));
            if let Some(first) = outputs.get(&output) {
                corpus.left_out.push(LeftOut {
                    reason: format!("would write {}, as {} does", output.display(), first.display()),
                    path,
                });
                continue;
            }
            outputs.insert(output.clone(), path.clone());
            corpus.inputs.push(Input { path, key, output, fingerprint });
        }
        corpus.inputs.sort_by(|a, b| a.path.cmp(&b.path));
        corpus.left_out.sort_by(|a, b| a.path.cmp(&b.path));
        Ok(corpus)
    }
}

fn walk(
    root: &Path,
    dir: &Path,
    extensions: &[&str],
    files: &mut Vec<PathBuf>,
    other: &mut Vec<PathBuf>,
) -> Result<(), CorpusError> {
    let mut entries: Vec<PathBuf> =
        std::fs::read_dir(dir).map_err(io(dir))?.filter_map(|e| e.ok().map(|e| e.path())).collect();
    entries.sort();
    for path in entries {
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        if name.starts_with('.') {
            continue;
        }
        if path.is_dir() {
            // A link to a directory is followed once: a loop back up the tree is left alone.
            let inside = std::fs::canonicalize(&path).ok().zip(std::fs::canonicalize(root).ok());
            if path.is_symlink() && inside.is_some_and(|(p, r)| r.starts_with(&p)) {
                continue;
            }
            walk(root, &path, extensions, files, other)?;
        } else if path.is_file() {
            let ext = path.extension().map(|e| e.to_string_lossy().to_lowercase()).unwrap_or_default();
            if extensions.is_empty() || extensions.iter().any(|e| *e == ext) {
                files.push(path);
            } else {
                other.push(path);
            }
        }
    }
    Ok(())
}

/// The hash that makes outputs stale when the graph or its arguments change: the graph file's
/// text and every argument but `input` and `output`, in order.
pub fn graph_hash(graph_text: &str, args: &BTreeMap<String, String>) -> String {
    let mut h = Fnv1a::new();
    h.write(graph_text.as_bytes());
    for (k, v) in args {
        if k == "input" || k == "output" {
            continue;
        }
        h.write(&[0]).write(k.as_bytes()).write(&[1]).write(v.as_bytes());
    }
    format!("{:016x}", h.finish())
}

/// What a run did to one input.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Entry {
    pub input: Fingerprint,
    pub graph_hash: String,
    /// Every file written for it (the main output first), relative to the output directory.
    pub outputs: Vec<String>,
    /// `null` when it succeeded.
    pub error: Option<String>,
    pub seconds: f64,
    pub media_seconds: f64,
}

/// A journal line: an entry and its key.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Line {
    key: String,
    #[serde(flatten)]
    entry: Entry,
}

/// The record of what runs into one output directory did.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub format: String,
    pub version: u32,
    pub entries: BTreeMap<String, Entry>,
}

impl Manifest {
    /// The manifest of `out_dir` with its journals folded in; empty when there is none.
    pub fn load(out_dir: &Path) -> Result<Manifest, CorpusError> {
        let path = out_dir.join(MANIFEST);
        let mut manifest = match std::fs::read_to_string(&path) {
            Ok(text) => {
                let m: Manifest = serde_json::from_str(&text).map_err(|e| CorpusError::Manifest {
                    path: path.clone(),
                    msg: format!("not a ggflow corpus manifest ({e}); move it away to start afresh"),
                })?;
                if m.format != FORMAT || m.version > VERSION {
                    return Err(CorpusError::Manifest {
                        path,
                        msg: format!("format {} version {} is not {FORMAT} version ≤ {VERSION}", m.format, m.version),
                    });
                }
                m
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                Manifest { format: FORMAT.into(), version: VERSION, entries: BTreeMap::new() }
            }
            Err(e) => return Err(io(&path)(e)),
        };
        for journal in journals(out_dir)? {
            let file = File::open(&journal).map_err(io(&journal))?;
            for line in BufReader::new(file).lines() {
                let Ok(line) = line else { break };
                // A line cut short by a kill is not a record: the file it names is redone.
                if let Ok(l) = serde_json::from_str::<Line>(&line) {
                    manifest.entries.insert(l.key, l.entry);
                }
            }
        }
        Ok(manifest)
    }

    /// Whether `input`'s outputs are complete and current for `graph_hash`.
    pub fn is_current(&self, input: &Input, graph_hash: &str, out_dir: &Path) -> bool {
        self.entries.get(&input.key).is_some_and(|e| {
            e.error.is_none()
                && e.graph_hash == graph_hash
                && e.input.checksum == input.fingerprint.checksum
                && !e.outputs.is_empty()
                && e.outputs.iter().all(|o| out_dir.join(o).is_file())
        })
    }

    /// Forgets the inputs that are no longer in `corpus` (removed, or now left out).
    pub fn retain(&mut self, corpus: &Corpus) {
        let keys: BTreeSet<&str> = corpus.inputs.iter().map(|i| i.key.as_str()).collect();
        self.entries.retain(|k, _| keys.contains(k.as_str()));
    }

    /// Writes the manifest atomically and removes the journals it has folded in.
    pub fn save(&self, out_dir: &Path) -> Result<(), CorpusError> {
        let path = out_dir.join(MANIFEST);
        let fail = |msg: String| CorpusError::Manifest { path: path.clone(), msg };
        let text = serde_json::to_string_pretty(self).map_err(|e| fail(e.to_string()))?;
        let mut file = AtomicFile::create(&path).map_err(|e| fail(e.to_string()))?;
        file.writer().write_all(text.as_bytes()).map_err(io(&path))?;
        file.commit().map_err(|e| fail(e.to_string()))?;
        for journal in journals(out_dir)? {
            let _ = std::fs::remove_file(journal);
        }
        Ok(())
    }
}

fn journals(out_dir: &Path) -> Result<Vec<PathBuf>, CorpusError> {
    let read = match std::fs::read_dir(out_dir) {
        Ok(r) => r,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(io(out_dir)(e)),
    };
    let mut found: Vec<PathBuf> = read
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with(".ggflow-journal-") && n.ends_with(".jsonl"))
        })
        .collect();
    found.sort();
    Ok(found)
}

/// The journal one process appends finished files to.
pub struct Journal {
    file: Mutex<File>,
    path: PathBuf,
}

impl Journal {
    pub fn open(out_dir: &Path, process: usize) -> Result<Journal, CorpusError> {
        let path = out_dir.join(format!(".ggflow-journal-{process}.jsonl"));
        let file = std::fs::OpenOptions::new().create(true).append(true).open(&path).map_err(io(&path))?;
        Ok(Journal { file: Mutex::new(file), path })
    }

    /// Appends `entry` for `key` as one line, flushed to the file.
    pub fn record(&self, key: &str, entry: &Entry) -> Result<(), CorpusError> {
        let line = Line { key: key.to_string(), entry: entry.clone() };
        let mut text = serde_json::to_string(&line)
            .map_err(|e| CorpusError::Manifest { path: self.path.clone(), msg: e.to_string() })?;
        text.push('\n');
        let mut file = self.file.lock().unwrap_or_else(|p| p.into_inner());
        file.write_all(text.as_bytes()).map_err(io(&self.path))?;
        file.flush().map_err(io(&self.path))
    }
}

/// The outputs a run wrote for `output`: the file itself and its siblings that share its stem
/// (`x.bvh` and `x.timeline.json`), relative to `out_dir`.
pub fn written_outputs(output: &Path, out_dir: &Path) -> Vec<String> {
    let Some(stem) = output.file_stem().map(|s| s.to_string_lossy().into_owned()) else { return Vec::new() };
    let dir = output.parent().unwrap_or(Path::new("."));
    let mut siblings: BTreeSet<PathBuf> = BTreeSet::new();
    if let Ok(read) = std::fs::read_dir(dir) {
        for entry in read.flatten() {
            let p = entry.path();
            let name = p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            if p != output && p.is_file() && name.starts_with(&format!("{stem}.")) && !name.ends_with(".tmp") {
                siblings.insert(p);
            }
        }
    }
    let rel = |p: &Path| p.strip_prefix(out_dir).unwrap_or(p).to_string_lossy().replace('\\', "/");
    let mut out = Vec::new();
    if output.is_file() {
        out.push(rel(output));
    }
    out.extend(siblings.iter().map(|p| rel(p)));
    out
}

/// One file of a run report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReportFile {
    pub input: PathBuf,
    /// `done`, `failed`, `current` (skipped: already done), `left out` (link, duplicate,
    /// collision) or `interrupted` (not started before Ctrl-C).
    pub status: String,
    pub outputs: Vec<String>,
    pub seconds: f64,
    pub media_seconds: f64,
    pub error: Option<String>,
}

/// The JSON run report of a batch run.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Report {
    pub graph: PathBuf,
    pub input: PathBuf,
    pub output: PathBuf,
    pub args: BTreeMap<String, String>,
    pub workers: usize,
    pub processes: usize,
    pub wall_seconds: f64,
    pub files: Vec<ReportFile>,
}

impl Report {
    pub fn write(&self, path: &Path) -> Result<(), CorpusError> {
        let fail = |msg: String| CorpusError::Manifest { path: path.to_path_buf(), msg };
        let text = serde_json::to_string_pretty(self).map_err(|e| fail(e.to_string()))?;
        let mut file = AtomicFile::create(path).map_err(|e| fail(e.to_string()))?;
        file.writer().write_all(text.as_bytes()).map_err(io(path))?;
        file.commit().map_err(|e| fail(e.to_string()))
    }
}
