//! `gesture_slots`: one gesture slot per pitch peak (thesis §7.4). The stroke is 55 % complete at
//! the peak and lasts at most twice the time to the nearest neighbouring peak (a lone peak:
//! `single_peak_duration_s`); its `start` is clamped at 0.
//!
//! Offline (`lookahead_ms` unbounded) a slot needs its later neighbour, so the node decides at
//! the end of its input and emits each slot at its anchor (peak) time. Live, a slot waits at
//! most its share of the lookahead ([`ggflow_core::GestureBudget::slots`], `W`) for the next peak
//! ([`LiveSlots`]) and is stamped when that wait ends, `anchor + W` (the slot's `anchor` keeps
//! the peak time): the stamp carries the wait, so the node's declared latency is 0 and the
//! predictor hears the speech up to the stamp (see [`ggflow_core::GestureBudget`]).

use ggflow_core::{
    BuildContext, ElementType, Emitter, GestureSlot, Item, Lookahead, Micros, Node, NodeError, NodeKind, Payload,
    PortSpec, Ports, Rate, END,
};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::slots::{slots_from_peaks, SlotOptions, DEFAULT_SINGLE_PEAK_DURATION_S, STROKE_COMPLETION_AT_PEAK};

/// Default cap of a live slot whose next peak did not come within the wait: twice the lone
/// peak's duration, i.e. what offline gives a peak whose nearest neighbour is at the thesis
/// speakers' mean gap (1.5 s). See docs/live.md for how often it matters.
pub const DEFAULT_MAX_SLOT_S: f64 = 2.0 * DEFAULT_SINGLE_PEAK_DURATION_S;

#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct GestureSlotsParams {
    /// Fraction of the stroke completed at the peak.
    #[schemars(range(min = 0.0, max = 1.0))]
    pub completion: f64,
    /// Maximum stroke duration (seconds) of a peak without neighbours (live: without a previous
    /// peak and without a next one within the wait).
    #[schemars(range(min = 0.01, max = 60.0))]
    pub single_peak_duration_s: f64,
    /// Unbounded (offline): decided at the end of the input, as the thesis. A number: live,
    /// with this node's share of the lookahead (ggflow_core::GestureBudget).
    pub lookahead_ms: Lookahead,
    /// Live: the longest maximum stroke duration (seconds) of a slot whose next peak did not
    /// come within the wait (it gets min(2 · gap to the previous peak, max_slot_s)).
    #[schemars(range(min = 0.01, max = 60.0))]
    pub max_slot_s: f64,
}

impl Default for GestureSlotsParams {
    fn default() -> Self {
        GestureSlotsParams {
            completion: STROKE_COMPLETION_AT_PEAK,
            single_peak_duration_s: DEFAULT_SINGLE_PEAK_DURATION_S,
            lookahead_ms: Lookahead::Unbounded,
            max_slot_s: DEFAULT_MAX_SLOT_S,
        }
    }
}

pub struct GestureSlotsNode {
    opts: SlotOptions,
    mode: Mode,
}

enum Mode {
    Offline { anchors: Vec<Micros> },
    Live(LiveSlots),
}

/// Live slots. A slot waits for its next peak at most `wait` (`W`):
///
/// - next peak at `t ≤ anchor + W`: `D = 2 · min(gap_prev, gap_next)` (no previous peak:
///   `2 · gap_next`), as offline;
/// - none by then (the next gap is known to be `> W`): `D = min(2 · gap_prev, max_slot_s)`,
///   or `single_peak_duration_s` without a previous peak.
///
/// The slot is decided as soon as its next peak arrives, or when the peaks' frontier passes
/// `anchor + W`, and stamped `anchor + W` either way (a stamp that does not depend on when the
/// decision happened). A peak that arrives later than `anchor + W` is not used for it,
/// whatever the batching, so the output depends only on the peak times; the end of the input
/// counts as "no next peak within the wait" for the same reason.
#[derive(Debug, Clone)]
pub struct LiveSlots {
    opts: SlotOptions,
    wait: Micros,
    max_slot_s: f64,
    /// The anchor before the pending one.
    previous: Option<Micros>,
    /// The anchor waiting for its next peak.
    pending: Option<Micros>,
}

impl LiveSlots {
    pub fn new(opts: SlotOptions, wait: Micros, max_slot_s: f64) -> Result<Self, NodeError> {
        slots_from_peaks(&[], &opts).map_err(NodeError::other)?;
        if !(max_slot_s.is_finite() && max_slot_s > 0.0) {
            return Err(NodeError::input(format!(
                "gesture_slots: max_slot_s must be finite and > 0, got {max_slot_s}"
            )));
        }
        Ok(LiveSlots { opts, wait, max_slot_s, previous: None, pending: None })
    }

    /// A peak at `t` (non-decreasing; a repeated time makes no new slot).
    pub fn peak(&mut self, t: Micros, out: &mut impl FnMut(Micros, GestureSlot)) {
        if self.pending == Some(t) || (self.pending.is_none() && self.previous == Some(t)) {
            return;
        }
        if let Some(anchor) = self.pending {
            let next = (t.saturating_sub(anchor) <= self.wait).then_some(t);
            self.decide(anchor, next, out);
        }
        self.pending = Some(t);
    }

    /// No peak earlier than `frontier` will come: a slot whose wait has passed is decided.
    pub fn frontier(&mut self, frontier: Micros, out: &mut impl FnMut(Micros, GestureSlot)) {
        if let Some(anchor) = self.pending {
            if frontier > anchor.saturating_add(self.wait) {
                self.decide(anchor, None, out);
            }
        }
    }

    /// The input ended: as a frontier past every wait.
    pub fn finish(&mut self, out: &mut impl FnMut(Micros, GestureSlot)) {
        if let Some(anchor) = self.pending {
            self.decide(anchor, None, out);
        }
    }

    /// The stamp of a slot anchored at `anchor`: the end of its wait.
    pub fn stamp(&self, anchor: Micros) -> Micros {
        anchor.saturating_add(self.wait)
    }

    /// The earliest stamp a slot may still be emitted at, given the input frontier: the
    /// pending slot's, else that of a peak at the frontier.
    pub fn earliest_stamp(&self, input_frontier: Micros) -> Micros {
        self.stamp(self.pending.unwrap_or(input_frontier))
    }

    fn decide(&mut self, anchor: Micros, next: Option<Micros>, out: &mut impl FnMut(Micros, GestureSlot)) {
        let s = |us: Micros| us as f64 / 1e6;
        // Gaps as `slots_from_peaks` computes them (difference of the times in seconds), so
        // that a slot decided as offline is offline's to the microsecond.
        let t = s(anchor);
        let stamp = self.stamp(anchor);
        let prev_gap = self.previous.map(|p| t - s(p));
        let next_gap = next.map(|n| s(n) - t);
        let d = match (prev_gap, next_gap) {
            (Some(l), Some(r)) => 2.0 * l.min(r),
            (None, Some(r)) => 2.0 * r,
            (Some(l), None) => (2.0 * l).min(self.max_slot_s),
            (None, None) => self.opts.single_peak_duration_s,
        };
        out(
            stamp,
            GestureSlot {
                anchor,
                start: to_micros(t - self.opts.completion * d),
                end: to_micros(t + (1.0 - self.opts.completion) * d),
            },
        );
        self.previous = Some(anchor);
        self.pending = None;
    }
}

impl NodeKind for GestureSlotsNode {
    type Params = GestureSlotsParams;
    const KIND: &'static str = "gesture_slots";
    const DOC: &'static str =
        "One gesture slot per pitch peak: stroke 55 % done at the peak, at most twice the time to the nearest peak; live, a slot waits its share of lookahead_ms for the next peak.";

    fn ports(_: &Self::Params) -> Ports {
        Ports {
            inputs: vec![PortSpec::new("peaks", ElementType::PitchPeaks, Rate::Irregular, "pitch peaks")],
            outputs: vec![PortSpec::new(
                "slots",
                ElementType::GestureSlots,
                Rate::Irregular,
                "one slot per peak, at the peak time",
            )],
        }
    }

    /// Offline: the end of the input. Live: 0, because a slot is stamped at the end of its
    /// wait (`anchor + W`), so everything still to come is stamped at or after the input
    /// frontier; the wait is carried by the stamps (downstream counts it, `transition_synth`).
    fn latency(params: &Self::Params) -> Micros {
        if params.lookahead_ms.is_bounded() {
            0
        } else {
            END
        }
    }

    fn check(params: &Self::Params) -> Vec<(&'static str, String)> {
        if params.max_slot_s.is_finite() && params.max_slot_s > 0.0 {
            Vec::new()
        } else {
            vec![("max_slot_s", "must be finite and > 0".to_string())]
        }
    }

    fn build(params: Self::Params, _: &BuildContext) -> Result<Self, NodeError> {
        let opts = SlotOptions { completion: params.completion, single_peak_duration_s: params.single_peak_duration_s };
        // Validate the options once (an empty peak list only checks them).
        slots_from_peaks(&[], &opts).map_err(NodeError::other)?;
        let mode = match params.lookahead_ms.budget() {
            None => Mode::Offline { anchors: Vec::new() },
            Some(b) => Mode::Live(LiveSlots::new(opts, b.slots, params.max_slot_s)?),
        };
        Ok(GestureSlotsNode { opts, mode })
    }
}

fn to_micros(s: f64) -> Micros {
    let us = (s * 1e6).round();
    if us <= 0.0 {
        0
    } else if us >= Micros::MAX as f64 {
        Micros::MAX
    } else {
        us as Micros
    }
}

fn emit_to(out: &mut Emitter) -> impl FnMut(Micros, GestureSlot) + '_ {
    |t, slot| out.emit(0, t, slot)
}

impl Node for GestureSlotsNode {
    fn on_item(&mut self, _: usize, item: Item, out: &mut Emitter) -> Result<(), NodeError> {
        let Payload::PitchPeak(_) = &item.payload else {
            return Ok(());
        };
        match &mut self.mode {
            Mode::Offline { anchors } => {
                // Two peaks at the same time make one slot.
                if anchors.last() != Some(&item.time) {
                    anchors.push(item.time);
                }
            }
            Mode::Live(live) => live.peak(item.time, &mut emit_to(out)),
        }
        Ok(())
    }

    fn on_frontier(&mut self, frontier: Micros, out: &mut Emitter) -> Result<(), NodeError> {
        if let Mode::Live(live) = &mut self.mode {
            live.frontier(frontier, &mut emit_to(out));
        }
        Ok(())
    }

    fn finish(&mut self, out: &mut Emitter) -> Result<(), NodeError> {
        let anchors = match &mut self.mode {
            Mode::Offline { anchors } => anchors,
            Mode::Live(live) => {
                live.finish(&mut emit_to(out));
                return Ok(());
            }
        };
        let times: Vec<f64> = anchors.iter().map(|&t| t as f64 / 1e6).collect();
        let slots =
            slots_from_peaks(&times, &self.opts).map_err(|e| NodeError::input(format!("gesture_slots: {e}")))?;
        for (&anchor, slot) in anchors.iter().zip(slots) {
            let gs = GestureSlot { anchor, start: to_micros(slot.start_s), end: to_micros(slot.end_s) };
            out.emit(0, anchor, gs);
        }
        Ok(())
    }

    fn output_frontier(&self, input_frontier: Micros) -> Option<Micros> {
        match &self.mode {
            Mode::Offline { .. } => Some(0),
            // The pending slot goes out at its stamp; with none, a slot can only come from a
            // peak not delivered yet, at or after the input frontier, stamped W later.
            Mode::Live(live) => Some(live.earliest_stamp(input_frontier)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ggflow_core::PitchPeak;

    #[test]
    fn slots_at_peak_times() {
        let mut node = GestureSlotsNode::build(GestureSlotsParams::default(), &BuildContext::default()).unwrap();
        let mut out = Emitter::new(vec![ElementType::GestureSlots]);
        for t in [1_000_000u64, 2_000_000, 2_000_000, 4_000_000] {
            node.on_item(0, Item::new(t, PitchPeak { value: 1.0, prominence: 1.0 }), &mut out).unwrap();
        }
        node.finish(&mut out).unwrap();
        let mut items = Vec::new();
        out.take(0, &mut items).unwrap();
        let got: Vec<(Micros, Micros, Micros)> = items
            .iter()
            .map(|i| match &i.payload {
                Payload::GestureSlot(s) => (s.start, s.anchor, s.end),
                _ => panic!("type"),
            })
            .collect();
        // D = 2 s, 2 s, 4 s; the first start (−0.1 s) is clamped at 0.
        assert_eq!(
            got,
            vec![(0, 1_000_000, 1_900_000), (900_000, 2_000_000, 2_900_000), (1_800_000, 4_000_000, 5_800_000)]
        );
        assert_eq!(items.iter().map(|i| i.time).collect::<Vec<_>>(), vec![1_000_000, 2_000_000, 4_000_000]);
    }

    #[test]
    fn bad_params_fail_to_build() {
        let p = GestureSlotsParams { completion: 2.0, ..Default::default() };
        assert!(GestureSlotsNode::build(p, &BuildContext::default()).is_err());
    }
}
