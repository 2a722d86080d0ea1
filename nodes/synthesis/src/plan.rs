//! The timeline of a synthesised motion (thesis §7.3.1, beyond it where §7.5.3/§8.3 name limits).
//!
//! Strokes play at their placements. Between two strokes there is either
//! * time to go back to rest: **retraction** to the rest pose, rest, **preparation** of the next
//!   stroke; or
//! * time for part of the way: a **partial retraction** (a phase of thesis §5.2.1), as far
//!   towards rest as the gap allows at the paced speed, and the preparation from there,
//!   stretched over the whole gap — the hands keep moving between strokes, as speakers' do; or
//! * not even that: a **post-stroke hold** of the last pose, a **direct transition** to the next
//!   stroke's first pose, and a **pre-stroke hold** there (holds at most `max_hold_s` each; the
//!   thesis names their absence as its main synthesis limitation).
//!
//! Synthetic segments are smoothstep blends. Their duration is the larger of
//! * the **speed-proportional** time: wrist distance / (`speed_ratio` × the stroke's mean wrist
//!   speed) — preparation and retraction are paced by the stroke's speed, as in the thesis
//!   (§7.3.1), at the pace captured speakers keep (`speed_ratio` 0.2, measured below); and
//! * the **speed limit**: no joint may turn faster than it ever does in the source mocap
//!   ([`Rig::required_time`]).
//!
//! When two strokes crowd each other so that not even the speed limit fits between them, the
//! end of the first and the start of the second are trimmed (each keeps at least `min_keep` of
//! its clip), then the second starts up to `max_delay_s` late; if that is not enough it is
//! dropped. So no seam moves faster than
//! the source ever does.
//!
//! **No dead stops at the seams** (with the idle layer; without it, the thesis' seams). A
//! stroke's clip begins and ends where the speaker's hand is still moving, but a blend to or from
//! a fixed pose starts and ends at rest, so every seam was a full stop, which speakers do not make
//! (and which the field's kinematic beats, speed minima of a moving hand, do not count). So a
//! stroke's first and last pose *carry* its velocity on for [`CARRY_S`] (0.1 s) before it begins
//! and after it ends, slowing linearly to a stop (each joint at most a quarter of its source speed
//! limit, which the blends leave as headroom): blends, holds and partial retractions start and end
//! moving with the stroke, and the velocity is continuous across the seam.

use ggflow_motion::math::{norm, Quat};

use crate::accents::Accents;
use crate::rig::{ease, Pose, Rig, EASE_PEAK};

/// Tunables of the plan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanOptions {
    /// Synthetic wrist speed as a fraction of the stroke's mean wrist speed. The default 0.2 is
    /// what captured speakers keep: over the preparations and retractions next to a stroke, the
    /// larger wrist's displacement per second over the stroke's mean wrist speed has median
    /// 0.185 in the GENEA 2023 sample (21 phases; mean 0.23, quartiles 0.09–0.30) and 0.200 with
    /// the ZeroEGGS take's 42 added (`cargo run --release -p ggflow-synthesis --example
    /// transition_pace -- TAKE.bvh...`). The thesis gives no figure (§7.3.1: speed proportional
    /// to the stroke's).
    pub speed_ratio: f64,
    /// Shortest rest worth retracting for (s).
    pub min_rest_s: f64,
    /// Longest post-stroke or pre-stroke hold (s).
    pub max_hold_s: f64,
    /// Fraction of a clip that trimming must leave.
    pub min_keep: f64,
    /// How late a crowded stroke may start when trimming is not enough (s); beyond, it is
    /// dropped.
    pub max_delay_s: f64,
}

impl Default for PlanOptions {
    fn default() -> Self {
        PlanOptions { speed_ratio: 0.2, min_rest_s: 1.5, max_hold_s: 0.2, min_keep: 0.6, max_delay_s: 0.25 }
    }
}

/// A stroke clip from the database.
#[derive(Debug, Clone)]
pub struct Clip<'a> {
    pub channels: &'a [f32],
    pub fps: f64,
    pub frames: usize,
    /// Mean wrist speed of its more active hand (m/s).
    pub mean_speed: f64,
    /// Body-frame wrists at its first and last frame (m).
    pub start_wrists: [f64; 6],
    pub end_wrists: [f64; 6],
}

impl Clip<'_> {
    pub fn duration(&self) -> f64 {
        self.frames as f64 / self.fps
    }
}

/// A stroke on the timeline: clip `clip` plays from clip time `clip_in` at `start` until `end`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placed {
    /// Index of the request it comes from.
    pub request: usize,
    pub clip: usize,
    pub start: f64,
    pub end: f64,
    pub clip_in: f64,
}

/// A pose the plan refers to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Key {
    Rest,
    /// Placed stroke `placed` at its output time `at`.
    Stroke {
        placed: usize,
        at: f64,
    },
    /// A partial retraction: `alpha` of the way from the end of stroke `placed` to rest.
    Partial {
        placed: usize,
        alpha: f64,
    },
}

/// What happens during one stretch of time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Segment {
    /// A held pose: rest, or a post-/pre-stroke hold.
    Still { t0: f64, t1: f64, key: Key },
    /// A smoothstep blend: preparation, retraction or a direct transition.
    Blend { t0: f64, t1: f64, from: Key, to: Key },
    /// A stroke playing.
    Play { t0: f64, t1: f64, placed: usize },
}

impl Segment {
    pub fn end(&self) -> f64 {
        match *self {
            Segment::Still { t1, .. } | Segment::Blend { t1, .. } | Segment::Play { t1, .. } => t1,
        }
    }
}

/// The timeline.
#[derive(Debug, Clone, Default)]
pub struct Plan {
    pub placed: Vec<Placed>,
    /// Requests left out: no room even after trimming.
    pub dropped: Vec<usize>,
    pub segments: Vec<Segment>,
}

/// The pose of `clip` at clip time `t` (s), root from the rest pose.
pub fn sample(rig: &Rig, clip: &Clip, t: f64) -> Pose {
    let mut out = rig.rest.clone();
    sample_into(rig, clip, t, &mut rig.rest.clone(), &mut out);
    out
}

/// [`sample`] into `out`; `scratch` holds the second frame of the interpolation.
pub fn sample_into(rig: &Rig, clip: &Clip, t: f64, scratch: &mut Pose, out: &mut Pose) {
    let nc = rig.num_channels();
    let last = clip.frames.saturating_sub(1);
    let x = (t * clip.fps).clamp(0.0, last as f64);
    let i = (x.floor() as usize).min(last);
    let frac = x - i as f64;
    let frame = |k: usize| &clip.channels[k * nc..(k + 1) * nc];
    if frac < 1e-9 || i == last {
        rig.pose_into(frame(i), Some(&rig.rest), out);
        return;
    }
    rig.pose_into(frame(i), Some(&rig.rest), scratch);
    let mut b = std::mem::replace(out, Pose { values: Vec::new(), rotations: Vec::new() });
    rig.pose_into(frame(i + 1), Some(&rig.rest), &mut b);
    rig.blend_into(scratch, &b, frac, out);
    // Keep `b`'s memory for the next call.
    *scratch = b;
}

fn wrist_distance(a: &[f64; 6], b: &[f64; 6]) -> f64 {
    ggflow_matching::catalog::wrist_distance(a, b)
}

struct Planner<'a> {
    rig: &'a Rig,
    clips: &'a [Clip<'a>],
    options: PlanOptions,
}

impl Planner<'_> {
    fn start_pose(&self, p: &Placed) -> Pose {
        sample(self.rig, &self.clips[p.clip], p.clip_in)
    }

    fn end_pose(&self, p: &Placed) -> Pose {
        sample(self.rig, &self.clips[p.clip], p.clip_in + (p.end - p.start))
    }

    /// Duration of a blend between two poses whose wrists are `distance` apart, paced by a
    /// stroke of mean speed `speed`.
    fn blend_time(&self, a: &Pose, b: &Pose, distance: f64, speed: f64) -> f64 {
        let paced = if speed > 1e-6 { distance / (self.options.speed_ratio * speed) } else { 0.0 };
        self.rig.required_time(a, b).max(paced)
    }
}

/// Plans strokes `requests` = (clip index, wanted start time s), sorted by start, on a
/// timeline of `duration` seconds.
pub fn plan(rig: &Rig, clips: &[Clip], requests: &[(usize, f64)], duration: f64, options: PlanOptions) -> Plan {
    let planner = Planner { rig, clips, options };
    let mut out = Plan::default();
    for (request, &(clip, start)) in requests.iter().enumerate() {
        let Some(c) = clips.get(clip) else { continue };
        let length = c.duration();
        let mut next = Placed { request, clip, start: start.max(0.0), end: start.max(0.0) + length, clip_in: 0.0 };
        if start < 0.0 {
            next.clip_in = -start;
            next.end = start + length;
        }
        next.end = next.end.min(duration);
        if next.end - next.start < options.min_keep * length * 0.5 || next.end <= next.start {
            out.dropped.push(request);
            continue;
        }
        if let Some(prev) = out.placed.last_mut() {
            let prev_length = clips[prev.clip].duration();
            let prev_end = prev.end;
            let mut fits = false;
            let mut shifted = 0.0f64;
            for _ in 0..16 {
                let (a, b) = (planner.end_pose(prev), planner.start_pose(&next));
                let need = rig.required_time(&a, &b);
                let gap = next.start - prev.end;
                if gap >= need {
                    fits = true;
                    break;
                }
                let prev_room = (prev.end - prev.start) - options.min_keep * prev_length;
                if !separate(prev, &mut next, need - gap, prev_room, length, &mut shifted, options, duration) {
                    break;
                }
            }
            if !fits {
                // The previous stroke keeps what it was trimmed for a stroke that is not played.
                prev.end = prev_end;
                out.dropped.push(request);
                continue;
            }
        }
        out.placed.push(next);
    }
    out.segments = segments(&planner, &out.placed, duration);
    out
}

/// The deepest partial retraction (fraction of the way to rest, at least 10 %) whose two
/// blends fit in `gap` at the paced speed: `(alpha, back time, forth time)`.
fn partial_retraction(
    planner: &Planner,
    end_pose: &Pose,
    end_clip: &Clip,
    start_pose: &Pose,
    start_clip: &Clip,
    gap: f64,
) -> Option<(f64, f64, f64)> {
    let rig = planner.rig;
    let mut between = rig.rest.clone();
    let mut times = |alpha: f64| {
        rig.blend_into(end_pose, &rig.rest, alpha, &mut between);
        let wrists: [f64; 6] =
            std::array::from_fn(|k| end_clip.end_wrists[k] + alpha * (rig.rest_wrists[k] - end_clip.end_wrists[k]));
        let back =
            planner.blend_time(end_pose, &between, wrist_distance(&end_clip.end_wrists, &wrists), end_clip.mean_speed);
        let forth = planner.blend_time(
            &between,
            start_pose,
            wrist_distance(&wrists, &start_clip.start_wrists),
            start_clip.mean_speed,
        );
        (back, forth)
    };
    let fits = |(b, f): (f64, f64)| b + f <= gap && b > 0.0 && f > 0.0;
    let (mut lo, mut hi) = (0.1f64, 1.0f64);
    if !fits(times(lo)) {
        return None;
    }
    if fits(times(hi)) {
        lo = hi;
    } else {
        for _ in 0..12 {
            let mid = 0.5 * (lo + hi);
            if fits(times(mid)) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
    }
    let (back, forth) = times(lo);
    Some((lo, back, forth))
}

fn segments(planner: &Planner, placed: &[Placed], duration: f64) -> Vec<Segment> {
    let rig = planner.rig;
    let options = planner.options;
    let mut segments = Vec::new();
    let mut cursor = 0.0f64;
    for (i, p) in placed.iter().enumerate() {
        let clip = &planner.clips[p.clip];
        let start_pose = planner.start_pose(p);
        let gap = p.start - cursor;
        if i == 0 {
            let prep = planner.blend_time(
                &rig.rest,
                &start_pose,
                wrist_distance(&rig.rest_wrists, &clip.start_wrists),
                clip.mean_speed,
            );
            if gap >= prep {
                if gap > prep {
                    segments.push(Segment::Still { t0: 0.0, t1: p.start - prep, key: Key::Rest });
                }
                segments.push(Segment::Blend {
                    t0: p.start - prep,
                    t1: p.start,
                    from: Key::Rest,
                    to: Key::Stroke { placed: i, at: p.start },
                });
            } else if gap > 0.0 {
                // Speech starts with a gesture: begin in its first pose.
                segments.push(Segment::Still { t0: 0.0, t1: p.start, key: Key::Stroke { placed: i, at: p.start } });
            }
        } else {
            let q = &placed[i - 1];
            let qclip = &planner.clips[q.clip];
            let end_pose = planner.end_pose(q);
            let from = Key::Stroke { placed: i - 1, at: q.end };
            let to = Key::Stroke { placed: i, at: p.start };
            let retract = planner.blend_time(
                &end_pose,
                &rig.rest,
                wrist_distance(&qclip.end_wrists, &rig.rest_wrists),
                qclip.mean_speed,
            );
            let prepare = planner.blend_time(
                &rig.rest,
                &start_pose,
                wrist_distance(&rig.rest_wrists, &clip.start_wrists),
                clip.mean_speed,
            );
            if gap >= retract + prepare + options.min_rest_s {
                segments.push(Segment::Blend { t0: q.end, t1: q.end + retract, from, to: Key::Rest });
                segments.push(Segment::Still { t0: q.end + retract, t1: p.start - prepare, key: Key::Rest });
                segments.push(Segment::Blend { t0: p.start - prepare, t1: p.start, from: Key::Rest, to });
            } else if let Some((alpha, back, forth)) =
                partial_retraction(planner, &end_pose, qclip, &start_pose, clip, gap)
            {
                // Stretched to the whole gap: the hands keep moving, as speakers' do.
                let mid = q.end + gap * back / (back + forth);
                let partial = Key::Partial { placed: i - 1, alpha };
                segments.push(Segment::Blend { t0: q.end, t1: mid, from, to: partial });
                segments.push(Segment::Blend { t0: mid, t1: p.start, from: partial, to });
            } else {
                let distance = wrist_distance(&qclip.end_wrists, &clip.start_wrists);
                let direct = planner
                    .blend_time(&end_pose, &start_pose, distance, qclip.mean_speed.max(clip.mean_speed))
                    .min(gap);
                let spare = (gap - direct).max(0.0);
                let post = (spare / 2.0).min(options.max_hold_s);
                let pre = (spare - post).min(options.max_hold_s);
                let (b0, b1) = (q.end + post, p.start - pre);
                if post > 0.0 {
                    segments.push(Segment::Still { t0: q.end, t1: b0, key: from });
                }
                if b1 > b0 {
                    segments.push(Segment::Blend { t0: b0, t1: b1, from, to });
                }
                if pre > 0.0 {
                    segments.push(Segment::Still { t0: b1, t1: p.start, key: to });
                }
            }
        }
        segments.push(Segment::Play { t0: p.start, t1: p.end, placed: i });
        cursor = p.end;
    }
    if let Some((i, q)) = placed.iter().enumerate().next_back() {
        let qclip = &planner.clips[q.clip];
        let end_pose = planner.end_pose(q);
        let from = Key::Stroke { placed: i, at: q.end };
        let retract = planner.blend_time(
            &end_pose,
            &rig.rest,
            wrist_distance(&qclip.end_wrists, &rig.rest_wrists),
            qclip.mean_speed,
        );
        let left = duration - q.end;
        if left >= retract {
            segments.push(Segment::Blend { t0: q.end, t1: q.end + retract, from, to: Key::Rest });
            cursor = q.end + retract;
        } else if left >= rig.required_time(&end_pose, &rig.rest) {
            segments.push(Segment::Blend { t0: q.end, t1: duration, from, to: Key::Rest });
            cursor = duration;
        } else {
            // The speech ends inside the retraction: hold the last pose.
            segments.push(Segment::Still { t0: q.end, t1: duration, key: from });
            cursor = duration;
        }
    }
    if cursor < duration {
        segments.push(Segment::Still { t0: cursor, t1: duration, key: Key::Rest });
    }
    segments
}

/// How long (s) the motion carries a stroke's velocity on past the ends of its clip, slowing
/// linearly to a stop: a hand does not stop dead where a clip ends, nor start from still where
/// one begins, so the seams are not the full stops no speaker makes.
pub const CARRY_S: f64 = 0.1;

/// The clip time of output time `at` of placed stroke `p` (at most the clip's last frame's), and
/// the clip's last frame's time.
fn edge_time(clip: &Clip, p: &Placed, at: f64) -> (f64, f64) {
    let last = clip.frames.saturating_sub(1) as f64 / clip.fps;
    ((p.clip_in + (at - p.start)).min(last), last)
}

/// Frames' worth (at `fps`) of an edge velocity carried `tau` seconds past the edge, for
/// `carry_s` seconds in all.
fn carried(tau: f64, fps: f64, carry_s: f64) -> f64 {
    if carry_s <= 0.0 {
        return 0.0;
    }
    let t = tau.clamp(0.0, carry_s);
    fps * (t - t * t / (2.0 * carry_s))
}

/// The fastest a carried velocity turns a joint, as a share of the joint's source limit (a clip
/// cut mid-motion is not carried on at full speed); blends leave it as headroom.
pub const CARRY_LIMIT: f64 = 0.25;

/// Moves `edge` on by `k` times the step from `near` to it, one frame at `fps` away (joint
/// rotations, each at most [`CARRY_LIMIT`] of its limit, and channel values).
fn carry(rig: &Rig, near: &Pose, k: f64, fps: f64, edge: &mut Pose) {
    for ((q, n), limit) in edge.rotations.iter_mut().zip(&near.rotations).zip(&rig.limits) {
        let step = (n.conj() * *q).normalized();
        let rate = Quat::IDENTITY.angle_to(step) * fps;
        let k = if rate > CARRY_LIMIT * limit { k * CARRY_LIMIT * limit / rate } else { k };
        *q = (*q * Quat::IDENTITY.slerp(step, k)).normalized();
    }
    for (v, n) in edge.values.iter_mut().zip(&near.values) {
        *v += k * (*v - n);
    }
}

/// Poses being put together for one output frame (kept between frames: no allocation per frame).
struct Frame {
    from: Pose,
    to: Pose,
    scratch: Pose,
    partial: Pose,
    near: Pose,
    pose: Pose,
}

impl Frame {
    /// The pose of `key` at time `t`: with the idle layer, a stroke's first or last pose carries
    /// its velocity on for [`CARRY_S`] before the stroke begins or after it ends.
    #[allow(clippy::too_many_arguments)]
    fn key_into(
        rig: &Rig,
        clips: &[Clip],
        plan: &Plan,
        key: Key,
        t: f64,
        scratch: &mut Pose,
        partial: &mut Pose,
        near: &mut Pose,
        out: &mut Pose,
    ) {
        match key {
            Key::Rest => out.clone_from(&rig.rest),
            Key::Stroke { placed, at } => {
                let p = &plan.placed[placed];
                let clip = &clips[p.clip];
                let (time, last) = edge_time(clip, p, at);
                sample_into(rig, clip, time, scratch, out);
                let step = 1.0 / clip.fps;
                let carry_s = rig.idle.carry_s;
                // Past the end, from the clip time the motion would have reached (a clip played to
                // its end has shown its last frame one step before `at`, and the last step of its
                // play is carried too: `Sampler::pose_at`).
                let beyond = p.clip_in + (t - p.start) - time;
                if carry_s > 0.0 && at >= p.end - 1e-9 && beyond > 0.0 && time >= step {
                    sample_into(rig, clip, time - step, scratch, near);
                    carry(rig, near, carried(beyond, clip.fps, carry_s), clip.fps, out);
                } else if carry_s > 0.0 && at <= p.start + 1e-9 && t < at && time + step <= last {
                    sample_into(rig, clip, time + step, scratch, near);
                    carry(rig, near, carried(at - t, clip.fps, carry_s), clip.fps, out);
                }
            }
            Key::Partial { placed, alpha } => {
                let p = &plan.placed[placed];
                sample_into(rig, &clips[p.clip], p.clip_in + (p.end - p.start), scratch, partial);
                rig.blend_into(partial, &rig.rest, alpha, out);
            }
        }
    }
}

/// Poses of a plan at increasing times, one frame after another.
pub struct Sampler {
    frame: Frame,
    segment: usize,
}

impl Sampler {
    pub fn new(rig: &Rig) -> Self {
        let rest = || rig.rest.clone();
        Sampler {
            frame: Frame { from: rest(), to: rest(), scratch: rest(), partial: rest(), near: rest(), pose: rest() },
            segment: 0,
        }
    }

    /// Starts again from the plan's first segment (for a new plan).
    pub fn restart(&mut self) {
        self.segment = 0;
    }

    /// The pose of `plan` at time `t` (s); times must not decrease between restarts.
    pub fn pose_at(&mut self, rig: &Rig, clips: &[Clip], plan: &Plan, t: f64) -> &Pose {
        let f = &mut self.frame;
        while self.segment + 1 < plan.segments.len() && t >= plan.segments[self.segment].end() {
            self.segment += 1;
        }
        match plan.segments.get(self.segment) {
            None => f.pose.clone_from(&rig.rest),
            Some(&Segment::Still { key, .. }) => {
                Frame::key_into(rig, clips, plan, key, t, &mut f.scratch, &mut f.partial, &mut f.near, &mut f.pose)
            }
            Some(&Segment::Play { placed, .. }) => {
                let p = &plan.placed[placed];
                let clip = &clips[p.clip];
                let time = p.clip_in + (t - p.start);
                let last = clip.frames.saturating_sub(1) as f64 / clip.fps;
                if rig.idle.carry_s > 0.0 && time > last {
                    // A clip played to its end shows its last frame one step before the stroke
                    // ends: held there, the hand would stop for that step and then jump on with the
                    // carried velocity, a hitch at every stroke's end. It moves on instead.
                    let end = Key::Stroke { placed, at: p.end };
                    Frame::key_into(rig, clips, plan, end, t, &mut f.scratch, &mut f.partial, &mut f.near, &mut f.pose);
                } else {
                    sample_into(rig, clip, time, &mut f.scratch, &mut f.pose);
                }
            }
            Some(&Segment::Blend { t0, t1, from, to }) => {
                let s = if t1 > t0 { ease((t - t0) / (t1 - t0)) } else { 1.0 };
                Frame::key_into(rig, clips, plan, from, t, &mut f.scratch, &mut f.partial, &mut f.near, &mut f.from);
                Frame::key_into(rig, clips, plan, to, t, &mut f.scratch, &mut f.partial, &mut f.near, &mut f.to);
                rig.blend_into(&f.from, &f.to, s, &mut f.pose);
            }
        }
        if !rig.idle.is_none() {
            rig.idle.apply(t, idle_weight(plan, self.segment, t, rig.idle.ramp_s), &mut f.pose);
        }
        &f.pose
    }
}

/// Mean wrist speed (m/s) of the faster hand over a stroke's stored wrist track.
pub fn mean_wrist_speed(wrists: &[[f32; 6]], fps: f64) -> f64 {
    let mut best = 0.0f64;
    for hand in 0..2 {
        let path: f64 = wrists
            .windows(2)
            .map(|w| norm(std::array::from_fn(|k| (w[1][3 * hand + k] - w[0][3 * hand + k]) as f64)))
            .filter(|d| d.is_finite())
            .sum();
        let duration = wrists.len().saturating_sub(1) as f64 / fps;
        if duration > 0.0 {
            best = best.max(path / duration);
        }
    }
    best
}

/// Scratch poses for [`accent_room`].
pub struct AccentRoom {
    frame: Frame,
    /// Per joint: the fastest a stroke edge's carried velocity turns it in the segment.
    rates: Vec<f64>,
}

impl AccentRoom {
    pub fn new(rig: &Rig) -> Self {
        let rest = || rig.rest.clone();
        AccentRoom {
            frame: Frame { from: rest(), to: rest(), scratch: rest(), partial: rest(), near: rest(), pose: rest() },
            rates: vec![0.0; rig.skeleton.joints.len()],
        }
    }
}

/// How much of the accent layer (0–1) fits on top of `plan` over `[from, to]`: all of it over
/// holds and rest, none where a stroke plays, and over a blend what the blend's own speed leaves
/// below each joint's source limit, with the idle layer's share kept.
pub fn accent_room(rig: &Rig, clips: &[Clip], plan: &Plan, from: f64, to: f64, room: &mut AccentRoom) -> f64 {
    let mut fit = 1.0f64;
    // The segments tile the timeline in time order.
    let first = plan.segments.partition_point(|s| s.end() <= from);
    for segment in &plan.segments[first..] {
        let (t0, t1) = match *segment {
            Segment::Still { t0, t1, .. } | Segment::Blend { t0, t1, .. } | Segment::Play { t0, t1, .. } => (t0, t1),
        };
        if t0 >= to {
            break;
        }
        if t1 <= from {
            continue;
        }
        let (a, b) = match *segment {
            Segment::Still { key, .. } => (key, key),
            Segment::Play { .. } => return 0.0,
            Segment::Blend { from, to, .. } => (from, to),
        };
        let f = &mut room.frame;
        // A stroke edge's velocity, carried on into a hold or blend beside it, takes its share.
        room.rates.iter_mut().for_each(|r| *r = 0.0);
        for key in [a, b] {
            if let Key::Stroke { placed, at } = key {
                let window = rig.idle.carry_s + 1e-9;
                if rig.idle.carry_s > 0.0 && ((at - t0).abs() < window || (at - t1).abs() < window) {
                    let p = &plan.placed[placed];
                    let clip = &clips[p.clip];
                    let (time, last) = edge_time(clip, p, at);
                    let other = if at >= p.end - 1e-9 { time - 1.0 / clip.fps } else { time + 1.0 / clip.fps };
                    sample_into(rig, clip, time, &mut f.scratch, &mut f.pose);
                    sample_into(rig, clip, other.clamp(0.0, last), &mut f.scratch, &mut f.near);
                    let edges = f.pose.rotations.iter().zip(&f.near.rotations);
                    for ((r, (q, n)), limit) in room.rates.iter_mut().zip(edges).zip(&rig.limits) {
                        *r = r.max((q.angle_to(*n) * clip.fps).min(CARRY_LIMIT * limit));
                    }
                }
            }
        }
        let still = matches!(segment, Segment::Still { .. });
        Frame::key_into(rig, clips, plan, a, t0, &mut f.scratch, &mut f.partial, &mut f.near, &mut f.from);
        Frame::key_into(rig, clips, plan, b, t1, &mut f.scratch, &mut f.partial, &mut f.near, &mut f.to);
        for (j, &peak) in rig.accents.peak.iter().enumerate() {
            if peak <= 0.0 {
                continue;
            }
            let angle = if still { 0.0 } else { f.from.rotations[j].angle_to(f.to.rotations[j]) };
            let speed = if t1 > t0 { EASE_PEAK * angle / (t1 - t0) } else { f64::INFINITY };
            let left = rig.limits[j] - rig.idle.peak.get(j).copied().unwrap_or(0.0) - speed - room.rates[j];
            fit = fit.min((left / peak).clamp(0.0, 1.0));
        }
    }
    fit
}

/// How much of the idle layer plays at `t` in segment `segment`: none during a stroke, all of it
/// `ramp_s` or more away from one, a smoothstep between.
fn idle_weight(plan: &Plan, segment: usize, t: f64, ramp_s: f64) -> f64 {
    let segments = &plan.segments;
    if matches!(segments.get(segment), Some(Segment::Play { .. })) {
        return 0.0;
    }
    let before = segments.get(..segment).unwrap_or(&[]).iter().rev().find_map(|s| match *s {
        Segment::Play { t1, .. } => Some(t - t1),
        _ => None,
    });
    let after = segments.get(segment + 1..).unwrap_or(&[]).iter().find_map(|s| match *s {
        Segment::Play { t0, .. } => Some(t0 - t),
        _ => None,
    });
    let distance = before.into_iter().chain(after).fold(f64::INFINITY, f64::min);
    if ramp_s > 0.0 {
        ease(distance / ramp_s)
    } else {
        1.0
    }
}

/// Renders `plan` at `fps` for `frames` frames into channel values (frames × channels).
pub fn render(rig: &Rig, clips: &[Clip], plan: &Plan, fps: f64, frames: usize) -> Vec<f64> {
    render_with_accents(rig, clips, plan, fps, frames, &mut Accents::default())
}

/// [`render`] with the secondary beats of `accents` (pitch accents queued in time order).
pub fn render_with_accents(
    rig: &Rig,
    clips: &[Clip],
    plan: &Plan,
    fps: f64,
    frames: usize,
    accents: &mut Accents,
) -> Vec<f64> {
    let mut out = Vec::with_capacity(frames * rig.num_channels());
    let mut renderer = Renderer::new(rig, fps);
    for _ in 0..frames {
        out.extend_from_slice(renderer.next_frame(rig, clips, plan, accents));
    }
    out
}

/// [`render_with_accents`] a frame at a time, for a caller that emits a long motion as it goes
/// instead of holding all of it: the same values, frame for frame.
pub struct Renderer {
    fps: f64,
    next: usize,
    sampler: Sampler,
    accented: Pose,
    room: AccentRoom,
    previous: Vec<f64>,
    channels: Vec<f64>,
}

impl Renderer {
    pub fn new(rig: &Rig, fps: f64) -> Renderer {
        let nc = rig.num_channels();
        Renderer {
            fps,
            next: 0,
            sampler: Sampler::new(rig),
            accented: rig.rest.clone(),
            room: AccentRoom::new(rig),
            previous: Vec::with_capacity(nc),
            channels: Vec::with_capacity(nc),
        }
    }

    /// The index of the frame [`Renderer::next_frame`] renders next.
    pub fn next_index(&self) -> usize {
        self.next
    }

    /// The channel values of the next frame of `plan` (the same `rig`, `clips`, `plan` and
    /// `accents` every call).
    pub fn next_frame(&mut self, rig: &Rig, clips: &[Clip], plan: &Plan, accents: &mut Accents) -> &[f64] {
        let k = self.next;
        let t = k as f64 / self.fps;
        let pose = self.sampler.pose_at(rig, clips, plan, t);
        let room = &mut self.room;
        let pose = accents.onto(rig, t, pose, |a, b| accent_room(rig, clips, plan, a, b, room), &mut self.accented);
        std::mem::swap(&mut self.previous, &mut self.channels);
        rig.write_channels(pose, if k == 0 { None } else { Some(&self.previous) }, &mut self.channels);
        self.next += 1;
        &self.channels
    }
}

/// Places one more stroke after `previous` for live synthesis, where what has been rendered
/// cannot change: the previous stroke may be cut short for the next one, as a speaker breaks
/// off a gesture for the next beat, but not before `keep_until` (at least the output clock;
/// the node passes the previous stroke's peak too), and the new stroke starts no earlier than
/// `earliest` (the clock plus a preparation), losing up to `1 − min_keep` of its beginning for
/// that; delays and drops are [`plan`]'s. Returns the
/// previous stroke's new end and the new stroke, or `None` when the new stroke does not fit
/// (the previous one is then left as it was).
#[allow(clippy::too_many_arguments)]
pub fn place_next(
    rig: &Rig,
    clips: &[Clip],
    previous: Option<&Placed>,
    request: usize,
    clip: usize,
    start: f64,
    keep_until: f64,
    earliest: f64,
    options: PlanOptions,
) -> Option<(f64, Placed)> {
    let planner = Planner { rig, clips, options };
    let length = clips.get(clip)?.duration();
    let mut next = Placed { request, clip, start, end: start + length, clip_in: 0.0 };
    if next.start < earliest {
        next.clip_in = earliest - next.start;
        next.start = earliest;
    }
    if next.end - next.start < options.min_keep * length || next.end <= next.start {
        return None;
    }
    let Some(previous) = previous else { return Some((f64::NAN, next)) };
    let mut prev = *previous;
    let prev_floor = keep_until.max(prev.start);
    let mut shifted = 0.0f64;
    for _ in 0..16 {
        let need = rig.required_time(&planner.end_pose(&prev), &planner.start_pose(&next));
        let gap = next.start - prev.end;
        if gap >= need {
            return Some((prev.end, next));
        }
        let prev_room = prev.end - prev_floor;
        if !separate(&mut prev, &mut next, need - gap, prev_room, length, &mut shifted, options, f64::INFINITY) {
            return None;
        }
    }
    None
}

/// One step apart for two crowded strokes, `shortfall` seconds too close for the speed limit:
/// trim the end of `prev` (by at most `prev_room`) and the start of `next` (keeping `min_keep`
/// of its clip of `length` s) by a little more than the shortfall, as the new seam poses need
/// their own time; when neither can give more, play `next` a little late (at most
/// `max_delay_s` in all, counted in `shifted`, and not past `duration`). False when no step is
/// left.
#[allow(clippy::too_many_arguments)]
fn separate(
    prev: &mut Placed,
    next: &mut Placed,
    shortfall: f64,
    prev_room: f64,
    length: f64,
    shifted: &mut f64,
    options: PlanOptions,
    duration: f64,
) -> bool {
    let short = shortfall * 1.2 + 1e-3;
    let next_room = (next.end - next.start) - options.min_keep * length;
    let cut_prev = (short / 2.0).min(prev_room.max(0.0));
    let cut_next = (short - cut_prev).min(next_room.max(0.0));
    if cut_prev + cut_next <= 1e-6 {
        let late = shortfall + 1e-3;
        if *shifted + late > options.max_delay_s || next.end + late > duration {
            return false;
        }
        *shifted += late;
        next.start += late;
        next.end += late;
        return true;
    }
    prev.end -= cut_prev;
    next.start += cut_next;
    next.clip_in += cut_next;
    true
}

/// The timeline of strokes already placed (by [`place_next`]), open-ended: after the last
/// stroke the body retracts and rests, as if the speech went on.
pub fn open_timeline(rig: &Rig, clips: &[Clip], placed: Vec<Placed>, options: PlanOptions) -> Plan {
    let planner = Planner { rig, clips, options };
    let segments = segments(&planner, &placed, f64::INFINITY);
    Plan { placed, dropped: Vec::new(), segments }
}

/// The fastest any joint turns between consecutive frames of `values` (degrees/s, per joint).
pub fn joint_speeds(rig: &Rig, values: &[f64], fps: f64) -> Vec<f64> {
    let nc = rig.num_channels().max(1);
    let nj = rig.skeleton.joints.len();
    let mut speeds = vec![0.0f64; nj];
    let mut previous: Option<Pose> = None;
    for frame in values.chunks_exact(nc) {
        let pose = rig.pose_of(frame, None);
        if let Some(prev) = &previous {
            let turns = prev.rotations.iter().zip(&pose.rotations).map(|(a, b)| a.angle_to(*b) * fps);
            for (s, turn) in speeds.iter_mut().zip(turns).skip(1) {
                *s = s.max(turn);
            }
        }
        previous = Some(pose);
    }
    speeds
}
