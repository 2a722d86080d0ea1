//! Procedural gesture takes: stroke shapes, their timing and placement, and the
//! rest → preparation → stroke → hold → retraction timeline.
//!
//! Every stroke is a wrist path `c(u)`, `u ∈ 0..1`, travelled with minimum-jerk timing
//! `u = min_jerk(t / T)`, a stroke of 0.6 s or longer as two overlapping minimum-jerk passes
//! (`Phases`). The path is designed for the left hand and mirrored for the right. Its size is
//! drawn from the family's path-length range and its target peak L1 speed log-uniformly from
//! what the duration range 0.2–1.6 s allows (mostly within 2.55–6.8 m/s, 15 % below); the
//! duration follows from the two, so speed, size and duration are spread jointly instead of all
//! long strokes being slow. The strokes are faster than a speaker's, because the synthesis
//! holds and rests between them where a speaker keeps moving (see `SPEED_TYPICAL`). The elbow
//! swings out (or, from a raised elbow, in) and back through each stroke, and out with the hand
//! (`ELBOW_FOLLOWS`), so the upper arm moves with the forearm as a speaker's does. Each stroke is
//! labelled where its hand moves at 30 % of its peak speed, as the segmenter delimits strokes
//! (`StrokePlan::segmented_ends`). Preparation and retraction are never much faster than their
//! stroke, the idle hand of a one-handed stroke moves along with a small mirrored echo of
//! the active one, and the torso's motion is laid over the whole take by `crate::body`.

use crate::math::*;
use crate::random::Rng;
use crate::rig::{rest_arm, shoulder, write_frame, ArmPose, ChannelLayout, FOREARM, FPS, UPPER_ARM};
use ggflow_motion::math::*;
use ggflow_motion::params::Side;
use ggflow_motion::segment::SegmenterParams;

/// A stroke family: one generated take each.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Family {
    /// Short down-up flicks.
    Beat,
    /// Straight outward, forward, inward or diagonal strokes.
    Straight,
    /// Circular arcs (70–200°) in frontal, transverse or sagittal planes.
    Arc,
    /// Full circles (1–1.3 turns).
    Circle,
}

impl Family {
    pub const ALL: [Family; 4] = [Family::Beat, Family::Straight, Family::Arc, Family::Circle];

    pub fn name(self) -> &'static str {
        match self {
            Family::Beat => "beat",
            Family::Straight => "straight",
            Family::Arc => "arc",
            Family::Circle => "circle",
        }
    }
    /// Strokes per take.
    pub fn count(self) -> usize {
        match self {
            Family::Beat => 170,
            Family::Straight => 150,
            Family::Arc => 130,
            Family::Circle => 110,
        }
    }
    /// L1 path length range (cm). Straight strokes stay short: a long straight line does
    /// not fit in one arm's reach; the long paths come from arcs and circles.
    fn path_cm(self) -> (f64, f64) {
        match self {
            Family::Beat => (21.0, 105.0),
            Family::Straight => (24.0, 127.5),
            Family::Arc => (45.0, 195.0),
            Family::Circle => (82.5, 210.0),
        }
    }
    fn seed(self) -> u64 {
        match self {
            Family::Beat => 0x6767_666c_6f77_0001,
            Family::Straight => 0x6767_666c_6f77_0002,
            Family::Arc => 0x6767_666c_6f77_0003,
            Family::Circle => 0x6767_666c_6f77_0004,
        }
    }
}

/// A left-hand wrist path relative to its start point (cm).
#[derive(Debug, Clone, Copy)]
enum Shape {
    Line {
        dir: Vec3,
        len: f64,
    },
    /// Out along `dir` by `amp` and back (`sin(πu)`), with a small sideways `drift`.
    Flick {
        dir: Vec3,
        amp: f64,
        drift: Vec3,
    },
    /// Circle of `radius` in the plane (e1, e2), from angle `start` through `sweep` (rad).
    Arc {
        e1: Vec3,
        e2: Vec3,
        radius: f64,
        start: f64,
        sweep: f64,
    },
}

impl Shape {
    fn eval(&self, u: f64) -> Vec3 {
        match *self {
            Shape::Line { dir, len } => scale(dir, len * u),
            Shape::Flick { dir, amp, drift } => {
                add(scale(dir, amp * (std::f64::consts::PI * u).sin()), scale(drift, u))
            }
            Shape::Arc { e1, e2, radius, start, sweep } => {
                let p = |a: f64| add(scale(e1, radius * a.cos()), scale(e2, radius * a.sin()));
                sub(p(start + sweep * u), p(start))
            }
        }
    }
    fn scaled(self, k: f64) -> Shape {
        match self {
            Shape::Line { dir, len } => Shape::Line { dir, len: len * k },
            Shape::Flick { dir, amp, drift } => Shape::Flick { dir, amp: amp * k, drift: scale(drift, k) },
            Shape::Arc { e1, e2, radius, start, sweep } => Shape::Arc { e1, e2, radius: radius * k, start, sweep },
        }
    }
}

/// L1 norm (the metric of the database's speeds and path lengths).
fn l1(v: Vec3) -> f64 {
    v[0].abs() + v[1].abs() + v[2].abs()
}

fn unit(v: Vec3) -> Vec3 {
    normalize(v).expect("shape directions are non-zero by construction")
}

fn sample_shape(f: Family, rng: &mut Rng, len: f64) -> Shape {
    use std::f64::consts::{PI, TAU};
    match f {
        Family::Beat => {
            let dir = unit([rng.range(-0.25, 0.35), -1.0, rng.range(0.0, 0.6)]);
            let drift = [rng.range(-0.12, 0.12) * len, 0.0, rng.range(-0.08, 0.08) * len];
            Shape::Flick { dir, amp: len / 2.0, drift }
        }
        Family::Straight => {
            let dir = match rng.next_u64() % 5 {
                0 => [1.0, rng.range(-0.3, 0.1), rng.range(-0.2, 0.3)], // outward
                1 => [rng.range(-0.2, 0.2), rng.range(-0.3, 0.1), 1.0], // forward
                2 => [-1.0, rng.range(-0.2, 0.1), rng.range(0.0, 0.3)], // inward, across
                3 => [rng.range(-0.3, 0.3), -1.0, rng.range(0.3, 0.9)], // down and forward
                _ => [rng.range(0.3, 0.8), rng.range(0.5, 1.0), rng.range(0.0, 0.4)], // up and out
            };
            Shape::Line { dir: unit(dir), len }
        }
        Family::Arc | Family::Circle => {
            let (e1, e2) = match rng.next_u64() % 4 {
                0 | 1 => ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),    // frontal
                2 => ([0.0, 0.0, 1.0], [0.0, 1.0, 0.0]),        // sagittal ("rolling")
                _ => ([1.0, 0.0, 0.0], unit([0.0, 0.35, 1.0])), // transverse, tilted
            };
            let dirn = if rng.chance(0.5) { 1.0 } else { -1.0 };
            let sweep = if f == Family::Arc { rng.range(70.0, 200.0).to_radians() } else { TAU * rng.range(1.0, 1.3) };
            let radius = (len / sweep).clamp(4.0, 30.0);
            Shape::Arc {
                e1,
                e2,
                radius,
                start: rng.range(0.0, TAU),
                sweep: dirn * sweep.min(len / radius).max(PI / 3.0),
            }
        }
    }
}

/// Samples per stroke used to measure and place a shape (the stroke itself is sampled at
/// its frames).
const SHAPE_SAMPLES: usize = 120;

/// L1 path length (cm) of a shape, as `ggflow_motion::params` measures path length.
fn l1_length(shape: &Shape) -> f64 {
    let mut prev = shape.eval(0.0);
    let mut len = 0.0;
    for k in 1..=SHAPE_SAMPLES {
        let p = shape.eval(k as f64 / SHAPE_SAMPLES as f64);
        let d = sub(p, prev);
        len += d[0].abs() + d[1].abs() + d[2].abs();
        prev = p;
    }
    len
}

/// Peak L1 speed (cm/s) of a shape travelled in 1 s with minimum-jerk timing; speed scales
/// as 1/T for other durations.
fn unit_peak_l1(shape: &Shape) -> f64 {
    let mut prev = shape.eval(0.0);
    let mut peak: f64 = 0.0;
    for k in 1..=SHAPE_SAMPLES {
        let p = shape.eval(min_jerk(k as f64 / SHAPE_SAMPLES as f64));
        let d = sub(p, prev);
        peak = peak.max((d[0].abs() + d[1].abs() + d[2].abs()) * SHAPE_SAMPLES as f64);
        prev = p;
    }
    peak
}

/// Where the left wrist may be during a stroke (world cm): in front of the body (z ≥ 14 cm
/// keeps the swivel's vertical plane well defined and away from the torso), from the
/// midline to a little outside the shoulder, hips to a little above shoulder height.
const BOX_MIN: Vec3 = [0.0, 88.0, 12.0];
const BOX_MAX: Vec3 = [48.0, 150.0, 55.0];
/// Shoulder–wrist distance allowed during strokes (cm): not folded, not locked straight.
const REACH: (f64, f64) = (22.0, 0.96 * (UPPER_ARM + FOREARM));

fn side_point(p: Vec3, side: Side) -> Vec3 {
    match side {
        Side::Left => p,
        Side::Right => mirror_x(p),
    }
}

fn fits(start: Vec3, shape: &Shape, side: Side) -> bool {
    let sh = shoulder(side);
    (0..=SHAPE_SAMPLES / 4).all(|k| {
        let p = side_point(add(start, shape.eval(k as f64 / (SHAPE_SAMPLES / 4) as f64)), side);
        let d = norm(sub(p, sh));
        (REACH.0..=REACH.1).contains(&d)
    })
}

/// A start point (left-hand coordinates) so that the whole path stays in the box and the
/// reach shell, shrinking the shape when it does not fit.
fn place(shape: Shape, rng: &mut Rng, sides: &[Side]) -> (Vec3, Shape) {
    let mut shape = shape;
    loop {
        let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        for k in 0..=SHAPE_SAMPLES {
            let p = shape.eval(k as f64 / SHAPE_SAMPLES as f64);
            for a in 0..3 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        // Two-handed (mirrored) strokes keep the wrists ≥ 14 cm apart so the hands never meet.
        let mut min = BOX_MIN;
        if sides.len() == 2 {
            min[0] = 7.0;
        }
        let room: [(f64, f64); 3] = std::array::from_fn(|a| (min[a] - lo[a], BOX_MAX[a] - hi[a]));
        if room.iter().all(|(a, b)| a <= b) {
            for _ in 0..40 {
                let start = std::array::from_fn(|a| rng.centred(room[a].0, room[a].1));
                if sides.iter().all(|&s| fits(start, &shape, s)) {
                    return (start, shape);
                }
            }
        }
        shape = shape.scaled(0.85);
    }
}

/// Stroke durations (s) the library spans.
const DURATION: (f64, f64) = (0.2, 1.6);
/// Peak L1 wrist speeds (m/s) the library spans (design values of the arm's own motion; the
/// measured speeds include the torso's share).
const SPEED: (f64, f64) = (0.6, 6.8);
/// Where most peak speeds lie, and the share of strokes drawn there. Faster than the strokes of
/// the real ZeroEGGS take (their mean velocity is 2.3–2.5 m/s L1, measured by ggflow, not a
/// thesis figure): the synthesis holds and rests between strokes where a speaker keeps moving,
/// so strokes this fast bring the whole motion's speed, acceleration and jerk to the real take's
/// (docs/gesture.md).
const SPEED_TYPICAL: (f64, f64) = (2.55, 6.8);
/// The peak speeds over which a stroke's effort, and so the body's share in it, grows.
const EFFORT_SPEED: (f64, f64) = (0.6, 4.0);
const TYPICAL_SHARE: f64 = 0.85;

/// One stroke ready to be laid out: per-hand pose at the stroke's start, the path, timing.
struct StrokePlan {
    /// Side, pose at the stroke start, path (left-hand coordinates), swivel drift and flare (deg).
    hands: Vec<(Side, ArmPose, Shape, f64, f64)>,
    /// Stroke length in frame steps (the stroke covers `frames + 1` positions).
    frames: usize,
    /// Finger curl change over the stroke (deg).
    curl_drift: f64,
    /// Design peak speed (m/s) and L1 path length (cm) of the first hand.
    speed: f64,
    length: f64,
    /// The path parameter `u` at each of the stroke's `frames + 1` positions.
    law: Vec<f64>,
}

impl StrokePlan {
    /// 0..1: how vigorous the stroke is, from its speed and size (drives the body).
    fn effort(&self) -> f64 {
        let v = ((self.speed - EFFORT_SPEED.0) / (EFFORT_SPEED.1 - EFFORT_SPEED.0)).clamp(0.0, 1.0);
        let l = (self.length / 70.0).clamp(0.0, 1.0);
        (0.3 + 0.7 * v) * (0.5 + 0.5 * l)
    }
}

fn hand_pose(rng: &mut Rng, start: Vec3, side: Side) -> ArmPose {
    // Openness classes: fist-like, relaxed, open/spread (gesturing hands are mostly relaxed).
    let r = rng.unit();
    let curl = if r < 0.2 {
        rng.range(95.0, 125.0)
    } else if r < 0.65 {
        rng.range(30.0, 85.0)
    } else {
        rng.range(-8.0, 25.0)
    };
    let spread = if curl < 20.0 { rng.range(0.3, 1.0) } else { rng.range(0.0, 0.3) };
    // Swivel: mostly the moderate values of real speakers (thesis Table 6.1 means 13–22°),
    // with a tail out to "chicken-wing" elbows and slightly inward ones.
    let swivel = if rng.chance(0.7) { rng.range(0.0, 40.0) } else { rng.range(-5.0, 60.0) };
    ArmPose { wrist: side_point(start, side), swivel, curl, spread, pronation: rng.range(0.0, 80.0) }
}

/// How far the elbow swings out (or, from an already high elbow, in) during a stroke and back:
/// speakers move the upper arm with the forearm, so the elbow travels with the hand.
fn flare(rng: &mut Rng, swivel: f64) -> f64 {
    rng.range(8.0, 22.0) * if swivel > 35.0 { -1.0 } else { 1.0 }
}

fn plan_stroke(f: Family, rng: &mut Rng) -> StrokePlan {
    let (lmin, lmax) = f.path_cm();
    // The range is in the metric the database measures (L1, like the speeds), so the
    // drawn shape is rescaled to its L1 length.
    let len = rng.range(lmin, lmax);
    let shape = sample_shape(f, rng, len);
    let shape = shape.scaled(len / l1_length(&shape));
    let r = rng.unit();
    let sides: &[Side] = if r < 0.3 {
        &[Side::Left]
    } else if r < 0.65 {
        &[Side::Right]
    } else {
        &[Side::Left, Side::Right]
    };
    let (start, shape) = place(shape, rng, sides);
    // Speed: log-uniform over what the duration range allows for this path, mostly within
    // the typical conversational range, the rest below it.
    let v1 = unit_peak_l1(&shape) / 100.0; // m/s at T = 1 s
    let (vlo, vhi) = ((v1 / DURATION.1).max(SPEED.0), (v1 / DURATION.0).min(SPEED.1));
    let typical = rng.chance(TYPICAL_SHARE);
    let v = if vlo < vhi {
        let (a, b) = if typical { (vlo.max(SPEED_TYPICAL.0), vhi) } else { (vlo, vhi.min(SPEED_TYPICAL.0)) };
        if a < b {
            rng.log_range(a, b)
        } else {
            rng.log_range(vlo, vhi)
        }
    } else {
        vlo.min(vhi)
    };
    let t = (v1 / v).clamp(DURATION.0, DURATION.1);
    let frames = ((t * FPS).round() as usize).max(6);
    let first = hand_pose(rng, start, sides[0]);
    let mut hands = vec![(sides[0], first, shape, rng.range(-18.0, 18.0), flare(rng, first.swivel))];
    if sides.len() == 2 {
        // The second hand mirrors the first (symmetric two-handed gesture), a little smaller
        // and with its own arm and hand posture close to the first one's.
        // Never scaled below the library's speed and size floors.
        let k = rng.range(0.8, 1.0).max(SPEED.0 / v).max(lmin / len).min(1.0);
        let small = shape.scaled(k);
        let sh = if fits(start, &small, Side::Right) { small } else { shape };
        let mut p = hand_pose(rng, start, Side::Right);
        p.swivel = (first.swivel + rng.range(-8.0, 8.0)).clamp(-5.0, 60.0);
        p.curl = first.curl + rng.range(-10.0, 10.0);
        p.spread = first.spread;
        let f = flare(rng, p.swivel);
        hands.push((Side::Right, p, sh, rng.range(-18.0, 18.0), f));
    }
    let law = Phases::draw(rng, frames).law(frames);
    StrokePlan { hands, frames, curl_drift: rng.range(-10.0, 10.0), speed: v, length: l1_length(&shape), law }
}

impl StrokePlan {
    /// Frames left out of the stroke's label at its start and at its end: those where the hand
    /// moves along its path slower than the kinematic segmenter's `boundary_fraction` (30 %) of
    /// the stroke's peak speed. `db build` delimits a captured take's strokes so, and there the
    /// hand is still moving at a stroke's first and last frame; labelled from the path's
    /// standstill to standstill, every library stroke began and ended in a stop, and so did
    /// every seam the synthesis joins it by, where a speaker's hand slows but moves on (a
    /// kinematic beat, which a stop is not). The frames left out count as preparation and
    /// hold.
    fn segmented_ends(&self) -> (usize, usize) {
        let boundary = SegmenterParams::default().boundary_fraction;
        let steps: Vec<f64> = self.law.windows(2).map(|w| w[1] - w[0]).collect();
        let peak = steps.iter().copied().fold(0.0, f64::max);
        let fast = |d: &f64| *d >= boundary * peak;
        let cut_in = steps.iter().position(fast).unwrap_or(0);
        let cut_out = steps.iter().rev().position(fast).unwrap_or(0);
        (cut_in, cut_out)
    }
}

/// How a stroke is travelled: one minimum-jerk pass, or, in a long stroke, two overlapping ones
/// (the submovements fast arm movements are built of). The first, shorter one carries the
/// smaller part of the path and the second sets off before it ends, so the hand slows about a
/// third of the way through, to 6–31 % of its peak speed (median 16 %) but never to a stop (a
/// kinematic beat, which a stop is not), and speeds up again to the second
/// pass's peak after the middle, near the stroke's 55 % point, which the synthesis puts on the
/// pitch peak (thesis §7.4). A single pass is smoother than captured strokes are; the library's
/// peak speeds are designed for it.
struct Phases {
    /// (onset, duration, share of the path) of each pass, in units of the stroke.
    passes: Vec<(f64, f64, f64)>,
}

/// Strokes of at least this many frames (0.6 s) have two phases: the slowing between them is a
/// beat only where it is the slowest frame within ±7 frames, so a shorter stroke's own ends
/// would hide it.
const TWO_PHASE_MIN_FRAMES: usize = 18;
/// The first pass's duration relative to the second's, where the second begins (a share of the
/// first's duration), and the first's share of the path.
const FIRST_PASS: (f64, f64) = (0.4, 0.7);
const SECOND_ONSET: (f64, f64) = (0.7, 0.85);
const FIRST_SHARE: (f64, f64) = (0.25, 0.4);

impl Phases {
    fn draw(rng: &mut Rng, frames: usize) -> Phases {
        if frames < TWO_PHASE_MIN_FRAMES {
            return Phases { passes: vec![(0.0, 1.0, 1.0)] };
        }
        let ratio = rng.range(FIRST_PASS.0, FIRST_PASS.1);
        let onset = rng.range(SECOND_ONSET.0, SECOND_ONSET.1);
        let share = rng.range(FIRST_SHARE.0, FIRST_SHARE.1);
        let second = 1.0 / (onset * ratio + 1.0);
        let first = ratio * second;
        Phases { passes: vec![(0.0, first, share), (onset * first, second, 1.0 - share)] }
    }
    /// The path parameter `u` at frames `0..=n` (0 at the start, 1 at the end).
    fn law(&self, n: usize) -> Vec<f64> {
        (0..=n)
            .map(|k| {
                let tau = k as f64 / n as f64;
                self.passes.iter().map(|&(onset, length, share)| share * min_jerk((tau - onset) / length)).sum()
            })
            .collect()
    }
}

/// Appends frames to both arms' pose tracks.
struct Timeline {
    left: Vec<ArmPose>,
    right: Vec<ArmPose>,
}

impl Timeline {
    fn track(&mut self, side: Side) -> &mut Vec<ArmPose> {
        match side {
            Side::Left => &mut self.left,
            Side::Right => &mut self.right,
        }
    }
    fn last(&self, side: Side) -> ArmPose {
        let t = match side {
            Side::Left => &self.left,
            Side::Right => &self.right,
        };
        *t.last().expect("timelines start with a rest frame")
    }
    /// Minimum-jerk move of every pose component from the current pose to `to` over `n`
    /// frames (the last frame lands on `to`).
    fn move_to(&mut self, side: Side, to: ArmPose, n: usize) {
        let from = self.last(side);
        for k in 1..=n {
            let p = from.lerp(&to, min_jerk(k as f64 / n as f64));
            self.track(side).push(p);
        }
    }
    fn hold(&mut self, side: Side, n: usize) {
        let p = self.last(side);
        self.track(side).extend(std::iter::repeat_n(p, n));
    }
}

/// The motion and stroke intervals of one family's take.
pub(crate) struct Take {
    pub motion: Vec<f64>,
    /// Stroke intervals (s) for `StrokeSource::Labels`.
    pub strokes: Vec<(f64, f64)>,
    /// Per stroke: whether the left / right hand performs it (by design).
    pub hands: Vec<[bool; 2]>,
}

/// How the idle hand of a one-handed stroke moves along: this fraction of the active hand's
/// pose change (mirrored), this many frames later.
const SYMPATHY: (f64, f64) = (0.2, 0.3);
const SYMPATHY_DELAY: (usize, usize) = (1, 3);
/// How far the elbow swings with the hand (degrees of swivel per cm the hand moves outwards from
/// the stroke's start; inwards, in): the upper arm abducts as the hand reaches out, so the elbow
/// travels with the hand as a speaker's does: the library's elbows move at well under half its
/// hands' speed, the real ZeroEGGS take's at 70–85 % (docs/gesture.md).
const ELBOW_FOLLOWS: f64 = 1.0;
/// Fastest preparation / retraction relative to the stroke's peak speed.
const PREP_SPEED: f64 = 1.5;

/// `variant` 0 is the library; another draws the same design's strokes with other random
/// numbers (the idle sway stays).
pub(crate) fn generate(rig: &ChannelLayout, f: Family, variant: u64) -> Take {
    let mut rng = Rng::new(f.seed() ^ variant);
    let idle = crate::body::Idle::new(&mut Rng::new(f.seed() ^ 0x0b0d_7000));
    let rest = [rest_arm(Side::Left), rest_arm(Side::Right)];
    let mut tl = Timeline { left: vec![rest[0]], right: vec![rest[1]] };
    let mut strokes = Vec::with_capacity(f.count());
    let mut efforts = Vec::with_capacity(f.count());
    let all = [Side::Left, Side::Right];
    tl.hold(Side::Left, 9);
    tl.hold(Side::Right, 9);
    for _ in 0..f.count() {
        let plan = plan_stroke(f, &mut rng);
        let (mut prep, hold, mut retract, pause) = (
            rng.frames(0.3, 0.6),
            if rng.chance(0.4) { rng.frames(0.1, 0.4) } else { 0 },
            rng.frames(0.4, 0.7),
            rng.frames(0.1, 0.4),
        );
        // Preparation and retraction are not much faster than the stroke (peak ≤ PREP_SPEED ×
        // its speed): a slow stroke after a fast preparation would let the idle hand's
        // sympathetic echo of the preparation outrun the stroke itself.
        let travel = plan
            .hands
            .iter()
            .map(|h| l1(sub(h.1.wrist, rest[if h.0 == Side::Left { 0 } else { 1 }].wrist)))
            .fold(0.0, f64::max);
        let slowest = ((1.875 * travel / (PREP_SPEED * 100.0 * plan.speed)).min(1.5) * FPS).ceil() as usize;
        prep = prep.max(slowest);
        retract = retract.max(slowest);
        let active = |s: Side| plan.hands.iter().find(|h| h.0 == s);
        let p0 = tl.left.len() - 1;
        let n = plan.frames;
        let s0 = p0 + prep;
        for s in all {
            let Some((_, p, shape, swivel_drift, flare)) = active(s) else { continue };
            // Preparation: rest → stroke start.
            tl.move_to(s, *p, prep);
            // Stroke: frames s0 ..= s0 + n (n steps); the label covers all n + 1 positions.
            let origin = shape.eval(0.0);
            let start = sub(p.wrist, side_point(origin, s));
            for &u in &plan.law[1..] {
                let mut q = *p;
                let at = shape.eval(u);
                q.wrist = add(start, side_point(at, s));
                let outwards = at[0] - origin[0];
                q.swivel += swivel_drift * u + flare * (std::f64::consts::PI * u).sin() + ELBOW_FOLLOWS * outwards;
                q.curl += plan.curl_drift * u;
                tl.track(s).push(q);
            }
            tl.hold(s, hold);
            tl.move_to(s, rest[if s == Side::Left { 0 } else { 1 }], retract);
            tl.hold(s, pause);
        }
        if plan.hands.len() == 1 {
            // The idle hand moves along: a smaller, mirrored, slightly later copy of the
            // active hand's excursion, nearly back at rest when the pause ends.
            let (a, i) =
                if plan.hands[0].0 == Side::Left { (Side::Left, Side::Right) } else { (Side::Right, Side::Left) };
            let k = rng.range(SYMPATHY.0, SYMPATHY.1);
            let delay = (SYMPATHY_DELAY.0 + (rng.unit() * (SYMPATHY_DELAY.1 - SYMPATHY_DELAY.0 + 1) as f64) as usize)
                .min(pause);
            // Smoothed by a short exponential follower (two passes, 30 ms), so it starts from
            // wherever the last stroke left it; its peak speed stays well below the active
            // hand's, so it does not count as active.
            let rest_idle = rest[if i == Side::Left { 0 } else { 1 }];
            let end = tl.track(a).len();
            let alpha = 1.0 - (-1.0 / (FPS * 0.03)).exp();
            let start = tl.last(i);
            let (mut s1, mut s2) = (start, start);
            for fr in p0 + 1..end {
                let src = tl.track(a)[fr.saturating_sub(delay).max(p0)];
                let mirrored = ArmPose { wrist: mirror_x(src.wrist), ..src };
                let target = rest_idle.lerp(&mirrored, k);
                s1 = s1.lerp(&target, alpha);
                s2 = s2.lerp(&s1, alpha);
                tl.track(i).push(s2);
            }
        }
        let (cut_in, cut_out) = plan.segmented_ends();
        strokes.push(((s0 + cut_in) as f64 / FPS, (s0 + n + 1 - cut_out) as f64 / FPS));
        efforts.push(crate::body::Effort {
            start: s0,
            frames: n,
            effort: plan.effort(),
            active: [active(Side::Left).is_some(), active(Side::Right).is_some()],
        });
        debug_assert_eq!(tl.left.len(), tl.right.len());
    }
    tl.hold(Side::Left, 9);
    tl.hold(Side::Right, 9);
    debug_assert_eq!(tl.left.len(), tl.right.len());

    let body = crate::body::animate(&tl.left, &tl.right, &efforts, &idle);
    let nc = rig.num_channels;
    let mut motion = vec![0.0; tl.left.len() * nc];
    for (fr, ((l, r), b)) in tl.left.iter().zip(&tl.right).zip(&body).enumerate() {
        write_frame(rig, &mut motion[fr * nc..(fr + 1) * nc], b, l, r);
    }
    unwrap_channels(rig, &mut motion);
    let hands = efforts.iter().map(|e| e.active).collect();
    Take { motion, strokes, hands }
}

/// Make every rotation channel continuous over the take (no ±360° jumps between frames).
fn unwrap_channels(rig: &ChannelLayout, motion: &mut [f64]) {
    let nc = rig.num_channels;
    if nc == 0 {
        return;
    }
    let frames = motion.len() / nc;
    for f in 1..frames {
        let (prev, cur) = motion.split_at_mut(f * nc);
        let prev = &prev[(f - 1) * nc..];
        // Channels 0..3 are the hips translation.
        for c in 3..nc {
            cur[c] = unwrap_deg(cur[c], prev[c]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Speeds (path units per frame step) of a law.
    fn steps(law: &[f64]) -> Vec<f64> {
        law.windows(2).map(|w| w[1] - w[0]).collect()
    }

    #[test]
    fn a_short_stroke_is_one_minimum_jerk_pass() {
        let n = TWO_PHASE_MIN_FRAMES - 1;
        let law = Phases::draw(&mut Rng::new(1), n).law(n);
        for (k, u) in law.iter().enumerate() {
            assert!((u - min_jerk(k as f64 / n as f64)).abs() < 1e-12);
        }
    }

    #[test]
    fn a_long_stroke_slows_without_stopping_before_its_middle_and_speeds_up_again_after_it() {
        let mut rng = Rng::new(7);
        for n in [TWO_PHASE_MIN_FRAMES, 30, 48] {
            for _ in 0..50 {
                let law = Phases::draw(&mut rng, n).law(n);
                assert_eq!(law[0], 0.0);
                assert!((law[n] - 1.0).abs() < 1e-12, "ends at {}", law[n]);
                let v = steps(&law);
                assert!(v.iter().all(|&d| d >= 0.0), "the hand never turns back along the path");
                let top = v.iter().copied().fold(0.0, f64::max);
                // The slowest step of the first half after the first speed peak, and the fastest
                // of the second half.
                let half = n / 2;
                let first_peak = (1..half).find(|&k| v[k] >= v[k - 1] && v[k] >= v[k + 1]).expect("a first peak");
                let dip = (first_peak..half).min_by(|&a, &b| v[a].total_cmp(&v[b])).expect("a dip");
                let second = v[half..].iter().copied().fold(0.0, f64::max);
                assert!(v[dip] > 0.04 * top, "n {n}: the hand stops ({} of {top})", v[dip]);
                assert!(v[dip] < 0.5 * v[first_peak] && v[dip] < 0.5 * second, "n {n}: no dip in {v:?}");
            }
        }
    }

    #[test]
    fn a_stroke_is_labelled_where_the_hand_moves_at_the_segmenters_boundary_speed() {
        let boundary = SegmenterParams::default().boundary_fraction;
        let mut rng = Rng::new(3);
        for n in [6, 12, TWO_PHASE_MIN_FRAMES, 30, 48] {
            for _ in 0..20 {
                let law = Phases::draw(&mut rng, n).law(n);
                let plan = StrokePlan { hands: Vec::new(), frames: n, curl_drift: 0.0, speed: 1.0, length: 1.0, law };
                let (cut_in, cut_out) = plan.segmented_ends();
                let v = steps(&plan.law);
                let top = v.iter().copied().fold(0.0, f64::max);
                let (first, last) = (cut_in, n - 1 - cut_out);
                assert!(cut_in > 0 && cut_out > 0 && first < last, "n {n}: {cut_in} + {cut_out} frames left out");
                // The first and the last labelled step move at the boundary speed at least; the
                // steps outside are slower: the label begins and ends moving, not standing.
                assert!(v[first] >= boundary * top && v[last] >= boundary * top, "n {n}: {v:?}");
                assert!(v[..first].iter().chain(&v[last + 1..]).all(|&d| d < boundary * top), "n {n}: {v:?}");
            }
        }
    }
}
