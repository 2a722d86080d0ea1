//! Files that appear under their final name only when complete.

use std::collections::BTreeSet;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

use crate::node::NodeError;

/// The temporary files of this process not yet committed or removed: what an exit that skips
/// destructors (a second Ctrl-C, a run that does not stop in time) removes through
/// [`remove_pending`]. Process-wide on purpose: the exit path cannot reach the sinks that own them.
static PENDING: Mutex<BTreeSet<PathBuf>> = Mutex::new(BTreeSet::new());

fn pending() -> std::sync::MutexGuard<'static, BTreeSet<PathBuf>> {
    PENDING.lock().unwrap_or_else(|p| p.into_inner())
}

/// Whether outputs replace write-protected files (`ggflow --force`): a policy of the whole
/// process, set once by the command line before anything is written.
static REPLACE_PROTECTED: AtomicBool = AtomicBool::new(false);

/// Lets [`AtomicFile::create`] replace write-protected files (the replacement keeps their mode).
pub fn replace_protected_files(yes: bool) {
    REPLACE_PROTECTED.store(yes, Ordering::Relaxed);
}

/// Removes every temporary file of this process not yet committed, before an abrupt exit.
pub fn remove_pending() {
    for temp in std::mem::take(&mut *pending()) {
        let _ = std::fs::remove_file(temp);
    }
}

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
            std::fs::create_dir_all(parent).map_err(|e| {
                // Name the output the user gave, and say which part of its path is in the way.
                let blocker = parent.ancestors().find(|a| a.is_file());
                let why = match blocker {
                    Some(file) => format!("{} is a file, not a directory", file.display()),
                    None => format!("cannot make its directory {}: {e}", parent.display()),
                };
                NodeError::io(&target, std::io::Error::new(e.kind(), why))
            })?;
        }
        // A file its owner protected is not replaced behind their back (the rename would), not
        // even by root.
        if let Ok(meta) = std::fs::metadata(&target) {
            if meta.is_file() && meta.permissions().readonly() && !REPLACE_PROTECTED.load(Ordering::Relaxed) {
                return Err(NodeError::input(format!(
                    "{} is write-protected; make it writable (chmod u+w), or give --force, to replace it",
                    target.display()
                )));
            }
        }
        let name = target.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let temp = target.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
        let file = File::create(&temp).map_err(|e| {
            let dir = temp.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
            NodeError::io(&target, std::io::Error::new(e.kind(), format!("cannot write in {}: {e}", dir.display())))
        })?;
        pending().insert(temp.clone());
        Ok(AtomicFile { target, temp, writer: Some(BufWriter::with_capacity(1 << 16, file)) })
    }

    pub fn path(&self) -> &Path {
        &self.target
    }

    pub fn writer(&mut self) -> &mut BufWriter<File> {
        self.writer.as_mut().expect("writer present until commit")
    }

    /// Flushes, syncs and renames the file into place; a file it replaces keeps its mode.
    pub fn commit(mut self) -> Result<(), NodeError> {
        let written = self.finish_writing();
        let renamed = written.and_then(|()| {
            if let Ok(meta) = std::fs::metadata(&self.target) {
                if meta.is_file() {
                    let _ = std::fs::set_permissions(&self.temp, meta.permissions());
                }
            }
            std::fs::rename(&self.temp, &self.target).map_err(|e| NodeError::io(&self.target, e))
        });
        if renamed.is_err() {
            let _ = std::fs::remove_file(&self.temp);
        }
        pending().remove(&self.temp);
        renamed
    }

    /// Errors name the output, not the temporary file the user never asked for.
    fn finish_writing(&mut self) -> Result<(), NodeError> {
        if let Some(mut writer) = self.writer.take() {
            writer.flush().map_err(|e| NodeError::io(&self.target, e))?;
            let file = writer.into_inner().map_err(|e| NodeError::io(&self.target, e.into_error()))?;
            file.sync_all().map_err(|e| NodeError::io(&self.target, e))?;
        }
        Ok(())
    }
}

/// The output files of one run, committed together when the run has succeeded, or none of them:
/// a run never leaves a new BVH beside an old timeline, or a timeline without its BVH. The
/// executor that made the group commits or abandons it; sinks hand their finished files to it
/// (through a [`Committer`]) instead of renaming them themselves.
#[derive(Default)]
pub struct CommitGroup {
    files: Mutex<Vec<(String, AtomicFile)>>,
}

impl std::fmt::Debug for CommitGroup {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let files = self.files.lock().unwrap_or_else(|p| p.into_inner());
        f.debug_struct("CommitGroup")
            .field("files", &files.iter().map(|(n, a)| (n, &a.target)).collect::<Vec<_>>())
            .finish()
    }
}

impl CommitGroup {
    /// Holds `file` (finished by node `node`) until [`CommitGroup::commit_all`].
    pub fn add(&self, node: &str, file: AtomicFile) {
        self.files.lock().unwrap_or_else(|p| p.into_inner()).push((node.to_string(), file));
    }

    /// Writes every file out, checks that every target can take it, then renames them all. On a
    /// failure before the renames (a full disk, a directory under a target's name) no file is
    /// committed; returns the node whose file failed, with the error.
    pub fn commit_all(&self) -> Result<(), (String, NodeError)> {
        let mut files = std::mem::take(&mut *self.files.lock().unwrap_or_else(|p| p.into_inner()));
        for (node, file) in &mut files {
            file.finish_writing().map_err(|e| (node.clone(), e))?;
        }
        for (node, file) in &files {
            if file.target.is_dir() {
                let e = std::io::Error::new(std::io::ErrorKind::IsADirectory, "a directory is in the way");
                return Err((node.clone(), NodeError::io(&file.target, e)));
            }
        }
        for (node, file) in files {
            file.commit().map_err(|e| (node, e))?;
        }
        Ok(())
    }

    /// Removes every file's temporary: the run's outputs are not written.
    pub fn abandon(&self) {
        self.files.lock().unwrap_or_else(|p| p.into_inner()).clear();
    }
}

/// How a sink commits its finished files: into the run's [`CommitGroup`] (built by the executor,
/// from [`crate::BuildContext::committer`]), or at once for a node built alone.
#[derive(Debug, Clone, Default)]
pub struct Committer {
    group: Option<std::sync::Arc<CommitGroup>>,
    node: String,
}

impl Committer {
    pub fn new(group: Option<std::sync::Arc<CommitGroup>>, node: &str) -> Committer {
        Committer { group, node: node.to_string() }
    }

    /// Commits `file` now, or hands it to the run's group to be committed with the others.
    pub fn commit(&self, file: AtomicFile) -> Result<(), NodeError> {
        match &self.group {
            Some(g) => {
                g.add(&self.node, file);
                Ok(())
            }
            None => file.commit(),
        }
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        // After a commit the temporary name is gone from the pending set (renamed or removed).
        if pending().remove(&self.temp) {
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

    #[test]
    fn an_output_that_cannot_be_made_is_named_with_what_is_in_the_way() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("afile");
        std::fs::write(&file, "x").unwrap();
        let target = file.join("sub").join("x.csv");
        let e = AtomicFile::create(&target).err().expect("refused").to_string();
        assert!(e.starts_with(&target.display().to_string()), "{e}");
        assert!(e.contains(&format!("{} is a file, not a directory", file.display())), "{e}");
        // A directory no file can be made in (procfs refuses new files, even to root).
        let e = AtomicFile::create("/proc/ggflow-test.csv").err().expect("refused").to_string();
        assert!(e.starts_with("/proc/ggflow-test.csv: cannot write in /proc:"), "{e}");
        assert!(!e.contains(".tmp:"), "the temporary file the user never asked for is not named: {e}");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1, "nothing made");
    }

    #[test]
    fn a_write_protected_file_is_not_replaced_and_a_replaced_file_keeps_its_mode() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("keep.csv");
        std::fs::write(&target, "old").unwrap();
        std::fs::set_permissions(&target, std::fs::Permissions::from_mode(0o444)).unwrap();
        let e = AtomicFile::create(&target).err().expect("refused").to_string();
        assert!(e.contains("write-protected"), "{e}");
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "old");

        let shared = dir.path().join("shared.csv");
        std::fs::write(&shared, "old").unwrap();
        std::fs::set_permissions(&shared, std::fs::Permissions::from_mode(0o640)).unwrap();
        let mut file = AtomicFile::create(&shared).unwrap();
        writeln!(file.writer(), "new").unwrap();
        file.commit().unwrap();
        assert_eq!(std::fs::metadata(&shared).unwrap().permissions().mode() & 0o777, 0o640);
    }
}
