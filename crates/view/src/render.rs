//! `ggflow render`: a video of a BVH with its sound. Each frame is drawn by the contact sheet's
//! skeleton drawing ([`crate::plot::draw_skeleton`], a three-quarter view), and the frames and the
//! WAV are encoded by ffmpeg (H.264 and AAC in MP4), an optional runtime tool found on the PATH.
//! The video is written under a temporary name and renamed when ffmpeg has finished.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use ggflow_motion::Bvh;
use plotters::prelude::*;

use crate::plot::{draw_error, draw_skeleton, fonts, SkeletonView, FONT_NAME};
use crate::ViewError;

#[derive(Debug, Clone)]
pub struct RenderConfig {
    /// Frame size in pixels (even numbers: H.264 in yuv420p needs them).
    pub size: (u32, u32),
    /// The ffmpeg to run (default: `ffmpeg` on the PATH).
    pub ffmpeg: PathBuf,
    /// The view: degrees about the vertical from the front.
    pub yaw_deg: f64,
}

impl Default for RenderConfig {
    fn default() -> Self {
        RenderConfig { size: (640, 480), ffmpeg: PathBuf::from("ffmpeg"), yaw_deg: 30.0 }
    }
}

/// What was written.
#[derive(Debug, Clone, PartialEq)]
pub struct Rendered {
    pub frames: usize,
    pub fps: f64,
}

/// Renders `bvh` (with `audio`, and the strokes of `placed` marked along the bottom) to `out`.
pub fn render_video(
    bvh: &Path,
    audio: Option<&Path>,
    placed: &[(f64, f64)],
    out: &Path,
    config: &RenderConfig,
) -> Result<Rendered, ViewError> {
    if out.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() != Some("mp4") {
        return Err(ViewError::Ffmpeg { file: out.to_path_buf(), msg: "expected a .mp4 file name".into() });
    }
    let (w, h) = config.size;
    if w < 16 || h < 16 || w % 2 == 1 || h % 2 == 1 {
        return Err(ViewError::Ffmpeg {
            file: out.to_path_buf(),
            msg: format!("frame size {w}×{h}: even, at least 16"),
        });
    }
    if let Some(a) = audio {
        if !a.is_file() {
            return Err(ViewError::Io {
                file: a.to_path_buf(),
                source: std::io::Error::new(std::io::ErrorKind::NotFound, "no such file"),
            });
        }
    }
    let motion = Bvh::read(bvh)?;
    let positions = motion.forward_kinematics();
    if positions.num_frames == 0 || !(motion.frame_time > 0.0) {
        return Err(ViewError::Draw { file: bvh.to_path_buf(), msg: "no frames to render".into() });
    }
    let fps = 1.0 / motion.frame_time;
    let view = SkeletonView::new(&motion, &positions);
    let duration = positions.num_frames as f64 * motion.frame_time;
    fonts();

    let temp = temp_name(out);
    let ffmpeg_fail = |msg: String| ViewError::Ffmpeg { file: out.to_path_buf(), msg };
    let mut cmd = Command::new(&config.ffmpeg);
    cmd.args(["-hide_banner", "-loglevel", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgb24"]).args([
        "-s",
        &format!("{w}x{h}"),
        "-framerate",
        &format!("{fps}"),
        "-i",
        "pipe:0",
    ]);
    if let Some(a) = audio {
        cmd.arg("-i").arg(a).args(["-map", "0:v", "-map", "1:a", "-c:a", "aac", "-b:a", "128k"]);
    }
    cmd.args(["-c:v", "libx264", "-preset", "veryfast", "-pix_fmt", "yuv420p", "-movflags", "+faststart", "-f", "mp4"])
        .arg(&temp)
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    let mut child = cmd.spawn().map_err(|e| {
        ffmpeg_fail(if e.kind() == std::io::ErrorKind::NotFound {
            format!(
                "`{}` is not on the PATH; ggflow render needs ffmpeg (Debian: apt install ffmpeg)",
                config.ffmpeg.display()
            )
        } else {
            format!("cannot start {}: {e}", config.ffmpeg.display())
        })
    })?;

    let mut rgb = vec![0u8; w as usize * h as usize * 3];
    let mut written = Ok(());
    if let Some(mut stdin) = child.stdin.take() {
        for frame in 0..positions.num_frames {
            let t = frame as f64 * motion.frame_time;
            {
                let area = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
                let drawn = draw_frame(&area, &view, &positions, frame, t, duration, placed, config.yaw_deg);
                drawn.map_err(draw_error(out))?;
                area.present().map_err(|e| draw_error(out)(e.to_string()))?;
            }
            if let Err(e) = stdin.write_all(&rgb) {
                written = Err(e);
                break;
            }
        }
    }
    let result = child.wait_with_output().map_err(|e| ffmpeg_fail(e.to_string()))?;
    if !result.status.success() || written.is_err() {
        let _ = std::fs::remove_file(&temp);
        let said = String::from_utf8_lossy(&result.stderr);
        let said = said.trim();
        let said: String = said.chars().take(400).collect();
        return Err(ffmpeg_fail(format!("ffmpeg failed ({}): {said}", result.status)));
    }
    std::fs::rename(&temp, out).map_err(|e| {
        let _ = std::fs::remove_file(&temp);
        ViewError::Write { file: out.to_path_buf(), msg: e.to_string() }
    })?;
    Ok(Rendered { frames: positions.num_frames, fps })
}

#[allow(clippy::too_many_arguments)]
fn draw_frame<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    view: &SkeletonView,
    positions: &ggflow_motion::Positions,
    frame: usize,
    t: f64,
    duration: f64,
    placed: &[(f64, f64)],
    yaw: f64,
) -> Result<(), String> {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    area.fill(&RGBColor(236, 239, 243)).map_err(e)?;
    let (w, h) = area.dim_in_pixel();
    let (figure, strip) = area.split_vertically(h - 24);
    draw_skeleton(&figure, view, positions, frame, yaw, RGBColor(40, 60, 90))?;
    figure.draw(&Text::new(format!("{t:5.2} s"), (10, 8), (FONT_NAME, 16).into_font().color(&BLACK))).map_err(e)?;
    // The strokes along the bottom; the one playing now highlighted; a playhead.
    let x = |s: f64| ((s / duration.max(1e-9)) * f64::from(w)).round() as i32;
    for &(a, b) in placed {
        let now = t >= a && t < b;
        let colour = if now { RGBColor(240, 168, 72) } else { RGBColor(79, 143, 214) };
        strip.draw(&Rectangle::new([(x(a), 6), (x(b).max(x(a) + 2), 18)], colour.filled())).map_err(e)?;
    }
    strip.draw(&Rectangle::new([(x(t), 0), (x(t) + 2, 24)], RED.filled())).map_err(e)?;
    Ok(())
}

fn temp_name(out: &Path) -> PathBuf {
    let name = out.file_name().map_or_else(|| "render".into(), |n| n.to_string_lossy().into_owned());
    out.with_file_name(format!(".{name}.{}.tmp", std::process::id()))
}
