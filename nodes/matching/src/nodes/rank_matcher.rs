//! `rank_matcher`: the thesis's database matching (§7.2). Per slot: weighted parameter ranks
//! among the strokes of similar duration, the ten best, then the best of those that the
//! previous gesture's wrists can reach at a realistic speed in the time between them.

use ggflow_core::{
    BuildContext, ElementType, Emitter, GestureBudget, Item, Lookahead, Micros, Node, NodeError, NodeKind, Payload,
    PortSpec, Ports, Rate,
};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::{candidate_range, chosen, placement};
use crate::catalog::{Catalog, Restriction};
use crate::database;
use crate::rank::{column_weights, RankIndex, Scratch, Weights, WEIGHTS_MOTION_TIMING, WEIGHTS_SPEECH_TIMING};

/// The built-in weight sets of thesis §7.2 and §7.4.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema, Default)]
#[serde(rename_all = "snake_case")]
pub enum WeightSet {
    /// Timings from speech (§7.4): velocity 0.6, acceleration 0.8, size 1.1, swivel 1.3, hand 1.
    #[default]
    Speech,
    /// Timings from motion (§7.2): velocity 0.6, acceleration 0.8, size 2, swivel 1.5, hand 1.
    Motion,
}

#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct RankMatcherParams {
    /// Gesture database file, or `default` for the embedded library.
    pub db: String,
    /// Built-in weights.
    pub weight_set: WeightSet,
    /// Own weights instead (velocity, initial acceleration, path length, major axis length,
    /// arm swivel, hand opening); size's thesis weight is split over its two measures.
    pub weights: Option<[f64; 6]>,
    /// Candidates fill at least this fraction of the slot window (and at most all of it).
    #[schemars(range(min = 0.0, max = 1.0))]
    pub min_duration_ratio: f64,
    /// Relax the duration constraint when fewer strokes than this qualify.
    #[schemars(range(min = 1.0))]
    pub min_candidates: usize,
    /// How many of the best-ranked strokes are considered for the transition (thesis: 10).
    #[schemars(range(min = 1.0))]
    pub top: usize,
    /// Fastest realistic wrist speed (m/s) between the previous stroke's end and the next
    /// one's start.
    #[schemars(range(min = 0.01))]
    pub max_transition_speed: f64,
    /// Style: scales the predicted velocity, acceleration and size (above 1: larger, livelier
    /// gestures, e.g. an extraverted character; clipped to the database's range).
    #[schemars(range(min = 0.0, max = 10.0))]
    pub scale: f64,
    /// Only strokes by this speaker (empty: any).
    pub speaker: String,
    /// Only strokes from this take (empty: any).
    pub take: String,
    /// Fraction of the stroke done at the slot's anchor.
    #[schemars(range(min = 0.0, max = 1.0))]
    pub completion: f64,
    /// Unbounded (offline): any stroke. A number (ms): live, only strokes that fit the time
    /// still ahead of the output clock when the slot is decided (the budget's `reach`, less a
    /// preparation), the synthesis cutting at most `1 − min_keep` of their beginning.
    pub lookahead_ms: Lookahead,
    /// Live: the share of a stroke the synthesis must keep (as `transition_synth`'s `min_keep`).
    #[schemars(range(min = 0.1, max = 1.0))]
    pub min_keep: f64,
}

impl Default for RankMatcherParams {
    fn default() -> Self {
        RankMatcherParams {
            db: database::DEFAULT.to_string(),
            weight_set: WeightSet::Speech,
            weights: None,
            min_duration_ratio: 0.75,
            min_candidates: 10,
            top: 10,
            max_transition_speed: 1.5,
            scale: 1.0,
            speaker: String::new(),
            take: String::new(),
            completion: 0.55,
            lookahead_ms: Lookahead::Unbounded,
            min_keep: 0.6,
        }
    }
}

pub struct RankMatcherNode {
    params: RankMatcherParams,
    catalog: Catalog,
    index: RankIndex,
    weights: [f64; 12],
    scratch: Scratch,
    best: Vec<(f64, u32)>,
    /// The previous choice: its stroke and placed end.
    previous: Option<(usize, Micros)>,
    /// Live: the longest stroke that fits the lookahead (s).
    longest: f64,
    /// Live: slots seen, and those no stroke fitted.
    slots: usize,
    unfitted: usize,
}

/// The longest stroke whose kept part before the anchor fits in `reach` after a preparation:
/// `(completion − (1 − min_keep)) · d ≤ reach − preparation`.
pub fn longest_live_stroke(budget: &GestureBudget, completion: f64, min_keep: f64) -> f64 {
    let room = (budget.reach.saturating_sub(GestureBudget::MIN_PREPARATION)) as f64 / 1e6;
    let before = completion - (1.0 - min_keep);
    if before <= 1e-9 {
        f64::INFINITY
    } else {
        room / before
    }
}

impl NodeKind for RankMatcherNode {
    type Params = RankMatcherParams;
    const KIND: &'static str = "rank_matcher";
    const DOC: &'static str =
        "Thesis §7.2 matching: weighted parameter ranks among strokes of similar duration, best 10, realistic transition.";

    fn ports(_: &Self::Params) -> Ports {
        Ports {
            inputs: vec![PortSpec::new(
                "params",
                ElementType::GestureParams,
                Rate::Irregular,
                "predicted parameters per slot",
            )],
            outputs: vec![PortSpec::new(
                "gestures",
                ElementType::ChosenGestures,
                Rate::Irregular,
                "one stroke per slot",
            )],
        }
    }

    fn latency(_: &Self::Params) -> Micros {
        0
    }

    fn check(p: &Self::Params) -> Vec<(&'static str, String)> {
        let mut problems = Vec::new();
        if let Some(w) = &p.weights {
            if w.iter().any(|v| !v.is_finite() || *v < 0.0) {
                problems.push(("weights", "must be finite and not negative".to_string()));
            }
        }
        problems
    }

    fn build(params: Self::Params, _: &BuildContext) -> Result<Self, NodeError> {
        let db = database::open(&params.db)?;
        let catalog = Catalog::new(db, &Restriction { speaker: params.speaker.clone(), take: params.take.clone() })?;
        let index = RankIndex::new(&catalog.values, &catalog.durations);
        let weights: Weights = params.weights.unwrap_or(match params.weight_set {
            WeightSet::Speech => WEIGHTS_SPEECH_TIMING,
            WeightSet::Motion => WEIGHTS_MOTION_TIMING,
        });
        let longest = params
            .lookahead_ms
            .budget()
            .map_or(f64::INFINITY, |b| longest_live_stroke(&b, params.completion, params.min_keep));
        Ok(RankMatcherNode {
            weights: column_weights(&weights),
            params,
            catalog,
            index,
            scratch: Scratch::default(),
            best: Vec::new(),
            previous: None,
            longest,
            slots: 0,
            unfitted: 0,
        })
    }
}

/// The predicted parameters as the 12 query values (left then right), scaled for style.
fn query(left: &[f32], right: &[f32], scale: f64) -> [f64; 12] {
    std::array::from_fn(|c| {
        let v = if c < 6 { left.get(c) } else { right.get(c - 6) }.copied().map_or(f64::NAN, f64::from);
        // Velocity, acceleration and the two size measures grow with the style scale.
        if c % 6 < 4 {
            (v * scale).clamp(0.0, 1.0)
        } else {
            v
        }
    })
}

impl Node for RankMatcherNode {
    fn on_item(&mut self, _: usize, item: Item, out: &mut Emitter) -> Result<(), NodeError> {
        let Payload::GestureParams(predicted) = item.payload else { return Ok(()) };
        let slot = predicted.slot.clone();
        let window_s = slot.end.saturating_sub(slot.start) as f64 / 1e6;
        let q = query(&predicted.left, &predicted.right, self.params.scale);
        let range = if self.longest.is_finite() {
            let range = candidate_range(
                &self.index,
                window_s.min(self.longest),
                self.params.min_duration_ratio,
                self.params.min_candidates,
            );
            // Strokes that cannot be placed in time are never candidates: none left, no gesture.
            range.start..range.end.min(self.index.duration_range(0.0, self.longest).end)
        } else {
            candidate_range(&self.index, window_s, self.params.min_duration_ratio, self.params.min_candidates)
        };
        self.slots += 1;
        if range.is_empty() {
            self.unfitted += 1;
            return Ok(());
        }
        self.index.top_k(&q, &self.weights, range, self.params.top, &mut self.scratch, &mut self.best);
        let Some(&(_, first)) = self.best.first() else { return Ok(()) };
        let mut pick = first as usize;
        if let Some((previous, previous_end)) = self.previous {
            // The first of the best that is reachable at a realistic speed, else the easiest.
            let mut easiest = (f64::INFINITY, pick);
            for &(_, local) in &self.best {
                let local = local as usize;
                let (start, _) = placement(&slot, self.catalog.durations[local], self.params.completion);
                let available = start.saturating_sub(previous_end) as f64 / 1e6;
                let speed = self.catalog.transition_distance(previous, local) / available.max(1e-3);
                if speed <= self.params.max_transition_speed {
                    easiest = (speed, local);
                    break;
                }
                if speed < easiest.0 {
                    easiest = (speed, local);
                }
            }
            pick = easiest.1;
        }
        let gesture = chosen(&self.catalog, pick, slot, Some(predicted), self.params.completion);
        self.previous = Some((pick, gesture.end));
        out.emit(0, item.time, gesture);
        Ok(())
    }

    fn finish(&mut self, _: &mut Emitter) -> Result<(), NodeError> {
        if self.longest.is_finite() && self.unfitted > 0 {
            eprintln!(
                "rank_matcher: {} of {} slots had no stroke short enough for the lookahead (strokes up to {:.2} s fit)",
                self.unfitted, self.slots, self.longest
            );
        }
        Ok(())
    }
}
