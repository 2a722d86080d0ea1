//! The indexed layout: a model file that can be changed in place, a few tensors at a time.
//!
//! A database of takes is mostly clips that a change leaves alone; rewriting all of it for one
//! take costs more than the change (`ggflow db sync`). In this layout:
//!
//! - the `checksums` metadata entry lists each tensor's FNV-1a 64 (a JSON object, name → hex);
//! - `checksum` covers the header alone: the metadata (`checksums` included) and each tensor's
//!   name, dtype and shape, as the whole-file checksum does but without the bytes;
//! - the header is padded with spaces to twice its length (at least 4 KiB), so that it can be
//!   rewritten in place as tensors come and go;
//! - space that a change frees is listed as `free/N` byte tensors: the data has no holes, as the
//!   safetensors format requires, and any safetensors reader opens the file.
//!
//! [`IndexedFile::update`] writes the new tensors into space that was already free or after
//! the end, then the new header. It first writes what it will do to `FILE.journal` (atomically),
//! and the next [`IndexedFile::open`] replays an update that was cut off, so the file is always
//! either as before or as after; a reader that meets a half-written file gets a checksum error
//! that points at the journal ([`crate::ModelFile::read`]), never wrong data. When the free space
//! would outgrow the live data, or the header its room, the update rewrites the whole file
//! (atomically) instead.

use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::Read;
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};

use safetensors::Dtype;
use serde::Deserialize;

use crate::{Fnv1a, ModelFile, ModelFileError, Result, TensorData};

/// The metadata entry listing each tensor's checksum.
pub(crate) const CHECKSUMS: &str = "checksums";
const FREE: &str = "free/";
const JOURNAL_FORMAT: &str = "ggflow-update-journal";
const JOURNAL_VERSION: u32 = 1;
/// The safetensors crate's limit.
const MAX_HEADER: u64 = 100_000_000;

pub(crate) fn is_free(name: &str) -> bool {
    name.starts_with(FREE)
}

fn hex(h: u64) -> String {
    format!("{h:016x}")
}

/// The `checksums` entry for tensors given in name order.
pub(crate) fn checksums_entry<'a>(tensors: impl Iterator<Item = (&'a str, &'a [u8])>) -> String {
    let map: serde_json::Map<String, serde_json::Value> =
        tensors.map(|(name, bytes)| (name.to_string(), hex(Fnv1a::new().write(bytes).finish()).into())).collect();
    serde_json::Value::Object(map).to_string()
}

/// The header checksum: metadata entries (all but `checksum`) sorted by key, then the tensors
/// (given in name order) by name, dtype and shape.
pub(crate) fn header_checksum<'a>(
    format: &str,
    version: u32,
    metadata: &BTreeMap<String, String>,
    tensors: impl Iterator<Item = (&'a str, Dtype, &'a [usize])>,
) -> u64 {
    let mut h = Fnv1a::new();
    let version = version.to_string();
    let mut entries: Vec<(&str, &str)> = metadata.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect();
    entries.push(("format", format));
    entries.push(("version", &version));
    entries.sort();
    for (k, v) in entries {
        h.write(k.as_bytes()).write(&[0]).write(v.as_bytes()).write(&[0]);
    }
    for (name, dtype, shape) in tensors {
        h.write(name.as_bytes()).write(&[0]).write(dtype.to_string().as_bytes()).write(&[0]);
        for &d in shape {
            h.write(&(d as u64).to_le_bytes());
        }
    }
    h.finish()
}

/// Room for a header of `len` bytes to grow in place.
pub(crate) fn header_capacity(len: usize) -> usize {
    (len * 2).max(4096).div_ceil(4096) * 4096
}

/// The first tensor whose checksum differs between two `checksums` entries.
pub(crate) fn first_mismatch(listed: &str, actual: &str) -> String {
    let parse = |s: &str| serde_json::from_str::<BTreeMap<String, String>>(s).unwrap_or_default();
    let (a, b) = (parse(listed), parse(actual));
    let mismatch = a.keys().chain(b.keys()).find(|n| a.get(*n) != b.get(*n)).cloned();
    mismatch.unwrap_or_else(|| "(checksums)".into())
}

fn journal_path(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    path.with_file_name(format!("{name}.journal"))
}

/// Removes the journal of an unfinished update of `path`, before `path` is replaced whole.
pub(crate) fn discard_journal(path: &Path) -> Result<()> {
    let journal = journal_path(path);
    match std::fs::remove_file(&journal) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(source) => Err(ModelFileError::Io { file: journal.display().to_string(), source }),
    }
}

/// `e`, with a pointer to the journal when an update of `path` was cut off.
pub(crate) fn with_journal_hint(path: &Path, e: ModelFileError) -> ModelFileError {
    let journal = journal_path(path);
    match e {
        ModelFileError::Corrupted { file, message } if journal.exists() => ModelFileError::Corrupted {
            file,
            message: format!(
                "{message}; an update of it was cut off ({} is left): run the update again (`ggflow db sync` for a \
                 gesture database) to finish it",
                journal.display()
            ),
        },
        ModelFileError::NotSafetensors { file, message } if journal.exists() => ModelFileError::NotSafetensors {
            file,
            message: format!(
                "{message}; an update of it was cut off ({} is left): run the update again to finish it",
                journal.display()
            ),
        },
        e => e,
    }
}

/// One tensor of an [`IndexedFile`]: its type, shape and place in the data.
#[derive(Debug, Clone, PartialEq)]
pub struct TensorEntry {
    pub dtype: Dtype,
    pub shape: Vec<usize>,
    offsets: (u64, u64),
}

impl TensorEntry {
    /// Bytes.
    pub fn len(&self) -> u64 {
        self.offsets.1 - self.offsets.0
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

#[derive(Deserialize)]
struct RawEntry {
    dtype: Dtype,
    shape: Vec<usize>,
    data_offsets: (u64, u64),
}

/// What the header of a file says.
struct Header {
    metadata: BTreeMap<String, String>,
    entries: BTreeMap<String, TensorEntry>,
    /// Header bytes (after the 8-byte length).
    capacity: u64,
    data_len: u64,
}

/// The header's JSON and its length, whether or not the tensors it lists fit the file.
fn header_json(file: &mut File, source: &str) -> Result<(u64, BTreeMap<String, serde_json::Value>)> {
    let not_st = |message: String| ModelFileError::NotSafetensors { file: source.to_string(), message };
    let io = |e: std::io::Error| ModelFileError::Io { file: source.to_string(), source: e };
    let len = file.metadata().map_err(io)?.len();
    let mut n = [0u8; 8];
    file.read_exact(&mut n).map_err(|_| not_st("shorter than a header".into()))?;
    let n = u64::from_le_bytes(n);
    if n > MAX_HEADER || 8 + n > len {
        return Err(not_st(format!("header length {n} does not fit the file's {len} bytes")));
    }
    let mut text = vec![0u8; n as usize];
    file.read_exact(&mut text).map_err(io)?;
    let raw = serde_json::from_slice(&text).map_err(|e| not_st(format!("header: {e}")))?;
    Ok((n, raw))
}

fn read_header(file: &mut File, source: &str) -> Result<Header> {
    let not_st = |message: String| ModelFileError::NotSafetensors { file: source.to_string(), message };
    let len = file.metadata().map_err(|e| ModelFileError::Io { file: source.to_string(), source: e })?.len();
    let (n, raw) = header_json(file, source)?;
    let mut metadata = BTreeMap::new();
    let mut entries = BTreeMap::new();
    for (name, value) in raw {
        if name == "__metadata__" {
            metadata = serde_json::from_value(value).map_err(|e| not_st(format!("metadata: {e}")))?;
            continue;
        }
        let e: RawEntry = serde_json::from_value(value).map_err(|e| not_st(format!("tensor `{name}`: {e}")))?;
        let elements = e.shape.iter().try_fold(1u64, |a, &d| a.checked_mul(d as u64));
        let bits = elements.and_then(|x| x.checked_mul(e.dtype.bitsize() as u64));
        if e.data_offsets.1 < e.data_offsets.0 || bits != Some((e.data_offsets.1 - e.data_offsets.0) * 8) {
            return Err(not_st(format!("tensor `{name}`: offsets {:?} do not fit its shape", e.data_offsets)));
        }
        entries.insert(name, TensorEntry { dtype: e.dtype, shape: e.shape, offsets: e.data_offsets });
    }
    let mut spans: Vec<(u64, u64)> = entries.values().map(|e| e.offsets).collect();
    spans.sort();
    let mut end = 0;
    for (s, e) in spans {
        if s != end {
            return Err(not_st(format!("the tensors leave a gap or overlap at byte {s} of the data")));
        }
        end = e;
    }
    if 8 + n + end != len {
        return Err(not_st(format!("the tensors end at byte {}, the file at {len}", 8 + n + end)));
    }
    Ok(Header { metadata, entries, capacity: n, data_len: end })
}

/// The header checksum the file at `path` states, if its header reads.
fn stated_checksum(path: &Path) -> Option<String> {
    let mut file = File::open(path).ok()?;
    let (_, raw) = header_json(&mut file, "").ok()?;
    raw.get("__metadata__")?.get("checksum")?.as_str().map(str::to_string)
}

/// Finishes an update of `path` that was cut off, if its journal is there.
fn recover(path: &Path) -> Result<()> {
    let journal = journal_path(path);
    if !journal.exists() {
        return Ok(());
    }
    let j = ModelFile::read(&journal, JOURNAL_FORMAT, JOURNAL_VERSION, None).map_err(|e| {
        ModelFileError::Corrupted {
            file: path.display().to_string(),
            message: format!(
                "the journal of an update that was cut off does not read ({}); the file may be half updated: rebuild it",
                e.message()
            ),
        }
    })?;
    // Replaying is idempotent, and a header that reads as the result's does not say the data
    // before it reached the disk: the update is applied again unless the file is another one.
    let stated = stated_checksum(path);
    let (base, result) = (j.metadata("base")?, j.metadata("result")?);
    if stated.as_deref().is_some_and(|s| s != base && s != result) {
        return discard_journal(path);
    }
    apply(path, &j)?;
    discard_journal(path)
}

fn apply(path: &Path, j: &ModelFile) -> Result<()> {
    let source = path.display().to_string();
    let io = |e: std::io::Error| ModelFileError::Io { file: source.clone(), source: e };
    let length: u64 = j.metadata("length")?.parse().map_err(|_| j.corrupted("bad `length`"))?;
    let offsets: Vec<u64> =
        serde_json::from_str(j.metadata("offsets")?).map_err(|e| j.corrupted(format!("bad `offsets`: {e}")))?;
    let file = OpenOptions::new().write(true).open(path).map_err(io)?;
    file.set_len(length).map_err(io)?;
    for (i, &offset) in offsets.iter().enumerate() {
        let t = j.tensor_data(&format!("write/{i:06}")).ok_or_else(|| j.corrupted(format!("no write {i}")))?;
        file.write_all_at(&t.bytes, offset).map_err(io)?;
    }
    file.sync_all().map_err(io)
}

/// A model file in the indexed layout, opened for reading tensors one at a time and for
/// updating in place (see the module doc). Only the header is read on opening.
pub struct IndexedFile {
    path: PathBuf,
    source: String,
    file: File,
    format: String,
    version: u32,
    /// The format's own metadata (not `format`, `version`, `checksum`, `checksums`).
    metadata: BTreeMap<String, String>,
    checksums: BTreeMap<String, String>,
    tensors: BTreeMap<String, TensorEntry>,
    /// Free spans of the data, `(start, end)`.
    free: Vec<(u64, u64)>,
    capacity: u64,
    data_len: u64,
    checksum: String,
}

/// What an [`IndexedFile::update`] wrote.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Written {
    /// In place: the new tensors and the header, this many bytes.
    InPlace(u64),
    /// The whole file, compacted (the free space had outgrown the data, or the header its room).
    Whole(u64),
}

impl IndexedFile {
    /// Opens a file of `format` at layout `version` in the indexed layout, first finishing an
    /// update that was cut off. `rebuild` says how to make a current file, for other versions.
    pub fn open(path: impl AsRef<Path>, format: &str, version: u32, rebuild: Option<&str>) -> Result<Self> {
        let path = path.as_ref().to_path_buf();
        let source = path.display().to_string();
        let mut file = File::open(&path).map_err(|e| ModelFileError::Io { file: source.clone(), source: e })?;
        // One updater at a time: two would place their tensors in the same free space. The lock
        // is advisory and held as long as this value lives; readers take none.
        match file.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => return Err(ModelFileError::Busy { file: source }),
            Err(std::fs::TryLockError::Error(e)) => {
                let message = format!("cannot lock it for an update: {e}");
                return Err(ModelFileError::Write { file: source, message });
            }
        }
        recover(&path)?;
        let header = read_header(&mut file, &source)?;
        let mut metadata = header.metadata;
        crate::check_format(&mut metadata, &source, format, version, rebuild)?;
        let corrupted = |message: String| ModelFileError::Corrupted { file: source.clone(), message };
        let checksum = metadata.remove("checksum").ok_or_else(|| corrupted("no `checksum` metadata".into()))?;
        let listed = metadata.get(CHECKSUMS).cloned().ok_or_else(|| {
            corrupted("not in the indexed layout (written whole), so it cannot be changed in place".into())
        })?;
        let tensors: BTreeMap<String, TensorEntry> =
            header.entries.iter().filter(|(n, _)| !is_free(n)).map(|(n, e)| (n.clone(), e.clone())).collect();
        let computed = hex(header_checksum(
            format,
            version,
            &metadata,
            tensors.iter().map(|(n, e)| (n.as_str(), e.dtype, &e.shape[..])),
        ));
        if computed != checksum {
            return Err(corrupted(format!("checksum mismatch (stored {checksum}, computed {computed})")));
        }
        metadata.remove(CHECKSUMS);
        let checksums: BTreeMap<String, String> =
            serde_json::from_str(&listed).map_err(|e| corrupted(format!("bad `checksums`: {e}")))?;
        if checksums.len() != tensors.len() || tensors.keys().any(|n| !checksums.contains_key(n)) {
            return Err(corrupted("`checksums` does not list the file's tensors".into()));
        }
        let mut free: Vec<(u64, u64)> =
            header.entries.iter().filter(|(n, _)| is_free(n)).map(|(_, e)| e.offsets).collect();
        free.sort();
        Ok(IndexedFile {
            path,
            source,
            file,
            format: format.to_string(),
            version,
            metadata,
            checksums,
            tensors,
            free,
            capacity: header.capacity,
            data_len: header.data_len,
            checksum,
        })
    }

    /// The header checksum: it changes with any tensor or metadata entry.
    pub fn checksum(&self) -> &str {
        &self.checksum
    }

    pub fn metadata(&self, key: &str) -> Result<&str> {
        self.metadata.get(key).map(String::as_str).ok_or_else(|| self.corrupted(format!("no `{key}` metadata")))
    }

    /// The tensors, by name.
    pub fn tensors(&self) -> &BTreeMap<String, TensorEntry> {
        &self.tensors
    }

    /// Bytes of data that no tensor holds.
    pub fn free_bytes(&self) -> u64 {
        self.free.iter().map(|(s, e)| e - s).sum()
    }

    fn corrupted(&self, message: impl Into<String>) -> ModelFileError {
        ModelFileError::Corrupted { file: self.source.clone(), message: message.into() }
    }

    /// Reads one tensor and checks it against its checksum.
    pub fn read(&self, name: &str) -> Result<TensorData> {
        let e = self.tensors.get(name).ok_or_else(|| self.corrupted(format!("tensor `{name}` is missing")))?;
        let mut bytes = vec![0u8; e.len() as usize];
        self.file
            .read_exact_at(&mut bytes, 8 + self.capacity + e.offsets.0)
            .map_err(|source| ModelFileError::Io { file: self.source.clone(), source })?;
        let actual = hex(Fnv1a::new().write(&bytes).finish());
        if self.checksums.get(name) != Some(&actual) {
            return Err(self.corrupted(format!("tensor `{name}` does not match its checksum")));
        }
        Ok(TensorData { dtype: e.dtype, shape: e.shape.clone(), bytes })
    }

    /// Removes the tensors `remove`, adds (or replaces) `add`, and replaces the format's
    /// metadata with `metadata`, in place where it can (see the module doc).
    pub fn update(
        &mut self,
        remove: &[String],
        add: Vec<(String, TensorData)>,
        metadata: BTreeMap<String, String>,
    ) -> Result<Written> {
        // A name added twice is the last one given, as in `ModelFile::add_tensor`.
        let add: Vec<(String, TensorData)> = add.into_iter().collect::<BTreeMap<_, _>>().into_iter().collect();
        let mut live = self.tensors.clone();
        let mut checksums = self.checksums.clone();
        for name in remove.iter().chain(add.iter().map(|(n, _)| n)) {
            live.remove(name);
            checksums.remove(name);
        }
        for (name, t) in &add {
            let elements: usize = t.shape.iter().product();
            if is_free(name) || elements * t.dtype.bitsize() != t.bytes.len() * 8 {
                return Err(ModelFileError::Write {
                    file: self.source.clone(),
                    message: format!("tensor `{name}`: {} bytes for {} {:?}", t.bytes.len(), t.dtype, t.shape),
                });
            }
            checksums.insert(name.clone(), hex(Fnv1a::new().write(&t.bytes).finish()));
        }
        // New tensors go where the current header already says nothing lives, largest first,
        // each into the smallest free span it fits, else after the end.
        let mut holes = self.free.clone();
        let mut end = self.data_len;
        let mut order: Vec<usize> = (0..add.len()).collect();
        order.sort_by(|&a, &b| add[b].1.bytes.len().cmp(&add[a].1.bytes.len()).then(add[a].0.cmp(&add[b].0)));
        let mut writes = Vec::new();
        for i in order {
            let (name, t) = &add[i];
            let size = t.bytes.len() as u64;
            let start = if size == 0 {
                0
            } else if let Some(h) = holes.iter_mut().filter(|h| h.1 - h.0 >= size).min_by_key(|h| h.1 - h.0) {
                h.0 += size;
                h.0 - size
            } else {
                end += size;
                end - size
            };
            live.insert(
                name.clone(),
                TensorEntry { dtype: t.dtype, shape: t.shape.clone(), offsets: (start, start + size) },
            );
            writes.push((start, i));
        }
        // Empty tensors hold no bytes but must sit on a boundary: where a file written whole put
        // one may be inside space freed since.
        for e in live.values_mut().filter(|e| e.is_empty()) {
            e.offsets = (0, 0);
        }
        let mut spans: Vec<(u64, u64)> = live.values().map(|e| e.offsets).filter(|o| o.1 > o.0).collect();
        spans.sort();
        let mut free = Vec::new();
        let mut at = 0;
        for (s, e) in spans {
            if s < at {
                return Err(self.corrupted(format!("placing the update overlapped tensors at byte {s}")));
            }
            if s > at {
                free.push((at, s));
            }
            at = e;
        }
        if at < end {
            free.push((at, end));
        }
        let free_bytes: u64 = free.iter().map(|(s, e)| e - s).sum();
        let live_bytes: u64 = live.values().map(TensorEntry::len).sum();
        let checksums_text = serde_json::to_string(&checksums).map_err(|e| self.corrupted(e.to_string()))?;
        let mut all_metadata = metadata.clone();
        all_metadata.insert(CHECKSUMS.to_string(), checksums_text);
        let checksum = hex(header_checksum(
            &self.format,
            self.version,
            &all_metadata,
            live.iter().map(|(n, e)| (n.as_str(), e.dtype, &e.shape[..])),
        ));
        let mut header = serde_json::Map::new();
        let mut meta_json: serde_json::Map<String, serde_json::Value> =
            all_metadata.iter().map(|(k, v)| (k.clone(), v.clone().into())).collect();
        meta_json.insert("format".into(), self.format.clone().into());
        meta_json.insert("version".into(), self.version.to_string().into());
        meta_json.insert("checksum".into(), checksum.clone().into());
        header.insert("__metadata__".into(), meta_json.into());
        let entry = |e: &TensorEntry| serde_json::json!({ "dtype": e.dtype.to_string(), "shape": e.shape, "data_offsets": [e.offsets.0, e.offsets.1] });
        for (name, e) in &live {
            header.insert(name.clone(), entry(e));
        }
        for (i, &(s, e)) in free.iter().enumerate() {
            header.insert(
                format!("{FREE}{i}"),
                entry(&TensorEntry { dtype: Dtype::U8, shape: vec![(e - s) as usize], offsets: (s, e) }),
            );
        }
        let mut text = serde_json::Value::Object(header).to_string().into_bytes();
        let protected = std::fs::metadata(&self.path).map(|m| m.permissions().readonly()).unwrap_or(false);
        if text.len() as u64 > self.capacity || (free_bytes > live_bytes && free_bytes > 1 << 20) || protected {
            return self.rewrite_whole(live.keys().cloned().collect(), add, metadata);
        }
        text.resize(self.capacity as usize, b' ');
        // The journal: every write of the update, then the header.
        let data_start = 8 + self.capacity;
        let mut journal = ModelFile::new(JOURNAL_FORMAT, JOURNAL_VERSION);
        let mut offsets = Vec::new();
        let mut written = 0u64;
        for (k, &(start, i)) in writes.iter().enumerate() {
            let bytes = &add[i].1.bytes;
            offsets.push(data_start + start);
            written += bytes.len() as u64;
            journal.add_tensor(&format!("write/{k:06}"), Dtype::U8, vec![bytes.len()], bytes.clone());
        }
        let mut head = (self.capacity).to_le_bytes().to_vec();
        head.extend_from_slice(&text);
        offsets.push(0);
        written += head.len() as u64;
        journal.add_tensor(&format!("write/{:06}", writes.len()), Dtype::U8, vec![head.len()], head);
        let offsets_text = serde_json::to_string(&offsets).map_err(|e| self.corrupted(e.to_string()))?;
        journal
            .set_metadata("target", self.source.clone())
            .set_metadata("length", (data_start + end).to_string())
            .set_metadata("offsets", offsets_text)
            .set_metadata("base", self.checksum.clone())
            .set_metadata("result", checksum.clone());
        journal.write(journal_path(&self.path))?;
        apply(&self.path, &journal)?;
        discard_journal(&self.path)?;
        self.metadata = metadata;
        self.checksums = checksums;
        self.tensors = live;
        self.free = free;
        self.data_len = end;
        self.checksum = checksum;
        Ok(Written::InPlace(written))
    }

    /// The update as a whole new file (the tensors `keep` of this file and `add`), written atomically.
    fn rewrite_whole(
        &mut self,
        keep: Vec<String>,
        add: Vec<(String, TensorData)>,
        metadata: BTreeMap<String, String>,
    ) -> Result<Written> {
        let added: std::collections::BTreeSet<&String> = add.iter().map(|(n, _)| n).collect();
        let mut file = ModelFile::new(&self.format, self.version);
        file.indexed();
        for name in keep.iter().filter(|n| !added.contains(n)) {
            let t = self.read(name)?;
            file.add_tensor(name, t.dtype, t.shape, t.bytes);
        }
        for (name, t) in add {
            file.add_tensor(&name, t.dtype, t.shape, t.bytes);
        }
        for (k, v) in metadata {
            file.set_metadata(&k, v);
        }
        file.write(&self.path)?;
        *self = IndexedFile::open(&self.path, &self.format.clone(), self.version, None)?;
        Ok(Written::Whole(8 + self.capacity + self.data_len))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> ModelFile {
        let mut m = ModelFile::new("ggflow-test", 1);
        m.indexed().set_metadata("order", "[\"a\",\"b\"]");
        m.add_f32("a", vec![3], &[1.0, 2.0, 3.0]);
        m.add_f32("b", vec![2, 2], &[4.0, 5.0, 6.0, 7.0]);
        m.add_tensor("empty", Dtype::I64, vec![0, 3], Vec::new());
        m
    }

    fn f32s(values: &[f32]) -> TensorData {
        TensorData {
            dtype: Dtype::F32,
            shape: vec![values.len()],
            bytes: values.iter().flat_map(|x| x.to_le_bytes()).collect(),
        }
    }

    fn meta(order: &str) -> BTreeMap<String, String> {
        BTreeMap::from([("order".to_string(), order.to_string())])
    }

    #[test]
    fn an_indexed_file_reads_back_whole_and_a_tensor_at_a_time() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.safetensors");
        sample().write(&path).unwrap();
        let whole = ModelFile::read(&path, "ggflow-test", 1, None).unwrap();
        assert!(whole.is_indexed());
        assert_eq!(whole.f32_values("b", &[2, 2]).unwrap(), vec![4.0, 5.0, 6.0, 7.0]);
        let f = IndexedFile::open(&path, "ggflow-test", 1, None).unwrap();
        assert_eq!(f.read("a").unwrap().bytes, whole.tensor_data("a").unwrap().bytes);
        assert_eq!(f.checksum(), format!("{:016x}", whole.checksum()));
        assert_eq!(f.metadata("order").unwrap(), "[\"a\",\"b\"]");
        // any safetensors reader opens it
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(safetensors::SafeTensors::deserialize(&bytes).unwrap().len(), 3);
    }

    #[test]
    fn updates_in_place_reuse_freed_space_and_read_as_a_file_written_whole() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.safetensors");
        sample().write(&path).unwrap();
        let mut f = IndexedFile::open(&path, "ggflow-test", 1, None).unwrap();
        let w = f.update(&["a".to_string()], vec![("c".into(), f32s(&[8.0, 9.0]))], meta("[\"b\",\"c\"]")).unwrap();
        assert!(matches!(w, Written::InPlace(_)), "{w:?}");
        assert_eq!(f.free_bytes(), 12, "a's 12 bytes are free now");
        let len = std::fs::metadata(&path).unwrap().len();
        // the next tensor of 8 bytes goes into a's old place: the file does not grow
        f.update(&[], vec![("d".into(), f32s(&[10.0, 11.0]))], meta("[\"b\",\"c\",\"d\"]")).unwrap();
        assert_eq!(std::fs::metadata(&path).unwrap().len(), len);
        assert_eq!(f.free_bytes(), 4);
        let back = ModelFile::read(&path, "ggflow-test", 1, None).unwrap();
        let mut expected = ModelFile::new("ggflow-test", 1);
        expected.indexed().set_metadata("order", "[\"b\",\"c\",\"d\"]");
        expected.add_f32("b", vec![2, 2], &[4.0, 5.0, 6.0, 7.0]);
        expected.add_tensor("empty", Dtype::I64, vec![0, 3], Vec::new());
        expected.add_f32("c", vec![2], &[8.0, 9.0]);
        expected.add_f32("d", vec![2], &[10.0, 11.0]);
        assert_eq!(back.tensor_names().collect::<Vec<_>>(), vec!["b", "c", "d", "empty"], "no free tensors seen");
        assert_eq!(back.to_bytes().unwrap(), expected.to_bytes().unwrap(), "the same file as one written whole");
        assert_eq!(f.checksum(), format!("{:016x}", expected.checksum()));
        assert!(!journal_path(&path).exists());
        let bytes = std::fs::read(&path).unwrap();
        assert!(safetensors::SafeTensors::deserialize(&bytes).is_ok(), "still plain safetensors");
    }

    #[test]
    fn free_space_past_the_live_data_compacts_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.safetensors");
        let mut m = ModelFile::new("ggflow-test", 1);
        m.indexed().add_f32("big", vec![1 << 19], &vec![1.0; 1 << 19]);
        m.write(&path).unwrap();
        let mut f = IndexedFile::open(&path, "ggflow-test", 1, None).unwrap();
        let w = f.update(&["big".into()], vec![("small".into(), f32s(&[1.0]))], BTreeMap::new()).unwrap();
        assert!(matches!(w, Written::Whole(_)), "{w:?}");
        assert_eq!(f.free_bytes(), 0);
        assert!(std::fs::metadata(&path).unwrap().len() < 10_000);
    }

    #[test]
    fn an_update_cut_off_after_its_journal_is_finished_on_the_next_open_and_named_before() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.safetensors");
        sample().write(&path).unwrap();
        let mut f = IndexedFile::open(&path, "ggflow-test", 1, None).unwrap();
        f.update(&[], vec![("c".into(), f32s(&[8.0; 64]))], meta("x")).unwrap();
        let after = std::fs::read(&path).unwrap();
        // The same update from the state before, cut off with its data half written: the file
        // torn, the journal (here one write of the whole result) left.
        sample().write(&path).unwrap();
        let base = IndexedFile::open(&path, "ggflow-test", 1, None).unwrap().checksum().to_string();
        std::fs::write(&path, &after[..after.len() - 100]).unwrap();
        let mut journal = ModelFile::new(JOURNAL_FORMAT, JOURNAL_VERSION);
        journal.add_tensor("write/000000", Dtype::U8, vec![after.len()], after.clone());
        journal
            .set_metadata("target", path.display().to_string())
            .set_metadata("length", after.len().to_string())
            .set_metadata("offsets", "[0]")
            .set_metadata("base", base)
            .set_metadata("result", f.checksum().to_string());
        journal.write(journal_path(&path)).unwrap();
        let e = ModelFile::read(&path, "ggflow-test", 1, None).unwrap_err().to_string();
        assert!(e.contains("was cut off") && e.contains("m.safetensors.journal"), "{e}");
        IndexedFile::open(&path, "ggflow-test", 1, None).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), after, "replayed");
        assert!(!journal_path(&path).exists());
        // a file written whole drops the journal of the file it replaces
        journal.write(journal_path(&path)).unwrap();
        sample().write(&path).unwrap();
        assert!(!journal_path(&path).exists());
    }

    #[test]
    fn any_sequence_of_updates_reads_as_the_file_written_whole() {
        // SplitMix64: a fixed sequence of adds, removals and replacements of tensors from
        // empty to 300 KB, some of which free enough space to make the file compact itself.
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            seed = seed.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = seed;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            z ^ (z >> 31)
        };
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.safetensors");
        let mut expected = ModelFile::new("ggflow-test", 1);
        expected.indexed().set_metadata("n", "0");
        expected.write(&path).unwrap();
        let mut f = IndexedFile::open(&path, "ggflow-test", 1, None).unwrap();
        let (mut in_place, mut whole) = (0, 0);
        for step in 0..200 {
            let names: Vec<String> = expected.tensor_names().map(str::to_string).collect();
            let mut remove = Vec::new();
            let mut add = Vec::new();
            for _ in 0..(next() % 3) {
                if !names.is_empty() && next() % 2 == 0 {
                    remove.push(names[(next() % names.len() as u64) as usize].clone());
                }
            }
            for _ in 0..(next() % 3) {
                let len = match next() % 4 {
                    0 => 0,
                    1 => (next() % 64) as usize,
                    _ => (next() % 300_000) as usize,
                };
                let bytes: Vec<u8> = (0..len).map(|i| (i as u64 ^ step) as u8).collect();
                let name = format!("t{}", next() % 40);
                add.push((name, TensorData { dtype: Dtype::U8, shape: vec![len], bytes }));
            }
            let metadata = BTreeMap::from([("n".to_string(), step.to_string())]);
            match f.update(&remove, add.clone(), metadata).unwrap() {
                Written::InPlace(_) => in_place += 1,
                Written::Whole(_) => whole += 1,
            }
            let mut want = ModelFile::new("ggflow-test", 1);
            want.indexed().set_metadata("n", step.to_string());
            for name in expected.tensor_names().filter(|n| !remove.iter().any(|r| r == n)) {
                let t = expected.tensor_data(name).unwrap();
                want.add_tensor(name, t.dtype, t.shape.clone(), t.bytes.clone());
            }
            for (name, t) in add {
                want.add_tensor(&name, t.dtype, t.shape, t.bytes);
            }
            expected = want;
            let back = ModelFile::read(&path, "ggflow-test", 1, None).unwrap_or_else(|e| panic!("step {step}: {e}"));
            assert_eq!(back.to_bytes().unwrap(), expected.to_bytes().unwrap(), "step {step}");
            assert_eq!(f.checksum(), format!("{:016x}", expected.checksum()), "step {step}");
            let bytes = std::fs::read(&path).unwrap();
            assert!(safetensors::SafeTensors::deserialize(&bytes).is_ok(), "step {step}: plain safetensors");
            let live: u64 = f.tensors().values().map(TensorEntry::len).sum();
            assert!(f.free_bytes() <= live.max(1 << 20) + 300_000 * 2, "step {step}: free space is bounded");
        }
        assert!(in_place > 130 && whole > 0, "both paths taken: {in_place} in place, {whole} whole");
    }

    #[test]
    fn one_updater_at_a_time() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.safetensors");
        sample().write(&path).unwrap();
        let first = IndexedFile::open(&path, "ggflow-test", 1, None).unwrap();
        let e = IndexedFile::open(&path, "ggflow-test", 1, None).err().expect("a second updater").to_string();
        assert!(e.contains("m.safetensors") && e.contains("another process has it open to update it"), "{e}");
        assert!(ModelFile::read(&path, "ggflow-test", 1, None).is_ok(), "readers take no lock");
        drop(first);
        assert!(IndexedFile::open(&path, "ggflow-test", 1, None).is_ok(), "free again");
    }

    #[test]
    fn a_damaged_tensor_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.safetensors");
        sample().write(&path).unwrap();
        let mut bytes = std::fs::read(&path).unwrap();
        let n = bytes.len();
        bytes[n - 1] ^= 1; // the last tensor in name order is `b`
        std::fs::write(&path, &bytes).unwrap();
        let e = ModelFile::read(&path, "ggflow-test", 1, None).unwrap_err().to_string();
        assert!(e.contains("tensor `b` does not match its checksum"), "{e}");
        let f = IndexedFile::open(&path, "ggflow-test", 1, None).unwrap();
        assert!(f.read("a").is_ok());
        assert!(f.read("b").unwrap_err().to_string().contains("`b` does not match"));
    }
}
