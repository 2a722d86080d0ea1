//! `ggflow plot` (figures) and `ggflow render` (a video with its sound), over `ggflow-view`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Args;
use ggflow_eval::{EvalOptions, Motion};
use ggflow_view::plot::{contact_sheet, eval_figure, pitch_figure};
use ggflow_view::render::{render_video, RenderConfig};
use ggflow_view::ViewError;

#[derive(Args)]
pub struct PlotArgs {
    /// Speech (WAV): draws its F0, the pitch peaks and the gesture slots (thesis Fig. 7.8).
    pub audio: Option<PathBuf>,
    /// With AUDIO: a timeline whose placed strokes are marked too.
    #[arg(long)]
    pub timeline: Option<PathBuf>,
    /// Generated motion (BVH): velocity histograms and wrist speed over time against --reference.
    #[arg(long, value_name = "GEN.bvh", requires = "reference")]
    pub eval: Option<PathBuf>,
    /// With --eval: the real take (BVH, any recognised skeleton).
    #[arg(long, value_name = "REF.bvh")]
    pub reference: Option<PathBuf>,
    /// A BVH to draw as a contact sheet: front and side views every --every seconds.
    #[arg(long, value_name = "BVH")]
    pub poses: Option<PathBuf>,
    /// With --poses: seconds between panels.
    #[arg(long, default_value_t = 1.0)]
    pub every: f64,
    /// With --poses: at most this many panels (a longer take is sampled more sparsely).
    #[arg(long, default_value_t = 12)]
    pub columns: usize,
    /// The figure: .svg or .png.
    #[arg(short, long)]
    pub output: PathBuf,
}

#[derive(Args)]
pub struct RenderArgs {
    /// The motion (BVH).
    pub motion: PathBuf,
    /// Its speech (WAV), muxed into the video.
    #[arg(long)]
    pub audio: Option<PathBuf>,
    /// A timeline whose strokes are shown along the bottom; default: the one beside the BVH.
    #[arg(long)]
    pub timeline: Option<PathBuf>,
    /// The video (.mp4).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Frame size, WIDTHxHEIGHT (even numbers).
    #[arg(long, default_value = "640x480")]
    pub size: String,
}

pub fn plot(args: PlotArgs) -> ExitCode {
    let modes = [args.audio.is_some(), args.eval.is_some(), args.poses.is_some()];
    if modes.iter().filter(|&&m| m).count() != 1 {
        eprintln!("error: give exactly one of: a WAV (pitch figure), --eval GEN.bvh --reference REF.bvh, --poses BVH");
        return ExitCode::from(2);
    }
    crate::error::exit_code(draw(&args))
}

fn draw(args: &PlotArgs) -> Result<(), ViewError> {
    let out = &args.output;
    if let Some(wav) = &args.audio {
        let lane = ggflow_view::pitch::pitch_lane(wav)?;
        let placed = match &args.timeline {
            Some(t) => ggflow_view::placed_strokes(t)?,
            None => Vec::new(),
        };
        let title = format!("{}: F0, pitch peaks and gesture slots", file_name(wav));
        pitch_figure(&lane, &placed, &title, out)?;
    } else if let (Some(gen), Some(reference)) = (&args.eval, &args.reference) {
        let read =
            |p: &Path| Motion::read(p).map_err(|e| ViewError::Draw { file: p.to_path_buf(), msg: e.to_string() });
        eval_figure(&read(gen)?, &read(reference)?, &EvalOptions::default(), out)?;
    } else if let Some(bvh) = &args.poses {
        contact_sheet(&ggflow_motion::Bvh::read(bvh)?, args.every, args.columns, out)?;
    }
    eprintln!("wrote {}", out.display());
    Ok(())
}

fn file_name(p: &Path) -> String {
    p.file_name().map_or_else(|| p.display().to_string(), |n| n.to_string_lossy().into_owned())
}

pub fn render(args: RenderArgs) -> ExitCode {
    let size =
        args.size.split_once(['x', 'X']).and_then(|(w, h)| Some((w.trim().parse().ok()?, h.trim().parse().ok()?)));
    let Some(size) = size else {
        eprintln!("error: --size {}: expected WIDTHxHEIGHT, e.g. 640x480", args.size);
        return ExitCode::from(2);
    };
    let timeline = args.timeline.clone().or_else(|| {
        let beside = args.motion.with_extension("timeline.json");
        beside.is_file().then_some(beside)
    });
    crate::error::exit_code((|| -> Result<(), ViewError> {
        let placed = match &timeline {
            Some(t) => ggflow_view::placed_strokes(t)?,
            None => Vec::new(),
        };
        let config = RenderConfig { size, ..RenderConfig::default() };
        let done = render_video(&args.motion, args.audio.as_deref(), &placed, &args.output, &config)?;
        eprintln!("wrote {} ({} frames at {:.0} fps)", args.output.display(), done.frames, done.fps);
        Ok(())
    })())
}
