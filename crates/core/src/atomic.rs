//! Files that appear under their final name only when complete.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::node::NodeError;

/// A file written to a temporary name beside its target and renamed into place by
/// [`AtomicFile::commit`]. Dropped without a commit, it removes the temporary file, so an
/// interrupted run never leaves a truncated output under the final name.
pub struct AtomicFile {
    target: PathBuf,
    temp: PathBuf,
    writer: Option<BufWriter<File>>,
}

impl AtomicFile {
    pub fn create(target: impl AsRef<Path>) -> Result<Self, NodeError> {
        let target = target.as_ref().to_path_buf();
        if target.as_os_str().is_empty() {
            return Err(NodeError::input("no output path given"));
        }
        if let Some(parent) = target.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent).map_err(|e| NodeError::io(parent, e))?;
        }
        let name = target.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let temp = target.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
        let file = File::create(&temp).map_err(|e| NodeError::io(&temp, e))?;
        Ok(AtomicFile { target, temp, writer: Some(BufWriter::with_capacity(1 << 16, file)) })
    }

    pub fn path(&self) -> &Path {
        &self.target
    }

    pub fn writer(&mut self) -> &mut BufWriter<File> {
        self.writer.as_mut().expect("writer present until commit")
    }

    /// Flushes, syncs and renames the file into place.
    pub fn commit(mut self) -> Result<(), NodeError> {
        if let Some(mut writer) = self.writer.take() {
            writer.flush().map_err(|e| NodeError::io(&self.temp, e))?;
            let file = writer.into_inner().map_err(|e| NodeError::io(&self.temp, e.into_error()))?;
            file.sync_all().map_err(|e| NodeError::io(&self.temp, e))?;
        }
        std::fs::rename(&self.temp, &self.target).map_err(|e| {
            // The writer is gone, so `Drop` no longer removes the temporary file.
            let _ = std::fs::remove_file(&self.temp);
            NodeError::io(&self.target, e)
        })
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.writer.is_some() {
            let _ = std::fs::remove_file(&self.temp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nothing_under_the_final_name_until_commit() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out.csv");
        let mut file = AtomicFile::create(&target).unwrap();
        writeln!(file.writer(), "a,b").unwrap();
        assert!(!target.exists());
        file.commit().unwrap();
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "a,b\n");

        let other = dir.path().join("other.csv");
        let mut file = AtomicFile::create(&other).unwrap();
        writeln!(file.writer(), "x").unwrap();
        drop(file);
        assert!(!other.exists());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn a_failed_rename_leaves_no_temporary_file() {
        let dir = tempfile::tempdir().unwrap();
        // A directory under the target name: the rename fails.
        let target = dir.path().join("d.csv");
        std::fs::create_dir(&target).unwrap();
        std::fs::write(target.join("inside"), "x").unwrap();
        let mut file = AtomicFile::create(&target).unwrap();
        writeln!(file.writer(), "a").unwrap();
        assert!(file.commit().is_err());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1, "only the directory");
    }
}
