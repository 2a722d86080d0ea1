//! `remove_pending` removes every uncommitted temporary file of the process: alone in its test
//! binary (its own process), so that it cannot remove another test's files.

use std::io::Write;

use ggflow_core::{remove_pending, AtomicFile};

#[test]
fn remove_pending_removes_what_is_not_committed() {
    let dir = tempfile::tempdir().unwrap();
    let mut open = AtomicFile::create(dir.path().join("a.csv")).unwrap();
    writeln!(open.writer(), "x").unwrap();
    let done = AtomicFile::create(dir.path().join("b.csv")).unwrap();
    done.commit().unwrap();
    remove_pending();
    let names: Vec<String> =
        std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    assert_eq!(names, ["b.csv"], "the open file's temporary is gone, the committed file stays");
    // As an abrupt exit would: no destructor runs.
    std::mem::forget(open);
}
