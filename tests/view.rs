//! `ggflow view` in a real browser: headless Chromium (Debian's, installed by
//! `crates/view/web/setup-tools.sh`, which `.ci/run` calls) driven by playwright-core through
//! `crates/view/web/check_page.mjs`, on the main job's output, side by side, and attached to a
//! live run. Without Chromium, Node.js or the npm packages the tests say so and skip.

use std::io::{BufRead, BufReader};
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use ggflow_test_support::{skip, workspace_root, write_wav};
use serde_json::Value;

fn ggflow() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_ggflow"));
    c.current_dir(workspace_root());
    c
}

fn fixture(name: &str) -> PathBuf {
    workspace_root().join("tests/fixtures").join(name)
}

/// Kills a background process when the test ends, whatever way it ends.
struct Background(Child);
impl Drop for Background {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn chromium() -> Option<PathBuf> {
    let path = std::env::var_os("CHROMIUM").map_or_else(|| PathBuf::from("/usr/bin/chromium"), PathBuf::from);
    path.is_file().then_some(path)
}

/// Why the browser tests cannot run here, if they cannot.
fn browser_missing() -> Option<String> {
    if chromium().is_none() {
        return Some(
            "no Chromium at /usr/bin/chromium or $CHROMIUM (crates/view/web/setup-tools.sh installs it)".into(),
        );
    }
    if Command::new("node").arg("--version").output().map_or(true, |o| !o.status.success()) {
        return Some("no Node.js on the PATH".into());
    }
    let web = workspace_root().join("crates/view/web/node_modules/playwright-core");
    if !web.is_dir() {
        return Some(format!("{} is missing (crates/view/web/setup-tools.sh runs npm ci)", web.display()));
    }
    None
}

fn run_main_job(dir: &Path) -> (PathBuf, PathBuf, Value) {
    let bvh = dir.join("arctic.bvh");
    let wav = fixture("arctic_a0007.wav");
    let out = ggflow().args(["run", "-q", "graphs/offline.ron", "-i"]).arg(&wav).arg("-o").arg(&bvh).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let timeline: Value = serde_json::from_slice(&std::fs::read(dir.join("arctic.timeline.json")).unwrap()).unwrap();
    (bvh, wav, timeline)
}

/// Starts `ggflow view ARGS --port 0`; returns it with the URL it printed.
fn start_view(args: &[&std::ffi::OsStr]) -> (Background, String) {
    let mut child = ggflow()
        .arg("view")
        .args(args)
        .args(["--port", "0"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
    let bg = Background(child);
    assert!(line.starts_with("http://127.0.0.1:"), "ggflow view printed {line:?}");
    (bg, line.trim().to_string())
}

/// The page as headless Chromium saw it (see check_page.mjs); screenshots go to `shots`.
fn check_page(url: &str, shots: &Path, mode: &str) -> Value {
    let script = workspace_root().join("crates/view/web/check_page.mjs");
    let out = Command::new("node")
        .arg(&script)
        .args([url, shots.to_str().unwrap(), mode])
        .env("CHROMIUM", chromium().unwrap())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let line = stdout.lines().last().unwrap_or("");
    let seen: Value = serde_json::from_str(line).unwrap_or_else(|e| {
        panic!("check_page: {e}\nstdout: {stdout}\nstderr: {}", String::from_utf8_lossy(&out.stderr))
    });
    assert!(seen.get("failure").is_none(), "{mode}: {}", seen["failure"]);
    assert_eq!(seen["console_errors"], serde_json::json!([]), "{mode}: console errors");
    seen
}

#[test]
fn the_page_shows_the_main_job_with_its_audio_timeline_and_pitch() {
    if let Some(why) = browser_missing() {
        return skip(why);
    }
    let dir = tempfile::tempdir().unwrap();
    let (bvh, wav, timeline) = run_main_job(dir.path());
    let (_view, url) = start_view(&[bvh.as_os_str(), "--audio".as_ref(), wav.as_os_str()]);
    let seen = check_page(&url, dir.path(), "file");
    println!("{seen}");
    let gestures = timeline["gestures"].as_array().unwrap().len();
    assert!(gestures > 0);
    assert_eq!(seen["lane_gestures"].as_u64(), Some(gestures as u64), "the lane shows every gesture of the timeline");
    let body = seen["body_pixels"].as_u64().unwrap();
    assert!(body > 2000, "the canvas draws the figure: {body} body pixels");
    let changed = seen["changed_pixels"].as_u64().unwrap();
    assert!(changed > 500, "playing moves the figure: {changed} pixels changed in a second");
    let tooltip = seen["tooltip"].as_str().unwrap_or("");
    assert!(tooltip.contains("predicted") && tooltip.contains("matched"), "{tooltip}");
}

#[test]
fn the_pitch_lane_holds_the_peaks_the_gestures_are_anchored_to() {
    let dir = tempfile::tempdir().unwrap();
    let (_, wav, timeline) = run_main_job(dir.path());
    let lane = ggflow_view::pitch::pitch_lane(&wav).unwrap();
    for g in timeline["gestures"].as_array().unwrap() {
        let anchor = g["slot"]["anchor_s"].as_f64().unwrap();
        assert!(
            lane.peaks.iter().any(|p| (p.time_s - anchor).abs() < 1e-6),
            "slot anchored at {anchor} s has no peak on the lane: {:?}",
            lane.peaks
        );
    }
}

#[test]
fn compare_shows_several_takes_side_by_side() {
    if let Some(why) = browser_missing() {
        return skip(why);
    }
    let dir = tempfile::tempdir().unwrap();
    let (bvh, wav, _) = run_main_job(dir.path());
    let random = dir.path().join("random.bvh");
    let out = ggflow()
        .args(["run", "-q", "graphs/baseline-random.ron", "-i"])
        .arg(&wav)
        .arg("-o")
        .arg(&random)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let (_view, url) = start_view(&[bvh.as_os_str(), "--compare".as_ref(), random.as_os_str()]);
    let seen = check_page(&url, dir.path(), "file");
    println!("{seen}");
    assert_eq!(seen["status"], "arctic.bvh · random.bvh");
    assert!(seen["body_pixels"].as_u64().unwrap() > 2000);
}

#[test]
fn the_page_follows_a_live_run() {
    if let Some(why) = browser_missing() {
        return skip(why);
    }
    let dir = tempfile::tempdir().unwrap();
    // 12 s of speech: the fixture three times, paced to real time.
    let (x, _, _) = ggflow_audio::decode_file_mono(fixture("arctic_a0007.wav"), 16000).unwrap();
    let speech: Vec<i16> = x.iter().map(|&v| (v * 32768.0) as i16).cycle().take(12 * 16000).collect();
    let wav = dir.path().join("speech.wav");
    write_wav(&wav, 16000, 1, &speech);
    let port = TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let _live = Background(
        ggflow()
            .args(["run", "graphs/live.ron", "--realtime", "-i"])
            .arg(&wav)
            .args(["--arg", &format!("ws={port}")])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    std::thread::sleep(Duration::from_millis(500));
    let (_view, url) = start_view(&["--live".as_ref(), format!("ws://127.0.0.1:{port}").as_ref()]);
    let seen = check_page(&url, dir.path(), "live");
    println!("{seen}");
    let poses = seen["poses"].as_array().unwrap();
    let (before, after) = (poses[0].as_u64().unwrap(), poses[1].as_u64().unwrap());
    assert!(after > before + 10, "pose messages keep arriving: {before} then {after}");
    assert!(seen["body_pixels"].as_u64().unwrap() > 2000, "the rig from the skeleton message is drawn");
    assert!(seen["changed_pixels"].as_u64().unwrap() > 200, "poses move the skeleton");
}

/// `bvh` in metres instead of centimetres: OFFSETs and the root's position channels (the first
/// three values of each frame, as on ggflow's standard skeleton) divided by 100.
fn in_metres(bvh: &str) -> String {
    let scale =
        |tokens: &[&str]| tokens.iter().map(|t| format!("{}", t.parse::<f64>().unwrap() / 100.0)).collect::<Vec<_>>();
    let mut out = String::new();
    let mut in_motion = false;
    let mut header = 0;
    for line in bvh.lines() {
        let trimmed = line.trim_start();
        if let Some(rest) = trimmed.strip_prefix("OFFSET") {
            let v = scale(&rest.split_whitespace().collect::<Vec<_>>());
            out += &format!("{}OFFSET {}\n", &line[..line.len() - trimmed.len()], v.join(" "));
        } else if trimmed.starts_with("MOTION") {
            in_motion = true;
            out += line;
            out += "\n";
        } else if in_motion && header < 2 {
            header += 1;
            out += line;
            out += "\n";
        } else if in_motion {
            let tokens: Vec<&str> = line.split_whitespace().collect();
            let mut v = scale(&tokens[..3]);
            v.extend(tokens[3..].iter().map(|t| t.to_string()));
            out += &v.join(" ");
            out += "\n";
        } else {
            out += line;
            out += "\n";
        }
    }
    out
}

#[test]
fn any_skeleton_in_any_unit_is_framed_and_drawn() {
    if let Some(why) = browser_missing() {
        return skip(why);
    }
    let dir = tempfile::tempdir().unwrap();
    let (bvh, _, _) = run_main_job(dir.path());
    let metres = dir.path().join("metres.bvh");
    std::fs::write(&metres, in_metres(&std::fs::read_to_string(&bvh).unwrap())).unwrap();
    let mut takes = vec![bvh, metres];
    // Real skeletons where the shared data is here: 6 channels on every joint (GENEA 2023), End
    // Sites, other channel orders (bvhtoolbox), 75 joints with fingers (ZeroEGGS).
    match ggflow_test_support::shared_data(&["motion/genea2023/sample1.bvh"]) {
        Some(data) => takes.extend(
            [
                "motion/genea2023/sample1.bvh",
                "motion/bvhtoolbox/test_freebvh.bvh",
                "motion/bvhtoolbox/test_mocapbank.bvh",
                "paired/zeggs-067/067_Speech_2_x_1_0.bvh",
            ]
            .map(|p| data.join(p)),
        ),
        None => skip("the real skeletons (GGFLOW_DATA) are absent; ggflow's own skeleton only"),
    }
    let mut body = Vec::new();
    for take in &takes {
        let (_view, url) = start_view(&[take.as_os_str()]);
        let seen = check_page(&url, dir.path(), "file");
        println!("{}: {seen}", take.display());
        let pixels = seen["body_pixels"].as_u64().unwrap();
        assert!(pixels > 2000, "{}: the figure is drawn ({pixels} pixels)", take.display());
        body.push(pixels as f64);
    }
    let ratio = body[1] / body[0];
    assert!((0.8..1.25).contains(&ratio), "metres are framed as centimetres: {} against {} pixels", body[1], body[0]);
}
