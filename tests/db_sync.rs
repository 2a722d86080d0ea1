//! `ggflow db sync`: the database a sync leaves is the one `db build` writes of the directory as
//! it is now, after adding, changing and removing takes; only what changed is rebuilt; one
//! worker, two workers and two processes write the same bytes; bad inputs are named, not fatal.
//! The takes are the shared BVH files (skipped, with the reason, where the data is absent).

use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use ggflow_motion::augment::{apply, Augmentation};
use ggflow_motion::bvh::Bvh;
use ggflow_motion::db::Database;
use ggflow_motion::params::Side;
use ggflow_test_support::{run_processes, shared_data, workspace_root};

const TAKES: [&str; 4] = [
    "paired/zeggs-067/067_Speech_2_x_1_0.bvh",
    "motion/genea2023/sample1.bvh",
    "motion/bvhtoolbox/test_mocapbank.bvh",
    "motion/bvhtoolbox/test_freebvh.bvh",
];

fn ggflow(args: &[&str], paths: &[&Path]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_ggflow"));
    c.current_dir(workspace_root()).args(args).args(paths);
    c.output().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A corpus of the shared takes in two speakers' directories, plus a mirrored copy of one.
fn corpus(dir: &Path) -> Option<PathBuf> {
    let data = shared_data(&TAKES)?;
    let root = dir.join("corpus");
    for (i, t) in TAKES.iter().enumerate() {
        let sub = root.join(if i % 2 == 0 { "anna" } else { "ben" });
        std::fs::create_dir_all(&sub).unwrap();
        let src = data.join(t);
        std::fs::copy(&src, sub.join(src.file_name().unwrap())).unwrap();
    }
    let bvh = Bvh::read(data.join(TAKES[1])).unwrap();
    apply(&bvh, &Augmentation { mirror: true, ..Augmentation::default() })
        .unwrap()
        .write(root.join("ben/sample1_mirrored.bvh"))
        .unwrap();
    Some(root)
}

fn build(corpus: &Path, db: &Path, extra: &[&str]) -> Vec<u8> {
    let mut args = vec!["db", "build"];
    args.extend(extra);
    let o = ggflow(&args, &[corpus, Path::new("-o"), db]);
    assert!(o.status.success(), "{}", stderr(&o));
    std::fs::read(db).unwrap()
}

/// Syncs and returns the stderr line's counts (added, changed, removed, unchanged, failed).
fn sync(corpus: &Path, db: &Path, extra: &[&str]) -> (Output, [usize; 5]) {
    let mut args = vec!["db", "sync"];
    args.extend(extra);
    let o = ggflow(&args, &[corpus, Path::new("-o"), db]);
    let text = stderr(&o);
    assert!(!text.contains("panicked"), "{text}");
    let counts = ["added", "changed", "removed", "unchanged", "failed"].map(|w| {
        text.split(&format!(" {w}"))
            .next()
            .and_then(|a| a.rsplit(['(', ' ']).next())
            .and_then(|n| n.parse().ok())
            .unwrap_or(usize::MAX)
    });
    (o, counts)
}

/// The database a file holds, as a file written whole would hold it: a sync updates a file in
/// place, keeping its takes' ids and leaving freed space listed, so its bytes differ from a
/// build's while every take, stroke and clip is the same.
fn content(db: &Path) -> Vec<u8> {
    Database::load(db).unwrap().to_bytes().unwrap()
}

fn info(db: &Path) -> String {
    let o = ggflow(&["db", "info", "--json"], &[db]);
    assert!(o.status.success(), "{}", stderr(&o));
    String::from_utf8(o.stdout).unwrap()
}

#[test]
fn a_sync_writes_what_a_build_writes() {
    let dir = tempfile::tempdir().unwrap();
    let Some(corpus) = corpus(dir.path()) else { return };
    let (built, synced) = (dir.path().join("built.safetensors"), dir.path().join("synced.safetensors"));
    let want = build(&corpus, &built, &["--time-warp", "1.1"]);
    let (o, counts) = sync(&corpus, &synced, &["--time-warp", "1.1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(counts, [10, 0, 0, 0, 0], "{}", stderr(&o));
    assert!(std::fs::read(&synced).unwrap() == want, "the synced database differs from the built one");
    assert_eq!(info(&synced), info(&built));
    // nothing changed: nothing rebuilt, nothing written
    let (o, counts) = sync(&corpus, &synced, &["--time-warp", "1.1"]);
    assert_eq!(counts, [0, 0, 0, 10, 0], "{}", stderr(&o));
    assert!(stderr(&o).contains("up to date"), "{}", stderr(&o));
    // other options: the state does not apply, every take is built again
    let (o, counts) = sync(&corpus, &synced, &[]);
    assert_eq!(counts, [5, 0, 0, 0, 0], "{}", stderr(&o));
    assert!(stderr(&o).contains("options differ"), "{}", stderr(&o));
    assert!(std::fs::read(&synced).unwrap() == build(&corpus, &built, &[]));
}

/// Every rank and normalised value the matcher asks for, over a grid of query values.
fn matching(db: &Path) -> Vec<(Vec<u32>, Option<f64>)> {
    let db = Database::load(db).unwrap();
    let mut out = Vec::new();
    for side in [Side::Left, Side::Right] {
        for p in 0..6 {
            let Some((lo, hi)) = db.range(side, p) else { continue };
            for q in 0..7 {
                let v = lo + (hi - lo) * (q as f64 - 1.0) / 5.0;
                let mut ranks = Vec::new();
                db.ranks_into(side, p, v, &mut ranks);
                out.push((ranks, db.normalize(side, p, v)));
            }
        }
    }
    out
}

#[test]
fn after_removing_a_take_matching_is_that_of_a_database_built_without_it() {
    let dir = tempfile::tempdir().unwrap();
    let Some(corpus) = corpus(dir.path()) else { return };
    let synced = dir.path().join("synced.safetensors");
    let (o, _) = sync(&corpus, &synced, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let before = matching(&synced);
    std::fs::remove_file(corpus.join("anna/067_Speech_2_x_1_0.bvh")).unwrap();
    let (o, counts) = sync(&corpus, &synced, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(counts, [0, 0, 1, 4, 0], "{}", stderr(&o));
    let built = dir.path().join("built.safetensors");
    let want = build(&corpus, &built, &[]);
    assert!(content(&synced) == want);
    assert_eq!(matching(&synced), matching(&built));
    assert_ne!(matching(&synced), before, "removing the longest take changed nothing the matcher sees");
    assert_eq!(info(&synced), info(&built));
}

#[test]
fn changing_one_take_rebuilds_that_one() {
    let dir = tempfile::tempdir().unwrap();
    let Some(corpus) = corpus(dir.path()) else { return };
    let synced = dir.path().join("synced.safetensors");
    let (o, _) = sync(&corpus, &synced, &["--mirror"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let take = corpus.join("ben/sample1.bvh");
    let warped =
        apply(&Bvh::read(&take).unwrap(), &Augmentation { time_warp: 1.2, ..Augmentation::default() }).unwrap();
    warped.write(&take).unwrap();
    let inode = std::fs::metadata(&synced).unwrap().ino();
    let (o, counts) = sync(&corpus, &synced, &["--mirror"]);
    assert!(o.status.success(), "{}", stderr(&o));
    // the take and its mirrored variant, nothing else
    assert_eq!(counts, [0, 2, 0, 8, 0], "{}", stderr(&o));
    assert_eq!(std::fs::metadata(&synced).unwrap().ino(), inode, "updated in place, not rewritten");
    let built = dir.path().join("built.safetensors");
    let want = build(&corpus, &built, &["--mirror"]);
    assert!(content(&synced) == want);
    assert!(std::fs::read(&synced).unwrap() != want, "the file keeps its layout");
    assert_eq!(info(&synced), info(&built));
}

#[test]
fn one_worker_two_workers_and_two_processes_write_the_same_database() {
    let dir = tempfile::tempdir().unwrap();
    let Some(corpus) = corpus(dir.path()) else { return };
    let one = dir.path().join("one.safetensors");
    let (o, _) = sync(&corpus, &one, &["-w", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let want = std::fs::read(&one).unwrap();
    let two = dir.path().join("two.safetensors");
    let (o, _) = sync(&corpus, &two, &["-w", "2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::read(&two).unwrap() == want, "2 workers differ from 1");
    let procs = dir.path().join("procs.safetensors");
    let outputs = run_processes(dir.path(), 2, || {
        let mut c = Command::new(env!("CARGO_BIN_EXE_ggflow"));
        c.current_dir(workspace_root()).args(["db", "sync", "-w", "1"]).arg(&corpus).arg("-o").arg(&procs);
        c
    });
    for o in outputs {
        assert!(o.status.success(), "{}", stderr(&o));
    }
    assert!(std::fs::read(&procs).unwrap() == want, "2 processes differ from 1");
    // and an incremental sync across processes: one take removed
    std::fs::remove_file(corpus.join("anna/test_mocapbank.bvh")).unwrap();
    let (o, counts) = sync(&corpus, &one, &["-w", "2"]);
    assert_eq!(counts, [0, 0, 1, 4, 0], "{}", stderr(&o));
    assert!(content(&one) == build(&corpus, &dir.path().join("b.safetensors"), &[]));
}

#[test]
fn bad_inputs_are_named_and_the_sync_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let Some(corpus) = corpus(dir.path()) else { return };
    std::fs::write(corpus.join("anna/broken.bvh"), "HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 0").unwrap();
    let synced = dir.path().join("synced.safetensors");
    let (o, counts) = sync(&corpus, &synced, &[]);
    let text = stderr(&o);
    assert!(!o.status.success(), "a failed take fails the command: {text}");
    assert!(text.contains("broken.bvh"), "{text}");
    assert_eq!(counts, [5, 0, 0, 0, 1], "{text}");
    let built = dir.path().join("built.safetensors");
    let o = ggflow(&["db", "build"], &[&corpus, Path::new("-o"), &built]);
    assert!(std::fs::read(&synced).unwrap() == std::fs::read(&built).unwrap(), "{}", stderr(&o));
    // the broken take is tried again next time, the rest is current
    let (o, counts) = sync(&corpus, &synced, &[]);
    assert_eq!(counts, [0, 0, 0, 5, 1], "{}", stderr(&o));
    // a state file that is not one: a full sync, not a failure
    std::fs::remove_file(corpus.join("anna/broken.bvh")).unwrap();
    std::fs::write(dir.path().join("synced.safetensors.sync.json"), "{ not json").unwrap();
    let (o, counts) = sync(&corpus, &synced, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("not a sync state"), "{}", stderr(&o));
    assert_eq!(counts, [5, 0, 0, 0, 0], "{}", stderr(&o));
    // no corpus, a file for a corpus, an empty one
    for (what, path) in [
        ("no such directory", dir.path().join("missing")),
        ("not a directory", synced.clone()),
        ("no BVH files", dir.path().join("empty")),
    ] {
        let _ = std::fs::create_dir(dir.path().join("empty"));
        let (o, _) = sync(&path, &dir.path().join("x.safetensors"), &[]);
        let text = stderr(&o);
        assert!(!o.status.success() && text.contains(what) && text.contains(&*path.to_string_lossy()), "{text}");
        assert!(!dir.path().join("x.safetensors").exists());
    }
}

#[test]
fn relabelling_a_take_rebuilds_it_and_its_old_strokes_are_retracted() {
    let dir = tempfile::tempdir().unwrap();
    let Some(data) = shared_data(&TAKES) else { return };
    let corpus = dir.path().join("labelled");
    std::fs::create_dir_all(&corpus).unwrap();
    for t in [TAKES[0], TAKES[1]] {
        let src = data.join(t);
        std::fs::copy(&src, corpus.join(src.file_name().unwrap())).unwrap();
    }
    let stem = |t: &str| Path::new(t).file_stem().unwrap().to_string_lossy().into_owned();
    let labels = |t: &str| corpus.join(format!("{}.phases.csv", stem(t)));
    std::fs::write(labels(TAKES[0]), "start,end,label\n1.0,1.6,stroke\n3.0,3.5,stroke\n").unwrap();
    std::fs::write(labels(TAKES[1]), "start,end,label\n0.5,1.0,stroke\n").unwrap();
    let synced = dir.path().join("synced.safetensors");
    let (o, counts) = sync(&corpus, &synced, &["--labels"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(counts, [2, 0, 0, 0, 0], "{}", stderr(&o));
    // the BVH untouched, its labels changed: that take alone is rebuilt, with its new strokes
    std::fs::write(labels(TAKES[0]), "start,end,label\n1.0,1.6,stroke\n3.0,3.5,stroke\n5.0,5.4,stroke\n").unwrap();
    let (o, counts) = sync(&corpus, &synced, &["--labels"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(counts, [0, 1, 0, 1, 0], "{}", stderr(&o));
    let built = dir.path().join("built.safetensors");
    let want = build(&corpus, &built, &["--labels"]);
    assert!(content(&synced) == want, "the relabelled take's strokes are the new labels'");
    assert_eq!(Database::load(&synced).unwrap().len(), 4);
    // the label file removed: the take fails (no labels) and its strokes are retracted
    std::fs::remove_file(labels(TAKES[1])).unwrap();
    let (o, counts) = sync(&corpus, &synced, &["--labels"]);
    assert!(!o.status.success() && stderr(&o).contains("no label file"), "{}", stderr(&o));
    assert_eq!(counts, [0, 0, 0, 1, 1], "{}", stderr(&o));
    assert_eq!(Database::load(&synced).unwrap().len(), 3);
}
