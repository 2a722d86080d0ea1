//! A growing sequence of fixed-size values kept in an anonymous temporary file instead of
//! memory, for nodes that decide at the end of the input and would otherwise hold the whole
//! utterance (an hour of 16 kHz samples is 230 MB).
//!
//! Values are appended in order and read back in chunks from any position (forwards for a
//! second pass, backwards for a backtrack). The file is unlinked from the start (`O_TMPFILE`
//! on Linux, in `$TMPDIR` or `/tmp`), so nothing is left behind whatever way the process ends;
//! it is read and written with `pread`/`write`, never mapped, so what it holds is page cache,
//! not the process's resident memory. Every failure (a full disk, an unwritable temporary
//! directory) is a [`SpillError`] naming what the file held.

use std::fs::File;
use std::io::Write;
use std::os::unix::fs::FileExt;
use std::path::Path;

/// Bytes buffered before a write to the file.
const WRITE_BUFFER: usize = 64 * 1024;

/// A value a [`Spill`] can hold: a fixed number of little-endian bytes.
pub trait SpillValue: Copy {
    const SIZE: usize;
    fn put(self, into: &mut Vec<u8>);
    fn get(bytes: &[u8]) -> Self;
}

macro_rules! spill_value {
    ($($t:ty),*) => {$(
        impl SpillValue for $t {
            const SIZE: usize = std::mem::size_of::<$t>();
            #[inline]
            fn put(self, into: &mut Vec<u8>) {
                into.extend_from_slice(&self.to_le_bytes());
            }
            #[inline]
            fn get(bytes: &[u8]) -> Self {
                let mut b = [0u8; std::mem::size_of::<$t>()];
                b.copy_from_slice(&bytes[..Self::SIZE]);
                <$t>::from_le_bytes(b)
            }
        }
    )*};
}
spill_value!(u8, f32, f64, u32, u64);

/// A failure of a spill file: what it held, what was being done, and the system's error.
#[derive(Debug, thiserror::Error)]
#[error("the temporary file holding {what} (in {dir}) could not be {op}: {source}")]
pub struct SpillError {
    pub what: &'static str,
    pub op: &'static str,
    pub dir: String,
    #[source]
    pub source: std::io::Error,
}

/// Values of type `T` in an anonymous temporary file; see the module documentation.
pub struct Spill<T: SpillValue> {
    what: &'static str,
    dir: String,
    file: File,
    /// Encoded values not written yet.
    pending: Vec<u8>,
    /// Values pushed (written or pending).
    len: u64,
    /// Values in the file.
    written: u64,
    /// Scratch for reads.
    bytes: Vec<u8>,
    _values: std::marker::PhantomData<T>,
}

impl<T: SpillValue> std::fmt::Debug for Spill<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Spill").field("what", &self.what).field("len", &self.len).finish()
    }
}

impl<T: SpillValue> Spill<T> {
    /// An empty spill in the system's temporary directory; `what` names its content in errors
    /// ("praat_pitch's samples").
    pub fn new(what: &'static str) -> Result<Self, SpillError> {
        Self::new_in(&std::env::temp_dir(), what)
    }

    /// An empty spill in `dir`.
    pub fn new_in(dir: &Path, what: &'static str) -> Result<Self, SpillError> {
        let shown = dir.display().to_string();
        let file = tempfile::tempfile_in(dir).map_err(|source| SpillError {
            what,
            op: "created",
            dir: shown.clone(),
            source,
        })?;
        Ok(Self::from_file(file, what, shown))
    }

    fn from_file(file: File, what: &'static str, dir: String) -> Self {
        Spill {
            what,
            dir,
            file,
            pending: Vec::with_capacity(WRITE_BUFFER),
            len: 0,
            written: 0,
            bytes: Vec::new(),
            _values: std::marker::PhantomData,
        }
    }

    fn error(&self, op: &'static str, source: std::io::Error) -> SpillError {
        SpillError { what: self.what, op, dir: self.dir.clone(), source }
    }

    /// Values pushed so far.
    pub fn len(&self) -> u64 {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Appends `value`.
    #[inline]
    pub fn push(&mut self, value: T) -> Result<(), SpillError> {
        value.put(&mut self.pending);
        self.len += 1;
        if self.pending.len() >= WRITE_BUFFER {
            self.flush()?;
        }
        Ok(())
    }

    /// Appends `values` in order.
    pub fn extend(&mut self, values: &[T]) -> Result<(), SpillError> {
        for &v in values {
            self.push(v)?;
        }
        Ok(())
    }

    /// Writes what is buffered to the file.
    fn flush(&mut self) -> Result<(), SpillError> {
        if self.pending.is_empty() {
            return Ok(());
        }
        let at = self.written * T::SIZE as u64;
        self.file.write_all_at(&self.pending, at).map_err(|e| self.error("written", e))?;
        self.written = self.len;
        self.pending.clear();
        Ok(())
    }

    /// Reads values `from..from + count` (clipped to what was pushed) into `out`, replacing its
    /// content.
    pub fn read(&mut self, from: u64, count: usize, out: &mut Vec<T>) -> Result<(), SpillError> {
        out.clear();
        let from = from.min(self.len);
        let count = (count as u64).min(self.len - from) as usize;
        if count == 0 {
            return Ok(());
        }
        self.flush()?;
        self.bytes.resize(count * T::SIZE, 0);
        let mut bytes = std::mem::take(&mut self.bytes);
        let read = self.file.read_exact_at(&mut bytes, from * T::SIZE as u64);
        if let Err(e) = read {
            self.bytes = bytes;
            return Err(self.error("read back", e));
        }
        out.extend(bytes.chunks_exact(T::SIZE).map(T::get));
        self.bytes = bytes;
        Ok(())
    }

    /// Forgets every value (the file is truncated; its space is given back).
    pub fn clear(&mut self) -> Result<(), SpillError> {
        self.pending.clear();
        self.len = 0;
        self.written = 0;
        self.file.set_len(0).map_err(|e| self.error("truncated", e))?;
        self.file.flush().map_err(|e| self.error("truncated", e))
    }
}

/// Bytes (formatted text a sink can only write once it has seen the end).
impl Spill<u8> {
    /// Appends `bytes`.
    pub fn extend_bytes(&mut self, bytes: &[u8]) -> Result<(), SpillError> {
        self.pending.extend_from_slice(bytes);
        self.len += bytes.len() as u64;
        if self.pending.len() >= WRITE_BUFFER {
            self.flush()?;
        }
        Ok(())
    }

    /// Writes every byte pushed, in order, to `w`, a buffer at a time. A failure to read the
    /// spill back is an error of kind `Other` carrying the [`SpillError`].
    pub fn copy_to(&mut self, w: &mut impl Write) -> std::io::Result<()> {
        self.flush().map_err(std::io::Error::other)?;
        let mut buffer = vec![0u8; WRITE_BUFFER];
        let mut at = 0u64;
        while at < self.written {
            let n = (self.written - at).min(WRITE_BUFFER as u64) as usize;
            let chunk = &mut buffer[..n];
            self.file.read_exact_at(chunk, at).map_err(|e| std::io::Error::other(self.error("read back", e)))?;
            w.write_all(chunk)?;
            at += n as u64;
        }
        Ok(())
    }
}

impl From<SpillError> for crate::NodeError {
    fn from(e: SpillError) -> Self {
        crate::NodeError::other(e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_come_back_in_chunks_from_anywhere() {
        let mut s = Spill::<f64>::new("test values").unwrap();
        let values = (0..100_000).map(|i| i as f64 * 0.5 - 3.0).collect::<Vec<_>>();
        s.extend(&values).unwrap();
        assert_eq!(s.len(), 100_000);
        let mut out = Vec::new();
        let mut back = Vec::new();
        let mut at = 0;
        while at < s.len() {
            s.read(at, 7777, &mut out).unwrap();
            back.extend_from_slice(&out);
            at += out.len() as u64;
        }
        assert_eq!(back, values);
        // Backwards, and past the end.
        s.read(99_990, 100, &mut out).unwrap();
        assert_eq!(out, values[99_990..]);
        s.read(200_000, 10, &mut out).unwrap();
        assert!(out.is_empty());
        // Pushing after reading appends.
        s.push(1e300).unwrap();
        s.read(100_000, 1, &mut out).unwrap();
        assert_eq!(out, [1e300]);
        s.clear().unwrap();
        assert!(s.is_empty());
        let mut text = Spill::<u8>::new("test text").unwrap();
        let lines = (0..20_000).map(|i| format!("{i} {}\n", i * 7)).collect::<String>();
        for line in lines.split_inclusive('\n') {
            text.extend_bytes(line.as_bytes()).unwrap();
        }
        assert_eq!(text.len(), lines.len() as u64);
        let mut copied = Vec::new();
        text.copy_to(&mut copied).unwrap();
        assert_eq!(copied, lines.as_bytes());
        let mut bits = Spill::<f32>::new("test bits").unwrap();
        bits.extend(&[f32::NAN, -0.0, f32::MIN_POSITIVE]).unwrap();
        let mut f = Vec::new();
        bits.read(0, 3, &mut f).unwrap();
        assert_eq!(
            f.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            [f32::NAN.to_bits(), (-0.0f32).to_bits(), 1 << 23]
        );
    }

    #[test]
    fn a_full_disk_is_an_error_naming_what_the_file_held() {
        // /dev/full fails every write with ENOSPC, as a full disk does.
        let Ok(full) = std::fs::OpenOptions::new().read(true).write(true).open("/dev/full") else {
            eprintln!("skipped: no /dev/full here");
            return;
        };
        let mut s = Spill::<f32>::from_file(full, "the test's samples", "/dev".into());
        let mut result = Ok(());
        for i in 0..100_000 {
            result = s.push(i as f32);
            if result.is_err() {
                break;
            }
        }
        let e = result.expect_err("a write to /dev/full fails").to_string();
        assert!(e.contains("the test's samples") && e.contains("written") && e.contains("No space left"), "{e}");
        let node_error: crate::NodeError = s.read(0, 1, &mut Vec::new()).unwrap_err().into();
        assert!(node_error.to_string().contains("the test's samples"), "{node_error}");
    }

    #[test]
    fn an_unusable_directory_is_an_error_and_nothing_is_left_behind() {
        let e = Spill::<u32>::new_in(Path::new("/nonexistent/spill/dir"), "test").unwrap_err().to_string();
        assert!(e.contains("/nonexistent/spill/dir") && e.contains("created"), "{e}");
        let dir = tempfile::tempdir().unwrap();
        {
            let mut s = Spill::<u32>::new_in(dir.path(), "test").unwrap();
            s.extend(&[1, 2, 3]).unwrap();
            let mut out = Vec::new();
            s.read(0, 3, &mut out).unwrap();
            assert_eq!(out, [1, 2, 3]);
            assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "the file has no name");
        }
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }
}
