//! The matching nodes (one file each).

pub mod random_matcher;
pub mod rank_matcher;

use std::sync::Arc;

use ggflow_core::{ChosenGesture, GestureParams, GestureSlot, Micros};

use crate::catalog::Catalog;
use crate::PARAM_NAMES_ARC;

/// Registers this family's node kinds (family `matching`).
pub fn register(registry: &mut ggflow_core::Registry) {
    registry.add::<rank_matcher::RankMatcherNode>("matching");
    registry.add::<random_matcher::RandomMatcherNode>("matching");
}

/// Where a stroke of `duration` goes in a slot: `completion` of it done at the anchor
/// (thesis §7.4: a stroke shorter than the window is realigned to be 55 % complete at the peak).
pub fn placement(slot: &GestureSlot, duration_s: f64, completion: f64) -> (Micros, Micros) {
    let duration = (duration_s * 1e6).round().max(1.0) as Micros;
    let before = (duration as f64 * completion).round() as Micros;
    let start = slot.anchor.saturating_sub(before);
    (start, start + duration)
}

/// The element describing stroke `local` of `catalog` placed for `slot`.
pub fn chosen(
    catalog: &Catalog,
    local: usize,
    slot: GestureSlot,
    predicted: Option<GestureParams>,
    completion: f64,
) -> ChosenGesture {
    let id = catalog.ids[local] as usize;
    let db = &catalog.db;
    let take = &db.takes()[db.strokes()[id].take];
    let (start, end) = placement(&slot, catalog.durations[local], completion);
    let values = &catalog.values[local];
    ChosenGesture {
        slot,
        stroke_id: id as u64,
        take: take.name.clone(),
        speaker: take.speaker.clone(),
        start,
        end,
        predicted,
        names: Arc::clone(&PARAM_NAMES_ARC),
        matched_left: values[..6].iter().map(|&v| v as f32).collect(),
        matched_right: values[6..].iter().map(|&v| v as f32).collect(),
    }
}

/// Candidates for a slot window of `window_s` seconds: strokes filling `min_ratio`–100 % of
/// it; when fewer than `min_candidates` qualify, the lower bound is dropped, and then the upper
/// bound is raised until enough do (a small database must still fill every slot; synthesis
/// shortens a stroke that then overlaps its neighbour).
pub fn candidate_range(
    index: &crate::rank::RankIndex,
    window_s: f64,
    min_ratio: f64,
    min_candidates: usize,
) -> std::ops::Range<usize> {
    let wanted = min_candidates.min(index.len()).max(1);
    let range = index.duration_range(window_s * min_ratio, window_s);
    if range.len() >= wanted {
        return range;
    }
    let mut hi = window_s.max(1e-3);
    loop {
        let range = index.duration_range(0.0, hi);
        if range.len() >= wanted || hi > 1e6 {
            return range;
        }
        hi *= 1.25;
    }
}
