//! `transition_synth`: places the chosen strokes at their slots and joins them with
//! preparation, retraction, holds and rest (see [`crate::plan`]), as BVH frames on the
//! database's skeleton at a chosen frame rate, as long as the audio.

use std::sync::Arc;

use ggflow_core::{
    BuildContext, ChosenGesture, ElementType, Emitter, Item, Micros, MotionFrame, Node, NodeError, NodeKind, Payload, PortSpec,
    Ports, Rate, END,
};
use ggflow_matching::catalog::stroke_endpoints;
use ggflow_matching::database;
use ggflow_motion::db::Database;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::plan::{plan, render, Clip, PlanOptions};
use crate::rig::Rig;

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
        }
    }
}

pub struct TransitionSynthNode {
    params: TransitionSynthParams,
    db: Arc<Database>,
    gestures: Vec<ChosenGesture>,
    /// Audio length so far (s).
    duration: f64,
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
            ],
            outputs: vec![
                PortSpec::new("motion", ElementType::Motion, Rate::Hz(p.fps), "frames on the database's skeleton"),
                PortSpec::new("placed", ElementType::ChosenGestures, Rate::Irregular, "the strokes as placed (after trimming), at their start"),
            ],
        }
    }

    fn latency(_: &Self::Params) -> Micros {
        END
    }

    fn build(params: Self::Params, _: &BuildContext) -> Result<Self, NodeError> {
        let db = database::open(&params.db)?;
        Ok(TransitionSynthNode { params, db, gestures: Vec::new(), duration: 0.0 })
    }
}

/// Mean wrist speed (m/s) of the faster hand over a stroke's stored wrist track.
fn mean_wrist_speed(wrists: &[[f32; 6]], fps: f64) -> f64 {
    let mut best = 0.0f64;
    for hand in 0..2 {
        let path: f64 = wrists
            .windows(2)
            .map(|w| (0..3).map(|k| ((w[1][3 * hand + k] - w[0][3 * hand + k]) as f64).powi(2)).sum::<f64>().sqrt())
            .filter(|d| d.is_finite())
            .sum();
        let duration = wrists.len().saturating_sub(1) as f64 / fps;
        if duration > 0.0 {
            best = best.max(path / duration);
        }
    }
    best
}

impl TransitionSynthNode {
    fn synthesize(&mut self, out: &mut Emitter) -> Result<(), NodeError> {
        let db = self.db.clone();
        let hierarchy = match self.gestures.first() {
            Some(g) => {
                let stroke = db.strokes().get(g.stroke_id as usize).ok_or_else(|| mismatch(g))?;
                db.takes()[stroke.take].hierarchy.clone()
            }
            None => db.takes().first().map(|t| t.hierarchy.clone()).ok_or_else(|| NodeError::input("the gesture database is empty"))?,
        };
        let rig = Rig::new(&db, &hierarchy)?;
        let mut clips = Vec::with_capacity(self.gestures.len());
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
                return Err(NodeError::input(format!("take `{}`: the database kept no motion for its strokes", take.name)));
            }
            let (start_wrists, end_wrists) = stroke_endpoints(&rig.skeleton, take, stroke).unwrap_or(([f64::NAN; 6], [f64::NAN; 6]));
            requests.push((clips.len(), g.start as f64 / 1e6));
            clips.push(Clip {
                channels: &stroke.channels,
                fps: take.fps,
                frames: stroke.frames(),
                mean_speed: mean_wrist_speed(&stroke.wrists, take.fps),
                start_wrists,
                end_wrists,
            });
        }
        let options = PlanOptions {
            speed_ratio: self.params.speed_ratio,
            min_rest_s: self.params.min_rest_s,
            max_hold_s: self.params.max_hold_s,
            min_keep: self.params.min_keep,
            max_delay_s: self.params.max_delay_s,
        };
        let fps = self.params.fps;
        let frames = (self.duration * fps).ceil() as usize;
        let timeline = plan(&rig, &clips, &requests, frames as f64 / fps, options);
        let values = render(&rig, &clips, &timeline, fps, frames);
        let skeleton_text: Arc<str> = Arc::from(hierarchy.as_str());
        let nc = rig.num_channels().max(1);
        for (index, channels) in values.chunks_exact(nc).enumerate() {
            let time = (index as f64 / fps * 1e6).round() as Micros;
            let frame = MotionFrame { skeleton: skeleton_text.clone(), fps, index: index as u64, channels: channels.to_vec() };
            out.emit(0, time, frame);
        }
        // At their placed start: the plan keeps starts in order (anchors need not be, once a
        // crowded stroke is trimmed or delayed).
        for p in &timeline.placed {
            let mut g = self.gestures[p.request].clone();
            g.start = (p.start * 1e6).round() as Micros;
            g.end = (p.end * 1e6).round() as Micros;
            out.emit(1, g.start, g);
        }
        Ok(())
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
            (0, Payload::ChosenGesture(g)) => self.gestures.push(g),
            (1, Payload::Audio(block)) if block.sample_rate > 0 => {
                let end = (block.first_sample + block.frames() as u64) as f64 / block.sample_rate as f64;
                self.duration = self.duration.max(end);
            }
            _ => {}
        }
        Ok(())
    }

    fn finish(&mut self, out: &mut Emitter) -> Result<(), NodeError> {
        self.synthesize(out)
    }

    fn output_frontier(&self, _: Micros) -> Option<Micros> {
        Some(0)
    }
}
