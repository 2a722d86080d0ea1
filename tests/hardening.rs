//! Defects a bad-input probe found (issue 18), each as the command a user would type: a stop
//! request ends a blocked run, an abandoned run leaves no temporary file, a write-protected output
//! is not replaced, `db build` with nothing built keeps the old database, an empty corpus is an
//! error.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use ggflow_test_support::{pcm16, workspace_root, write_wav};

fn ggflow() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_ggflow"));
    c.current_dir(workspace_root());
    c
}

fn temporaries(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tmp"))
        .collect()
}

/// `seconds` of white noise at 16 kHz (a long input whose processing takes seconds).
fn noise(path: &Path, seconds: f64, seed: u32) {
    let mut x = seed;
    let samples: Vec<i16> = (0..(16000.0 * seconds) as usize)
        .map(|_| {
            x = x.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            pcm16(0.3 * ((x >> 8) as f32 / (1u32 << 24) as f32 - 0.5))
        })
        .collect();
    write_wav(path, 16000, 1, &samples);
}

fn signal(child: &std::process::Child, sig: i32) {
    // SAFETY: kill(2) on our own child's pid.
    unsafe { libc::kill(child.id() as i32, sig) };
}

/// Waits for `child` at most `limit`; returns its exit code and how long it took.
fn wait(mut child: std::process::Child, limit: Duration) -> (Option<i32>, Duration) {
    let t0 = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return (status.code(), t0.elapsed());
        }
        if t0.elapsed() > limit {
            let _ = child.kill();
            panic!("still running {limit:?} after the stop request");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn sigterm_ends_a_run_blocked_on_a_fifo_within_a_second_or_so() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("f.wav");
    assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    let out = dir.path().join("x.bvh");
    let child = ggflow()
        .args(["run", "graphs/offline.ron", "-i"])
        .arg(&fifo)
        .arg("-o")
        .arg(&out)
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(300));
    signal(&child, libc::SIGTERM);
    let (code, took) = wait(child, Duration::from_secs(5));
    assert_eq!(code, Some(130));
    assert!(took < Duration::from_millis(1800), "took {took:?} to stop");
    assert!(!out.exists() && temporaries(dir.path()).is_empty());
}

#[test]
fn a_batch_run_waiting_for_peers_that_never_come_stops_on_sigint() {
    let child = ggflow()
        .args(["run", "graphs/energy.ron", "-i", "tests/fixtures", "-o"])
        .arg(tempfile::tempdir().unwrap().path().join("out"))
        .args(["--processes", "2", "--process", "0"])
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(300));
    signal(&child, libc::SIGINT);
    let (code, took) = wait(child, Duration::from_secs(5));
    assert_eq!(code, Some(130));
    assert!(took < Duration::from_millis(1800), "took {took:?} to stop");
}

#[test]
fn ctrl_c_in_features_abandons_the_file_and_leaves_no_temporary() {
    let dir = tempfile::tempdir().unwrap();
    // Twenty minutes of noise: the extraction takes seconds.
    let wav = dir.path().join("long.wav");
    noise(&wav, 1200.0, 12345);
    let out = dir.path().join("f.csv");
    let child = ggflow()
        .args(["features"])
        .arg(&wav)
        .args(["--set", "egemaps", "-o"])
        .arg(&out)
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(400));
    signal(&child, libc::SIGINT);
    let (code, _) = wait(child, Duration::from_secs(5));
    assert_eq!(code, Some(130), "an abandoned extraction is not a success");
    assert!(!out.exists(), "no CSV covering part of the audio");
    assert!(temporaries(dir.path()).is_empty(), "{:?}", temporaries(dir.path()));
}

#[test]
fn a_write_protected_output_is_not_replaced() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ro.csv");
    std::fs::write(&out, "mine").unwrap();
    std::fs::set_permissions(&out, std::fs::Permissions::from_mode(0o444)).unwrap();
    let run = ggflow()
        .args(["run", "-q", "graphs/energy.ron", "-i", "tests/fixtures/arctic_a0007.wav", "-o"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(!run.status.success());
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(err.contains("ro.csv") && err.contains("write-protected"), "{err}");
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "mine");
    assert_eq!(std::fs::metadata(&out).unwrap().permissions().mode() & 0o777, 0o444);
    assert!(temporaries(dir.path()).is_empty());
    // With --force the file is replaced and keeps its mode.
    let run = ggflow()
        .args(["run", "-q", "--force", "graphs/energy.ron", "-i", "tests/fixtures/arctic_a0007.wav", "-o"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    assert!(std::fs::read_to_string(&out).unwrap().starts_with("frameTime,"), "replaced");
    assert_eq!(std::fs::metadata(&out).unwrap().permissions().mode() & 0o777, 0o444);
    assert!(temporaries(dir.path()).is_empty());
}

#[test]
fn db_build_with_nothing_built_keeps_the_old_database() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("db.safetensors");
    // A database of one take first: the committed output of the main job (ggflow's own skeleton).
    let bvh = workspace_root().join("tests/fixtures/offline/arctic_a0007.bvh");
    let built = ggflow().args(["db", "build"]).arg(&bvh).arg("-o").arg(&db).output().unwrap();
    assert!(built.status.success(), "{}", String::from_utf8_lossy(&built.stderr));
    let before = std::fs::read(&db).unwrap();
    let bad = dir.path().join("bad.bvh");
    std::fs::write(&bad, "HIERARCHY\nROOT Hips\n{\n").unwrap();
    let run = ggflow().args(["db", "build"]).arg(&bad).arg("-o").arg(&db).output().unwrap();
    assert!(!run.status.success());
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(err.contains("bad.bvh") && err.contains("left as it was"), "{err}");
    assert!(std::fs::read(&db).unwrap() == before, "the database is unchanged");
}

#[test]
fn an_empty_corpus_is_an_error_and_creates_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("in");
    std::fs::create_dir(&input).unwrap();
    let out = dir.path().join("out");
    let run = ggflow().args(["run", "graphs/offline.ron", "-i"]).arg(&input).arg("-o").arg(&out).output().unwrap();
    assert_eq!(run.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&run.stderr).contains("holds no wav"));
    assert!(!out.exists());
}

#[test]
fn the_outputs_of_a_run_commit_together_or_not_at_all() {
    let dir = tempfile::tempdir().unwrap();
    // A directory under the BVH's name: the BVH cannot be committed, so neither is the timeline.
    let bvh = dir.path().join("o.bvh");
    std::fs::create_dir(&bvh).unwrap();
    let run = ggflow()
        .args(["run", "-q", "graphs/offline.ron", "-i", "tests/fixtures/arctic_a0007.wav", "-o"])
        .arg(&bvh)
        .output()
        .unwrap();
    assert!(!run.status.success());
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(err.contains("o.bvh"), "{err}");
    assert!(!dir.path().join("o.timeline.json").exists(), "the timeline is not written without its BVH");
    assert!(temporaries(dir.path()).is_empty());
}

#[test]
fn an_interrupted_offline_run_writes_nothing_and_exits_130() {
    let dir = tempfile::tempdir().unwrap();
    let wav = dir.path().join("long.wav");
    noise(&wav, 1200.0, 777);
    let out = dir.path().join("f.csv");
    let child = ggflow()
        .args(["run", "graphs/features.ron", "-i"])
        .arg(&wav)
        .arg("-o")
        .arg(&out)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(400));
    signal(&child, libc::SIGINT);
    let out_all = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out_all.stderr);
    assert_eq!(out_all.status.code(), Some(130), "{err}");
    assert!(err.contains("no output was written"), "{err}");
    assert!(!out.exists(), "a CSV covering part of the audio would be wrong");
    assert!(temporaries(dir.path()).is_empty());
}

#[test]
fn meaningless_segmenter_settings_and_a_graph_without_a_sink_are_errors() {
    let out = ggflow()
        .args(["segment", "tests/fixtures/offline/arctic_a0007.bvh", "--segmenter", "(hold_speed: -1)"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("hold_speed") && err.contains("≥ 0"), "{err}");

    let dir = tempfile::tempdir().unwrap();
    let graph = dir.path().join("nosink.ron");
    std::fs::write(
        &graph,
        r#"Graph(args: {"input": ()}, nodes: [Node(id: "wav", kind: "wav_source", params: (path: "$input")), Node(id: "f", kind: "framer")], edges: ["wav.audio -> f.audio"])"#,
    )
    .unwrap();
    let out = ggflow().arg("validate").arg(&graph).args(["-i", "tests/fixtures/arctic_a0007.wav"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no sink"), "{err}");
}

#[test]
fn inputs_too_short_or_not_files_say_so() {
    let dir = tempfile::tempdir().unwrap();
    // One sample: shorter than any analysis frame, so no CSV (a header alone would pass for one).
    let wav = dir.path().join("one.wav");
    write_wav(&wav, 16000, 1, &[100i16]);
    let csv = dir.path().join("one.csv");
    let out = ggflow().arg("features").arg(&wav).args(["--set", "egemaps", "-o"]).arg(&csv).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("shorter than one analysis frame"));
    assert!(!csv.exists() && temporaries(dir.path()).is_empty());
    // A take with no frames.
    let text = std::fs::read_to_string(workspace_root().join("tests/fixtures/offline/arctic_a0007.bvh")).unwrap();
    let hierarchy = &text[..text.find("MOTION").unwrap()];
    let zero = dir.path().join("zero.bvh");
    std::fs::write(&zero, format!("{hierarchy}MOTION\nFrames: 0\nFrame Time: 0.033333\n")).unwrap();
    let out = ggflow().arg("segment").arg(&zero).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no frames"));
    // A device is not a BVH file.
    let out = ggflow().args(["db", "build", "/dev/urandom", "-o"]).arg(dir.path().join("db")).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/dev/urandom") && err.contains("not a BVH file"), "{err}");
}

#[test]
fn an_implausible_frame_time_is_refused_alike_by_segment_db_build_and_eval_naming_the_input() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(workspace_root().join("tests/fixtures/offline/arctic_a0007.bvh")).unwrap();
    let (hierarchy, motion) = text.split_at(text.find("MOTION").unwrap());
    let frames: Vec<&str> = motion.lines().skip(3).collect();
    for frame_time in ["1e-300", "1e300", "0.0001", "2"] {
        let take = dir.path().join(format!("ft{frame_time}.bvh"));
        let body =
            format!("{hierarchy}MOTION\nFrames: {}\nFrame Time: {frame_time}\n{}\n", frames.len(), frames.join("\n"));
        std::fs::write(&take, body).unwrap();
        let name = take.file_name().unwrap().to_string_lossy().to_string();
        let db = dir.path().join("db.safetensors");
        let runs = [
            ggflow().arg("segment").arg(&take).output().unwrap(),
            ggflow().args(["db", "build"]).arg(&take).arg("-o").arg(&db).output().unwrap(),
            ggflow().arg("eval").arg(&take).output().unwrap(),
        ];
        for out in runs {
            assert!(!out.status.success());
            let err = String::from_utf8_lossy(&out.stderr);
            assert!(err.contains(&name) && err.contains("1–1000 fps"), "Frame Time {frame_time}: {err}");
        }
        assert!(!db.exists());
    }
}

/// A tmpfs of `bytes` mounted on a fresh directory, unmounted when dropped; `None` (with the
/// reason printed) where this process may not mount one.
struct SmallDisk {
    dir: tempfile::TempDir,
}

impl SmallDisk {
    fn mount(bytes: u64) -> Option<SmallDisk> {
        let dir = tempfile::tempdir().unwrap();
        let out = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={bytes}"), "tmpfs"])
            .arg(dir.path())
            .output();
        match out {
            Ok(o) if o.status.success() => Some(SmallDisk { dir }),
            Ok(o) => {
                eprintln!("SKIP: cannot mount a small tmpfs here: {}", String::from_utf8_lossy(&o.stderr).trim());
                None
            }
            Err(e) => {
                eprintln!("SKIP: cannot run mount: {e}");
                None
            }
        }
    }
}

impl Drop for SmallDisk {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(self.dir.path()).status();
    }
}

#[test]
fn a_full_disk_fails_the_run_names_the_output_and_leaves_the_old_outputs_and_no_temporary() {
    let wav = workspace_root().join("tests/fixtures/librivox_0870.wav");
    let run = |output: &Path| {
        ggflow().args(["run", "-q", "graphs/offline.ron", "-i"]).arg(&wav).arg("-o").arg(output).output().unwrap()
    };
    // How much the run writes: the BVH and its timeline.
    let scratch = tempfile::tempdir().unwrap();
    let full = scratch.path().join("o.bvh");
    let out = run(&full);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let page = 4096;
    let pages = |p: &Path| std::fs::metadata(p).unwrap().len().div_ceil(page);
    let timeline_pages = pages(&scratch.path().join("o.timeline.json"));
    assert!(timeline_pages >= 2);
    // A disk with room for the BVH and one page more: the timeline cannot be written.
    let Some(disk) = SmallDisk::mount((pages(&full) + 1) * page) else { return };
    let target = disk.dir.path().join("o.bvh");
    let out = run(&target);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("No space left on device"), "{err}");
    assert!(err.contains("o.timeline.json") || err.contains("o.bvh"), "the error names the output: {err}");
    assert!(!err.contains("/.o."), "the error names the output, not a temporary file: {err}");
    let left: Vec<_> = std::fs::read_dir(disk.dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert!(left.is_empty(), "left on the full disk: {left:?}");
    // Old outputs of an earlier run stay as they were, both of them.
    std::fs::write(&target, "old bvh").unwrap();
    std::fs::write(disk.dir.path().join("o.timeline.json"), "old timeline").unwrap();
    let out = run(&target);
    assert!(!out.status.success());
    assert_eq!(std::fs::read_to_string(&target).unwrap(), "old bvh");
    assert_eq!(std::fs::read_to_string(disk.dir.path().join("o.timeline.json")).unwrap(), "old timeline");
    assert!(temporaries(disk.dir.path()).is_empty());
}

#[test]
fn a_truncated_database_and_an_output_that_cannot_be_made_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let take = workspace_root().join("tests/fixtures/offline/arctic_a0007.bvh");
    let db = dir.path().join("db.safetensors");
    let out = ggflow().args(["db", "build", "-o"]).arg(&db).arg(&take).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let bytes = std::fs::read(&db).unwrap();
    let cut = dir.path().join("cut.safetensors");
    let wav = workspace_root().join("tests/fixtures/arctic_a0007.wav");
    for n in [0, 7, 100, bytes.len() / 2, bytes.len() - 1] {
        std::fs::write(&cut, &bytes[..n]).unwrap();
        let info = ggflow().args(["db", "info"]).arg(&cut).output().unwrap();
        let err = String::from_utf8_lossy(&info.stderr);
        assert!(!info.status.success() && err.contains("cut.safetensors: not a ggflow gesture database"), "{n}: {err}");
        let bvh = dir.path().join("o.bvh");
        let run = ggflow()
            .args(["run", "-q", "graphs/offline.ron", "-i"])
            .arg(&wav)
            .arg("-o")
            .arg(&bvh)
            .arg("--arg")
            .arg(format!("db={}", cut.display()))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&run.stderr);
        assert!(!run.status.success() && err.contains("cut.safetensors: not a ggflow gesture database"), "{n}: {err}");
        assert!(!bvh.exists(), "nothing written");
    }
    // An output under a file, and one in a directory no file can be made in (procfs, even as root).
    let file = dir.path().join("afile");
    std::fs::write(&file, "x").unwrap();
    for (target, says) in [
        (file.join("o.csv"), format!("{} is a file, not a directory", file.display())),
        ("/proc/ggflow-o.csv".into(), "/proc/ggflow-o.csv: cannot write in /proc".to_string()),
    ] {
        let out = ggflow().arg("features").arg(&wav).arg("-o").arg(&target).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && err.contains(&says) && !err.contains(".tmp:"), "{err}");
    }
    assert!(temporaries(dir.path()).is_empty());
}
