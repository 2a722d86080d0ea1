//! `transition_synth`: places the chosen strokes at their slots and joins them with
//! preparation, retraction, holds and rest (see [`crate::plan`]), as BVH frames on the
//! database's skeleton at a chosen frame rate, as long as the audio.
//!
//! Offline (`lookahead_ms: "unbounded"`) the whole timeline is planned at the end, as the
//! thesis does. Live, each frame goes out as soon as the input is the lookahead past it: a
//! gesture is taken into the plan (revealed) `reach` before its peak (the budget's share, see
//! `ggflow_core::GestureBudget`), placed for good — losing up to `1 − min_keep` of its beginning
//! if its preparation would otherwise start in the past — and the motion crossfades from the
//! plan it had to the plan with the new stroke.

use std::collections::VecDeque;
use std::sync::Arc;

use ggflow_core::{
    BuildContext, ChosenGesture, ElementType, Emitter, GestureBudget, Item, Lookahead, Micros, MotionFrame, Node,
    NodeError, NodeKind, Payload, PortSpec, Ports, Rate, END,
};
use ggflow_matching::catalog::stroke_endpoints;
use ggflow_matching::database;
use ggflow_motion::bvh::Bvh;
use ggflow_motion::db::Database;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::accents::{Accents, HALF_WIDTH_S};
use crate::idle::IdleSource;
use crate::plan::{
    accent_room, mean_wrist_speed, open_timeline, place_next, plan, AccentRoom, Clip, Placed, Plan, PlanOptions,
    Renderer, Sampler,
};
use crate::rig::{ease, Pose, Rig};

#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct TransitionSynthParams {
    /// Gesture database file, or `default` (the same as the matcher's).
    pub db: String,
    /// Output frame rate.
    #[schemars(range(min = 1.0, max = 240.0))]
    pub fps: f64,
    /// Preparation and retraction wrist speed as a fraction of the stroke's mean wrist speed.
    #[schemars(range(min = 0.05, max = 5.0))]
    pub speed_ratio: f64,
    /// Shortest rest worth retracting for (s); shorter gaps get a partial retraction, or holds
    /// and a direct transition.
    #[schemars(range(min = 0.0, max = 10.0))]
    pub min_rest_s: f64,
    /// Longest post-stroke and pre-stroke hold (s).
    #[schemars(range(min = 0.0, max = 10.0))]
    pub max_hold_s: f64,
    /// Fraction of a stroke that trimming between crowded strokes must leave.
    #[schemars(range(min = 0.1, max = 1.0))]
    pub min_keep: f64,
    /// How late (s) a crowded stroke may start before it is dropped.
    #[schemars(range(min = 0.0, max = 5.0))]
    pub max_delay_s: f64,
    /// Unbounded (offline): the whole timeline planned at the end. A number (ms): live, each
    /// frame emitted once the input is this far past it.
    pub lookahead_ms: Lookahead,
    /// The idle layer under rest and holds (breathing, sway, the hands' drift), as a multiple of
    /// its amplitudes: 1 = as designed, 0 = none (the thesis system's still rest and holds).
    #[schemars(range(min = 0.0, max = 3.0))]
    pub idle: f64,
    /// Where the idle motion comes from: `database` (the database's own idle spans, the motion
    /// its speakers make between gestures), `procedural` (slow sinusoids), or `auto`: the
    /// database where its spans on the skeleton add up to 4 s, else procedural (so the embedded
    /// default library, which stores none, is procedural).
    pub idle_source: IdleSource,
    /// Secondary beats: small accents of the arms on the weaker pitch accents (the `accents`
    /// input), on holds, rest and blends with room for them, never on a stroke, as a multiple of
    /// their amplitudes: 1 = as designed, 0 = none (the thesis system). Live, they need a
    /// lookahead whose synthesis share exceeds their half span (0.33 s): none at 250 ms.
    #[schemars(range(min = 0.0, max = 3.0))]
    pub accents: f64,
}

impl Default for TransitionSynthParams {
    fn default() -> Self {
        let p = PlanOptions::default();
        TransitionSynthParams {
            db: database::DEFAULT.to_string(),
            fps: 30.0,
            speed_ratio: p.speed_ratio,
            min_rest_s: p.min_rest_s,
            max_hold_s: p.max_hold_s,
            min_keep: p.min_keep,
            max_delay_s: p.max_delay_s,
            lookahead_ms: Lookahead::Unbounded,
            idle: 1.0,
            idle_source: IdleSource::Auto,
            accents: 1.0,
        }
    }
}

pub struct TransitionSynthNode {
    params: TransitionSynthParams,
    db: Arc<Database>,
    gestures: Vec<ChosenGesture>,
    /// Offline: the pitch accents, queued for the render.
    accents: Accents,
    /// Audio length so far (s).
    duration: f64,
    live: Option<Live>,
    /// Offline, once rendered: what is left to emit, in chunks.
    rendered: Option<Rendered>,
}

/// The offline plan, rendered and emitted a chunk of frames per `finish` call, so that an
/// hour's motion is neither held whole nor copied into elements at once; the placed gestures
/// follow the last frame.
struct Rendered {
    rig: Rig,
    clips: Vec<StrokeClip>,
    timeline: Plan,
    renderer: Renderer,
    frames: usize,
    fps: f64,
    skeleton: Arc<str>,
    /// Frames rendered ahead, from frame `buffer_from` on (frames × channels).
    buffer: Vec<f64>,
    buffer_from: usize,
    /// The next frame to emit.
    next: usize,
    placed: Vec<ChosenGesture>,
    done: bool,
}

/// Motion frames per `finish` call (about 1 s at 30 fps): small, because an edge holds up to
/// 64 batches while a slower BVH writer catches up.
const FRAMES_PER_CHUNK: usize = 32;

/// Frames rendered in one go (34 s at 30 fps, under a MB of channel values): the clips that
/// borrow the database's motion are gathered once per this many frames.
const RENDER_FRAMES: usize = 1024;

/// How long the motion takes to crossfade to a plan with a newly revealed stroke (s).
const CROSSFADE_S: f64 = 0.25;

/// The latency of a live synthesiser: gestures come stamped when their slot was decided (the
/// slots' share after the peak), and are revealed `reach` before their peak.
fn live_latency(budget: &GestureBudget) -> Micros {
    budget.reach + budget.slots
}

impl NodeKind for TransitionSynthNode {
    type Params = TransitionSynthParams;
    const KIND: &'static str = "transition_synth";
    const DOC: &'static str =
        "Strokes at their slots joined by spline preparation, retraction, holds and rest: BVH frames as long as the audio.";

    fn ports(p: &Self::Params) -> Ports {
        Ports {
            inputs: vec![
                PortSpec::new("gestures", ElementType::ChosenGestures, Rate::Irregular, "chosen strokes"),
                PortSpec::new("audio", ElementType::Audio, Rate::AsInput, "the speech (sets the length of the motion)"),
                PortSpec::new(
                    "accents",
                    ElementType::PitchPeaks,
                    Rate::Irregular,
                    "weaker pitch accents for secondary beats (pitch_peaks' `accents`)",
                )
                .optional(),
            ],
            outputs: vec![
                PortSpec::new("motion", ElementType::Motion, Rate::Hz(p.fps), "frames on the database's skeleton"),
                PortSpec::new(
                    "placed",
                    ElementType::ChosenGestures,
                    Rate::Irregular,
                    "the strokes as placed (after trimming), at their start",
                ),
            ],
        }
    }

    fn latency(p: &Self::Params) -> Micros {
        p.lookahead_ms.budget().map_or(END, |b| live_latency(&b))
    }

    fn build(params: Self::Params, _: &BuildContext) -> Result<Self, NodeError> {
        let db = database::open(&params.db)?;
        let live = match params.lookahead_ms.budget() {
            Some(budget) => Some(Live::new(&db, &params, &budget)?),
            None => None,
        };
        Ok(TransitionSynthNode {
            params,
            db,
            gestures: Vec::new(),
            accents: Accents::default(),
            duration: 0.0,
            live,
            rendered: None,
        })
    }
}

fn plan_options(p: &TransitionSynthParams) -> PlanOptions {
    PlanOptions {
        speed_ratio: p.speed_ratio,
        min_rest_s: p.min_rest_s,
        max_hold_s: p.max_hold_s,
        min_keep: p.min_keep,
        max_delay_s: p.max_delay_s,
    }
}

/// A database stroke as the plan plays it: what [`Clip`] needs besides the motion, which stays
/// in the database (a clip borrows it for as long as a render step takes).
struct StrokeClip {
    stroke: usize,
    take: usize,
    mean_speed: f64,
    start_wrists: [f64; 6],
    end_wrists: [f64; 6],
}

impl StrokeClip {
    /// Stroke `stroke` of take `take` (both in `db`), for a rig on `skeleton`.
    fn new(db: &Database, skeleton: &Bvh, stroke: usize, take: usize) -> StrokeClip {
        let (s, t) = (&db.strokes()[stroke], &db.takes()[take]);
        let (start_wrists, end_wrists) = stroke_endpoints(skeleton, t, s).unwrap_or(([f64::NAN; 6], [f64::NAN; 6]));
        StrokeClip { stroke, take, mean_speed: mean_wrist_speed(&s.wrists, t.fps), start_wrists, end_wrists }
    }

    fn clip<'a>(&self, db: &'a Database) -> Clip<'a> {
        let stroke = &db.strokes()[self.stroke];
        let take = &db.takes()[self.take];
        Clip {
            channels: &stroke.channels,
            fps: take.fps,
            frames: stroke.frames(),
            mean_speed: self.mean_speed,
            start_wrists: self.start_wrists,
            end_wrists: self.end_wrists,
        }
    }
}

/// A stroke placed by the live synthesiser.
struct LiveStroke {
    gesture: ChosenGesture,
    clip: StrokeClip,
}

/// A plan over the placed strokes from `base` on (its clip indices count from `base`).
struct WindowPlan {
    base: usize,
    plan: Plan,
}

/// The live synthesiser's state: strokes placed for good, the plan they make, and the plan
/// being faded out.
struct Live {
    rig: Rig,
    skeleton: Arc<str>,
    options: PlanOptions,
    fps: f64,
    /// How long before its peak a gesture is revealed (s).
    reach: f64,
    latency: Micros,
    pending: VecDeque<(f64, ChosenGesture)>,
    strokes: Vec<LiveStroke>,
    placed: Vec<Placed>,
    current: WindowPlan,
    fading: Option<(WindowPlan, f64, f64)>,
    sampler: Sampler,
    fading_sampler: Sampler,
    blended: Pose,
    accents: Accents,
    accented: Pose,
    room: AccentRoom,
    channels: Vec<f64>,
    previous: Vec<f64>,
    next_frame: u64,
    dropped: usize,
    /// Placed strokes emitted on `placed` so far (a stroke is final when the next is placed or
    /// once it has ended).
    announced: usize,
    /// How many strokes the last [`Live::forget`] dropped.
    forgotten_now: usize,
}

impl Live {
    fn new(db: &Database, params: &TransitionSynthParams, budget: &GestureBudget) -> Result<Live, NodeError> {
        // Frames go out before any gesture is known, so the skeleton is the database's first.
        let hierarchy = db
            .takes()
            .first()
            .map(|t| t.hierarchy.clone())
            .ok_or_else(|| NodeError::input("the gesture database is empty"))?;
        // An accent begins HALF_WIDTH_S before its pitch accent, which must have arrived by then.
        let accents = if (HALF_WIDTH_S * 1e6) < live_latency(budget) as f64 { params.accents } else { 0.0 };
        let rig = Rig::new(db, &hierarchy)?.with_idle(db, params.idle_source, params.idle)?.with_accents(db, accents);
        let options = plan_options(params);
        let current = WindowPlan { base: 0, plan: open_timeline(&rig, &[], Vec::new(), options) };
        Ok(Live {
            skeleton: Arc::from(hierarchy.as_str()),
            sampler: Sampler::new(&rig),
            fading_sampler: Sampler::new(&rig),
            blended: rig.rest.clone(),
            accents: Accents::default(),
            accented: rig.rest.clone(),
            room: AccentRoom::new(&rig),
            channels: Vec::with_capacity(rig.num_channels()),
            previous: Vec::with_capacity(rig.num_channels()),
            rig,
            options,
            fps: params.fps,
            reach: budget.reach as f64 / 1e6,
            latency: live_latency(budget),
            pending: VecDeque::new(),
            strokes: Vec::new(),
            placed: Vec::new(),
            current,
            fading: None,
            next_frame: 0,
            dropped: 0,
            announced: 0,
            forgotten_now: 0,
        })
    }

    /// Queues a gesture: it is revealed at the first frame at or after `anchor − reach`, or,
    /// for one stamped later than that allows, the first frame its stamp lets out.
    fn push(&mut self, time: Micros, g: ChosenGesture) {
        let by_anchor = g.slot.anchor as f64 / 1e6 - self.reach;
        let by_stamp = time.saturating_sub(self.latency) as f64 / 1e6;
        self.pending.push_back((by_anchor.max(by_stamp), g));
    }

    fn frame_time(&self, k: u64) -> Micros {
        (k as f64 / self.fps * 1e6).round() as Micros
    }

    /// Emits every frame before `until` (µs) and before frame `max_frames`.
    fn advance(&mut self, db: &Database, until: Micros, max_frames: u64, out: &mut Emitter) -> Result<(), NodeError> {
        let mut clips = self.clips(db);
        while self.next_frame < max_frames {
            let k = self.next_frame;
            let time = self.frame_time(k);
            if time >= until {
                break;
            }
            let t = k as f64 / self.fps;
            while self.pending.front().is_some_and(|(at, _)| *at <= t) {
                if let Some((at, g)) = self.pending.pop_front() {
                    drop(clips);
                    self.reveal(db, g, at, t, time, out)?;
                    clips = self.clips(db);
                }
            }
            if self.placed.last().is_some_and(|p| p.end <= t) {
                self.announce(time, out);
            }
            let low = self.fading.as_ref().map_or(self.current.base, |(f, _, _)| f.base.min(self.current.base));
            let window = |base: usize| &clips[base - low..];
            let new_pose = self.sampler.pose_at(&self.rig, window(self.current.base), &self.current.plan, t);
            let pose = match &self.fading {
                Some((old, t0, t1)) if t < *t1 => {
                    let old_pose = self.fading_sampler.pose_at(&self.rig, window(old.base), &old.plan, t);
                    self.rig.blend_into(old_pose, new_pose, ease((t - t0) / (t1 - t0)), &mut self.blended);
                    &self.blended
                }
                _ => new_pose,
            };
            // No accent begins while the motion blends between two plans.
            let (rig, plan, room) = (&self.rig, &self.current.plan, &mut self.room);
            let steady = self.fading.is_none();
            let current = window(self.current.base);
            let room = |a, b| if steady { accent_room(rig, current, plan, a, b, room) } else { 0.0 };
            let pose = self.accents.onto(rig, t, pose, room, &mut self.accented);
            self.rig.write_channels(pose, if k == 0 { None } else { Some(&self.previous) }, &mut self.channels);
            std::mem::swap(&mut self.previous, &mut self.channels);
            if self.fading.as_ref().is_some_and(|(_, _, t1)| t >= *t1) {
                self.fading = None;
                clips = self.clips(db);
            }
            out.emit(
                0,
                time,
                MotionFrame {
                    skeleton: self.skeleton.clone(),
                    fps: self.fps,
                    index: k,
                    channels: self.previous.clone(),
                },
            );
            self.next_frame += 1;
        }
        Ok(())
    }

    /// The clips of every stroke a plan in use refers to, from the lowest window base on.
    fn clips<'a>(&self, db: &'a Database) -> Vec<Clip<'a>> {
        let low = self.fading.as_ref().map_or(self.current.base, |(f, _, _)| f.base.min(self.current.base));
        self.strokes[low..].iter().map(|s| s.clip.clip(db)).collect()
    }

    /// Places gesture `g`, due at `revealed_at`, at frame time `t` (or counts it as dropped).
    fn reveal(
        &mut self,
        db: &Database,
        g: ChosenGesture,
        revealed_at: f64,
        t: f64,
        time: Micros,
        out: &mut Emitter,
    ) -> Result<(), NodeError> {
        let stroke = db.strokes().get(g.stroke_id as usize).ok_or_else(|| mismatch(&g))?;
        let take = &db.takes()[stroke.take];
        if take.name != g.take {
            return Err(mismatch(&g));
        }
        if take.hierarchy.as_str() != &*self.skeleton {
            return Err(NodeError::input(format!(
                "stroke {} (take `{}`) is not on the database's first skeleton, which a live run animates; restrict the matcher to one skeleton",
                g.stroke_id, take.name
            )));
        }
        if stroke.channels.len() != stroke.frames() * take.num_channels || stroke.frames() == 0 {
            return Err(NodeError::input(format!("take `{}`: the database kept no motion for its strokes", take.name)));
        }
        let candidate =
            LiveStroke { clip: StrokeClip::new(db, &self.rig.skeleton, g.stroke_id as usize, stroke.take), gesture: g };
        let index = self.strokes.len();
        let previous = self.placed.last().copied();
        // The previous stroke keeps what has been shown, its peak, and `min_keep` of its
        // placement: a new gesture that would cut it shorter is left out instead.
        let keep_until = match (self.strokes.last(), previous) {
            (Some(s), Some(p)) => {
                t.max(s.gesture.slot.anchor as f64 / 1e6).max(p.start + self.options.min_keep * (p.end - p.start))
            }
            _ => t,
        };
        let mut pair: Vec<Clip> = Vec::with_capacity(2);
        let previous_rel = previous.map(|p| {
            pair.push(self.strokes[p.clip].clip.clip(db));
            Placed { clip: 0, ..p }
        });
        pair.push(candidate.clip.clip(db));
        let start = candidate.gesture.start as f64 / 1e6;
        // Before the first frame nothing has been shown: the motion may begin in the stroke.
        // Otherwise the preparation counts from the reveal time itself, not the frame after it.
        let earliest =
            if self.next_frame == 0 { t } else { t.max(revealed_at + GestureBudget::MIN_PREPARATION as f64 / 1e6) };
        let Some((previous_end, placed)) = place_next(
            &self.rig,
            &pair,
            previous_rel.as_ref(),
            index,
            pair.len() - 1,
            start,
            keep_until,
            earliest,
            self.options,
        ) else {
            self.dropped += 1;
            return Ok(());
        };
        if let Some(last) = self.placed.last_mut() {
            last.end = previous_end;
        }
        // The previous stroke is final now: no later stroke trims it.
        self.announce(time, out);
        let placed = Placed { clip: index, ..placed };
        self.strokes.push(candidate);
        self.placed.push(placed);
        // Strokes that ended before the one before the clock no longer shape what is ahead.
        let first_ahead = self.placed.iter().position(|p| p.end > t).unwrap_or(self.placed.len() - 1);
        let base = first_ahead.saturating_sub(1);
        let clips: Vec<Clip> = self.strokes[base..].iter().map(|s| s.clip.clip(db)).collect();
        let window: Vec<Placed> = self.placed[base..].iter().map(|p| Placed { clip: p.clip - base, ..*p }).collect();
        let plan = WindowPlan { base, plan: open_timeline(&self.rig, &clips, window, self.options) };
        let old = std::mem::replace(&mut self.current, plan);
        self.forget(old.base.min(self.current.base));
        let old = WindowPlan { base: old.base - self.forgotten_now, plan: old.plan };
        std::mem::swap(&mut self.sampler, &mut self.fading_sampler);
        self.sampler.restart();
        let t1 = t + CROSSFADE_S.min((placed.start - t).max(0.0));
        self.fading = (t1 > t).then_some((old, t, t1));
        Ok(())
    }

    /// Drops the strokes before `base` once there are enough of them: no plan refers to them,
    /// and a live run must not grow with its length.
    fn forget(&mut self, base: usize) {
        self.forgotten_now = 0;
        if base < 64 || self.announced < base {
            return;
        }
        self.strokes.drain(..base);
        self.placed.drain(..base);
        for p in &mut self.placed {
            p.clip -= base;
        }
        self.current.base -= base;
        self.announced -= base;
        self.forgotten_now = base;
    }

    /// Emits the last placed stroke on `placed` (once): its placement is final.
    fn announce(&mut self, time: Micros, out: &mut Emitter) {
        let index = self.placed.len();
        if self.announced >= index {
            return;
        }
        let (p, s) = (&self.placed[index - 1], &self.strokes[index - 1]);
        let mut event = s.gesture.clone();
        event.start = (p.start * 1e6).round() as Micros;
        event.end = (p.end * 1e6).round() as Micros;
        out.emit(1, time, event);
        self.announced = index;
    }
}

impl TransitionSynthNode {
    fn synthesize(&mut self, out: &mut Emitter) -> Result<(), NodeError> {
        let db = self.db.clone();
        let hierarchy = match self.gestures.first() {
            Some(g) => {
                let stroke = db.strokes().get(g.stroke_id as usize).ok_or_else(|| mismatch(g))?;
                db.takes()[stroke.take].hierarchy.clone()
            }
            None => db
                .takes()
                .first()
                .map(|t| t.hierarchy.clone())
                .ok_or_else(|| NodeError::input("the gesture database is empty"))?,
        };
        let rig = Rig::new(&db, &hierarchy)?
            .with_idle(&db, self.params.idle_source, self.params.idle)?
            .with_accents(&db, self.params.accents);
        let mut sources = Vec::with_capacity(self.gestures.len());
        let mut requests = Vec::with_capacity(self.gestures.len());
        self.gestures.sort_by_key(|g| (g.start, g.slot.anchor));
        for g in &self.gestures {
            let stroke = db.strokes().get(g.stroke_id as usize).ok_or_else(|| mismatch(g))?;
            let take = &db.takes()[stroke.take];
            if take.name != g.take {
                return Err(mismatch(g));
            }
            if take.hierarchy != hierarchy {
                return Err(NodeError::input(format!(
                    "stroke {} (take `{}`) is on another skeleton than the first chosen stroke; restrict the matcher to one skeleton",
                    g.stroke_id, take.name
                )));
            }
            if stroke.channels.len() != stroke.frames() * take.num_channels || stroke.frames() == 0 {
                return Err(NodeError::input(format!(
                    "take `{}`: the database kept no motion for its strokes",
                    take.name
                )));
            }
            requests.push((sources.len(), g.start as f64 / 1e6));
            sources.push(StrokeClip::new(&db, &rig.skeleton, g.stroke_id as usize, stroke.take));
        }
        let clips: Vec<Clip> = sources.iter().map(|c| c.clip(&db)).collect();
        let options = plan_options(&self.params);
        let fps = self.params.fps;
        let frames = (self.duration * fps).ceil() as usize;
        let timeline = plan(&rig, &clips, &requests, frames as f64 / fps, options);
        drop(clips);
        let skeleton = Arc::from(hierarchy.as_str());
        let placed = timeline
            .placed
            .iter()
            .map(|p| {
                let mut g = self.gestures[p.request].clone();
                g.start = (p.start * 1e6).round() as Micros;
                g.end = (p.end * 1e6).round() as Micros;
                g
            })
            .collect();
        // A skeleton without channels has no frames to write.
        let frames = if rig.num_channels() == 0 { 0 } else { frames };
        self.rendered = Some(Rendered {
            renderer: Renderer::new(&rig, fps),
            rig,
            clips: sources,
            timeline,
            frames,
            fps,
            skeleton,
            buffer: Vec::new(),
            buffer_from: 0,
            next: 0,
            placed,
            done: false,
        });
        self.emit_rendered(out);
        Ok(())
    }

    /// The next chunk of the offline render's frames; after the last, the placed gestures.
    fn emit_rendered(&mut self, out: &mut Emitter) {
        let Some(r) = &mut self.rendered else { return };
        let nc = r.rig.num_channels();
        let end = (r.next + FRAMES_PER_CHUNK).min(r.frames);
        for index in r.next..end {
            if index >= r.renderer.next_index() {
                let clips: Vec<Clip> = r.clips.iter().map(|c| c.clip(&self.db)).collect();
                let upto = (index + RENDER_FRAMES).min(r.frames);
                r.buffer.clear();
                r.buffer_from = index;
                while r.renderer.next_index() < upto {
                    r.buffer.extend_from_slice(r.renderer.next_frame(&r.rig, &clips, &r.timeline, &mut self.accents));
                }
            }
            let at = (index - r.buffer_from) * nc;
            let channels = r.buffer[at..at + nc].to_vec();
            let time = (index as f64 / r.fps * 1e6).round() as Micros;
            out.emit(0, time, MotionFrame { skeleton: r.skeleton.clone(), fps: r.fps, index: index as u64, channels });
        }
        r.next = end;
        if r.next >= r.frames && !r.done {
            // At their placed start: the plan keeps starts in order (anchors need not be, once
            // a crowded stroke is trimmed or delayed).
            for g in r.placed.drain(..) {
                out.emit(1, g.start, g);
            }
            r.done = true;
            r.buffer = Vec::new();
        }
    }
}

fn mismatch(g: &ChosenGesture) -> NodeError {
    NodeError::input(format!(
        "stroke {} of take `{}` is not in the synthesiser's database: give `transition_synth` the matcher's `db`",
        g.stroke_id, g.take
    ))
}

impl Node for TransitionSynthNode {
    fn on_item(&mut self, port: usize, item: Item, _: &mut Emitter) -> Result<(), NodeError> {
        match (port, item.payload) {
            (0, Payload::ChosenGesture(g)) => match &mut self.live {
                Some(live) => live.push(item.time, g),
                None => self.gestures.push(g),
            },
            (2, Payload::PitchPeak(_)) => match &mut self.live {
                Some(live) => live.accents.push(item.time as f64 / 1e6),
                None => self.accents.push(item.time as f64 / 1e6),
            },
            (1, Payload::Audio(block)) if block.sample_rate > 0 => {
                let end = (block.first_sample + block.frames() as u64) as f64 / block.sample_rate as f64;
                self.duration = self.duration.max(end);
            }
            _ => {}
        }
        Ok(())
    }

    fn on_frontier(&mut self, frontier: Micros, out: &mut Emitter) -> Result<(), NodeError> {
        let db = Arc::clone(&self.db);
        if let Some(live) = &mut self.live {
            // The audio heard so far reaches the frontier, so every frame before it is in the
            // motion whatever the final length.
            live.advance(&db, frontier.saturating_sub(live.latency), u64::MAX, out)?;
        }
        Ok(())
    }

    fn finish(&mut self, out: &mut Emitter) -> Result<(), NodeError> {
        let db = Arc::clone(&self.db);
        match &mut self.live {
            Some(live) => {
                let frames = (self.duration * self.params.fps).ceil() as u64;
                live.advance(&db, END, frames, out)?;
                // The motion ends with the speech, and so does the last stroke's event.
                let end = frames as f64 / self.params.fps;
                if let Some(last) = live.placed.last_mut() {
                    last.end = last.end.min(end);
                }
                let last = live.frame_time(live.next_frame);
                live.announce(last, out);
                if live.dropped > 0 {
                    let (n, verb) = if live.dropped == 1 { ("gesture", "was") } else { ("gestures", "were") };
                    eprintln!("transition_synth: {} {n} did not fit the lookahead and {verb} left out", live.dropped);
                }
                Ok(())
            }
            None if self.rendered.is_none() => self.synthesize(out),
            None => {
                self.emit_rendered(out);
                Ok(())
            }
        }
    }

    fn more_to_finish(&self) -> bool {
        self.rendered.as_ref().is_some_and(|r| !r.done)
    }

    fn output_frontier(&self, _: Micros) -> Option<Micros> {
        // Live: the declared latency is the promise (the engine holds the node to it).
        self.live.is_none().then_some(0)
    }
}
