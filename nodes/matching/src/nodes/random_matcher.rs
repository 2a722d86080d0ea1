//! `random_matcher`: the thesis's baselines (§7.3.1), parameter-agnostic. In `slots` timing it
//! fills each slot with a random stroke of fitting duration (experiment I, "unmatched"); in
//! `shuffled` timing it also scrambles the order of the slots' (duration, time to the next
//! slot) pairs, keeping realistic timings but breaking speech–gesture synchrony (experiment
//! II, "random"). Swapping it for `rank_matcher` is the whole difference between the graphs.

use ggflow_core::rng::SplitMix64;
use ggflow_core::{
    BuildContext, ElementType, Emitter, GestureSlot, Item, Micros, Node, NodeError, NodeKind, Payload, PortSpec, Ports,
    Rate,
};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::{candidate_range, chosen};
use crate::catalog::{Catalog, Restriction};
use crate::database;
use crate::rank::RankIndex;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema, Default)]
#[serde(rename_all = "snake_case")]
pub enum Timing {
    /// At the given slots (timed, unmatched).
    #[default]
    Slots,
    /// At the slots' timings in random order (untimed, unmatched); decides at the end.
    Shuffled,
}

#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct RandomMatcherParams {
    /// Gesture database file, or `default` for the embedded library.
    pub db: String,
    pub timing: Timing,
    /// Seed of the random choices (same seed, same output).
    pub seed: u64,
    /// Candidates fill at least this fraction of the slot window (as `rank_matcher`).
    #[schemars(range(min = 0.0, max = 1.0))]
    pub min_duration_ratio: f64,
    #[schemars(range(min = 1.0))]
    pub min_candidates: usize,
    /// Only strokes by this speaker / from this take (empty: any).
    pub speaker: String,
    pub take: String,
    #[schemars(range(min = 0.0, max = 1.0))]
    pub completion: f64,
}

impl Default for RandomMatcherParams {
    fn default() -> Self {
        RandomMatcherParams {
            db: database::DEFAULT.to_string(),
            timing: Timing::Slots,
            seed: 1,
            min_duration_ratio: 0.75,
            min_candidates: 10,
            speaker: String::new(),
            take: String::new(),
            completion: 0.55,
        }
    }
}

pub struct RandomMatcherNode {
    params: RandomMatcherParams,
    catalog: Catalog,
    index: RankIndex,
    rng: SplitMix64,
    held: Vec<GestureSlot>,
}

impl NodeKind for RandomMatcherNode {
    type Params = RandomMatcherParams;
    const KIND: &'static str = "random_matcher";
    const DOC: &'static str =
        "Baselines: random strokes of fitting duration at the slots (unmatched) or at shuffled slot timings (random).";

    fn ports(_: &Self::Params) -> Ports {
        Ports {
            inputs: vec![PortSpec::new(
                "params",
                ElementType::GestureParams,
                Rate::Irregular,
                "slots (the parameters are ignored)",
            )],
            outputs: vec![PortSpec::new(
                "gestures",
                ElementType::ChosenGestures,
                Rate::Irregular,
                "one stroke per slot",
            )],
        }
    }

    fn latency(p: &Self::Params) -> Micros {
        match p.timing {
            Timing::Slots => 0,
            Timing::Shuffled => ggflow_core::END,
        }
    }

    fn build(params: Self::Params, _: &BuildContext) -> Result<Self, NodeError> {
        let db = database::open(&params.db)?;
        let catalog = Catalog::new(db, &Restriction { speaker: params.speaker.clone(), take: params.take.clone() })?;
        let index = RankIndex::new(&catalog.values, &catalog.durations);
        Ok(RandomMatcherNode { rng: SplitMix64::new(params.seed), params, catalog, index, held: Vec::new() })
    }
}

impl RandomMatcherNode {
    fn fill(&mut self, time: Micros, slot: GestureSlot, out: &mut Emitter) {
        let window_s = slot.end.saturating_sub(slot.start) as f64 / 1e6;
        let range = candidate_range(&self.index, window_s, self.params.min_duration_ratio, self.params.min_candidates);
        let candidates = self.index.candidates(range);
        if candidates.is_empty() {
            return;
        }
        let local = candidates[self.rng.below(candidates.len())] as usize;
        out.emit(0, time, chosen(&self.catalog, local, slot, None, self.params.completion));
    }
}

impl Node for RandomMatcherNode {
    fn on_item(&mut self, _: usize, item: Item, out: &mut Emitter) -> Result<(), NodeError> {
        let Payload::GestureParams(p) = item.payload else { return Ok(()) };
        match self.params.timing {
            Timing::Slots => self.fill(item.time, p.slot, out),
            Timing::Shuffled => self.held.push(p.slot),
        }
        Ok(())
    }

    fn finish(&mut self, out: &mut Emitter) -> Result<(), NodeError> {
        if self.params.timing != Timing::Shuffled || self.held.is_empty() {
            return Ok(());
        }
        let slots = std::mem::take(&mut self.held);
        // (reach before the anchor, reach after it, time to the next anchor), shuffled together.
        let mut pairs: Vec<(Micros, Micros, Micros)> = slots
            .windows(2)
            .map(|w| {
                (
                    w[0].anchor.saturating_sub(w[0].start),
                    w[0].end.saturating_sub(w[0].anchor),
                    w[1].anchor.saturating_sub(w[0].anchor),
                )
            })
            .collect();
        for i in (1..pairs.len()).rev() {
            let j = self.rng.below(i + 1);
            pairs.swap(i, j);
        }
        let last = slots[slots.len() - 1].clone();
        let mut anchor = slots[0].anchor;
        let shapes = pairs.into_iter().chain(std::iter::once((
            last.anchor.saturating_sub(last.start),
            last.end.saturating_sub(last.anchor),
            0,
        )));
        for (before, after, gap) in shapes {
            let slot = GestureSlot { anchor, start: anchor.saturating_sub(before), end: anchor + after };
            self.fill(anchor, slot, out);
            anchor += gap;
        }
        Ok(())
    }

    fn output_frontier(&self, _: Micros) -> Option<Micros> {
        match self.params.timing {
            Timing::Slots => None,
            Timing::Shuffled => Some(0),
        }
    }
}
