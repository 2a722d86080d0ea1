//! Corpus runs that remember: the output tree mirrors the input tree, links, duplicates and
//! collisions are reported, a rerun redoes only what is missing, stale or failed, a killed or
//! interrupted run resumes, the JSON report lists every file, and two processes give the bytes
//! one process gives.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use ggflow_test_support::{pcm16, run_processes, workspace_root, write_wav};
use serde_json::Value;

fn ggflow() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_ggflow"));
    c.current_dir(workspace_root());
    c
}

/// `seconds` of a voiced signal whose F0 glides around `f0` (so the gesture path has peaks),
/// different for every `f0`.
fn speech_like(path: &Path, f0: f64, seconds: f64) {
    let rate = 16000.0;
    let mut phase = 0.0f64;
    let samples: Vec<i16> = (0..(seconds * rate) as usize)
        .map(|i| {
            let t = i as f64 / rate;
            let f = f0 * (1.0 + 0.25 * (2.0 * std::f64::consts::PI * 0.7 * t).sin());
            phase += f / rate;
            let voiced = (t * 1.3).fract() < 0.7;
            let pulse = if phase.fract() < f / rate { 1.0 } else { 0.0 };
            pcm16(if voiced {
                (0.3 * pulse + 0.05 * (2.0 * std::f64::consts::PI * 3.0 * phase).sin()) as f32
            } else {
                0.0
            })
        })
        .collect();
    write_wav(path, 16000, 1, &samples);
}

fn run(input: &Path, output: &Path, extra: &[&str]) -> (std::process::ExitStatus, String) {
    let out = ggflow()
        .args(["run", "-q", "graphs/offline.ron", "-i"])
        .arg(input)
        .arg("-o")
        .arg(output)
        .args(extra)
        .output()
        .unwrap();
    (out.status, String::from_utf8_lossy(&out.stderr).into_owned())
}

fn report(path: &Path) -> Vec<(String, String)> {
    let r: Value = serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap();
    let root = r["input"].as_str().unwrap().to_string();
    r["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| {
            let input = f["input"].as_str().unwrap();
            (
                input.strip_prefix(&root).unwrap_or(input).trim_start_matches('/').to_string(),
                f["status"].as_str().unwrap().to_string(),
            )
        })
        .collect()
}

fn status_of<'a>(files: &'a [(String, String)], name: &str) -> &'a str {
    files.iter().find(|(f, _)| f == name).map(|(_, s)| s.as_str()).unwrap_or_else(|| panic!("{name} not in {files:?}"))
}

fn modified(path: &Path) -> std::time::SystemTime {
    std::fs::metadata(path).unwrap().modified().unwrap()
}

#[test]
fn the_output_tree_mirrors_the_input_tree_and_links_duplicates_and_collisions_are_reported() {
    let dir = tempfile::tempdir().unwrap();
    let (input, output) = (dir.path().join("in"), dir.path().join("out"));
    std::fs::create_dir_all(input.join("a")).unwrap();
    std::fs::create_dir_all(input.join("b/deep")).unwrap();
    speech_like(&input.join("a/x.wav"), 120.0, 3.0);
    speech_like(&input.join("b/x.wav"), 180.0, 3.0);
    speech_like(&input.join("b/deep/y.wav"), 150.0, 3.0);
    std::fs::copy(input.join("a/x.wav"), input.join("copy.wav")).unwrap();
    std::os::unix::fs::symlink(input.join("b/x.wav"), input.join("a/link.wav")).unwrap();
    speech_like(&input.join("b/deep/y.wave"), 200.0, 3.0);
    std::fs::write(input.join("notes.txt"), "not audio").unwrap();
    let json = dir.path().join("report.json");
    let (status, err) = run(&input, &output, &["--report", json.to_str().unwrap()]);
    assert!(status.success(), "{err}");
    for out in ["a/x.bvh", "a/x.timeline.json", "b/x.bvh", "b/x.timeline.json", "b/deep/y.bvh"] {
        assert!(output.join(out).is_file(), "{out} missing: {err}");
    }
    assert_ne!(std::fs::read(output.join("a/x.bvh")).unwrap(), std::fs::read(output.join("b/x.bvh")).unwrap());
    assert!(!output.join("copy.bvh").exists() && !output.join("a/link.bvh").exists());
    let files = report(&json);
    assert_eq!(status_of(&files, "a/x.wav"), "done");
    assert_eq!(status_of(&files, "copy.wav"), "left out", "same contents as a/x.wav");
    assert_eq!(status_of(&files, "a/link.wav"), "left out", "a link to b/x.wav");
    assert_eq!(status_of(&files, "b/deep/y.wave"), "left out", "would write b/deep/y.bvh too");
    assert!(err.contains("a/link.wav") && err.contains("copy.wav") && err.contains("y.wave"), "{err}");
    // A directory input needs an output directory.
    let out = ggflow().args(["run", "graphs/offline.ron", "-i"]).arg(&input).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn a_rerun_redoes_only_the_missing_stale_and_failed_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let (input, output) = (dir.path().join("in"), dir.path().join("out"));
    std::fs::create_dir_all(&input).unwrap();
    for (k, f0) in [110.0, 140.0, 170.0, 200.0].iter().enumerate() {
        speech_like(&input.join(format!("s{k}.wav")), *f0, 3.0);
    }
    std::fs::write(input.join("broken.wav"), b"RIFF....WAVEjunk").unwrap();
    let json = dir.path().join("report.json");
    let rep = ["--report", json.to_str().unwrap()];
    let (status, err) = run(&input, &output, &rep);
    assert_eq!(status.code(), Some(1), "a failed file fails the run: {err}");
    assert!(err.contains("broken.wav"), "{err}");
    let first = report(&json);
    assert_eq!(status_of(&first, "broken.wav"), "failed");
    assert_eq!(first.iter().filter(|(_, s)| s == "done").count(), 4);
    let before = modified(&output.join("s0.bvh"));

    // Nothing changed: only the failed file is tried again.
    let (_, err) = run(&input, &output, &rep);
    assert!(err.contains("4 of 5 inputs already done and current"), "{err}");
    assert_eq!(modified(&output.join("s0.bvh")), before, "a current output is not rewritten");
    std::fs::remove_file(input.join("broken.wav")).unwrap();
    let (status, err) = run(&input, &output, &rep);
    assert!(status.success() && err.contains("nothing to do"), "{err}");
    assert!(report(&json).iter().all(|(_, s)| s == "current"));

    // A missing output, a changed input: those two are redone.
    std::fs::remove_file(output.join("s1.timeline.json")).unwrap();
    speech_like(&input.join("s2.wav"), 230.0, 3.0);
    let (status, err) = run(&input, &output, &rep);
    assert!(status.success(), "{err}");
    let files = report(&json);
    assert_eq!((status_of(&files, "s0.wav"), status_of(&files, "s1.wav")), ("current", "done"));
    assert_eq!((status_of(&files, "s2.wav"), status_of(&files, "s3.wav")), ("done", "current"));
    assert!(output.join("s1.timeline.json").is_file());

    // Another argument makes every output stale.
    let (status, _) = run(&input, &output, &["--report", json.to_str().unwrap(), "--arg", "idle=0"]);
    assert!(status.success());
    assert!(report(&json).iter().all(|(_, s)| s == "done"));
    let manifest: Value =
        serde_json::from_slice(&std::fs::read(output.join(".ggflow-manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["entries"].as_object().unwrap().len(), 4);
    assert!(!output.join(".ggflow-journal-0.jsonl").exists(), "the journal is folded into the manifest");
}

/// A corpus of `n` different 40 s files.
fn corpus(dir: &Path, n: usize) -> PathBuf {
    let input = dir.join("in");
    std::fs::create_dir_all(&input).unwrap();
    for k in 0..n {
        speech_like(&input.join(format!("f{k:02}.wav")), 100.0 + 9.0 * k as f64, 40.0);
    }
    input
}

fn journal_lines(output: &Path) -> usize {
    std::fs::read_to_string(output.join(".ggflow-journal-0.jsonl")).map_or(0, |t| t.lines().count())
}

#[test]
fn a_killed_run_resumes_without_redoing_the_files_it_finished() {
    let dir = tempfile::tempdir().unwrap();
    let input = corpus(dir.path(), 12);
    let output = dir.path().join("out");
    let mut child = ggflow()
        .args(["run", "-q", "graphs/offline.ron", "-i"])
        .arg(&input)
        .arg("-o")
        .arg(&output)
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(60);
    while journal_lines(&output) < 2 {
        assert!(Instant::now() < deadline, "no file finished in a minute");
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let finished = journal_lines(&output);
    assert!(finished < 12, "the run ended before it was killed; make the corpus larger");
    let json = dir.path().join("report.json");
    let (status, err) = run(&input, &output, &["--report", json.to_str().unwrap()]);
    assert!(status.success(), "{err}");
    let files = report(&json);
    let current = files.iter().filter(|(_, s)| s == "current").count();
    assert!(
        current >= finished.saturating_sub(1) && current >= 1,
        "{current} current after {finished} finished: {files:?}"
    );
    assert_eq!(current + files.iter().filter(|(_, s)| s == "done").count(), 12);
    assert!(!dir.path().read_dir().unwrap().any(|e| e.unwrap().file_name().to_string_lossy().ends_with(".tmp")));
    // Every output is complete: a third run has nothing to do.
    let (_, err) = run(&input, &output, &[]);
    assert!(err.contains("nothing to do"), "{err}");
}

#[test]
fn ctrl_c_finishes_the_files_in_flight_exits_130_and_the_run_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let input = corpus(dir.path(), 12);
    let output = dir.path().join("out");
    let child = ggflow()
        .args(["run", "-q", "graphs/offline.ron", "-i"])
        .arg(&input)
        .arg("-o")
        .arg(&output)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(60);
    while journal_lines(&output) < 1 {
        assert!(Instant::now() < deadline, "no file finished in a minute");
        std::thread::sleep(Duration::from_millis(2));
    }
    // SAFETY: kill(2) on our own child's pid.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{err}");
    assert!(err.contains("interrupted") && err.contains("resume"), "{err}");
    let manifest: Value =
        serde_json::from_slice(&std::fs::read(output.join(".ggflow-manifest.json")).unwrap()).unwrap();
    let done = manifest["entries"].as_object().unwrap().len();
    assert!((1..12).contains(&done), "{done} files done before the interrupt");
    let (status, err) = run(&input, &output, &[]);
    assert!(status.success() && err.contains(&format!("{done} of 12 inputs already done")), "{err}");
}

#[test]
fn two_processes_write_the_bytes_one_process_writes() {
    let dir = tempfile::tempdir().unwrap();
    let input = corpus(dir.path(), 6);
    let one = dir.path().join("one");
    let (status, err) = run(&input, &one, &[]);
    assert!(status.success(), "{err}");
    let two = dir.path().join("two");
    let outputs = run_processes(dir.path(), 2, || {
        let mut c = ggflow();
        c.args(["run", "-q", "graphs/offline.ron", "-i"]).arg(&input).arg("-o").arg(&two);
        c
    });
    for out in outputs {
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    }
    for k in 0..6 {
        for ext in ["bvh", "timeline.json"] {
            let name = format!("f{k:02}.{ext}");
            assert!(
                std::fs::read(one.join(&name)).unwrap() == std::fs::read(two.join(&name)).unwrap(),
                "{name} differs"
            );
        }
    }
    let manifest: Value = serde_json::from_slice(&std::fs::read(two.join(".ggflow-manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["entries"].as_object().unwrap().len(), 6, "both processes' files are in the manifest");
}
