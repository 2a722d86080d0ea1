//! The manifest and its journals: a torn journal line is not a record, a foreign manifest is an
//! error that names it, and saving folds the journals in.

use std::io::Write;

use ggflow_corpus::{Entry, Fingerprint, Journal, Manifest, MANIFEST};

fn entry(sum: &str) -> Entry {
    Entry {
        input: Fingerprint { size: 10, modified_ns: 1, checksum: sum.into() },
        graph_hash: "g".into(),
        outputs: vec!["x.bvh".into()],
        error: None,
        seconds: 0.1,
        media_seconds: 4.0,
    }
}

#[test]
fn a_torn_journal_line_is_ignored_and_saving_folds_the_journals() {
    let dir = tempfile::tempdir().unwrap();
    let journal = Journal::open(dir.path(), 0).unwrap();
    journal.record("a.wav", &entry("1")).unwrap();
    journal.record("b.wav", &entry("2")).unwrap();
    // A kill in the middle of the third line.
    let mut f = std::fs::OpenOptions::new().append(true).open(dir.path().join(".ggflow-journal-0.jsonl")).unwrap();
    f.write_all(br#"{"key":"c.wav","input":{"size":1"#).unwrap();
    Journal::open(dir.path(), 1).unwrap().record("d.wav", &entry("4")).unwrap();
    let m = Manifest::load(dir.path()).unwrap();
    assert_eq!(m.entries.keys().collect::<Vec<_>>(), ["a.wav", "b.wav", "d.wav"]);
    m.save(dir.path()).unwrap();
    let names: Vec<String> =
        std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    assert_eq!(names, [MANIFEST], "journals folded in and removed");
    assert_eq!(Manifest::load(dir.path()).unwrap(), m);
}

#[test]
fn a_manifest_that_is_not_ggflows_is_an_error_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join(MANIFEST), "{\"hello\": 1}").unwrap();
    let e = Manifest::load(dir.path()).unwrap_err().to_string();
    assert!(e.contains(MANIFEST) && e.contains("move it away"), "{e}");
    std::fs::write(dir.path().join(MANIFEST), r#"{"format":"other","version":1,"entries":{}}"#).unwrap();
    let e = Manifest::load(dir.path()).unwrap_err().to_string();
    assert!(e.contains("other"), "{e}");
}
