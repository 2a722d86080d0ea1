//! The figures of `ggflow plot`, drawn with plotters into SVG or PNG and written atomically:
//! - the pitch figure of thesis Fig. 7.8: F0, its peaks and the gesture slots;
//! - the evaluation figure: wrist velocity histograms (thesis Eq. 5.6, the bins of
//!   `ggflow eval`) and wrist speed over time, generated against a reference take;
//! - a contact sheet: the skeleton from the front and the side every N seconds.
//!
//! The skeleton drawing ([`draw_skeleton`]) is also what `ggflow render` draws its video frames
//! with.

use std::io::Write;
use std::path::Path;
use std::sync::Once;

use ggflow_core::AtomicFile;
use ggflow_eval::{histogram, wrist_velocities, EvalOptions, Motion};
use ggflow_motion::{Bvh, Positions};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

use crate::pitch::PitchLane;
use crate::ViewError;

/// DejaVu Sans (Bitstream Vera licence, `assets/fonts/DejaVuSans.LICENSE`): text in PNGs needs
/// a font, and embedding one spares users a system font library.
const FONT: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");
pub(crate) const FONT_NAME: &str = "sans-serif";

pub(crate) fn fonts() {
    static REGISTER: Once = Once::new();
    REGISTER.call_once(|| {
        // The bytes are a valid font file of this crate; a failure would show as missing text.
        let _ = register_font(FONT_NAME, FontStyle::Normal, FONT);
    });
}

/// What a file name asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Svg,
    Png,
}

impl Format {
    pub fn of(path: &Path) -> Result<Format, ViewError> {
        match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
            Some("svg") => Ok(Format::Svg),
            Some("png") => Ok(Format::Png),
            _ => Err(ViewError::Format { file: path.to_path_buf() }),
        }
    }
}

pub(crate) fn draw_error(file: &Path) -> impl Fn(String) -> ViewError + '_ {
    move |msg| ViewError::Draw { file: file.to_path_buf(), msg }
}

/// Draws with `draw` (called with an SVG or a bitmap area, as `out` asks) and writes `out`
/// atomically.
macro_rules! figure {
    ($out:expr, $size:expr, |$area:ident| $draw:expr) => {{
        let out: &Path = $out;
        let size: (u32, u32) = $size;
        fonts();
        let bytes = match Format::of(out)? {
            Format::Svg => {
                let mut text = String::new();
                {
                    let $area = SVGBackend::with_string(&mut text, size).into_drawing_area();
                    $draw.map_err(draw_error(out))?;
                    $area.present().map_err(|e| draw_error(out)(e.to_string()))?;
                }
                text.into_bytes()
            }
            Format::Png => {
                let mut rgb = vec![0u8; size.0 as usize * size.1 as usize * 3];
                {
                    let $area = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
                    $draw.map_err(draw_error(out))?;
                    $area.present().map_err(|e| draw_error(out)(e.to_string()))?;
                }
                encode_png(&rgb, size).map_err(draw_error(out))?
            }
        };
        write_atomic(out, &bytes)
    }};
}

/// RGB bytes as a PNG file's bytes.
pub fn encode_png(rgb: &[u8], (w, h): (u32, u32)) -> Result<Vec<u8>, String> {
    let mut bytes = Vec::new();
    let mut encoder = png::Encoder::new(&mut bytes, w, h);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().map_err(|e| e.to_string())?;
    writer.write_image_data(rgb).map_err(|e| e.to_string())?;
    writer.finish().map_err(|e| e.to_string())?;
    Ok(bytes)
}

pub(crate) fn write_atomic(out: &Path, bytes: &[u8]) -> Result<(), ViewError> {
    let fail = |msg: String| ViewError::Write { file: out.to_path_buf(), msg };
    let mut file = AtomicFile::create(out).map_err(|e| fail(e.to_string()))?;
    file.writer().write_all(bytes).map_err(|e| fail(e.to_string()))?;
    file.commit().map_err(|e| fail(e.to_string()))
}

fn err<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

const SLOT_FILL: RGBColor = RGBColor(79, 143, 214);
const F0_LINE: RGBColor = RGBColor(46, 125, 50);
const PEAK: RGBColor = RGBColor(230, 81, 0);
const GENERATED: RGBColor = RGBColor(25, 118, 210);
const REFERENCE: RGBColor = RGBColor(120, 120, 120);

/// Thesis Fig. 7.8: the F0 contour, its peaks (the gesture anchors) and the slots around them.
/// `placed`, when given (from a timeline), marks the strokes the synthesis placed.
pub fn pitch_figure(lane: &PitchLane, placed: &[(f64, f64)], title: &str, out: &Path) -> Result<(), ViewError> {
    figure!(out, (1200, 420), |area| draw_pitch(&area, lane, placed, title))
}

fn draw_pitch<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    lane: &PitchLane,
    placed: &[(f64, f64)],
    title: &str,
) -> Result<(), String> {
    area.fill(&WHITE).map_err(err)?;
    let voiced: Vec<f32> = lane.f0.iter().copied().filter(|&v| v > 0.0).collect();
    let lo = voiced.iter().copied().fold(f32::INFINITY, f32::min).min(75.0) as f64 * 0.9;
    let hi = voiced.iter().copied().fold(0.0f32, f32::max).max(300.0) as f64 * 1.05;
    let end = lane.duration_s.max(1e-3);
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FONT_NAME, 20))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(52)
        .build_cartesian_2d(0.0..end, lo..hi)
        .map_err(err)?;
    chart.configure_mesh().x_desc("time (s)").y_desc("F0 (Hz)").light_line_style(WHITE.mix(0.0)).draw().map_err(err)?;
    chart
        .draw_series(
            lane.slots.iter().map(|s| Rectangle::new([(s.start_s, lo), (s.end_s, hi)], SLOT_FILL.mix(0.18).filled())),
        )
        .map_err(err)?
        .label("gesture slot")
        .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], SLOT_FILL.mix(0.3).filled()));
    if !placed.is_empty() {
        let band = (hi - lo) * 0.04;
        chart
            .draw_series(placed.iter().map(|&(a, b)| Rectangle::new([(a, lo), (b, lo + band)], SLOT_FILL.filled())))
            .map_err(err)?
            .label("placed stroke")
            .legend(|(x, y)| Rectangle::new([(x, y - 3), (x + 14, y + 3)], SLOT_FILL.filled()));
    }
    // One line per voiced stretch.
    let mut stretches: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut open = false;
    for (i, &hz) in lane.f0.iter().enumerate() {
        if hz > 0.0 {
            if !open {
                stretches.push(Vec::new());
                open = true;
            }
            if let Some(s) = stretches.last_mut() {
                s.push((i as f64 * lane.step_s, f64::from(hz)));
            }
        } else {
            open = false;
        }
    }
    for (k, s) in stretches.into_iter().enumerate() {
        let series = chart.draw_series(LineSeries::new(s, F0_LINE.stroke_width(2))).map_err(err)?;
        if k == 0 {
            series.label("F0 (praat_pitch)").legend(|(x, y)| PathElement::new([(x, y), (x + 14, y)], F0_LINE));
        }
    }
    chart
        .draw_series(lane.peaks.iter().map(|p| Circle::new((p.time_s, f64::from(p.hz)), 5, PEAK.filled())))
        .map_err(err)?
        .label("peak (pitch_peaks)")
        .legend(|(x, y)| Circle::new((x + 7, y), 4, PEAK.filled()));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .label_font((FONT_NAME, 13))
        .draw()
        .map_err(err)?;
    Ok(())
}

/// Velocity histograms of both wrists pooled (the bins `ggflow eval` compares with the Hellinger
/// distance) and the mean wrist speed over time, `generated` against `reference`.
pub fn eval_figure(generated: &Motion, reference: &Motion, options: &EvalOptions, out: &Path) -> Result<(), ViewError> {
    figure!(out, (1200, 520), |area| draw_eval(&area, generated, reference, options))
}

fn draw_eval<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    generated: &Motion,
    reference: &Motion,
    options: &EvalOptions,
) -> Result<(), String> {
    area.fill(&WHITE).map_err(err)?;
    let (left, right) = area.split_horizontally(480);
    let takes = [(generated, GENERATED, "generated"), (reference, REFERENCE, "reference")];
    let speeds: Vec<(Vec<f64>, Vec<f64>, f64)> = takes.iter().map(|(m, _, _)| wrist_velocities(m, options)).collect();

    let bins = options.velocity_bins.max(1);
    let width = options.velocity_max / bins as f64;
    let hists: Vec<Vec<f64>> = speeds
        .iter()
        .map(|(l, r, _)| {
            let pooled: Vec<f64> = l.iter().chain(r).copied().collect();
            histogram(&pooled, bins, options.velocity_max)
        })
        .collect();
    let top = hists.iter().flatten().copied().fold(0.0, f64::max).max(1e-6) * 1.1;
    let mut chart = ChartBuilder::on(&left)
        .caption("wrist velocity (L1), both wrists", (FONT_NAME, 18))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(52)
        .build_cartesian_2d(0.0..options.velocity_max, 0.0..top)
        .map_err(err)?;
    chart.configure_mesh().x_desc("m/s").y_desc("share of frames").draw().map_err(err)?;
    for (h, (_, colour, name)) in hists.iter().zip(&takes) {
        let steps = h.iter().enumerate().flat_map(|(i, &p)| [(i as f64 * width, p), ((i + 1) as f64 * width, p)]);
        chart
            .draw_series(LineSeries::new(steps, colour.stroke_width(2)))
            .map_err(err)?
            .label(*name)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 14, y)], colour.stroke_width(2)));
    }
    chart.configure_series_labels().label_font((FONT_NAME, 13)).border_style(BLACK.mix(0.3)).draw().map_err(err)?;

    let over_time: Vec<Vec<(f64, f64)>> = speeds
        .iter()
        .map(|(l, r, fps)| l.iter().zip(r).enumerate().map(|(i, (a, b))| (i as f64 / fps, 0.5 * (a + b))).collect())
        .collect();
    let end = over_time.iter().filter_map(|s| s.last().map(|p| p.0)).fold(1e-3, f64::max);
    let peak = over_time.iter().flatten().map(|p| p.1).fold(0.0, f64::max).max(1e-6) * 1.05;
    let mut chart = ChartBuilder::on(&right)
        .caption("mean wrist speed over time", (FONT_NAME, 18))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(52)
        .build_cartesian_2d(0.0..end, 0.0..peak)
        .map_err(err)?;
    chart.configure_mesh().x_desc("time (s)").y_desc("m/s").draw().map_err(err)?;
    // The reference first, so that the generated curve stays visible on top.
    for (series, (_, colour, name)) in over_time.into_iter().zip(&takes).rev() {
        chart
            .draw_series(LineSeries::new(series, colour.stroke_width(1)))
            .map_err(err)?
            .label(*name)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 14, y)], colour.stroke_width(2)));
    }
    chart.configure_series_labels().label_font((FONT_NAME, 13)).border_style(BLACK.mix(0.3)).draw().map_err(err)?;
    Ok(())
}

/// The skeleton of `bvh` every `every_s` seconds, from the front (upper row) and the side (lower
/// row), all panels at one scale. At most `max_columns` panels: a longer take is sampled more
/// sparsely (the sheet says at which times).
pub fn contact_sheet(bvh: &Bvh, every_s: f64, max_columns: usize, out: &Path) -> Result<(), ViewError> {
    if !(every_s > 0.0) || max_columns == 0 {
        return Err(ViewError::Draw { file: out.to_path_buf(), msg: "--every must be above 0 s".into() });
    }
    let positions = bvh.forward_kinematics();
    if positions.num_frames == 0 {
        return Err(ViewError::Draw { file: out.to_path_buf(), msg: format!("{} has no frames", bvh.source) });
    }
    let duration = positions.num_frames as f64 * bvh.frame_time;
    let count = ((duration / every_s).floor() as usize + 1).min(max_columns);
    let step = if count > 1 { (duration / count as f64).max(every_s) } else { every_s };
    let frames: Vec<usize> = (0..count)
        .map(|k| ((k as f64 * step / bvh.frame_time).round() as usize).min(positions.num_frames - 1))
        .collect();
    let view = SkeletonView::new(bvh, &positions);
    let (pw, ph) = (180u32, 260u32);
    let size = (pw * count as u32, ph * 2 + 30);
    figure!(out, size, |area| draw_sheet(&area, &view, &positions, &frames, bvh.frame_time, (pw, ph)))
}

fn draw_sheet<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    view: &SkeletonView,
    positions: &Positions,
    frames: &[usize],
    frame_time: f64,
    (pw, ph): (u32, u32),
) -> Result<(), String> {
    area.fill(&WHITE).map_err(err)?;
    let (header, body) = area.split_vertically(30);
    header
        .draw(&Text::new("front (top) and side (bottom)", (8, 8), (FONT_NAME, 14).into_font().color(&BLACK.mix(0.6))))
        .map_err(err)?;
    for (k, &f) in frames.iter().enumerate() {
        for (row, yaw) in [(0u32, 0.0f64), (1, 90.0)] {
            let x0 = k as u32 * pw;
            let y0 = row * ph;
            let panel = body.clone().shrink((x0, y0), (pw, ph));
            panel
                .fill(&if (k + row as usize).is_multiple_of(2) { RGBColor(246, 247, 249) } else { WHITE })
                .map_err(err)?;
            draw_skeleton(&panel, view, positions, f, yaw, RGBColor(40, 60, 90)).map_err(err)?;
            if row == 0 {
                let label = format!("{:.1} s", f as f64 * frame_time);
                panel.draw(&Text::new(label, (6, 6), (FONT_NAME, 13).into_font().color(&BLACK))).map_err(err)?;
            }
        }
    }
    Ok(())
}

/// Joint parents and the box of every joint over the take, for drawings at one scale.
pub struct SkeletonView {
    parents: Vec<Option<usize>>,
    heads: Vec<bool>,
    /// Centre and half-extent of the box of all joints over all frames (file units).
    centre: [f64; 3],
    radius: f64,
}

impl SkeletonView {
    pub fn new(bvh: &Bvh, positions: &Positions) -> SkeletonView {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in &positions.data {
            for a in 0..3 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        let centre = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), 0.5 * (lo[2] + hi[2])];
        let radius = (0..3).map(|a| 0.5 * (hi[a] - lo[a])).fold(1e-9, f64::max);
        SkeletonView {
            parents: bvh.joints.iter().map(|j| j.parent).collect(),
            heads: bvh.joints.iter().map(|j| j.name.eq_ignore_ascii_case("head")).collect(),
            centre,
            radius,
        }
    }
}

/// Draws frame `frame` of `positions` into `area`, seen from the front turned by `yaw_deg`
/// about the vertical (90 = from the figure's left side), orthographic, scaled to the take's box.
pub fn draw_skeleton<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    view: &SkeletonView,
    positions: &Positions,
    frame: usize,
    yaw_deg: f64,
    colour: RGBColor,
) -> Result<(), String> {
    let (w, h) = area.dim_in_pixel();
    let scale = 0.46 * f64::from(w.min(h)) / view.radius;
    let (sin, cos) = yaw_deg.to_radians().sin_cos();
    let project = |p: [f64; 3]| -> (i32, i32) {
        let (x, y, z) = (p[0] - view.centre[0], p[1] - view.centre[1], p[2] - view.centre[2]);
        let u = x * cos + z * sin;
        ((f64::from(w) / 2.0 + u * scale).round() as i32, (f64::from(h) / 2.0 - y * scale).round() as i32)
    };
    for (j, parent) in view.parents.iter().enumerate() {
        if let Some(p) = *parent {
            let a = project(positions.get(frame, p));
            let b = project(positions.get(frame, j));
            area.draw(&PathElement::new([a, b], colour.stroke_width(3))).map_err(err)?;
        }
        if view.heads[j] {
            let c = project(positions.get(frame, j));
            area.draw(&Circle::new(c, (0.07 * view.radius * scale).max(3.0) as i32, colour.filled())).map_err(err)?;
        }
    }
    Ok(())
}
