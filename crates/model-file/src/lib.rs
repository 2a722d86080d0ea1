//! The one file type for what ggflow trains or builds (the parameter model, the phase model, the
//! gesture database): a safetensors file whose metadata holds
//!
//! - `format`: what the file is (`ggflow-param-model`, `ggflow-gesture-db`, …),
//! - `version`: the layout of that format, a positive integer,
//! - `checksum`: FNV-1a 64 (hex) over every other metadata entry and every tensor (below),
//!
//! plus whatever metadata and tensors the format defines. It is written through
//! [`ggflow_core::AtomicFile`], so an interrupted write never leaves a truncated model under the
//! final name, and read back with the format and version checked first, then the checksum, so a
//! corrupted or foreign file is an error that names the file and says what is wrong.
//!
//! The checksum covers, in this order: each metadata entry except `checksum`, sorted by key, as
//! `key 0 value 0`; then each tensor, sorted by name, as `name 0 dtype 0`, every dimension as a
//! little-endian `u64`, and its bytes.
//!
//! A file in the **indexed layout** ([`ModelFile::indexed`], [`indexed`]) can instead be changed in
//! place, a few tensors at a time, without reading or rewriting the rest: each tensor's checksum is
//! kept in the `checksums` metadata entry, the `checksum` covers the header alone (the tensors
//! entering as their name, dtype and shape), and the header is reserved at twice its size. It is
//! still a plain safetensors file: space freed in place is itself listed, as `free/N` byte tensors,
//! so the data has no holes. Readers see the same [`ModelFile`] in both layouts.

mod indexed;
pub use indexed::{IndexedFile, TensorEntry, Written};

use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

use safetensors::tensor::SafeTensors;
#[cfg(test)]
use safetensors::tensor::TensorView;
pub use safetensors::Dtype;

/// What went wrong reading or writing a model file. `file` names the file (or `<memory>`).
#[derive(Debug, thiserror::Error)]
pub enum ModelFileError {
    #[error("{file}: {source}")]
    Io { file: String, source: std::io::Error },
    #[error("{file}: not a readable safetensors file (truncated or corrupted?): {message}")]
    NotSafetensors { file: String, message: String },
    #[error("{file}: {}", wrong_format(found.as_deref(), expected))]
    WrongFormat { file: String, found: Option<String>, expected: String },
    #[error(
        "{file}: {format} version {found}, but this build reads version {supported}{}",
        rebuild.as_ref().map(|r| format!("; rebuild it: {r}")).unwrap_or_default()
    )]
    UnsupportedVersion { file: String, format: String, found: String, supported: u32, rebuild: Option<String> },
    #[error("{file}: corrupted: {message}")]
    Corrupted { file: String, message: String },
    #[error("{file}: cannot write: {message}")]
    Write { file: String, message: String },
    /// Another process holds the file open to update it ([`IndexedFile`]).
    #[error(
        "{file}: another process has it open to update it (a `ggflow db sync` running?); try again when that has \
         finished"
    )]
    Busy { file: String },
}

impl ModelFileError {
    /// The file the error is about.
    pub fn file(&self) -> &str {
        match self {
            ModelFileError::Io { file, .. }
            | ModelFileError::NotSafetensors { file, .. }
            | ModelFileError::WrongFormat { file, .. }
            | ModelFileError::UnsupportedVersion { file, .. }
            | ModelFileError::Corrupted { file, .. }
            | ModelFileError::Write { file, .. }
            | ModelFileError::Busy { file } => file,
        }
    }

    /// What is wrong, without the file name (for errors that name the file themselves).
    pub fn message(&self) -> String {
        let text = self.to_string();
        let prefix = format!("{}: ", self.file());
        text.strip_prefix(&prefix).map(str::to_string).unwrap_or(text)
    }
}

fn wrong_format(found: Option<&str>, expected: &str) -> String {
    match found {
        Some(f) => format!("a {f:?} file, expected {expected:?}"),
        None => format!("a safetensors file without `format` metadata, not a {expected:?} file"),
    }
}

pub type Result<T, E = ModelFileError> = std::result::Result<T, E>;

/// One stored tensor: element type, shape and little-endian bytes.
#[derive(Debug, Clone, PartialEq)]
pub struct TensorData {
    pub dtype: Dtype,
    pub shape: Vec<usize>,
    pub bytes: Vec<u8>,
}

/// A model file in memory: its format, version, metadata and tensors.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelFile {
    format: String,
    version: u32,
    metadata: BTreeMap<String, String>,
    tensors: BTreeMap<String, TensorData>,
    /// Names the file in errors.
    source: String,
    indexed: bool,
}

/// Metadata keys the type itself writes.
const RESERVED: [&str; 4] = ["format", "version", "checksum", indexed::CHECKSUMS];

impl ModelFile {
    /// An empty file of `format`, layout `version`.
    pub fn new(format: &str, version: u32) -> Self {
        ModelFile {
            format: format.to_string(),
            version,
            metadata: BTreeMap::new(),
            tensors: BTreeMap::new(),
            source: "<memory>".to_string(),
            indexed: false,
        }
    }

    /// Writes this file in the indexed layout (see the module doc), which [`IndexedFile`] can
    /// change in place.
    pub fn indexed(&mut self) -> &mut Self {
        self.indexed = true;
        self
    }

    /// Whether the file is in the indexed layout.
    pub fn is_indexed(&self) -> bool {
        self.indexed
    }

    pub fn format(&self) -> &str {
        &self.format
    }

    pub fn version(&self) -> u32 {
        self.version
    }

    /// Sets a metadata entry (`format`, `version` and `checksum` are the type's own).
    pub fn set_metadata(&mut self, key: &str, value: impl Into<String>) -> &mut Self {
        debug_assert!(!RESERVED.contains(&key), "`{key}` is written by ModelFile itself");
        self.metadata.insert(key.to_string(), value.into());
        self
    }

    /// Adds a tensor of little-endian `bytes`.
    pub fn add_tensor(&mut self, name: &str, dtype: Dtype, shape: Vec<usize>, bytes: Vec<u8>) -> &mut Self {
        self.tensors.insert(name.to_string(), TensorData { dtype, shape, bytes });
        self
    }

    /// Adds an F32 tensor.
    pub fn add_f32(&mut self, name: &str, shape: Vec<usize>, values: &[f32]) -> &mut Self {
        self.add_tensor(name, Dtype::F32, shape, values.iter().flat_map(|x| x.to_le_bytes()).collect())
    }

    /// Tensor names, sorted.
    pub fn tensor_names(&self) -> impl Iterator<Item = &str> {
        self.tensors.keys().map(String::as_str)
    }

    /// A metadata entry, or a "corrupted" error naming it.
    pub fn metadata(&self, key: &str) -> Result<&str> {
        self.metadata.get(key).map(String::as_str).ok_or_else(|| self.corrupted(format!("no `{key}` metadata")))
    }

    /// A metadata entry if present.
    pub fn metadata_opt(&self, key: &str) -> Option<&str> {
        self.metadata.get(key).map(String::as_str)
    }

    /// A tensor of type `dtype`, with `columns` columns when given (shape `[rows, columns]`) or
    /// one dimension otherwise; returns it and its row count.
    pub fn tensor(&self, name: &str, dtype: Dtype, columns: Option<usize>) -> Result<(&TensorData, usize)> {
        let t = self.tensors.get(name).ok_or_else(|| self.corrupted(format!("tensor `{name}` is missing")))?;
        if t.dtype != dtype {
            return Err(self.corrupted(format!("tensor `{name}` is {}, expected {dtype}", t.dtype)));
        }
        let rows = match (columns, t.shape.as_slice()) {
            (Some(c), &[r, c2]) if c2 == c => r,
            (None, &[r]) => r,
            _ => return Err(self.corrupted(format!("tensor `{name}` has shape {:?}", t.shape))),
        };
        Ok((t, rows))
    }

    /// An F32 tensor of exactly `shape`, as values; non-finite values are an error.
    pub fn f32_values(&self, name: &str, shape: &[usize]) -> Result<Vec<f32>> {
        let t = self.tensors.get(name).ok_or_else(|| self.corrupted(format!("tensor `{name}` is missing")))?;
        if t.dtype != Dtype::F32 || t.shape != shape {
            return Err(self.corrupted(format!("tensor `{name}`: {} {:?}, expected F32 {shape:?}", t.dtype, t.shape)));
        }
        let values: Vec<f32> = t.bytes.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
        if values.iter().any(|x| !x.is_finite()) {
            return Err(self.corrupted(format!("tensor `{name}` holds non-finite values")));
        }
        Ok(values)
    }

    /// A "corrupted" error naming this file.
    pub fn corrupted(&self, message: impl Into<String>) -> ModelFileError {
        ModelFileError::Corrupted { file: self.source.clone(), message: message.into() }
    }

    /// The checksum over everything but itself (see the module doc).
    pub fn checksum(&self) -> u64 {
        if self.indexed {
            let checksums = indexed::checksums_entry(self.tensors.iter().map(|(n, t)| (n.as_str(), &t.bytes[..])));
            let mut metadata = self.metadata.clone();
            metadata.insert(indexed::CHECKSUMS.to_string(), checksums);
            return indexed::header_checksum(
                &self.format,
                self.version,
                &metadata,
                self.tensors.iter().map(|(n, t)| (n.as_str(), t.dtype, &t.shape[..])),
            );
        }
        let mut h = Fnv1a::new();
        let version = self.version.to_string();
        let mut entries: Vec<(&str, &str)> = self.metadata.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect();
        entries.push(("format", &self.format));
        entries.push(("version", &version));
        entries.sort();
        for (k, v) in entries {
            h.write(k.as_bytes()).write(&[0]).write(v.as_bytes()).write(&[0]);
        }
        for (name, t) in &self.tensors {
            h.write(name.as_bytes()).write(&[0]).write(t.dtype.to_string().as_bytes()).write(&[0]);
            for &d in &t.shape {
                h.write(&(d as u64).to_le_bytes());
            }
            h.write(&t.bytes);
        }
        h.finish()
    }

    /// The safetensors bytes, with `format`, `version` and `checksum` in the metadata. The same
    /// file always gives the same bytes: metadata keys and tensors are in name order (the
    /// `safetensors` crate's writer orders metadata as a hash map iterates).
    pub fn to_bytes(&self) -> Result<Vec<u8>> {
        let mut metadata = serde_json::Map::new();
        for (k, v) in &self.metadata {
            metadata.insert(k.clone(), v.clone().into());
        }
        metadata.insert("format".into(), self.format.clone().into());
        metadata.insert("version".into(), self.version.to_string().into());
        metadata.insert("checksum".into(), format!("{:016x}", self.checksum()).into());
        if self.indexed {
            let checksums = indexed::checksums_entry(self.tensors.iter().map(|(n, t)| (n.as_str(), &t.bytes[..])));
            metadata.insert(indexed::CHECKSUMS.into(), checksums.into());
        }
        let mut header = serde_json::Map::new();
        header.insert("__metadata__".into(), metadata.into());
        let mut offset = 0usize;
        for (name, t) in &self.tensors {
            let elements: usize = t.shape.iter().product();
            if elements * t.dtype.bitsize() != t.bytes.len() * 8 {
                return Err(ModelFileError::Write {
                    file: self.source.clone(),
                    message: format!("tensor `{name}`: {} bytes for {} {:?}", t.bytes.len(), t.dtype, t.shape),
                });
            }
            let end = offset + t.bytes.len();
            header.insert(
                name.clone(),
                serde_json::json!({ "dtype": t.dtype.to_string(), "shape": t.shape, "data_offsets": [offset, end] }),
            );
            offset = end;
        }
        let mut text = serde_json::Value::Object(header).to_string().into_bytes();
        // The data starts 8-byte aligned, as the safetensors writer pads it; an indexed file
        // reserves room for its header to grow in place.
        let len = if self.indexed { indexed::header_capacity(text.len()) } else { text.len().div_ceil(8) * 8 };
        text.resize(len, b' ');
        let mut bytes = Vec::with_capacity(8 + text.len() + offset);
        bytes.extend_from_slice(&(text.len() as u64).to_le_bytes());
        bytes.extend_from_slice(&text);
        for t in self.tensors.values() {
            bytes.extend_from_slice(&t.bytes);
        }
        Ok(bytes)
    }

    /// Writes the file atomically: it appears under `path` only when complete.
    pub fn write(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        let file = path.display().to_string();
        let bytes = self.to_bytes()?;
        let io = |e: ggflow_core::NodeError| ModelFileError::Write { file: file.clone(), message: e.to_string() };
        let mut out = ggflow_core::AtomicFile::create(path).map_err(io)?;
        out.writer().write_all(&bytes).map_err(|source| ModelFileError::Io { file: file.clone(), source })?;
        // An unfinished in-place update of the file this one replaces must not be replayed onto it.
        indexed::discard_journal(path)?;
        out.commit().map_err(io)
    }

    /// Reads a file of `format` at layout `version`. `rebuild` says how to make a current one
    /// (e.g. "`ggflow db build TAKES -o FILE`"), for files of another version.
    pub fn read(path: impl AsRef<Path>, format: &str, version: u32, rebuild: Option<&str>) -> Result<Self> {
        let path = path.as_ref();
        let file = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|source| ModelFileError::Io { file: file.clone(), source })?;
        Self::from_bytes(&bytes, &file, format, version, rebuild).map_err(|e| indexed::with_journal_hint(path, e))
    }

    /// [`ModelFile::read`] from bytes; `file` names the source in errors.
    pub fn from_bytes(bytes: &[u8], file: &str, format: &str, version: u32, rebuild: Option<&str>) -> Result<Self> {
        let not_st = |e: safetensors::SafeTensorError| ModelFileError::NotSafetensors {
            file: file.to_string(),
            message: e.to_string(),
        };
        let st = SafeTensors::deserialize(bytes).map_err(not_st)?;
        let (_, header) = SafeTensors::read_metadata(bytes).map_err(not_st)?;
        let mut metadata: BTreeMap<String, String> =
            header.metadata().clone().unwrap_or_default().into_iter().collect();
        check_format(&mut metadata, file, format, version, rebuild)?;
        let stored = metadata.remove("checksum");
        let checksums = metadata.remove(indexed::CHECKSUMS);
        let mut tensors = BTreeMap::new();
        for (name, view) in st.tensors() {
            if checksums.is_some() && indexed::is_free(&name) {
                continue;
            }
            tensors.insert(
                name,
                TensorData { dtype: view.dtype(), shape: view.shape().to_vec(), bytes: view.data().to_vec() },
            );
        }
        let model = ModelFile {
            format: format.to_string(),
            version,
            metadata,
            tensors,
            source: file.to_string(),
            indexed: checksums.is_some(),
        };
        // The header's checksum covers the tensors' listed checksums; each tensor is checked
        // against its own.
        let computed = match &checksums {
            Some(listed) => {
                let mut metadata = model.metadata.clone();
                metadata.insert(indexed::CHECKSUMS.to_string(), listed.clone());
                let tensors = model.tensors.iter().map(|(n, t)| (n.as_str(), t.dtype, &t.shape[..]));
                indexed::header_checksum(format, version, &metadata, tensors)
            }
            None => model.checksum(),
        };
        let computed = format!("{computed:016x}");
        match stored {
            Some(s) if s == computed => {}
            Some(s) => return Err(model.corrupted(format!("checksum mismatch (stored {s}, computed {computed})"))),
            None => return Err(model.corrupted("no `checksum` metadata")),
        }
        if let Some(listed) = checksums {
            let actual = indexed::checksums_entry(model.tensors.iter().map(|(n, t)| (n.as_str(), &t.bytes[..])));
            if listed != actual {
                let bad = indexed::first_mismatch(&listed, &actual);
                return Err(model.corrupted(format!("tensor `{bad}` does not match its checksum")));
            }
        }
        Ok(model)
    }
}

impl ModelFile {
    /// A safetensors file written before ggflow's files carried `format`, `version` and
    /// `checksum` (version 0 here): its metadata and tensors as they are, unchecked. Only for
    /// formats that keep reading such files; a file that does carry a `format` is read with
    /// [`ModelFile::from_bytes`] instead.
    pub fn from_legacy_bytes(bytes: &[u8], file: &str, format: &str) -> Result<Self> {
        let not_st = |e: safetensors::SafeTensorError| ModelFileError::NotSafetensors {
            file: file.to_string(),
            message: e.to_string(),
        };
        let st = SafeTensors::deserialize(bytes).map_err(not_st)?;
        let (_, header) = SafeTensors::read_metadata(bytes).map_err(not_st)?;
        let metadata = header.metadata().clone().unwrap_or_default().into_iter().collect();
        let tensors = st
            .tensors()
            .into_iter()
            .map(|(name, view)| {
                (name, TensorData { dtype: view.dtype(), shape: view.shape().to_vec(), bytes: view.data().to_vec() })
            })
            .collect();
        Ok(ModelFile {
            format: format.to_string(),
            version: 0,
            metadata,
            tensors,
            source: file.to_string(),
            indexed: false,
        })
    }

    /// Whether the safetensors `bytes` carry a `format` entry (a file of this type), as opposed
    /// to a legacy file ([`ModelFile::from_legacy_bytes`]); `None` if they are not safetensors.
    pub fn has_format(bytes: &[u8]) -> Option<bool> {
        let (_, header) = SafeTensors::read_metadata(bytes).ok()?;
        Some(header.metadata().as_ref().is_some_and(|m| m.contains_key("format")))
    }

    /// A tensor, whatever its type and shape.
    pub fn tensor_data(&self, name: &str) -> Option<&TensorData> {
        self.tensors.get(name)
    }
}

/// Checks (and removes) the `format` and `version` entries of a file's metadata.
fn check_format(
    metadata: &mut BTreeMap<String, String>,
    file: &str,
    format: &str,
    version: u32,
    rebuild: Option<&str>,
) -> Result<()> {
    let found = metadata.remove("format");
    if found.as_deref() != Some(format) {
        return Err(ModelFileError::WrongFormat { file: file.to_string(), found, expected: format.to_string() });
    }
    let found_version = metadata.remove("version").unwrap_or_else(|| "(none)".to_string());
    if found_version.parse::<u32>().ok() != Some(version) {
        return Err(ModelFileError::UnsupportedVersion {
            file: file.to_string(),
            format: format.to_string(),
            found: found_version,
            supported: version,
            rebuild: rebuild.map(str::to_string),
        });
    }
    Ok(())
}

/// FNV-1a, 64 bit: the checksum of every ggflow model file (and of corpus inputs).
pub use ggflow_core::Fnv1a;

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> ModelFile {
        let mut m = ModelFile::new("ggflow-test", 3);
        m.set_metadata("config", "{\"a\":1}");
        m.add_f32("w", vec![2, 2], &[1.0, 2.0, 3.0, 4.0]);
        m.add_tensor("idx", Dtype::I64, vec![1], 7i64.to_le_bytes().to_vec());
        m
    }

    #[test]
    fn round_trips_through_a_file_written_atomically() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.safetensors");
        let m = sample();
        m.write(&path).unwrap();
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1, "no temporary file left");
        let back = ModelFile::read(&path, "ggflow-test", 3, None).unwrap();
        assert_eq!(back.metadata("config").unwrap(), "{\"a\":1}");
        assert_eq!(back.f32_values("w", &[2, 2]).unwrap(), vec![1.0, 2.0, 3.0, 4.0]);
        assert_eq!(back.tensor("idx", Dtype::I64, None).unwrap().1, 1);
        assert_eq!(back.checksum(), m.checksum());
        assert_eq!(back.to_bytes().unwrap(), m.to_bytes().unwrap(), "bytes are deterministic");
    }

    #[test]
    fn the_checksum_covers_metadata_names_shapes_and_bytes() {
        let base = sample().checksum();
        let mut m = sample();
        m.set_metadata("config", "{\"a\":2}");
        assert_ne!(m.checksum(), base);
        let mut m = sample();
        m.add_f32("w", vec![4], &[1.0, 2.0, 3.0, 4.0]);
        assert_ne!(m.checksum(), base, "shape");
        let mut m = sample();
        m.add_f32("w", vec![2, 2], &[1.0, 2.0, 3.0, 5.0]);
        assert_ne!(m.checksum(), base, "bytes");
    }

    #[test]
    fn wrong_format_version_or_bytes_are_errors_that_say_so() {
        let bytes = sample().to_bytes().unwrap();
        let e = ModelFile::from_bytes(&bytes, "f.st", "ggflow-other", 3, None).unwrap_err().to_string();
        assert!(e.contains("f.st") && e.contains("\"ggflow-test\" file, expected \"ggflow-other\""), "{e}");
        let e = ModelFile::from_bytes(&bytes, "f.st", "ggflow-test", 4, Some("`make it`")).unwrap_err().to_string();
        assert!(e.contains("version 3, but this build reads version 4; rebuild it: `make it`"), "{e}");
        let e = ModelFile::from_bytes(&bytes[..bytes.len() / 2], "f.st", "ggflow-test", 3, None).unwrap_err();
        assert!(matches!(e, ModelFileError::NotSafetensors { .. }), "{e}");
        // Flip one byte of tensor data (the last byte of the file).
        let mut bad = bytes.clone();
        *bad.last_mut().unwrap() ^= 1;
        let e = ModelFile::from_bytes(&bad, "f.st", "ggflow-test", 3, None).unwrap_err().to_string();
        assert!(e.contains("corrupted: checksum mismatch"), "{e}");
        let plain = safetensors::serialize(Vec::<(&str, TensorView)>::new(), None).unwrap();
        let e = ModelFile::from_bytes(&plain, "f.st", "ggflow-test", 3, None).unwrap_err().to_string();
        assert!(e.contains("without `format` metadata"), "{e}");
    }

    #[test]
    fn tensor_checks_name_dtype_and_shape() {
        let m = sample();
        assert!(m.tensor("nope", Dtype::F32, None).unwrap_err().to_string().contains("`nope` is missing"));
        assert!(m.tensor("w", Dtype::F64, Some(2)).unwrap_err().to_string().contains("expected F64"));
        assert!(m.tensor("w", Dtype::F32, Some(3)).unwrap_err().to_string().contains("shape [2, 2]"));
        assert_eq!(m.tensor("w", Dtype::F32, Some(2)).unwrap().1, 2);
        assert!(m.f32_values("w", &[4]).is_err());
    }
}
