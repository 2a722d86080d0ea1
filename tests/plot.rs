//! `ggflow plot` and `ggflow render`, judged on their outputs: SVG and PNG of the expected size and
//! content, an MP4 with a video and an audio stream as long as the speech. The video test needs
//! ffmpeg (`crates/view/web/setup-tools.sh` installs it) and skips without it.

use std::path::{Path, PathBuf};
use std::process::Command;

use ggflow_test_support::{skip, workspace_root};

fn ggflow() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_ggflow"));
    c.current_dir(workspace_root());
    c
}

fn ok(c: &mut Command) -> std::process::Output {
    let out = c.output().unwrap();
    assert!(out.status.success(), "{c:?}: {}", String::from_utf8_lossy(&out.stderr));
    out
}

fn wav() -> PathBuf {
    workspace_root().join("tests/fixtures/arctic_a0007.wav")
}

fn main_job(dir: &Path, graph: &str, name: &str) -> PathBuf {
    let bvh = dir.join(name);
    ok(ggflow().args(["run", "-q", graph, "-i"]).arg(wav()).arg("-o").arg(&bvh));
    bvh
}

/// Width and height from a PNG's IHDR chunk.
fn png_size(path: &Path) -> (u32, u32) {
    let b = std::fs::read(path).unwrap();
    assert_eq!(&b[..8], b"\x89PNG\r\n\x1a\n", "{} is a PNG", path.display());
    assert_eq!(&b[12..16], b"IHDR");
    let be = |i: usize| u32::from_be_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
    (be(16), be(20))
}

fn leftovers(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.file_name().to_string_lossy().into_owned()))
        .filter(|n| n.ends_with(".tmp"))
        .collect()
}

#[test]
fn the_pitch_figure_draws_f0_every_peak_and_the_slots() {
    let dir = tempfile::tempdir().unwrap();
    let bvh = main_job(dir.path(), "graphs/offline.ron", "a.bvh");
    let svg = dir.path().join("pitch.svg");
    ok(ggflow().arg("plot").arg(wav()).arg("--timeline").arg(bvh.with_extension("timeline.json")).arg("-o").arg(&svg));
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.starts_with("<svg") && text.trim_end().ends_with("</svg>"), "an SVG document");
    assert!(text.contains(r#"width="1200""#) && text.contains(r#"height="420""#));
    assert!(text.contains("<polyline"), "the F0 contour");
    let lane = ggflow_view::pitch::pitch_lane(&wav()).unwrap();
    assert!(!lane.peaks.is_empty());
    // One circle per peak, plus the legend's.
    assert_eq!(text.matches("<circle").count(), lane.peaks.len() + 1);
    assert!(text.contains("gesture slot") && text.contains("placed stroke"));

    let png = dir.path().join("pitch.png");
    ok(ggflow().arg("plot").arg(wav()).arg("-o").arg(&png));
    assert_eq!(png_size(&png), (1200, 420));
    assert!(leftovers(dir.path()).is_empty());
}

#[test]
fn the_eval_figure_and_the_contact_sheet_have_their_sizes() {
    let dir = tempfile::tempdir().unwrap();
    let gen = main_job(dir.path(), "graphs/offline.ron", "a.bvh");
    let reference = main_job(dir.path(), "graphs/baseline-random.ron", "random.bvh");
    let eval = dir.path().join("eval.svg");
    ok(ggflow().args(["plot", "--eval"]).arg(&gen).arg("--reference").arg(&reference).arg("-o").arg(&eval));
    let text = std::fs::read_to_string(&eval).unwrap();
    assert!(text.contains("wrist velocity") && text.contains("mean wrist speed over time"));
    assert!(text.matches("<polyline").count() >= 4, "two histograms and two speed curves");

    let sheet = dir.path().join("sheet.png");
    ok(ggflow().args(["plot", "--poses"]).arg(&gen).args(["--every", "1"]).arg("-o").arg(&sheet));
    // 4 s of motion: panels at 0, 1, 2, 3 s, front and side, 180 × 260 each, a 30 px header.
    assert_eq!(png_size(&sheet), (4 * 180, 2 * 260 + 30));
    let capped = dir.path().join("capped.png");
    ok(ggflow().args(["plot", "--poses"]).arg(&gen).args(["--every", "0.1", "--columns", "5"]).arg("-o").arg(&capped));
    assert_eq!(png_size(&capped).0, 5 * 180);
}

#[test]
fn plot_refuses_what_it_cannot_draw() {
    let dir = tempfile::tempdir().unwrap();
    let out = ggflow().arg("plot").arg(wav()).arg("-o").arg(dir.path().join("f.jpg")).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains(".svg or .png"));
    let out = ggflow().args(["plot", "-o"]).arg(dir.path().join("f.svg")).output().unwrap();
    assert_eq!(out.status.code(), Some(2), "nothing to draw");
    let bad = dir.path().join("bad.bvh");
    std::fs::write(&bad, "HIERARCHY\nROOT x\n").unwrap();
    let out = ggflow().args(["plot", "--poses"]).arg(&bad).arg("-o").arg(dir.path().join("s.png")).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("bad.bvh"));
    assert!(!dir.path().join("s.png").exists() && leftovers(dir.path()).is_empty());
}

#[test]
fn render_makes_an_mp4_with_sound_as_long_as_the_speech() {
    if Command::new("ffprobe").arg("-version").output().is_err() {
        return skip("no ffmpeg/ffprobe on the PATH (crates/view/web/setup-tools.sh installs them)");
    }
    let dir = tempfile::tempdir().unwrap();
    let bvh = main_job(dir.path(), "graphs/offline.ron", "a.bvh");
    let mp4 = dir.path().join("a.mp4");
    ok(ggflow().arg("render").arg(&bvh).arg("--audio").arg(wav()).arg("-o").arg(&mp4));
    let probe = ok(Command::new("ffprobe")
        .args(["-v", "error", "-show_entries", "format=duration:stream=codec_type,width,height", "-of", "json"])
        .arg(&mp4));
    let info: serde_json::Value = serde_json::from_slice(&probe.stdout).unwrap();
    let duration: f64 = info["format"]["duration"].as_str().unwrap().parse().unwrap();
    assert!((duration - 4.0).abs() < 0.1, "{duration} s");
    let streams = info["streams"].as_array().unwrap();
    let video = streams.iter().find(|s| s["codec_type"] == "video").expect("a video stream");
    assert_eq!((video["width"].as_u64(), video["height"].as_u64()), (Some(640), Some(480)));
    assert!(streams.iter().any(|s| s["codec_type"] == "audio"), "with its sound");
    assert!(leftovers(dir.path()).is_empty());
}

#[test]
fn render_without_ffmpeg_says_so_and_leaves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let bvh = main_job(dir.path(), "graphs/offline.ron", "a.bvh");
    let mp4 = dir.path().join("a.mp4");
    let out = ggflow().env("PATH", "").arg("render").arg(&bvh).arg("-o").arg(&mp4).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("ffmpeg") && err.contains("PATH"), "{err}");
    assert!(!mp4.exists() && leftovers(dir.path()).is_empty());
}
