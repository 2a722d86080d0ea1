//! The gesture database: strokes with their five parameters per hand and their motion clips.
//!
//! Building is per take and pure: [`strokes_from_take`] turns one parsed BVH into a
//! [`TakeStrokes`]; the caller may run it in parallel and feed the results to
//! [`Database::add`] (or combine databases with [`Database::merge`]).
//!
//! `add` is incremental: its cost is proportional to the strokes added (× log n). The
//! database keeps, per hand and parameter, a sorted index (`BTreeSet` of (value, stroke))
//! for rank/nearest queries, the normalisation range (min/max, updated on insert), and
//! mergeable running statistics (count, mean, M2: Chan/Welford) per hand, parameter and
//! speaker. Nothing is rebuilt on `add`. [`Database::rebuild_indexes`] rebuilds everything
//! from the stroke list, for comparison (`examples/incremental_add.rs`).
//!
//! ## File format (safetensors)
//! A [`ModelFile`] of format `ggflow-gesture-db`, version 4, in the indexed layout (a checksum
//! per tensor, so that [`DatabaseFile`] can replace a take in place, as `ggflow db sync` does).
//! Metadata `takes` lists the takes' ids in database order (a JSON array); each take `ID` has
//! its own tensors (little-endian, rows in stroke order):
//! * `take/ID/info` U8: the [`Take`] as JSON (name, speaker, skeleton map, units, fps,
//!   augmentation, build configuration, idle spans), without the four below.
//! * `take/ID/hierarchy` U8: the BVH HIERARCHY text; `take/ID/rest_pose` F32: the rest pose's
//!   channel values; `take/ID/speed_limits` F32: each joint's speed limit; `take/ID/idle` F32
//!   `[C]`: the BVH channel values of the take's idle spans (frames × channel count, spans
//!   concatenated in the order of [`Take::idle_spans`]).
//! * `take/ID/params` F64 `[N, 12]`: left then right hand, in [`PARAM_NAMES`] order; NaN = `None`.
//! * `take/ID/strokes` I64 `[N, 3]`: start frame, end frame (exclusive), active-hands code
//!   (1 left, 2 right, 3 both).
//! * `take/ID/wrists` F32 `[F, 6]`: the wrist positions (left xyz, right xyz, metres; NaN where
//!   the wrist is missing) of every stroke's frames, strokes concatenated (F = Σ frames).
//! * `take/ID/channels` F32 `[C]`: every stroke's BVH channel values (frames × the take's
//!   channel count), concatenated; with the take's hierarchy this re-emits the clip as BVH
//!   ([`Database::clip_bvh`]).
//!
//! A database written whole numbers its takes 0, 1, …; one updated in place keeps the ids it
//! had, and reads as the same database. A file that is not safetensors, is another format (a
//! foreign safetensors file, a parameter model), is of another version (1 to 3: rebuild it) or
//! fails a checksum or the shape checks gives [`MotionError::Database`] naming the file. It is
//! written atomically.

use crate::augment::{self, Augmentation};
use crate::bvh::Bvh;
use crate::error::{MotionError, Result};
use crate::params::{hand_params, outward_dirs, GestureParams, ParamConfig, Scratch, Side, PARAM_NAMES};
use crate::segment::{segment, ActiveHands, SegmenterParams};
use crate::skeleton::{detect, RolePositions, SkeletonMap, Units};
pub use ggflow_model_file::Written;
use ggflow_model_file::{Dtype, IndexedFile, ModelFile, ModelFileError, TensorData};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::Path;

/// Identity of a take.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TakeInfo {
    pub name: String,
    pub speaker: String,
}

/// Where stroke timings come from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum StrokeSource {
    /// The kinematic segmenter ([`crate::segment`]).
    Segment(SegmenterParams),
    /// Given intervals `(start_s, end_s)` (e.g. a label file) in seconds of the take as
    /// recorded: a time-warped copy takes the same frames as strokes. Active hands are set by
    /// the segmenter's `active_fraction` rule on the smoothed wrist speed.
    Labels(Vec<(f64, f64)>),
}

impl Default for StrokeSource {
    fn default() -> Self {
        StrokeSource::Segment(SegmenterParams::default())
    }
}

/// Configuration of a build.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default)]
pub struct BuildConfig {
    pub params: ParamConfig,
    pub source: StrokeSource,
    /// `None` = the map's declared units, else detected from the skeleton height.
    pub units: Option<Units>,
    pub augmentation: Augmentation,
    /// Keep BVH channel values of every stroke (needed to re-emit clips).
    pub keep_channels: bool,
}

impl BuildConfig {
    /// Defaults with channels kept.
    pub fn new() -> Self {
        BuildConfig { keep_channels: true, ..Default::default() }
    }
}

/// A take in the database.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Take {
    pub name: String,
    pub speaker: String,
    /// Skeleton map name.
    pub skeleton: String,
    pub units: Units,
    pub fps: f64,
    pub frames: usize,
    pub duration_s: f64,
    pub num_channels: usize,
    /// BVH HIERARCHY text (to re-emit clips).
    pub hierarchy: String,
    /// Roles the map could not find in this take.
    pub missing_roles: Vec<String>,
    pub augmentation: Augmentation,
    pub params: ParamConfig,
    pub source: StrokeSource,
    /// The take's rest pose: BVH channel values of the frame whose wrists hang lowest relative
    /// to the hips (hands by the sides, arms extended — the rest pose synthesis returns to;
    /// thesis §7.3.1). Empty when channels were not kept.
    #[serde(default)]
    pub rest_pose: Vec<f32>,
    /// Per joint: the fastest it turns between consecutive frames anywhere in the take
    /// (degrees per second; 0 for joints without three rotation channels). Synthesis keeps
    /// every synthetic transition below these.
    #[serde(default)]
    pub joint_speed_limits: Vec<f32>,
    /// The take's idle spans: frames `start..end` outside every stroke, at least
    /// [`IDLE_SPAN_MIN_S`] long (the speaker between gestures: preparing, holding, retracting,
    /// resting), whose motion the synthesis' idle layer can play under its own rest and holds.
    /// Empty when channels were not kept.
    #[serde(default)]
    pub idle_spans: Vec<(usize, usize)>,
    /// The BVH channel values of the idle spans' frames, spans concatenated (frames × channel
    /// count; empty when channels were not kept).
    #[serde(skip)]
    pub idle: Vec<f32>,
    /// The speech recorded with the take: a WAV of the same stem beside the BVH when the
    /// database was built (absolute path), for training predictors from paired takes.
    #[serde(default)]
    pub audio: Option<String>,
}

/// One stroke.
#[derive(Debug, Clone, PartialEq)]
pub struct Stroke {
    /// Index into the database's takes (0 inside a [`TakeStrokes`]).
    pub take: usize,
    pub start_frame: usize,
    pub end_frame: usize,
    pub active: ActiveHands,
    pub left: GestureParams,
    pub right: GestureParams,
    /// Wrist positions per frame: left xyz, right xyz (metres, world; NaN = missing).
    pub wrists: Vec<[f32; 6]>,
    /// BVH channel values, frames × take channel count (empty if not kept).
    pub channels: Vec<f32>,
}

impl Stroke {
    pub fn frames(&self) -> usize {
        self.end_frame - self.start_frame
    }
    pub fn hand(&self, side: Side) -> &GestureParams {
        match side {
            Side::Left => &self.left,
            Side::Right => &self.right,
        }
    }
}

/// The strokes of one take (output of [`strokes_from_take`]).
#[derive(Debug, Clone, PartialEq)]
pub struct TakeStrokes {
    pub take: Take,
    pub strokes: Vec<Stroke>,
}

impl TakeStrokes {
    pub fn duration_s(&self) -> f64 {
        self.take.duration_s
    }
    pub fn strokes_per_minute(&self) -> f64 {
        if self.take.duration_s > 0.0 {
            self.strokes.len() as f64 / (self.take.duration_s / 60.0)
        } else {
            0.0
        }
    }
}

/// Build the strokes of one take: augmentation → FK → (segmentation | labels) → parameters.
/// Pure: no I/O, no shared state.
pub fn strokes_from_take(bvh: &Bvh, info: &TakeInfo, map: &SkeletonMap, cfg: &BuildConfig) -> Result<TakeStrokes> {
    let aug_bvh;
    let bvh = if cfg.augmentation.is_identity() {
        bvh
    } else {
        aug_bvh = augment::apply(bvh, &cfg.augmentation)?;
        &aug_bvh
    };
    let skel = map.resolve(bvh);
    let (mut roles, units) = RolePositions::from_bvh(bvh, &skel, cfg.units.or(map.units))?;
    let rest_pose = match (cfg.keep_channels, rest_frame(&roles)) {
        (true, Some(f)) => bvh.frame(f).iter().map(|&v| v as f32).collect(),
        _ => Vec::new(),
    };
    // world wrist tracks for the stored clips (kept only when they differ from `roles`)
    let world =
        if cfg.params.relative_to_hips { Some((roles.left.wrist.clone(), roles.right.wrist.clone())) } else { None };
    if cfg.params.relative_to_hips {
        let Some(h) = roles.hips.clone() else {
            return Err(MotionError::MissingRole {
                file: bvh.source.clone(),
                map: map.name.clone(),
                role: "hips (needed for relative_to_hips)".into(),
            });
        };
        for arm in [&mut roles.left, &mut roles.right] {
            for t in [&mut arm.shoulder, &mut arm.elbow, &mut arm.wrist, &mut arm.hand_base, &mut arm.thumb_tip]
                .into_iter()
                .flatten()
            {
                for (p, q) in t.iter_mut().zip(&h) {
                    *p = [p[0] - q[0], p[1] - q[1], p[2] - q[2]];
                }
            }
            for t in arm.fingertips.iter_mut().flatten() {
                for (p, q) in t.iter_mut().zip(&h) {
                    *p = [p[0] - q[0], p[1] - q[1], p[2] - q[2]];
                }
            }
        }
    }
    let fps = bvh.fps();
    let n = bvh.num_frames;
    let lw = roles.left.wrist.as_deref();
    let rw = roles.right.wrist.as_deref();
    if lw.is_none() && rw.is_none() {
        return Err(MotionError::MissingRole {
            file: bvh.source.clone(),
            map: map.name.clone(),
            role: "left.wrist and right.wrist".into(),
        });
    }
    let spans: Vec<(usize, usize, ActiveHands)> = match &cfg.source {
        StrokeSource::Segment(sp) => {
            segment(lw, rw, fps, sp).strokes.into_iter().map(|s| (s.start, s.end, s.active)).collect()
        }
        StrokeSource::Labels(iv) => {
            let sp = SegmenterParams::default();
            let sl = lw.map(|t| crate::segment::smoothed_speed(t, fps, sp.smooth_s));
            let sr = rw.map(|t| crate::segment::smoothed_speed(t, fps, sp.smooth_s));
            // frames per second of the recording: the labels' time base, whatever the warp
            let label_fps = fps * cfg.augmentation.time_warp;
            let mut v = Vec::with_capacity(iv.len());
            for &(a, b) in iv {
                if !(a.is_finite() && b.is_finite()) || b <= a || a < 0.0 {
                    return Err(MotionError::Invalid {
                        file: bvh.source.clone(),
                        msg: format!("bad stroke interval {a}..{b} s"),
                    });
                }
                let s = (a * label_fps).round() as usize;
                let e = ((b * label_fps).round() as usize).min(n);
                if s + 2 > e {
                    return Err(MotionError::Invalid {
                        file: bvh.source.clone(),
                        msg: format!("stroke interval {a}..{b} s is outside the take or shorter than 2 frames"),
                    });
                }
                let pk = |x: &Option<Vec<f64>>| {
                    x.as_ref().map(|x| x[s..e].iter().copied().fold(0.0, f64::max)).unwrap_or(0.0)
                };
                let (pl, pr) = (pk(&sl), pk(&sr));
                let active = if pl >= sp.active_fraction * pr && pr >= sp.active_fraction * pl {
                    ActiveHands::Both
                } else if pl > pr {
                    ActiveHands::Left
                } else {
                    ActiveHands::Right
                };
                v.push((s, e, active));
            }
            v
        }
    };
    let dirs = outward_dirs(&roles.left, &roles.right);
    let (lo, ro) = match &dirs {
        Some((l, r)) => (Some(l.as_slice()), Some(r.as_slice())),
        None => (None, None),
    };
    let mut scratch = Scratch::default();
    let mut strokes = Vec::with_capacity(spans.len());
    for (s, e, active) in spans {
        let left = hand_params(&roles.left, roles.up, lo, Side::Left, s..e, fps, &cfg.params, &mut scratch);
        let right = hand_params(&roles.right, roles.up, ro, Side::Right, s..e, fps, &cfg.params, &mut scratch);
        let mut wrists = Vec::with_capacity(e - s);
        let (wl, wr) = match &world {
            Some((a, b)) => (a.as_deref(), b.as_deref()),
            None => (lw, rw),
        };
        for f in s..e {
            let g = |t: Option<&[[f64; 3]]>| t.map(|t| t[f].map(|v| v as f32)).unwrap_or([f32::NAN; 3]);
            let (a, b) = (g(wl), g(wr));
            wrists.push([a[0], a[1], a[2], b[0], b[1], b[2]]);
        }
        let channels = if cfg.keep_channels {
            bvh.motion[s * bvh.num_channels..e * bvh.num_channels].iter().map(|&v| v as f32).collect()
        } else {
            Vec::new()
        };
        strokes.push(Stroke { take: 0, start_frame: s, end_frame: e, active, left, right, wrists, channels });
    }
    let (idle_spans, idle) = if cfg.keep_channels { idle_spans(bvh, &strokes) } else { (Vec::new(), Vec::new()) };
    let take = Take {
        name: info.name.clone(),
        speaker: info.speaker.clone(),
        skeleton: map.name.clone(),
        units,
        fps,
        frames: n,
        duration_s: bvh.duration(),
        num_channels: if cfg.keep_channels { bvh.num_channels } else { 0 },
        hierarchy: bvh.hierarchy_text(),
        missing_roles: skel.missing.clone(),
        augmentation: cfg.augmentation,
        params: cfg.params,
        source: cfg.source.clone(),
        rest_pose,
        joint_speed_limits: joint_speed_limits(bvh),
        idle_spans,
        idle,
        audio: None,
    };
    Ok(TakeStrokes { take, strokes })
}

/// The shortest stretch between strokes kept as an idle span (s).
pub const IDLE_SPAN_MIN_S: f64 = 1.0;
/// The most idle motion kept per take (s): a loop needs far less than an hour-long take holds,
/// and every second is a frame of channels in the database.
pub const IDLE_TAKE_MAX_S: f64 = 30.0;

/// The take's runs of frames outside every stroke, at least [`IDLE_SPAN_MIN_S`] long, the first
/// [`IDLE_TAKE_MAX_S`] of them (the last one cut short), and their channel values.
fn idle_spans(bvh: &Bvh, strokes: &[Stroke]) -> (Vec<(usize, usize)>, Vec<f32>) {
    let n = bvh.num_frames;
    let mut in_stroke = vec![false; n];
    for s in strokes {
        in_stroke[s.start_frame.min(n)..s.end_frame.min(n)].iter_mut().for_each(|f| *f = true);
    }
    let min = (IDLE_SPAN_MIN_S * bvh.fps()).ceil() as usize;
    let mut spans = Vec::new();
    let mut f = 0;
    while f < n {
        if in_stroke[f] {
            f += 1;
            continue;
        }
        let start = f;
        while f < n && !in_stroke[f] {
            f += 1;
        }
        if f - start >= min.max(2) {
            spans.push((start, f));
        }
    }
    let mut budget = (IDLE_TAKE_MAX_S * bvh.fps()).floor() as usize;
    spans.retain_mut(|(a, b)| {
        let keep = (*b - *a).min(budget);
        budget -= keep;
        *b = *a + keep;
        keep >= min.max(2)
    });
    let c = bvh.num_channels;
    let values = spans.iter().flat_map(|&(a, b)| bvh.motion[a * c..b * c].iter().map(|&v| v as f32)).collect();
    (spans, values)
}

/// Per joint, the largest rotation between consecutive frames of the take, per second.
fn joint_speed_limits(bvh: &Bvh) -> Vec<f32> {
    use crate::math::Quat;
    let fps = bvh.fps();
    bvh.joints
        .iter()
        .map(|j| {
            let rot = j.rotation_channels();
            if rot.len() != 3 {
                return 0.0;
            }
            let axes = [rot[0].0, rot[1].0, rot[2].0];
            let mut fastest = 0.0f64;
            let mut previous: Option<Quat> = None;
            for f in 0..bvh.num_frames {
                let frame = bvh.frame(f);
                let q = Quat::from_euler(&axes, &[frame[rot[0].1], frame[rot[1].1], frame[rot[2].1]]);
                if let Some(p) = previous {
                    fastest = fastest.max(p.angle_to(q) * fps);
                }
                previous = Some(q);
            }
            fastest as f32
        })
        .collect()
}

/// The frame whose wrists are lowest relative to the hips (both wrists summed; frames with a
/// missing value are skipped).
fn rest_frame(roles: &RolePositions) -> Option<usize> {
    let up = roles.up;
    let height = |p: &[f64; 3]| p[0] * up[0] + p[1] * up[1] + p[2] * up[2];
    let (l, r) = (roles.left.wrist.as_deref()?, roles.right.wrist.as_deref()?);
    let mut best: Option<(f64, usize)> = None;
    for (f, (a, b)) in l.iter().zip(r).enumerate() {
        let hips = roles.hips.as_ref().and_then(|h| h.get(f)).map_or(0.0, height);
        let h = height(a) + height(b) - 2.0 * hips;
        if h.is_finite() && best.is_none_or(|(bh, _)| h < bh) {
            best = Some((h, f));
        }
    }
    best.map(|(_, f)| f)
}

/// Read, detect the skeleton among `maps`, and build one take.
pub fn build_take_file(
    path: impl AsRef<Path>,
    info: &TakeInfo,
    maps: &[SkeletonMap],
    cfg: &BuildConfig,
) -> Result<TakeStrokes> {
    let bvh = Bvh::read(path)?;
    let (map, _) = detect(&bvh, maps)?;
    strokes_from_take(&bvh, info, map, cfg)
}

/// Total-ordered f64 for the indexes.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Key(f64);
impl Eq for Key {}
impl PartialOrd for Key {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Key {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&o.0)
    }
}

/// Mergeable running mean / variance (Chan et al.). Public so that a database assembled from
/// statistics computed elsewhere ([`Database::from_parts`]) accumulates them the same way, to
/// the bit, as [`Database::add`] does.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Running {
    pub n: u64,
    pub mean: f64,
    pub m2: f64,
}
impl Running {
    pub fn push(&mut self, x: f64) {
        self.n += 1;
        let d = x - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d * (x - self.mean);
    }
    fn out(&self) -> Option<MeanSd> {
        if self.n == 0 {
            return None;
        }
        let sd = if self.n > 1 { (self.m2 / (self.n - 1) as f64).sqrt() } else { 0.0 };
        Some(MeanSd { mean: self.mean, sd, n: self.n })
    }
}

/// 12 slots: hand (0 left, 1 right) × 6 parameters.
pub type Stats12 = [Running; 12];

/// One speaker's stroke count and statistics (every stroke; strokes where the hand is active).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SpeakerAcc {
    pub strokes: usize,
    pub all: Stats12,
    pub active: Stats12,
}

/// Everything [`Database::add`] derives from the strokes, computed elsewhere (the
/// differential dataflow of `ggflow-db-sync`) and handed to [`Database::from_parts`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Derived {
    /// Per slot ([`values12`] order: left then right hand), the normalisation range.
    pub range: [Option<(f64, f64)>; 12],
    pub all: Stats12,
    pub active: Stats12,
    pub speakers: BTreeMap<String, SpeakerAcc>,
    /// Per slot, the ids of the strokes that have the value, ascending by (value, id): the
    /// sorted columns the rank matcher walks.
    pub sorted: Vec<Vec<u32>>,
}

/// In-memory database.
#[derive(Debug, Clone, Default)]
pub struct Database {
    takes: Vec<Take>,
    strokes: Vec<Stroke>,
    take_strokes: Vec<usize>,
    index: Vec<BTreeSet<(Key, u32)>>,
    range: [Option<(f64, f64)>; 12],
    all: Stats12,
    active: Stats12,
    speakers: BTreeMap<String, SpeakerAcc>,
}

/// Mean, sample standard deviation and count.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MeanSd {
    pub mean: f64,
    pub sd: f64,
    pub n: u64,
}

/// Per-hand statistics of one parameter (`null` where no stroke has the value).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HandStats {
    pub left: Option<MeanSd>,
    pub right: Option<MeanSd>,
}

/// Per-take summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TakeSummary {
    pub name: String,
    pub speaker: String,
    pub skeleton: String,
    pub minutes: f64,
    pub strokes: usize,
    pub strokes_per_minute: f64,
    /// Seconds of idle spans (motion between strokes the synthesis' idle layer can play).
    #[serde(default)]
    pub idle_s: f64,
}

/// Per-speaker summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpeakerSummary {
    pub strokes: usize,
    pub minutes: f64,
    pub strokes_per_minute: f64,
    pub params: BTreeMap<String, HandStats>,
    pub params_active: BTreeMap<String, HandStats>,
}

/// What [`Database::info`] reports. `params.<name>.<left|right>` covers every stroke (both
/// hands' values are computed for every stroke); `params_active` only strokes in which that
/// hand is active.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DbInfo {
    pub strokes: usize,
    pub takes: usize,
    pub minutes: f64,
    pub strokes_per_minute: f64,
    /// Mean stroke duration (s), `null` when empty.
    pub mean_stroke_duration_s: Option<f64>,
    /// Skeleton map name → number of takes.
    pub skeletons: BTreeMap<String, usize>,
    pub per_take: Vec<TakeSummary>,
    pub params: BTreeMap<String, HandStats>,
    pub params_active: BTreeMap<String, HandStats>,
    pub speakers: BTreeMap<String, SpeakerSummary>,
}

fn stats_map(s: &Stats12) -> BTreeMap<String, HandStats> {
    PARAM_NAMES
        .iter()
        .enumerate()
        .map(|(k, n)| (n.to_string(), HandStats { left: s[k].out(), right: s[6 + k].out() }))
        .collect()
}

/// A stroke's parameters in slot order: left hand then right, each in [`PARAM_NAMES`] order.
pub fn values12(s: &Stroke) -> [Option<f64>; 12] {
    let (l, r) = (s.left.to_array(), s.right.to_array());
    std::array::from_fn(|i| if i < 6 { l[i] } else { r[i - 6] })
}

const FORMAT: &str = "ggflow-gesture-db";
/// 3: each take's tensors of their own, in the indexed layout, so that a take can be replaced in
/// place; 2: one set of tensors for all strokes, with the checksum of [`ggflow_model_file`];
/// 1 had its own checksum.
const VERSION: u32 = 4;
/// How to make a current file from an old one.
const REBUILD: &str = "build it again with `ggflow db build TAKES... -o DB`";

/// A model-file error as this crate's: the file and what is wrong with it.
fn file_err(e: ModelFileError) -> MotionError {
    match e {
        ModelFileError::Io { file, source } => MotionError::io(&file, source),
        ModelFileError::Busy { file } => MotionError::Busy { file },
        ModelFileError::WrongFormat { .. } | ModelFileError::NotSafetensors { .. } => {
            db_err(e.file(), format!("not a ggflow gesture database ({})", e.message()))
        }
        other => db_err(other.file(), other.message()),
    }
}

impl Database {
    pub fn new() -> Self {
        Database { index: (0..12).map(|_| BTreeSet::new()).collect(), ..Default::default() }
    }

    /// Build from takes (in order).
    pub fn from_takes(takes: impl IntoIterator<Item = TakeStrokes>) -> Self {
        let mut db = Database::new();
        for t in takes {
            db.add(t);
        }
        db
    }

    pub fn takes(&self) -> &[Take] {
        &self.takes
    }
    pub fn strokes(&self) -> &[Stroke] {
        &self.strokes
    }
    pub fn len(&self) -> usize {
        self.strokes.len()
    }
    pub fn is_empty(&self) -> bool {
        self.strokes.is_empty()
    }

    /// Add one take's strokes. Cost O(k log n) for k strokes: indexes, ranges and
    /// statistics are updated in place, never rebuilt.
    pub fn add(&mut self, t: TakeStrokes) {
        if self.index.len() != 12 {
            self.index = (0..12).map(|_| BTreeSet::new()).collect();
        }
        let ti = self.takes.len();
        let speaker = self.speakers.entry(t.take.speaker.clone()).or_default();
        for mut s in t.strokes {
            s.take = ti;
            let id = self.strokes.len() as u32;
            let vals = values12(&s);
            let act = [
                matches!(s.active, ActiveHands::Left | ActiveHands::Both),
                matches!(s.active, ActiveHands::Right | ActiveHands::Both),
            ];
            for (k, v) in vals.iter().enumerate() {
                if let Some(v) = *v {
                    self.index[k].insert((Key(v), id));
                    self.range[k] = Some(match self.range[k] {
                        None => (v, v),
                        Some((a, b)) => (a.min(v), b.max(v)),
                    });
                    self.all[k].push(v);
                    speaker.all[k].push(v);
                    if act[k / 6] {
                        self.active[k].push(v);
                        speaker.active[k].push(v);
                    }
                }
            }
            speaker.strokes += 1;
            self.strokes.push(s);
        }
        self.take_strokes.push(self.strokes.len());
        self.takes.push(t.take);
    }

    /// Append all takes of `other`.
    pub fn merge(&mut self, other: Database) {
        for t in other.into_takes() {
            self.add(t);
        }
    }

    /// The takes with their strokes, in order (stroke `take` fields reset to 0, as
    /// [`strokes_from_take`] gives them).
    pub fn into_takes(self) -> Vec<TakeStrokes> {
        let mut strokes = self.strokes.into_iter();
        let mut first = 0;
        self.takes
            .into_iter()
            .zip(self.take_strokes)
            .map(|(take, end)| {
                let ss = strokes.by_ref().take(end - first).map(|s| Stroke { take: 0, ..s }).collect();
                first = end;
                TakeStrokes { take, strokes: ss }
            })
            .collect()
    }

    /// Rebuild indexes, ranges and statistics from the stroke list (what `add` avoids).
    pub fn rebuild_indexes(&mut self) {
        *self = Database::from_takes(std::mem::take(self).into_takes());
    }

    /// A database of `takes` (in order) whose indexes, ranges and statistics are `derived`
    /// instead of computed here. The sorted columns are checked against the strokes (every
    /// stroke with the value once, ascending by (value, id)); a mismatch is an error, not a
    /// database that answers queries wrongly.
    pub fn from_parts(takes: Vec<TakeStrokes>, derived: Derived) -> Result<Database> {
        let mut db = Database::new();
        for t in takes {
            let ti = db.takes.len();
            db.strokes.extend(t.strokes.into_iter().map(|s| Stroke { take: ti, ..s }));
            db.take_strokes.push(db.strokes.len());
            db.takes.push(t.take);
        }
        let bad = |msg: String| db_err("(derived indexes)", msg);
        if derived.sorted.len() != 12 {
            return Err(bad(format!("{} sorted columns, not 12", derived.sorted.len())));
        }
        let values: Vec<[Option<f64>; 12]> = db.strokes.iter().map(values12).collect();
        for (k, ids) in derived.sorted.iter().enumerate() {
            let want = values.iter().filter(|v| v[k].is_some()).count();
            if ids.len() != want {
                return Err(bad(format!("column {k} has {} strokes, the strokes give {want}", ids.len())));
            }
            let mut entries = Vec::with_capacity(ids.len());
            for &id in ids {
                let v = values.get(id as usize).and_then(|v| v[k]);
                let Some(v) = v else { return Err(bad(format!("column {k} names stroke {id}, which has no value"))) };
                entries.push((Key(v), id));
            }
            if entries.windows(2).any(|w| w[0] >= w[1]) {
                return Err(bad(format!("column {k} is not in ascending (value, stroke) order")));
            }
            db.index[k] = entries.into_iter().collect();
        }
        db.range = derived.range;
        db.all = derived.all;
        db.active = derived.active;
        db.speakers = derived.speakers;
        Ok(db)
    }

    /// What this database derives from its strokes (to compare with [`Database::from_parts`]'s input).
    pub fn derived(&self) -> Derived {
        Derived {
            range: self.range,
            all: self.all,
            active: self.active,
            speakers: self.speakers.clone(),
            sorted: self.index.iter().map(|s| s.iter().map(|(_, id)| *id).collect()).collect(),
        }
    }

    /// Start time and duration (s) of a stroke.
    pub fn stroke_time(&self, stroke: usize) -> Option<(f64, f64)> {
        let s = self.strokes.get(stroke)?;
        let fps = self.takes.get(s.take)?.fps;
        Some((s.start_frame as f64 / fps, s.frames() as f64 / fps))
    }

    /// Stroke ids of take `take`.
    pub fn take_strokes(&self, take: usize) -> std::ops::Range<usize> {
        let end = self.take_strokes.get(take).copied().unwrap_or(0);
        let start = if take == 0 { 0 } else { self.take_strokes.get(take - 1).copied().unwrap_or(end) };
        start..end
    }

    /// Normalisation range (min, max) of a parameter (`param` in [`PARAM_NAMES`] order).
    pub fn range(&self, side: Side, param: usize) -> Option<(f64, f64)> {
        self.range.get(slot(side, param)).copied().flatten()
    }

    /// Value normalised to 0..1 by the database range (0.5 when the range is a single value).
    pub fn normalize(&self, side: Side, param: usize, v: f64) -> Option<f64> {
        let (a, b) = self.range(side, param)?;
        Some(if b > a { ((v - a) / (b - a)).clamp(0.0, 1.0) } else { 0.5 })
    }

    /// The `k` strokes whose parameter value is closest to `v` (ascending |difference|),
    /// from the sorted index: O(k + log n).
    pub fn nearest(&self, side: Side, param: usize, v: f64, k: usize) -> Vec<(usize, f64)> {
        self.nearest_iter(side, param, v).take(k).collect()
    }

    /// Rank (1 = closest) of every stroke by |value − `v`| for one parameter (thesis §7.2),
    /// written into `out` (resized to the stroke count; strokes without the value get
    /// `u32::MAX`). O(n) walk outwards from `v` over the sorted index; no sorting.
    pub fn ranks_into(&self, side: Side, param: usize, v: f64, out: &mut Vec<u32>) {
        out.clear();
        out.resize(self.strokes.len(), u32::MAX);
        for (rank, (id, _)) in (1u32..).zip(self.nearest_iter(side, param, v)) {
            if let Some(o) = out.get_mut(id) {
                *o = rank;
            }
        }
    }

    /// Strokes in ascending |value − `v`| order, lazily (the first k cost O(k + log n)).
    pub fn nearest_iter(&self, side: Side, param: usize, v: f64) -> impl Iterator<Item = (usize, f64)> + '_ {
        let set = self.index.get(slot(side, param));
        let mut up = set.into_iter().flat_map(move |s| s.range((Key(v), 0)..)).peekable();
        let mut down = set.into_iter().flat_map(move |s| s.range(..(Key(v), 0)).rev()).peekable();
        std::iter::from_fn(move || {
            let take_up = match (up.peek(), down.peek()) {
                (Some(x), Some(y)) => (x.0 .0 - v).abs() <= (v - y.0 .0).abs(),
                (Some(_), None) => true,
                (None, Some(_)) => false,
                (None, None) => return None,
            };
            let it = if take_up { up.next() } else { down.next() };
            it.map(|(k, id)| (*id as usize, (k.0 - v).abs()))
        })
    }

    /// Stroke ids sorted by one parameter (ascending).
    pub fn sorted_ids(&self, side: Side, param: usize) -> impl Iterator<Item = usize> + '_ {
        self.index.get(slot(side, param)).into_iter().flat_map(|s| s.iter().map(|(_, i)| *i as usize))
    }

    /// Counts, minutes, rates and parameter statistics.
    pub fn info(&self) -> DbInfo {
        let minutes: f64 = self.takes.iter().map(|t| t.duration_s / 60.0).sum();
        let mut skeletons = BTreeMap::new();
        let mut per_take = Vec::with_capacity(self.takes.len());
        let mut spk_min: HashMap<&str, f64> = HashMap::new();
        let mut first = 0;
        for (t, &end) in self.takes.iter().zip(&self.take_strokes) {
            *skeletons.entry(t.skeleton.clone()).or_insert(0usize) += 1;
            let m = t.duration_s / 60.0;
            *spk_min.entry(t.speaker.as_str()).or_insert(0.0) += m;
            let k = end - first;
            first = end;
            per_take.push(TakeSummary {
                name: t.name.clone(),
                speaker: t.speaker.clone(),
                skeleton: t.skeleton.clone(),
                minutes: m,
                strokes: k,
                strokes_per_minute: if m > 0.0 { k as f64 / m } else { 0.0 },
                idle_s: t.idle_spans.iter().map(|&(a, b)| b.saturating_sub(a) as f64).sum::<f64>() / t.fps.max(1e-9),
            });
        }
        let speakers = self
            .speakers
            .iter()
            .map(|(name, acc)| {
                let m = spk_min.get(name.as_str()).copied().unwrap_or(0.0);
                (
                    name.clone(),
                    SpeakerSummary {
                        strokes: acc.strokes,
                        minutes: m,
                        strokes_per_minute: if m > 0.0 { acc.strokes as f64 / m } else { 0.0 },
                        params: stats_map(&acc.all),
                        params_active: stats_map(&acc.active),
                    },
                )
            })
            .collect();
        let dur: f64 = self.strokes.iter().map(|s| s.frames() as f64 / self.takes[s.take].fps).sum();
        DbInfo {
            mean_stroke_duration_s: if self.strokes.is_empty() { None } else { Some(dur / self.strokes.len() as f64) },
            strokes: self.strokes.len(),
            takes: self.takes.len(),
            minutes,
            strokes_per_minute: if minutes > 0.0 { self.strokes.len() as f64 / minutes } else { 0.0 },
            skeletons,
            per_take,
            params: stats_map(&self.all),
            params_active: stats_map(&self.active),
            speakers,
        }
    }

    /// Re-emit a stroke's clip as BVH (needs channels kept at build time).
    pub fn clip_bvh(&self, stroke: usize) -> Result<Bvh> {
        let s = self
            .strokes
            .get(stroke)
            .ok_or_else(|| MotionError::Invalid { file: "database".into(), msg: format!("no stroke {stroke}") })?;
        let t = &self.takes[s.take];
        if t.num_channels == 0 || s.channels.is_empty() {
            return Err(MotionError::Invalid {
                file: t.name.clone(),
                msg: "channels were not kept for this take".into(),
            });
        }
        let text = format!("{}MOTION\nFrames: 0\nFrame Time: {}\n", t.hierarchy, 1.0 / t.fps);
        let mut b = Bvh::parse(&text, &t.name)?;
        b.motion = s.channels.iter().map(|&v| v as f64).collect();
        b.num_frames = s.frames();
        Ok(b)
    }

    /// The database as a [`ModelFile`]: its takes numbered in order.
    fn model_file(&self) -> Result<ModelFile> {
        let mut file = ModelFile::new(FORMAT, VERSION);
        file.indexed();
        let mut ids = Vec::with_capacity(self.takes.len());
        for (i, take) in self.takes.iter().enumerate() {
            let strokes = &self.strokes[self.take_strokes(i)];
            for (name, t) in take_tensors(take, strokes, i as u32)? {
                file.add_tensor(&name, t.dtype, t.shape, t.bytes);
            }
            ids.push(i as u32);
        }
        file.set_metadata("takes", order_text(&ids)?);
        Ok(file)
    }

    /// Serialise to safetensors bytes.
    pub fn to_bytes(&self) -> Result<Vec<u8>> {
        self.model_file()?.to_bytes().map_err(file_err)
    }

    /// Write to a file.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<()> {
        self.model_file()?.write(path).map_err(file_err)
    }

    /// Read from a file.
    pub fn load(path: impl AsRef<Path>) -> Result<Database> {
        let p = path.as_ref();
        let name = p.display().to_string();
        let model = ModelFile::read(p, FORMAT, VERSION, Some(REBUILD)).map_err(file_err)?;
        Database::from_model(&model, &name)
    }

    /// Parse safetensors bytes; `file` names the source in errors.
    pub fn from_bytes(bytes: &[u8], file: &str) -> Result<Database> {
        let model = ModelFile::from_bytes(bytes, file, FORMAT, VERSION, Some(REBUILD)).map_err(file_err)?;
        Database::from_model(&model, file)
    }

    fn from_model(model: &ModelFile, file: &str) -> Result<Database> {
        let ids = parse_order(model.metadata("takes").map_err(file_err)?, file)?;
        let get = |name: &str| {
            model
                .tensor_data(name)
                .cloned()
                .ok_or_else(|| db_err(file, format!("corrupted: tensor `{name}` is missing")))
        };
        let mut takes = Vec::with_capacity(ids.len());
        for &id in &ids {
            takes.push(take_from_tensors(&get, id, file, true)?);
        }
        if model.tensor_names().count() != ids.len() * TAKE_TENSORS.len() {
            return Err(db_err(file, "corrupted: tensors of no listed take"));
        }
        Ok(Database::from_takes(takes))
    }
}

/// A database file opened to be changed a take at a time (`ggflow db sync`): its takes'
/// descriptions and strokes read on demand, without their clips, and updated in place.
pub struct DatabaseFile {
    file: IndexedFile,
    /// The takes' ids in database order.
    ids: Vec<u32>,
    name: String,
}

/// A take of a [`DatabaseFile::update`]: one the file holds, or a new one.
pub enum FileTake {
    /// The `n`-th take of the file as it is.
    Stored(usize),
    New(Box<TakeStrokes>),
}

impl DatabaseFile {
    /// Opens a database file (first finishing an update of it that was cut off).
    pub fn open(path: impl AsRef<Path>) -> Result<DatabaseFile> {
        let name = path.as_ref().display().to_string();
        let file = IndexedFile::open(path, FORMAT, VERSION, Some(REBUILD)).map_err(file_err)?;
        let ids = parse_order(file.metadata("takes").map_err(file_err)?, &name)?;
        Ok(DatabaseFile { file, ids, name })
    }

    /// The file's header checksum, which changes with any take.
    pub fn checksum(&self) -> &str {
        self.file.checksum()
    }

    /// How many takes it holds.
    pub fn len(&self) -> usize {
        self.ids.len()
    }

    pub fn is_empty(&self) -> bool {
        self.ids.is_empty()
    }

    /// The `i`-th take with its strokes' frames and parameters, but not their clips: no wrists
    /// and channels, and the take without its hierarchy, rest pose and speed limits (what the
    /// statistics and the indexes need, and no more, is read).
    pub fn outline(&self, i: usize) -> Result<TakeStrokes> {
        let id = *self.ids.get(i).ok_or_else(|| db_err(&self.name, format!("no take {i}")))?;
        let get = |name: &str| self.file.read(name).map_err(file_err);
        take_from_tensors(&get, id, &self.name, false)
    }

    /// Makes the file hold `takes`, in this order, writing only the new takes and the header.
    pub fn update(&mut self, takes: Vec<FileTake>) -> Result<Written> {
        let mut next = self.ids.iter().max().map_or(0, |m| m + 1);
        let mut ids = Vec::with_capacity(takes.len());
        let mut add = Vec::new();
        for t in takes {
            match t {
                FileTake::Stored(i) => {
                    ids.push(*self.ids.get(i).ok_or_else(|| db_err(&self.name, format!("no take {i}")))?)
                }
                FileTake::New(t) => {
                    add.extend(take_tensors(&t.take, &t.strokes, next)?);
                    ids.push(next);
                    next += 1;
                }
            }
        }
        let kept: BTreeSet<u32> = ids.iter().copied().collect();
        let remove: Vec<String> = self
            .ids
            .iter()
            .filter(|id| !kept.contains(id))
            .flat_map(|&id| TAKE_TENSORS.iter().map(move |part| tensor_name(id, part)))
            .collect();
        let metadata = BTreeMap::from([("takes".to_string(), order_text(&ids)?)]);
        let written = self.file.update(&remove, add, metadata).map_err(file_err)?;
        self.ids = ids;
        Ok(written)
    }
}

/// The tensors of one take, under `take/ID/`.
const TAKE_TENSORS: [&str; 9] =
    ["info", "params", "strokes", "hierarchy", "rest_pose", "speed_limits", "idle", "wrists", "channels"];

fn tensor_name(id: u32, part: &str) -> String {
    format!("take/{id}/{part}")
}

fn order_text(ids: &[u32]) -> Result<String> {
    serde_json::to_string(ids).map_err(|e| db_err("(memory)", e.to_string()))
}

fn parse_order(text: &str, file: &str) -> Result<Vec<u32>> {
    let ids: Vec<u32> =
        serde_json::from_str(text).map_err(|e| db_err(file, format!("corrupted `takes` metadata: {e}")))?;
    if ids.iter().collect::<BTreeSet<_>>().len() != ids.len() {
        return Err(db_err(file, "corrupted `takes` metadata: a take is listed twice"));
    }
    Ok(ids)
}

fn take_tensors(take: &Take, strokes: &[Stroke], id: u32) -> Result<Vec<(String, TensorData)>> {
    let n = strokes.len();
    let mut params = Vec::with_capacity(n * 12 * 8);
    let mut sidx = Vec::with_capacity(n * 3 * 8);
    let (mut wr, mut ch) = (Vec::new(), Vec::new());
    for s in strokes {
        for v in values12(s) {
            params.extend_from_slice(&v.unwrap_or(f64::NAN).to_le_bytes());
        }
        for v in [s.start_frame as i64, s.end_frame as i64, s.active.code() as i64] {
            sidx.extend_from_slice(&v.to_le_bytes());
        }
        for w in &s.wrists {
            for v in w {
                wr.extend_from_slice(&v.to_le_bytes());
            }
        }
        for v in &s.channels {
            ch.extend_from_slice(&v.to_le_bytes());
        }
    }
    // What re-emits and blends clips is stored beside the description, which an outline reads alone.
    let description = Take {
        hierarchy: String::new(),
        rest_pose: Vec::new(),
        joint_speed_limits: Vec::new(),
        idle: Vec::new(),
        ..take.clone()
    };
    let info = serde_json::to_vec(&description).map_err(|e| db_err("(memory)", e.to_string()))?;
    let f32s = |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
    let tensor = |dtype, shape, bytes| TensorData { dtype, shape, bytes };
    Ok(vec![
        (tensor_name(id, "info"), tensor(Dtype::U8, vec![info.len()], info)),
        (
            tensor_name(id, "hierarchy"),
            tensor(Dtype::U8, vec![take.hierarchy.len()], take.hierarchy.as_bytes().to_vec()),
        ),
        (tensor_name(id, "rest_pose"), tensor(Dtype::F32, vec![take.rest_pose.len()], f32s(&take.rest_pose))),
        (tensor_name(id, "idle"), tensor(Dtype::F32, vec![take.idle.len()], f32s(&take.idle))),
        (
            tensor_name(id, "speed_limits"),
            tensor(Dtype::F32, vec![take.joint_speed_limits.len()], f32s(&take.joint_speed_limits)),
        ),
        (tensor_name(id, "params"), tensor(Dtype::F64, vec![n, 12], params)),
        (tensor_name(id, "strokes"), tensor(Dtype::I64, vec![n, 3], sidx)),
        (tensor_name(id, "wrists"), tensor(Dtype::F32, vec![wr.len() / 24, 6], wr)),
        (tensor_name(id, "channels"), tensor(Dtype::F32, vec![ch.len() / 4], ch)),
    ])
}

/// One take from its tensors (`get` by name); with `clips`, its strokes' wrists and channels too.
fn take_from_tensors(
    get: &dyn Fn(&str) -> Result<TensorData>,
    id: u32,
    file: &str,
    clips: bool,
) -> Result<TakeStrokes> {
    let bad = |msg: String| db_err(file, format!("corrupted: take {id}: {msg}"));
    let tensor = |part: &str, dtype: Dtype, columns: Option<usize>| -> Result<(Vec<u8>, usize)> {
        let t = get(&tensor_name(id, part))?;
        let rows = match (columns, t.shape.as_slice()) {
            (Some(c), &[r, c2]) if c2 == c => r,
            (None, &[r]) => r,
            _ => return Err(bad(format!("`{part}` has shape {:?}", t.shape))),
        };
        if t.dtype != dtype {
            return Err(bad(format!("`{part}` is {}, expected {dtype}", t.dtype)));
        }
        Ok((t.bytes, rows))
    };
    let (info, _) = tensor("info", Dtype::U8, None)?;
    let mut take: Take =
        serde_json::from_slice(&info).map_err(|e| bad(format!("its description does not read: {e}")))?;
    let (params, n) = tensor("params", Dtype::F64, Some(12))?;
    let (sidx, n2) = tensor("strokes", Dtype::I64, Some(3))?;
    if n != n2 {
        return Err(bad("`params` and `strokes` disagree on the stroke count".into()));
    }
    let values = |bytes: Vec<u8>| bytes.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
    if clips {
        let (text, _) = tensor("hierarchy", Dtype::U8, None)?;
        take.hierarchy = String::from_utf8(text).map_err(|_| bad("its hierarchy is not UTF-8 text".into()))?;
        take.rest_pose = values(tensor("rest_pose", Dtype::F32, None)?.0);
        take.joint_speed_limits = values(tensor("speed_limits", Dtype::F32, None)?.0);
        take.idle = values(tensor("idle", Dtype::F32, None)?.0);
        let frames: usize = take.idle_spans.iter().map(|&(a, b)| b.saturating_sub(a)).sum();
        if take.idle_spans.iter().any(|&(a, b)| b <= a || b > take.frames)
            || frames.checked_mul(take.num_channels) != Some(take.idle.len())
        {
            return Err(bad(format!(
                "its idle spans ({frames} frames of {} channels) do not match the {} idle values stored",
                take.num_channels,
                take.idle.len()
            )));
        }
    }
    let (wr, nf, ch, nc) = if clips {
        let (wr, nf) = tensor("wrists", Dtype::F32, Some(6))?;
        let (ch, nc) = tensor("channels", Dtype::F32, None)?;
        (wr, nf, ch, nc)
    } else {
        (Vec::new(), 0, Vec::new(), 0)
    };
    let f64_at = |b: &[u8], i: usize| f64::from_le_bytes(b[i * 8..i * 8 + 8].try_into().unwrap_or([0; 8]));
    let i64_at = |b: &[u8], i: usize| i64::from_le_bytes(b[i * 8..i * 8 + 8].try_into().unwrap_or([0; 8]));
    let f32_at = |b: &[u8], i: usize| f32::from_le_bytes(b[i * 4..i * 4 + 4].try_into().unwrap_or([0; 4]));
    let mut strokes = Vec::with_capacity(n);
    let (mut wpos, mut cpos) = (0usize, 0usize);
    for i in 0..n {
        let (s, e) = (i64_at(&sidx, i * 3), i64_at(&sidx, i * 3 + 1));
        let active = ActiveHands::from_code(i64_at(&sidx, i * 3 + 2) as u8)
            .ok_or_else(|| bad(format!("stroke {i} has a bad active-hands code")))?;
        if s < 0 || e <= s {
            return Err(bad(format!("stroke {i} spans frames {s}..{e}")));
        }
        let frames = (e - s) as usize;
        let (mut wrists, mut channels) = (Vec::new(), Vec::new());
        if clips {
            if wpos + frames > nf {
                return Err(bad("`wrists` is shorter than the strokes' frames".into()));
            }
            wrists = (0..frames).map(|f| std::array::from_fn(|k| f32_at(&wr, (wpos + f) * 6 + k))).collect();
            wpos += frames;
            let c = frames.checked_mul(take.num_channels).ok_or_else(|| {
                bad(format!("take `{}` declares {} channels per frame", take.name, take.num_channels))
            })?;
            if c > nc - cpos {
                return Err(bad("`channels` is shorter than the strokes' clips".into()));
            }
            channels = (cpos..cpos + c).map(|k| f32_at(&ch, k)).collect();
            cpos += c;
        }
        let v: [Option<f64>; 12] = std::array::from_fn(|k| Some(f64_at(&params, i * 12 + k)).filter(|x| !x.is_nan()));
        strokes.push(Stroke {
            take: 0,
            start_frame: s as usize,
            end_frame: e as usize,
            active,
            left: GestureParams::from_array(std::array::from_fn(|k| v[k])),
            right: GestureParams::from_array(std::array::from_fn(|k| v[6 + k])),
            wrists,
            channels,
        });
    }
    if wpos != nf || cpos != nc {
        return Err(bad("clip data past the strokes".into()));
    }
    Ok(TakeStrokes { take, strokes })
}

fn slot(side: Side, param: usize) -> usize {
    match side {
        Side::Left => param,
        Side::Right => 6 + param,
    }
}

fn db_err(file: &str, msg: impl Into<String>) -> MotionError {
    MotionError::Database { file: file.to_string(), msg: msg.into() }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fake_take(name: &str, k: usize, base: f64) -> TakeStrokes {
        let strokes = (0..k)
            .map(|i| {
                let v = base + i as f64 * 0.1;
                let gp = GestureParams {
                    velocity: Some(v),
                    initial_acceleration: Some(v / 2.0),
                    path_length: Some(v / 3.0),
                    major_axis_length: Some(v / 4.0),
                    arm_swivel: Some(10.0 + v),
                    hand_opening: None,
                };
                Stroke {
                    take: 0,
                    start_frame: i * 10,
                    end_frame: i * 10 + 5,
                    active: ActiveHands::Both,
                    left: gp,
                    right: GestureParams { arm_swivel: Some(-10.0 - v), ..gp },
                    wrists: vec![[0.1, 0.2, 0.3, 0.4, 0.5, 0.6]; 5],
                    channels: vec![1.5; 5 * 3],
                }
            })
            .collect();
        let take = Take {
            name: name.into(),
            speaker: "spk".into(),
            skeleton: "test".into(),
            units: Units::Centimetres,
            fps: 30.0,
            frames: 600,
            duration_s: 20.0,
            num_channels: 3,
            hierarchy: "HIERARCHY\nROOT a\n{\n\tOFFSET 0 0 0\n\tCHANNELS 3 Zrotation Xrotation Yrotation\n}\n".into(),
            missing_roles: vec!["left.hand_opening".into()],
            augmentation: Augmentation::default(),
            params: ParamConfig::default(),
            source: StrokeSource::default(),
            rest_pose: vec![0.0; 3],
            joint_speed_limits: vec![0.0],
            idle_spans: vec![(5, 8), (590, 600)],
            idle: (0..13 * 3).map(|k| k as f32 * 0.25).collect(),
            audio: None,
        };
        TakeStrokes { take, strokes }
    }

    #[test]
    fn add_info_and_incremental_equals_rebuild() {
        let mut db = Database::new();
        db.add(fake_take("a", 4, 1.0));
        db.add(fake_take("b", 3, 0.0));
        let info = db.info();
        assert_eq!(info.strokes, 7);
        assert!((info.minutes - 40.0 / 60.0).abs() < 1e-12);
        assert!((info.strokes_per_minute - 7.0 / (40.0 / 60.0)).abs() < 1e-9);
        let v = info.params["velocity"].left.unwrap();
        let vals = [1.0, 1.1, 1.2, 1.3, 0.0, 0.1, 0.2];
        let m = vals.iter().sum::<f64>() / 7.0;
        assert!((v.mean - m).abs() < 1e-12);
        assert!(info.params["hand_opening"].left.is_none());
        let j = serde_json::to_value(&info).expect("json");
        assert!(j["params"]["hand_opening"]["left"].is_null());
        assert!(j["params"]["velocity"]["right"]["sd"].is_number());
        assert_eq!(db.range(Side::Left, 0), Some((0.0, 1.3)));
        let near = db.nearest(Side::Left, 0, 1.14, 2);
        assert_eq!(near.iter().map(|x| x.0).collect::<Vec<_>>(), vec![1, 2]);
        let mut rk = Vec::new();
        db.ranks_into(Side::Left, 0, 1.14, &mut rk);
        // values 1.0 1.1 1.2 1.3 0.0 0.1 0.2 -> distances .14 .04 .06 .16 1.14 1.04 .94
        assert_eq!(rk, vec![3, 1, 2, 4, 7, 6, 5]);
        db.ranks_into(Side::Left, 5, 1.0, &mut rk);
        assert!(rk.iter().all(|&r| r == u32::MAX));
        let before: Vec<usize> = db.sorted_ids(Side::Right, 4).collect();
        let mut r = db.clone();
        r.rebuild_indexes();
        assert_eq!(before, r.sorted_ids(Side::Right, 4).collect::<Vec<_>>());
        assert_eq!(r.info(), info);
    }

    #[test]
    fn save_load_checksum_foreign() {
        let mut db = Database::new();
        db.add(fake_take("a", 4, 1.0));
        db.add(fake_take("b", 2, 3.0));
        let bytes = db.to_bytes().expect("bytes");
        let back = Database::from_bytes(&bytes, "x.safetensors").expect("load");
        assert_eq!(back.strokes(), db.strokes());
        assert_eq!(back.takes(), db.takes());
        assert_eq!(back.info(), db.info());
        let clip = back.clip_bvh(1).expect("clip");
        assert_eq!(clip.num_frames, 5);
        // corrupt one byte of tensor data near the end
        let mut bad = bytes.clone();
        let l = bad.len();
        bad[l - 3] ^= 0x55;
        let e = Database::from_bytes(&bad, "bad.safetensors").unwrap_err();
        assert!(e.to_string().contains("bad.safetensors") && e.to_string().contains("checksum"), "{e}");
        // foreign safetensors
        use safetensors::tensor::{Dtype, TensorView};
        let d = [0u8; 8];
        let f = safetensors::serialize(vec![("w", TensorView::new(Dtype::F32, vec![2], &d).expect("tv"))], None)
            .expect("ser");
        let e = Database::from_bytes(&f, "model.safetensors").unwrap_err();
        assert!(e.to_string().contains("not a ggflow gesture database"), "{e}");
        // a parameter model, or a database of the old version
        let other = ModelFile::new("ggflow-param-model", 2).to_bytes().expect("bytes");
        let e = Database::from_bytes(&other, "model.safetensors").unwrap_err().to_string();
        assert!(e.contains("not a ggflow gesture database (a \"ggflow-param-model\" file"), "{e}");
        let old = ModelFile::new("ggflow-gesture-db", 1).to_bytes().expect("bytes");
        let e = Database::from_bytes(&old, "old.safetensors").unwrap_err().to_string();
        assert!(e.contains("old.safetensors") && e.contains("version 1") && e.contains("ggflow db build"), "{e}");
        // written atomically: nothing else is left beside it
        let dir = tempfile::tempdir().expect("tmp");
        db.save(dir.path().join("db.safetensors")).expect("save");
        assert_eq!(std::fs::read_dir(dir.path()).expect("dir").count(), 1);
        assert_eq!(Database::load(dir.path().join("db.safetensors")).expect("load").strokes(), db.strokes());
        let e = Database::from_bytes(b"hello world, not a file", "junk.bin").unwrap_err();
        assert!(e.to_string().contains("junk.bin"), "{e}");
        // empty database round-trips
        let empty = Database::new().to_bytes().expect("empty");
        assert!(Database::from_bytes(&empty, "e").expect("e").is_empty());
    }

    #[test]
    fn a_take_declaring_more_channels_than_a_usize_holds_is_corrupted_not_accepted() {
        // Found writing the `model_file` fuzz target (docs/reliability.md, "Fuzzing"): strokes × a
        // take's `num_channels` overflowed; in a release build 4 frames × (2^62 + 3) channels
        // wrapped to the 12 values stored, and the database loaded with that take.
        let mut take = fake_take("a", 1, 1.0);
        // (Idle spans would be refused first, for the same reason: their values do not match.)
        take.take.idle_spans.clear();
        take.take.idle.clear();
        let stroke = &mut take.strokes[0];
        stroke.end_frame = stroke.start_frame + 4;
        stroke.wrists.truncate(4);
        stroke.channels.truncate(4 * 3);
        let mut db = Database::new();
        db.add(take);
        let bytes = db.to_bytes().expect("bytes");
        assert_eq!(Database::from_bytes(&bytes, "ok.safetensors").expect("the file as written").len(), 1);
        let mut file = ModelFile::from_bytes(&bytes, "db", FORMAT, VERSION, None).expect("model file");
        let info = String::from_utf8(file.tensor_data("take/0/info").expect("info").bytes.clone()).expect("text");
        let info = info.replace("\"num_channels\":3", "\"num_channels\":4611686018427387907");
        file.add_tensor("take/0/info", Dtype::U8, vec![info.len()], info.into_bytes());
        let e = Database::from_bytes(&file.to_bytes().expect("bytes"), "huge.safetensors").unwrap_err().to_string();
        assert!(e.contains("huge.safetensors") && e.contains("take `a` declares 4611686018427387907 channels"), "{e}");
    }

    #[test]
    fn a_file_updated_a_take_at_a_time_reads_as_the_database_written_whole() {
        let dir = tempfile::tempdir().expect("tmp");
        let path = dir.path().join("db.safetensors");
        Database::from_takes([fake_take("a", 4, 1.0), fake_take("b", 3, 0.0), fake_take("c", 2, 5.0)])
            .save(&path)
            .expect("save");
        let mut file = DatabaseFile::open(&path).expect("open");
        assert_eq!(file.len(), 3);
        let outline = file.outline(1).expect("outline");
        assert_eq!(outline.take.name, "b");
        assert_eq!(outline.strokes.len(), 3);
        assert!(outline.strokes.iter().all(|s| s.wrists.is_empty() && s.channels.is_empty()), "no clips read");
        // b removed, c replaced by another take, d added before it
        let written = file
            .update(vec![
                FileTake::Stored(0),
                FileTake::New(Box::new(fake_take("d", 5, 2.0))),
                FileTake::New(Box::new(fake_take("c", 3, 7.0))),
            ])
            .expect("update");
        assert!(matches!(written, Written::InPlace(_)), "{written:?}");
        let whole = Database::from_takes([fake_take("a", 4, 1.0), fake_take("d", 5, 2.0), fake_take("c", 3, 7.0)]);
        let back = Database::load(&path).expect("load");
        assert_eq!(back.strokes(), whole.strokes());
        assert_eq!(back.info(), whole.info());
        assert_eq!(back.to_bytes().expect("bytes"), whole.to_bytes().expect("bytes"), "renumbered, the same file");
        let checksum = file.checksum().to_string();
        drop(file); // its lock
        assert_eq!(DatabaseFile::open(&path).expect("reopen").checksum(), checksum);
        assert_ne!(std::fs::read(&path).expect("read"), whole.to_bytes().expect("bytes"), "but updated in place");
    }

    #[test]
    fn merge_equals_sequential() {
        let mut a = Database::new();
        a.add(fake_take("a", 4, 1.0));
        let mut b = Database::new();
        b.add(fake_take("b", 3, 0.0));
        b.add(fake_take("c", 2, 5.0));
        a.merge(b);
        let s = Database::from_takes([fake_take("a", 4, 1.0), fake_take("b", 3, 0.0), fake_take("c", 2, 5.0)]);
        assert_eq!(a.info(), s.info());
        assert_eq!(a.strokes(), s.strokes());
    }
}
