//! The idle layer: the small motion a standing speaker never stops making, under the rest pose and
//! the holds, so the body never freezes between gestures. It comes from one of two sources
//! ([`IdleSource`]):
//!
//! **The database's own idle spans** (`db build` stores every run of at least a second between
//! a take's strokes: the speaker preparing, holding, retracting, resting). The spans on the
//! rig's skeleton are joined into one loop, each crossfading into the next over up to 0.5 s
//! (the last into the first), and each joint the skeleton map names (the trunk from the hips to
//! the neck, neck, head, clavicles, shoulders, elbows, wrists) plays its turn away from its span's
//! mean pose. So breathing, sway, weight shifts and the idle hands' drift are the speaker's own,
//! with the speaker's rhythm. The spans also hold the gestures' own preparations and
//! retractions, so each joint's excursion is scaled to stay within a bound
//! ([`DATABASE_BOUNDS_DEG`]: 3° per trunk joint, 4° neck, 5° head, 4° clavicles, 6° shoulders, 8°
//! elbows, 10° wrists); the root sways as the spans do, its horizontal offset within
//! [`ROOT_SWAY_M`] (2 cm) and its turn within [`ROOT_TURN_DEG`] (1.5°) of the rest placement.
//! With [`IdleSource::Auto`] (the default) the database is the source where its spans on the
//! skeleton add up to [`DATABASE_IDLE_MIN_S`] (4 s); a shorter loop would repeat visibly.
//!
//! **Procedural** (the embedded default library, whose frames between strokes are designed
//! transitions, and databases with too few spans): each joint the skeleton map names turns by a
//! few slow sinusoids of incommensurate frequencies about its own axes:
//!
//! | joints | what | amplitudes | frequencies |
//! |---|---|---|---|
//! | spine | breathing (bend), sway (lean, twist) | 1.5–2° | 0.07–0.25 Hz (15 breaths a minute) |
//! | neck, head | small nods, turns and tilts | 0.7–1.8° | 0.13–0.37 Hz |
//! | clavicles | small shrugs | 2–2.5° | 0.17–0.23 Hz |
//! | shoulders, elbows | the resting hands' drift | 2.2–4.5° | 0.15–0.41 Hz |
//! | root | weight shift: sideways and forwards, a slight turn | ≤ 1.2 cm, ≤ 0.8° | 0.05–0.11 Hz |
//!
//! The right side runs at other frequencies and phases than the left, so the two never mirror.
//!
//! Either way strokes play as they were captured: the layer's weight is 0 during a stroke and rises to 1 over
//! `ramp_s` away from one (smoothstep), so preparations, retractions and holds carry it. Every
//! joint's idle motion, ramp included, stays below a share of the fastest the source strokes turn
//! it (a tenth for the arms, three tenths for the trunk, clavicles and head; amplitudes are cut to
//! fit), and the planner leaves that much headroom in its blends: no seam turns a joint faster
//! than the source motion.

use ggflow_core::NodeError;
use ggflow_motion::db::Database;
use ggflow_motion::math::Quat;
use ggflow_motion::skeleton::{Axis, ResolvedSkeleton, SkeletonMap};
use ggflow_motion::Bvh;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::rig::{Pose, Rig, EASE_PEAK};

/// Where the idle layer's motion comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum IdleSource {
    /// The database's idle spans where those on the skeleton add up to
    /// [`DATABASE_IDLE_MIN_S`], else procedural.
    #[default]
    Auto,
    /// The database's idle spans (an error where it has none on the skeleton).
    Database,
    /// Slow sinusoids.
    Procedural,
}

/// The least idle material (s) [`IdleSource::Auto`] takes from a database.
pub const DATABASE_IDLE_MIN_S: f64 = 4.0;
/// The longest crossfade between two spans of the loop (s).
const CROSSFADE_S: f64 = 0.5;
/// How far (degrees) each joint of the database loop turns from its span's mean pose at most:
/// per trunk joint (hips to neck), neck, head, clavicle, shoulder, elbow, wrist.
pub const DATABASE_BOUNDS_DEG: [f64; 7] = [3.0, 4.0, 5.0, 4.0, 6.0, 8.0, 10.0];
/// The root's sway from the rest placement at most, from the database loop: horizontally (m) and
/// about the up axis (degrees).
pub const ROOT_SWAY_M: f64 = 0.02;
pub const ROOT_TURN_DEG: f64 = 1.5;

/// One sinusoid: degrees about one of the joint's axes (0 = x, 1 = y, 2 = z).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Wave {
    axis: usize,
    amplitude: f64,
    hz: f64,
    phase: f64,
}

impl Wave {
    fn at(&self, t: f64) -> f64 {
        self.amplitude * (2.0 * std::f64::consts::PI * self.hz * t + self.phase).sin()
    }
}

/// A loop of a database's idle spans, sampled at the takes' frame rate.
#[derive(Debug, Clone, PartialEq)]
struct IdleLoop {
    fps: f64,
    frames: usize,
    /// The joints that move, and per frame their turns (frames × joints).
    joints: Vec<usize>,
    turns: Vec<Quat>,
    /// The root's horizontal position channels, and per frame their offsets (frames × channels,
    /// file units).
    root_channels: Vec<usize>,
    root_offsets: Vec<f64>,
    /// The root's turn about the up axis per frame (empty: the root has no rotation).
    root_turn: Vec<Quat>,
}

impl IdleLoop {
    /// The two frames around time `t` and the share of the second.
    fn at(&self, t: f64) -> (usize, usize, f64) {
        let x = (t * self.fps).rem_euclid(self.frames as f64);
        let i = (x.floor() as usize).min(self.frames - 1);
        (i, (i + 1) % self.frames, x - i as f64)
    }
}

/// The idle motion of a rig.
#[derive(Debug, Clone, PartialEq)]
pub struct IdleLayer {
    /// Per joint, its waves (empty: the joint is left alone).
    joints: Vec<Vec<Wave>>,
    /// Root translation: (position channel, waves in file units).
    root_position: Vec<(usize, Vec<Wave>)>,
    /// Root turn about the up axis (waves in degrees), when the root has a rotation.
    root_turn: Vec<Wave>,
    /// The database's loop, when that is the source (the waves are then empty).
    database: Option<IdleLoop>,
    up: usize,
    /// Per joint: the fastest the layer turns it (ramp included), degrees per second.
    pub peak: Vec<f64>,
    /// Seconds over which the layer fades in after a stroke and out before one.
    pub ramp_s: f64,
    /// Seconds for which a stroke's edge velocity carries on into the motion beside it
    /// ([`crate::plan::CARRY_S`]; 0: none, the thesis' seams).
    pub carry_s: f64,
}

/// Of a joint's source speed limit, the share the layer may use (ramp included): a tenth for the
/// arms, whose strokes set the pace of every blend, three tenths for the torso, clavicles, neck
/// and head, which the source strokes turn slowly and blends seldom wait for.
const ARM_HEADROOM: f64 = 0.1;
const BODY_HEADROOM: f64 = 0.3;

fn waves(list: &[(usize, f64, f64)], side: usize) -> Vec<Wave> {
    list.iter()
        .enumerate()
        .map(|(k, &(axis, amplitude, hz))| Wave {
            axis,
            amplitude,
            // The right side 13 % faster and shifted, so the arms never move as mirror images.
            hz: hz * if side == 1 { 1.13 } else { 1.0 },
            phase: 0.7 * k as f64 + 2.1 * side as f64,
        })
        .collect()
}

impl IdleLayer {
    /// No idle motion.
    pub fn none(joints: usize) -> IdleLayer {
        IdleLayer {
            joints: vec![Vec::new(); joints],
            root_position: Vec::new(),
            root_turn: Vec::new(),
            database: None,
            up: 1,
            peak: vec![0.0; joints],
            ramp_s: 0.4,
            carry_s: 0.0,
        }
    }

    /// The layer of `skeleton` (whose joints `map` names), `scale` times the amplitudes above
    /// (0 = none), within `limits` (degrees per second per joint); `metres_per_unit` converts the
    /// root sway to the file's units.
    pub fn new(
        skeleton: &Bvh,
        map: Option<&SkeletonMap>,
        limits: &[f64],
        metres_per_unit: f64,
        scale: f64,
    ) -> IdleLayer {
        let n = skeleton.joints.len();
        let mut layer = IdleLayer::none(n);
        let Some(map) = map.filter(|_| scale > 0.0) else { return layer };
        let r = map.resolve(skeleton);
        let spine = [(0, 1.5, 0.25), (2, 2.0, 0.11), (1, 2.0, 0.07)];
        let neck = [(0, 1.0, 0.17), (1, 1.5, 0.13), (2, 0.7, 0.23)];
        let head = [(0, 1.2, 0.29), (1, 1.8, 0.19), (2, 0.8, 0.37)];
        let clavicle = [(2, 2.5, 0.23), (1, 2.0, 0.17)];
        let shoulder = [(0, 3.0, 0.21), (1, 2.2, 0.33), (2, 3.0, 0.15)];
        let elbow = [(0, 4.5, 0.27), (1, 3.0, 0.41)];
        let mut headroom = vec![0.0; n];
        let mut set = |joint: Option<usize>, list: &[(usize, f64, f64)], side: usize, share: f64| {
            if let Some(j) = joint.filter(|&j| j > 0 && j < n) {
                layer.joints[j] = waves(list, side);
                headroom[j] = share;
            }
        };
        set(r.spine, &spine, 0, BODY_HEADROOM);
        set(r.neck, &neck, 0, BODY_HEADROOM);
        set(r.head, &head, 0, BODY_HEADROOM);
        let trunk = [r.spine, r.neck, r.head, r.hips];
        for (side, s) in [&r.left, &r.right].into_iter().enumerate() {
            // The clavicle: the shoulder's parent, unless that is the trunk itself.
            let parent = s.shoulder.and_then(|j| skeleton.joints[j].parent).filter(|p| !trunk.contains(&Some(*p)));
            set(parent, &clavicle, side, BODY_HEADROOM);
            set(s.shoulder, &shoulder, side, ARM_HEADROOM);
            set(s.elbow, &elbow, side, ARM_HEADROOM);
        }
        layer.up = match map.up {
            Axis::X => 0,
            Axis::Y => 1,
            Axis::Z => 2,
        };
        // Weight shift of the root, in the plane the floor spans.
        if let Some(root) = skeleton.joints.first() {
            let cm = 0.01 / metres_per_unit.max(1e-9);
            let horizontal: Vec<usize> = (0..3).filter(|&a| a != layer.up).collect();
            for (i, ch) in root.channels.iter().enumerate() {
                if ch.is_rotation() {
                    continue;
                }
                if let Some(k) = horizontal.iter().position(|&h| h == ch.axis()) {
                    let (amplitude, hz) = if k == 0 { (1.2 * cm, 0.09) } else { (0.6 * cm, 0.05) };
                    layer.root_position.push((root.first_channel + i, waves(&[(0, amplitude, hz)], k)));
                }
            }
            layer.root_turn = waves(&[(layer.up, 0.8, 0.11)], 0);
        }
        // Each joint within a tenth of its limit, ramp included.
        for (j, w) in layer.joints.iter_mut().enumerate() {
            if w.is_empty() {
                continue;
            }
            let bound = |w: &[Wave]| {
                let amplitude: f64 = w.iter().map(|v| v.amplitude).sum();
                w.iter().map(|v| v.amplitude * 2.0 * std::f64::consts::PI * v.hz).sum::<f64>()
                    + crate::rig::EASE_PEAK / layer.ramp_s * amplitude
            };
            let allowed = headroom[j] * limits.get(j).copied().unwrap_or(0.0);
            let wanted = scale * bound(w);
            let fit = if wanted > allowed { allowed / wanted.max(1e-12) } else { 1.0 };
            for v in w.iter_mut() {
                v.amplitude *= scale * fit;
            }
            layer.peak[j] = bound(w);
        }
        for (_, w) in &mut layer.root_position {
            w.iter_mut().for_each(|v| v.amplitude *= scale);
        }
        layer.root_turn.iter_mut().for_each(|v| v.amplitude *= scale);
        layer
    }

    pub fn is_none(&self) -> bool {
        self.joints.iter().all(Vec::is_empty)
            && self.root_position.is_empty()
            && self.root_turn.is_empty()
            && self.database.is_none()
    }

    /// Whether the motion comes from the database's idle spans.
    pub fn from_database(&self) -> bool {
        self.database.is_some()
    }

    /// The layer of `rig` from `source`: the database's idle spans on the rig's skeleton, or the
    /// procedural waves of [`IdleLayer::new`], at `scale` times their size (0 = none).
    pub fn for_rig(rig: &Rig, db: &Database, source: IdleSource, scale: f64) -> Result<IdleLayer, NodeError> {
        let mut layer = IdleLayer::from_source(rig, db, source, scale)?;
        if !layer.is_none() {
            layer.carry_s = crate::plan::CARRY_S;
        }
        Ok(layer)
    }

    fn from_source(rig: &Rig, db: &Database, source: IdleSource, scale: f64) -> Result<IdleLayer, NodeError> {
        let map = rig.skeleton_map();
        let procedural = || IdleLayer::new(&rig.skeleton, map.as_ref(), &rig.limits, rig.metres_per_unit(), scale);
        if source == IdleSource::Procedural || scale <= 0.0 {
            return Ok(procedural());
        }
        let spans = idle_spans(rig, db);
        let seconds: f64 =
            spans.iter().map(|s| s.rows.len() as f64 / rig.skeleton.num_channels.max(1) as f64 / s.fps).sum();
        match (source, map.as_ref()) {
            (IdleSource::Database, None) => Err(NodeError::input(
                "idle_source `database`: the database's skeleton has no built-in skeleton map naming its joints",
            )),
            (IdleSource::Database, Some(_)) if spans.is_empty() => Err(NodeError::input(
                "idle_source `database`: the gesture database holds no idle spans on this skeleton \
                 (`ggflow db build` stores each take's runs of a second or more between strokes, \
                 the embedded library none): use idle_source `auto` or `procedural`",
            )),
            (IdleSource::Auto, _) if seconds < DATABASE_IDLE_MIN_S || map.is_none() => Ok(procedural()),
            (_, Some(map)) => Ok(IdleLayer::looped(rig, map, &spans, scale)),
            (_, None) => Ok(procedural()),
        }
    }

    /// The loop of `spans` (all at one frame rate) on `rig`, whose joints `map` names.
    fn looped(rig: &Rig, map: &SkeletonMap, spans: &[Span], scale: f64) -> IdleLayer {
        let n = rig.skeleton.joints.len();
        let nc = rig.skeleton.num_channels;
        let fps = spans[0].fps;
        let r = map.resolve(&rig.skeleton);
        let moving: Vec<(usize, usize)> =
            moving_joints(&rig.skeleton, &r).into_iter().filter(|&(j, _)| rig.turns(j)).collect();
        let joints: Vec<usize> = moving.iter().map(|&(j, _)| j).collect();
        let up = match map.up {
            Axis::X => 0,
            Axis::Y => 1,
            Axis::Z => 2,
        };
        let root = rig.skeleton.joints.first();
        let root_channels: Vec<usize> = root
            .map(|j| {
                j.channels
                    .iter()
                    .enumerate()
                    .filter(|(_, c)| !c.is_rotation() && c.axis() != up)
                    .map(|(i, _)| j.first_channel + i)
                    .collect()
            })
            .unwrap_or_default();
        let root_turns = rig.turns(0);
        // Each span as offsets from its own mean: per frame the moving joints' turns, the root's
        // horizontal offsets and its turn about the up axis.
        struct Offsets {
            turns: Vec<Quat>,
            root: Vec<f64>,
            root_turn: Vec<Quat>,
            frames: usize,
        }
        let offsets: Vec<Offsets> = spans
            .iter()
            .map(|span| {
                let frames = span.rows.len() / nc;
                let row = |f: usize| &span.rows[f * nc..(f + 1) * nc];
                let rotation = |f: usize, j: usize| rig.joint_rotation(row(f), j).unwrap_or(Quat::IDENTITY);
                let mut turns = vec![Quat::IDENTITY; frames * joints.len()];
                for (k, &j) in joints.iter().enumerate() {
                    let mean = mean_rotation((0..frames).map(|f| rotation(f, j)));
                    for f in 0..frames {
                        turns[f * joints.len() + k] = (mean.conj() * rotation(f, j)).normalized();
                    }
                }
                let mut root = vec![0.0; frames * root_channels.len()];
                for (k, &c) in root_channels.iter().enumerate() {
                    let mean = (0..frames).map(|f| row(f)[c] as f64).sum::<f64>() / frames as f64;
                    for f in 0..frames {
                        root[f * root_channels.len() + k] = row(f)[c] as f64 - mean;
                    }
                }
                let root_turn = if root_turns {
                    let mean = mean_rotation((0..frames).map(|f| rotation(f, 0)));
                    (0..frames).map(|f| twist(mean.conj() * rotation(f, 0), up)).collect()
                } else {
                    Vec::new()
                };
                Offsets { turns, root, root_turn, frames }
            })
            .collect();
        // Spans end to end, each crossfading into the next (the last into the first).
        let fade = offsets.iter().map(|o| o.frames / 2).min().unwrap_or(0).min((CROSSFADE_S * fps).round() as usize);
        let starts: Vec<usize> = offsets
            .iter()
            .scan(0, |at, o| {
                let s = *at;
                *at += o.frames - fade;
                Some(s)
            })
            .collect();
        let frames: usize = offsets.iter().map(|o| o.frames - fade).sum();
        let (nj, nr) = (joints.len(), root_channels.len());
        let mut turns = vec![Quat::IDENTITY; frames * nj];
        let mut root_offsets = vec![0.0; frames * nr];
        let mut root_turn = if root_turns { vec![Quat::IDENTITY; frames] } else { Vec::new() };
        for (i, o) in offsets.iter().enumerate() {
            let prev = &offsets[(i + offsets.len() - 1) % offsets.len()];
            for tau in 0..o.frames - fade {
                let g = starts[i] + tau;
                // In the first `fade` frames the previous span's tail fades out.
                let w = if tau < fade { crate::rig::ease((tau as f64 + 0.5) / fade as f64) } else { 1.0 };
                let p = prev.frames - fade + tau;
                for k in 0..nj {
                    let q = o.turns[tau * nj + k];
                    turns[g * nj + k] = if w < 1.0 { prev.turns[p * nj + k].slerp(q, w) } else { q };
                }
                for k in 0..nr {
                    let v = o.root[tau * nr + k];
                    root_offsets[g * nr + k] =
                        if w < 1.0 { prev.root[p * nr + k] + w * (v - prev.root[p * nr + k]) } else { v };
                }
                if root_turns {
                    let q = o.root_turn[tau];
                    root_turn[g] = if w < 1.0 { prev.root_turn[p].slerp(q, w) } else { q };
                }
            }
        }
        let mut layer = IdleLayer::none(n);
        layer.up = up;
        // Each joint within its bound, then within its share of the source speed limit.
        let ramp = EASE_PEAK / layer.ramp_s;
        for (k, &(j, group)) in moving.iter().enumerate() {
            let track: Vec<Quat> = (0..frames).map(|f| turns[f * nj + k]).collect();
            let widest = track.iter().map(|q| Quat::IDENTITY.angle_to(*q)).fold(0.0, f64::max);
            // Shoulders, elbows and wrists set the pace of the blends (as in the procedural layer).
            let headroom = if group >= 4 { ARM_HEADROOM } else { BODY_HEADROOM };
            let bound = DATABASE_BOUNDS_DEG[group];
            let mut s = scale * if widest > bound { bound / widest } else { 1.0 };
            let allowed = headroom * rig.limits.get(j).copied().unwrap_or(0.0);
            // The fastest the joint turns at scale `s`, the weight's ramp included (the speed
            // scales nearly, not exactly, with `s`, so a few rounds close in on the limit).
            let peak_at = |s: f64| {
                let scaled: Vec<Quat> = track.iter().map(|q| Quat::IDENTITY.slerp(*q, s)).collect();
                (0..frames).map(|f| scaled[f].angle_to(scaled[(f + 1) % frames]) * fps).fold(0.0, f64::max)
                    + ramp * scaled.iter().map(|q| Quat::IDENTITY.angle_to(*q)).fold(0.0, f64::max)
            };
            let mut peak = peak_at(s);
            for _ in 0..6 {
                if peak <= allowed {
                    break;
                }
                s *= 0.98 * allowed / peak.max(1e-12);
                peak = peak_at(s);
            }
            if peak > allowed {
                (s, peak) = (0.0, 0.0);
            }
            for f in 0..frames {
                turns[f * nj + k] = Quat::IDENTITY.slerp(turns[f * nj + k], s);
            }
            layer.peak[j] = peak;
        }
        let metres = rig.metres_per_unit().max(1e-12);
        let widest = root_offsets.iter().fold(0.0f64, |m, v| m.max(v.abs())) * metres;
        let s = scale * if widest > ROOT_SWAY_M { ROOT_SWAY_M / widest } else { 1.0 };
        root_offsets.iter_mut().for_each(|v| *v *= s);
        let widest = root_turn.iter().map(|q| Quat::IDENTITY.angle_to(*q)).fold(0.0, f64::max);
        let s = scale * if widest > ROOT_TURN_DEG { ROOT_TURN_DEG / widest } else { 1.0 };
        root_turn.iter_mut().for_each(|q| *q = Quat::IDENTITY.slerp(*q, s));
        layer.database = Some(IdleLoop { fps, frames, joints, turns, root_channels, root_offsets, root_turn });
        layer
    }

    /// Adds the layer at time `t` (s) to `pose`: the joints with `weight` (0–1), the root sway
    /// always (it is not part of any stroke: strokes keep the rest placement).
    pub fn apply(&self, t: f64, weight: f64, pose: &mut Pose) {
        if let Some(l) = &self.database {
            let (i, k, a) = l.at(t);
            if weight > 0.0 {
                let nj = l.joints.len();
                for (n, &j) in l.joints.iter().enumerate() {
                    let Some(q) = pose.rotations.get_mut(j) else { continue };
                    let turn = l.turns[i * nj + n].slerp(l.turns[k * nj + n], a);
                    *q = *q * if weight < 1.0 { Quat::IDENTITY.slerp(turn, weight) } else { turn };
                }
            }
            let nr = l.root_channels.len();
            for (n, &c) in l.root_channels.iter().enumerate() {
                if let Some(value) = pose.values.get_mut(c) {
                    let (p, q) = (l.root_offsets[i * nr + n], l.root_offsets[k * nr + n]);
                    *value += p + a * (q - p);
                }
            }
            if let (Some(root), false) = (pose.rotations.first_mut(), l.root_turn.is_empty()) {
                *root = l.root_turn[i].slerp(l.root_turn[k], a) * *root;
            }
            return;
        }
        if weight > 0.0 {
            for (j, w) in self.joints.iter().enumerate() {
                if w.is_empty() {
                    continue;
                }
                let Some(q) = pose.rotations.get_mut(j) else { continue };
                for v in w {
                    *q = *q * Quat::about_axis(v.axis, weight * v.at(t));
                }
            }
        }
        for (channel, w) in &self.root_position {
            if let Some(value) = pose.values.get_mut(*channel) {
                *value += w.iter().map(|v| v.at(t)).sum::<f64>();
            }
        }
        if let Some(root) = pose.rotations.first_mut() {
            for v in &self.root_turn {
                *root = Quat::about_axis(v.axis, v.at(t)) * *root;
            }
        }
    }
}

/// One idle span of the database: its frames' channel values (frames × the rig's channel count).
struct Span<'a> {
    fps: f64,
    rows: &'a [f32],
}

/// The idle spans of the takes on `rig`'s skeleton, at the first such take's frame rate (spans of
/// takes at other rates are left out).
fn idle_spans<'a>(rig: &Rig, db: &'a Database) -> Vec<Span<'a>> {
    let nc = rig.skeleton.num_channels;
    let takes: Vec<_> = db.takes().iter().filter(|t| t.hierarchy == rig.hierarchy && t.num_channels == nc).collect();
    let Some(fps) = takes.iter().find(|t| !t.idle_spans.is_empty()).map(|t| t.fps) else { return Vec::new() };
    let mut spans = Vec::new();
    for t in takes.iter().filter(|t| (t.fps - fps).abs() < 1e-6) {
        let mut at = 0;
        for &(a, b) in &t.idle_spans {
            let len = (b - a) * nc;
            if let Some(rows) = t.idle.get(at..at + len).filter(|_| b - a >= 2) {
                spans.push(Span { fps, rows });
            }
            at += len;
        }
    }
    spans
}

/// The joints the database loop moves, each with its group in [`DATABASE_BOUNDS_DEG`]: the trunk
/// from the hips up to the neck (0), neck (1), head (2), clavicles (3), shoulders (4), elbows
/// (5), wrists (6).
fn moving_joints(skeleton: &Bvh, r: &ResolvedSkeleton) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let top = r.neck.or(r.head);
    // The trunk chain: from the neck's parent down to the hips, the hips themselves excluded.
    let mut trunk = Vec::new();
    let mut at = top.and_then(|j| skeleton.joints[j].parent);
    while let Some(j) = at.filter(|&j| j > 0 && Some(j) != r.hips) {
        trunk.push(j);
        at = skeleton.joints[j].parent;
    }
    if top.is_none() {
        trunk.extend(r.spine);
    }
    out.extend(trunk.iter().rev().map(|&j| (j, 0)));
    out.extend(r.neck.map(|j| (j, 1)));
    out.extend(r.head.filter(|&h| Some(h) != r.neck).map(|j| (j, 2)));
    for s in [&r.left, &r.right] {
        let clavicle = s
            .shoulder
            .and_then(|j| skeleton.joints[j].parent)
            .filter(|p| *p > 0 && !trunk.contains(p) && Some(*p) != r.neck);
        out.extend(clavicle.map(|j| (j, 3)));
        out.extend(s.shoulder.map(|j| (j, 4)));
        out.extend(s.elbow.map(|j| (j, 5)));
        out.extend(s.wrist.map(|j| (j, 6)));
    }
    let mut seen = std::collections::BTreeSet::new();
    out.retain(|(j, _)| *j > 0 && *j < skeleton.joints.len() && seen.insert(*j));
    out
}

/// The mean of rotations (their normalised sum, each on the first one's hemisphere): close to the
/// true mean for the small spread of one span.
fn mean_rotation(rotations: impl Iterator<Item = Quat>) -> Quat {
    let mut first: Option<Quat> = None;
    let mut sum = Quat { w: 0.0, x: 0.0, y: 0.0, z: 0.0 };
    for q in rotations {
        let f = *first.get_or_insert(q);
        let q = if f.dot(q) < 0.0 { Quat { w: -q.w, x: -q.x, y: -q.y, z: -q.z } } else { q };
        sum = Quat { w: sum.w + q.w, x: sum.x + q.x, y: sum.y + q.y, z: sum.z + q.z };
    }
    if first.is_none() {
        return Quat::IDENTITY;
    }
    sum.normalized()
}

/// The part of `q` that turns about coordinate axis `up` (its twist).
fn twist(q: Quat, up: usize) -> Quat {
    let c = [q.x, q.y, q.z][up];
    let mut t = Quat { w: q.w, x: 0.0, y: 0.0, z: 0.0 };
    match up {
        0 => t.x = c,
        1 => t.y = c,
        _ => t.z = c,
    }
    t.normalized()
}
