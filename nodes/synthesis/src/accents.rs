//! Secondary beats: small accents of the arms on the weaker pitch accents, the syllable-level
//! beats real speakers make between and around their main gestures (thesis §2.4: beat gestures
//! go with stressed words or syllables, range from small flicks of the hands to large arm
//! motions, and make up most gestures in conversation). The thesis system gestures only on the
//! peaks its rate calibration selects and holds still in between.
//!
//! An accent is a short movement of the elbow, shoulder and clavicle, `2 · HALF_WIDTH_S` long,
//! centred on a pitch maximum that `pitch_peaks` did not select: the forearm dips to its extreme at the accent
//! while drifting sideways, so the hand's speed rises, dips at the accent and rises again — a
//! kinematic beat (a local minimum of speed, as the field's Beat Consistency counts them) on the
//! syllable. The dip is about the way the source strokes turn each joint most: its axes are the
//! two along which the database's strokes turn it furthest from the rest pose.
//!
//! Accents play on holds, rest and blends, never on a stroke: over a blend only as much of an
//! accent as the blend's own speed leaves below each joint's source limit (less than `MIN_ROOM`
//! of it: none), and each joint's accent stays within `HEADROOM` of the fastest the source
//! strokes turn it: with the idle layer's tenth on top, no seam turns a joint faster than the
//! source motion. Accents begin at least `MIN_SPACING_S` apart, and the hand that gestured last
//! (the one further from its rest place) beats more.
//!
//! The decision for an accent is made when the motion reaches its beginning, from the plan of
//! that moment, so the offline render and the live synthesis decide alike; live, a pitch accent
//! has arrived by then when the synthesis' share of the lookahead exceeds `HALF_WIDTH_S`.

use std::collections::VecDeque;

use ggflow_motion::db::Database;
use ggflow_motion::math::{add, dist, norm, normalize, Quat};

use crate::plan::mean_wrist_speed;
use crate::rig::{Pose, Rig};

/// Half the span of one accent (s). The speed dip at the accent must be the lowest speed within
/// ±7 frames at 30 fps (±0.23 s) for a beat to count, so the movement around it lasts longer.
pub const HALF_WIDTH_S: f64 = 0.33;
/// The least time between two accents (s): the next may begin in the last one's tail.
pub const MIN_SPACING_S: f64 = 1.5 * HALF_WIDTH_S;
/// The share of a joint's source speed limit an accent may use.
const HEADROOM: f64 = 0.4;
/// How fast the hand moves in an accent: its peak speed from the elbow's dip is this share of
/// the database's typical stroke (the median of the strokes' mean wrist speeds), so a database of
/// large, fast gestures beats as large as its speaker does.
const WRIST_SHARE: f64 = 0.3;
/// The shoulder's and the clavicle's dips, relative to the elbow's.
const SHOULDER_SHARE: f64 = 0.375;
const CLAVICLE_SHARE: f64 = 0.19;
/// The elbow's dip at most (degrees).
const MAX_DIP_DEG: f64 = 15.0;
/// The sideways drift through the accent, relative to the dip: at the accent the hand keeps
/// about 40 % of its peak speed, so the minimum is a beat, not a stop.
const LATERAL: f64 = 0.69;
/// Bounds of the dip's and the drift's angular speed, in units of amplitude / `HALF_WIDTH_S`:
/// max |d/du (1 − u²)³| = 1.717 (at u = 1/√5) and max |d/du u(1 − u²)³| = 1 (at u = 0).
const DIP_RATE: f64 = 1.717;
const DRIFT_RATE: f64 = 1.0;
/// A wrist this far (m) from its rest place beats at full weight; a resting hand at 35 %.
const RAISED_M: f64 = 0.15;
const RESTING_WEIGHT: f64 = 0.35;
/// An accent plays only where at least this share of it fits on the plan's own motion.
const MIN_ROOM: f64 = 0.3;

#[derive(Debug, Clone, Copy, PartialEq)]
struct AccentJoint {
    joint: usize,
    side: usize,
    dip_axis: usize,
    dip_deg: f64,
    drift_axis: usize,
    drift_deg: f64,
}

/// How a rig beats: the joints that move and how far.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct AccentLayer {
    joints: Vec<AccentJoint>,
    /// Per joint of the rig: the fastest an accent turns it (degrees per second).
    pub peak: Vec<f64>,
}

impl AccentLayer {
    /// The accents of `rig` at `scale` times the amplitudes above (0 = none), with the axes read
    /// off the strokes of `db` on the rig's skeleton.
    pub fn new(rig: &Rig, db: &Database, scale: f64) -> AccentLayer {
        let n = rig.skeleton.joints.len();
        let mut layer = AccentLayer { joints: Vec::new(), peak: vec![0.0; n] };
        let Some(map) = rig.skeleton_map().filter(|_| scale > 0.0) else { return layer };
        let Some(typical) = typical_stroke_speed(rig, db) else { return layer };
        let r = map.resolve(&rig.skeleton);
        let trunk = [r.spine, r.neck, r.head, r.hips];
        for (side, s) in [&r.left, &r.right].into_iter().enumerate() {
            let (Some(elbow), Some(wrist)) = (s.elbow, s.wrist) else { continue };
            let Some((forearm, _)) = chain_to(rig, elbow, wrist) else { continue };
            // The elbow's dip that moves the hand at WRIST_SHARE of the typical stroke speed.
            let elbow_dip = (WRIST_SHARE * typical * HALF_WIDTH_S / (DIP_RATE * forearm)).to_degrees().min(MAX_DIP_DEG);
            // The clavicle: the shoulder's parent, unless that is the trunk itself.
            let clavicle =
                s.shoulder.and_then(|j| rig.skeleton.joints[j].parent).filter(|p| !trunk.contains(&Some(*p)));
            for (joint, share) in [(Some(elbow), 1.0), (s.shoulder, SHOULDER_SHARE), (clavicle, CLAVICLE_SHARE)] {
                let Some(j) = joint.filter(|&j| j > 0 && j < n && rig.turns(j)) else { continue };
                let Some((_, bone)) = chain_to(rig, j, wrist) else { continue };
                // A turn about the bone itself does not move the hand: weigh each axis by how far
                // it moves the bone's far end.
                let spread = rotation_spread(rig, db, j);
                let effect: [f64; 3] = std::array::from_fn(|a| spread[a] * (1.0 - bone[a] * bone[a]));
                let mut axes = [0usize, 1, 2];
                axes.sort_by(|&a, &b| effect[b].total_cmp(&effect[a]));
                if effect[axes[0]] <= 0.0 {
                    continue;
                }
                let bound = |dip: f64| (DIP_RATE + DRIFT_RATE * LATERAL) * dip / HALF_WIDTH_S;
                let allowed = HEADROOM * rig.limits[j];
                let wanted = scale * share * elbow_dip;
                let dip = if bound(wanted) > allowed { allowed / bound(1.0) } else { wanted };
                if !(dip > 0.0) {
                    continue;
                }
                layer.joints.push(AccentJoint {
                    joint: j,
                    side,
                    dip_axis: axes[0],
                    dip_deg: dip,
                    drift_axis: axes[1],
                    drift_deg: LATERAL * dip,
                });
                layer.peak[j] = bound(dip);
            }
        }
        layer
    }

    pub fn is_none(&self) -> bool {
        self.joints.is_empty()
    }
}

/// The median over the rig's strokes of their mean wrist speed (m/s).
fn typical_stroke_speed(rig: &Rig, db: &Database) -> Option<f64> {
    let mut speeds: Vec<f64> = db
        .strokes()
        .iter()
        .filter(|s| db.takes()[s.take].hierarchy == rig.hierarchy)
        .map(|s| mean_wrist_speed(&s.wrists, db.takes()[s.take].fps))
        .filter(|v| v.is_finite() && *v > 0.0)
        .collect();
    speeds.sort_by(f64::total_cmp);
    speeds.get(speeds.len() / 2).copied()
}

/// From joint `from` down to its descendant `to`: the length of the chain (m, summed offsets)
/// and the unit direction from `from` to `to` in the rest skeleton's offsets (twist joints of
/// zero length on the way count for nothing).
fn chain_to(rig: &Rig, from: usize, to: usize) -> Option<(f64, [f64; 3])> {
    let joints = &rig.skeleton.joints;
    let (mut length, mut sum) = (0.0, [0.0; 3]);
    let mut at = to;
    while at != from {
        let j = joints.get(at)?;
        length += norm(j.offset);
        sum = add(sum, j.offset);
        at = j.parent?;
    }
    let metres = length * rig.metres_per_unit();
    Some((metres, normalize(sum)?)).filter(|_| metres > 0.0)
}

/// Of the stroke frames, every this many is read for [`rotation_spread`]: the axes need a
/// statistic, not every frame, and every run that builds a rig pays for it.
const SPREAD_STRIDE: usize = 4;

/// Per local axis, the mean square of joint `j`'s rotation away from the rest pose over the
/// strokes (the rotation vector of rest⁻¹ · pose, radians²).
fn rotation_spread(rig: &Rig, db: &Database, j: usize) -> [f64; 3] {
    let mut sum = [0.0f64; 3];
    let mut count = 0usize;
    let Some(rest) = rig.rest.rotations.get(j).copied() else { return sum };
    let nc = rig.num_channels().max(1);
    for (t, take) in db.takes().iter().enumerate() {
        if take.hierarchy != rig.hierarchy {
            continue;
        }
        for id in db.take_strokes(t) {
            for frame in db.strokes()[id].channels.chunks_exact(nc).step_by(SPREAD_STRIDE) {
                let Some(q) = rig.joint_rotation(frame, j) else { continue };
                let d = rest.conj() * q;
                let sign = if d.w < 0.0 { -2.0 } else { 2.0 };
                for (a, v) in [d.x, d.y, d.z].into_iter().enumerate() {
                    sum[a] += (sign * v).powi(2);
                }
                count += 1;
            }
        }
    }
    let count = count.max(1) as f64;
    sum.map(|v| v / count)
}

/// One accent the synthesis plays: its time, which way the drift goes, and how much each side beats.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Accent {
    t: f64,
    drift_sign: f64,
    weight: [f64; 2],
}

/// The accents of one run: candidates in time order, decided when the motion reaches them.
#[derive(Debug, Clone, Default)]
pub struct Accents {
    /// Pitch accents not decided yet (s), in time order.
    candidates: VecDeque<f64>,
    /// Accents playing or about to.
    playing: VecDeque<Accent>,
    last: Option<f64>,
    /// The last time [`Accents::decide`] saw: an accent that would begin before it is skipped.
    decided_until: Option<f64>,
    count: usize,
}

impl Accents {
    /// Queues a pitch accent at `t` (s); accents must come in time order.
    pub fn push(&mut self, t: f64) {
        if self.candidates.back().is_none_or(|&b| b <= t) {
            self.candidates.push_back(t);
        }
    }

    /// How many accents have played so far.
    pub fn count(&self) -> usize {
        self.count
    }

    /// Decides every candidate whose accent begins by `t`, where the motion (before accents) is
    /// `pose`; `room(from, to)` says how much of the layer fits on the plan over an accent's span
    /// (0–1, [`crate::plan::accent_room`]). An accent with less than `MIN_ROOM` is left out.
    pub fn decide(&mut self, rig: &Rig, t: f64, pose: &Pose, mut room: impl FnMut(f64, f64) -> f64) {
        while let Some(&c) = self.candidates.front() {
            if c - HALF_WIDTH_S > t {
                break;
            }
            self.candidates.pop_front();
            let spaced = self.last.is_none_or(|last| c - last >= MIN_SPACING_S);
            let begins_now = self.decided_until.is_none_or(|until| c - HALF_WIDTH_S > until);
            if !(spaced && begins_now) {
                continue;
            }
            let fit = room(c - HALF_WIDTH_S, c + HALF_WIDTH_S);
            if fit < MIN_ROOM {
                continue;
            }
            let wrists = rig.wrists_of(pose);
            let weight: [f64; 2] = std::array::from_fn(|side| {
                let at = std::array::from_fn::<f64, 3, _>(|a| wrists[3 * side + a]);
                let rest = std::array::from_fn::<f64, 3, _>(|a| rig.rest_wrists[3 * side + a]);
                let raised = (dist(at, rest) / RAISED_M).clamp(0.0, 1.0);
                fit * if raised.is_finite() { RESTING_WEIGHT + (1.0 - RESTING_WEIGHT) * raised } else { RESTING_WEIGHT }
            });
            let drift_sign = if self.count.is_multiple_of(2) { 1.0 } else { -1.0 };
            self.playing.push_back(Accent { t: c, drift_sign, weight });
            self.last = Some(c);
            self.count += 1;
        }
        self.decided_until = Some(t);
    }

    /// Adds the accents playing at `t` to `pose`; returns whether any did.
    pub fn apply(&mut self, layer: &AccentLayer, t: f64, pose: &mut Pose) -> bool {
        while self.playing.front().is_some_and(|a| a.t + HALF_WIDTH_S <= t) {
            self.playing.pop_front();
        }
        let mut any = false;
        for a in &self.playing {
            let u = (t - a.t) / HALF_WIDTH_S;
            if u <= -1.0 || u >= 1.0 {
                continue;
            }
            let bell = (1.0 - u * u).powi(3);
            for j in &layer.joints {
                let Some(q) = pose.rotations.get_mut(j.joint) else { continue };
                let w = a.weight[j.side];
                *q = *q
                    * Quat::about_axis(j.dip_axis, w * j.dip_deg * bell)
                    * Quat::about_axis(j.drift_axis, w * a.drift_sign * j.drift_deg * u * bell);
            }
            any = true;
        }
        any
    }

    /// The motion at `t` with its accents: decides those that begin by `t` on `pose` (the
    /// motion before accents; `room` as for [`Accents::decide`]) and returns `pose` itself, or
    /// `accented` holding it with the accents playing added.
    pub fn onto<'a>(
        &mut self,
        rig: &Rig,
        t: f64,
        pose: &'a Pose,
        room: impl FnMut(f64, f64) -> f64,
        accented: &'a mut Pose,
    ) -> &'a Pose {
        if rig.accents.is_none() {
            return pose;
        }
        self.decide(rig, t, pose, room);
        if self.playing.is_empty() {
            return pose;
        }
        accented.clone_from(pose);
        if self.apply(&rig.accents, t, accented) {
            accented
        } else {
            pose
        }
    }
}
