//! `prosody_predictor`: the default gesture-parameter predictor (no training data needed):
//! loudness, pitch range and length of each slot's speech segment mapped monotonically to the
//! five parameters per hand (see [`crate::prosody`] for the mapping).
//!
//! Offline a slot waits for the speech of its whole segment. Live (`lookahead_ms` a number) a
//! slot arrives when it is decided, already past its peak, and is answered at once from the
//! speech heard up to then: the segment up to its end or up to the slot's arrival, whichever
//! is earlier. The loudness percentiles are over the speech heard before, in both modes.

use std::sync::Arc;

use ggflow_core::{
    BuildContext, ElementType, Emitter, GestureParams, GestureSlot, Item, Lookahead, Micros, Node, NodeError, NodeKind,
    Payload, PortSpec, Ports, Rate, END,
};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::prosody::{cues, parameters, voiced, LoudnessHistogram, ProsodyColumns};
use crate::window::SlotWindows;
use crate::PARAM_NAMES;

#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct ProsodyPredictorParams {
    /// Loudness column (openSMILE's `Loudness_sma3`, from `spectral_lld`).
    pub loudness_column: String,
    /// F0 column: Hz (`F0_Hz` from `praat_pitch`) or semitones (a name containing `semitone`,
    /// e.g. eGeMAPS' `F0semitoneFrom27.5Hz_sma3nz`); 0 = unvoiced.
    pub pitch_column: String,
    /// Unbounded (offline): each slot waits for its whole speech segment. A number (ms): live,
    /// a slot is answered when it arrives, from the speech heard so far.
    pub lookahead_ms: Lookahead,
}

impl Default for ProsodyPredictorParams {
    fn default() -> Self {
        ProsodyPredictorParams {
            loudness_column: "Loudness_sma3".into(),
            pitch_column: "F0_Hz".into(),
            lookahead_ms: Lookahead::Unbounded,
        }
    }
}

/// How much speech a live predictor keeps: more than any slot's segment reaches back.
const LIVE_HISTORY: Micros = 30_000_000;

pub struct ProsodyPredictorNode {
    params: ProsodyPredictorParams,
    windows: SlotWindows,
    columns: Option<ProsodyColumns>,
    /// The loudness of the voiced frames before `heard_until`.
    history: LoudnessHistogram,
    heard_until: Micros,
    names: Arc<[String]>,
    scratch: Vec<f32>,
}

impl NodeKind for ProsodyPredictorNode {
    type Params = ProsodyPredictorParams;
    const KIND: &'static str = "prosody_predictor";
    const DOC: &'static str =
        "Default parameter predictor: loudness, pitch range and length of a slot's speech mapped to the five gesture parameters.";

    fn ports(_: &Self::Params) -> Ports {
        Ports {
            inputs: vec![
                PortSpec::new(
                    "features",
                    ElementType::Features,
                    Rate::Hz(100.0),
                    "frames with the loudness and F0 columns",
                ),
                PortSpec::new("slots", ElementType::GestureSlots, Rate::Irregular, "gesture slots"),
            ],
            outputs: vec![PortSpec::new(
                "params",
                ElementType::GestureParams,
                Rate::Irregular,
                "normalised parameters per slot, at the slot's anchor",
            )],
        }
    }

    /// Offline, a slot's parameters are known once its segment has been heard: up to the
    /// longest slot. Live, a slot is answered at once.
    fn latency(p: &Self::Params) -> Micros {
        if p.lookahead_ms.is_bounded() {
            0
        } else {
            END
        }
    }

    fn check(p: &Self::Params) -> Vec<(&'static str, String)> {
        let mut problems = Vec::new();
        if p.loudness_column.is_empty() {
            problems.push(("loudness_column", "must name a column".to_string()));
        }
        if p.pitch_column.is_empty() {
            problems.push(("pitch_column", "must name a column".to_string()));
        }
        problems
    }

    fn build(params: Self::Params, _: &BuildContext) -> Result<Self, NodeError> {
        Ok(ProsodyPredictorNode {
            windows: if params.lookahead_ms.is_bounded() { SlotWindows::new(0) } else { SlotWindows::spilling(0) },
            params,
            columns: None,
            history: LoudnessHistogram::default(),
            heard_until: 0,
            names: PARAM_NAMES.iter().map(|s| s.to_string()).collect(),
            scratch: Vec::new(),
        })
    }
}

impl ProsodyPredictorNode {
    fn resolve_columns(&mut self, names: &[String]) -> Result<ProsodyColumns, NodeError> {
        let find = |name: &str| {
            names.iter().position(|c| c == name).ok_or_else(|| {
                NodeError::input(format!(
                    "prosody_predictor: no column `{name}` in the features (they have: {})",
                    names.join(", ")
                ))
            })
        };
        Ok(ProsodyColumns {
            loudness: find(&self.params.loudness_column)?,
            pitch: find(&self.params.pitch_column)?,
            pitch_in_semitones: self.params.pitch_column.to_ascii_lowercase().contains("semitone"),
        })
    }

    fn emit_ready(&mut self, frontier: Micros, out: &mut Emitter) -> Result<(), NodeError> {
        while let Some(slot) = self.windows.pop_ready(frontier) {
            let anchor = slot.anchor;
            let end = slot.end;
            self.answer(slot, end, anchor, out)?;
        }
        Ok(())
    }

    /// Moves the loudness history to the voiced frames before `until`, forwards or back.
    fn hear_until(&mut self, until: Micros) -> Result<(), NodeError> {
        let Some(columns) = &self.columns else { return Ok(()) };
        let (loudness, pitch) = (columns.loudness, columns.pitch);
        let (from, to) = (self.heard_until.min(until), self.heard_until.max(until));
        let frames = self.windows.window(from, to)?;
        let voiced_frames = frames.column(loudness).zip(frames.column(pitch)).filter(|&(_, p)| voiced(p));
        if until > self.heard_until {
            voiced_frames.for_each(|(loud, _)| self.history.push(loud));
        } else {
            voiced_frames.for_each(|(loud, _)| self.history.remove(loud));
        }
        self.heard_until = until;
        Ok(())
    }

    /// Emits the parameters of `slot` at `time` from its speech before `heard`.
    fn answer(&mut self, slot: GestureSlot, heard: Micros, time: Micros, out: &mut Emitter) -> Result<(), NodeError> {
        let values = match self.columns {
            Some(columns) => {
                // The loudness history up to the segment's end exactly, however late the
                // executor's frontier let the slot out.
                let end = slot.end.min(heard);
                self.hear_until(end)?;
                let segment = self.windows.window(slot.start, end)?;
                let duration_s = slot.end.saturating_sub(slot.start) as f64 / 1e6;
                parameters(cues(&segment, &columns, &self.history, duration_s, &mut self.scratch))
            }
            // No speech frames at all: middling gestures.
            None => [0.5; 12],
        };
        let params =
            GestureParams { slot, names: self.names.clone(), left: values[..6].to_vec(), right: values[6..].to_vec() };
        out.emit(0, time, params);
        Ok(())
    }
}

impl Node for ProsodyPredictorNode {
    fn on_item(&mut self, port: usize, item: Item, out: &mut Emitter) -> Result<(), NodeError> {
        match (port, item.payload) {
            (0, Payload::Features(frame)) => {
                if self.columns.is_none() {
                    self.columns = Some(self.resolve_columns(&frame.columns)?);
                }
                self.windows.push_frame(item.time, &frame)?;
                if self.params.lookahead_ms.is_bounded() {
                    // The history must have heard a frame before it is forgotten; a slot never
                    // reaches back that far.
                    let forget = item.time.saturating_sub(LIVE_HISTORY);
                    if self.heard_until < forget {
                        self.hear_until(forget)?;
                    }
                    self.windows.forget_before(forget);
                } else {
                    self.emit_ready(item.time, out)?;
                }
            }
            // Live: every frame before the slot's arrival has been delivered (inputs come in
            // time order), which is all the speech there is to hear.
            (1, Payload::GestureSlot(slot)) if self.params.lookahead_ms.is_bounded() => {
                self.answer(slot, item.time, item.time, out)?
            }
            (1, Payload::GestureSlot(slot)) => self.windows.push_slot(slot),
            _ => {}
        }
        Ok(())
    }

    fn on_frontier(&mut self, frontier: Micros, out: &mut Emitter) -> Result<(), NodeError> {
        self.emit_ready(frontier, out)
    }

    fn finish(&mut self, out: &mut Emitter) -> Result<(), NodeError> {
        self.emit_ready(END, out)
    }

    fn output_frontier(&self, input_frontier: Micros) -> Option<Micros> {
        Some(self.windows.output_frontier(input_frontier))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ggflow_core::{FeatureFrame, GestureSlot};

    #[test]
    fn one_params_element_per_slot_at_its_anchor() {
        let mut node =
            ProsodyPredictorNode::build(ProsodyPredictorParams::default(), &BuildContext::default()).unwrap();
        let mut out = Emitter::new(vec![ElementType::GestureParams]);
        let columns: Arc<[String]> = vec!["Loudness_sma3".to_string(), "F0_Hz".to_string()].into();
        node.on_item(1, Item::new(0, GestureSlot { anchor: 300_000, start: 0, end: 500_000 }), &mut out).unwrap();
        for k in 0..100u64 {
            let frame =
                FeatureFrame { columns: columns.clone(), values: vec![0.5 + k as f32 * 0.01, 120.0 + k as f32] };
            node.on_item(0, Item::new(k * 10_000, frame), &mut out).unwrap();
        }
        node.finish(&mut out).unwrap();
        let mut items = Vec::new();
        out.take(0, &mut items).unwrap();
        assert_eq!(items.len(), 1);
        assert_eq!(items[0].time, 300_000);
        let Payload::GestureParams(p) = &items[0].payload else { panic!("type") };
        assert_eq!((p.left.len(), p.right.len(), p.names.len()), (6, 6, 6));
        assert!(p.left.iter().all(|v| (0.0..=1.0).contains(v)));
    }

    #[test]
    fn a_missing_column_is_named() {
        let mut node =
            ProsodyPredictorNode::build(ProsodyPredictorParams::default(), &BuildContext::default()).unwrap();
        let mut out = Emitter::new(vec![ElementType::GestureParams]);
        let columns: Arc<[String]> = vec!["Loudness_sma3".to_string()].into();
        let err = node.on_item(0, Item::new(0, FeatureFrame { columns, values: vec![1.0] }), &mut out).unwrap_err();
        assert!(err.to_string().contains("F0_Hz"), "{err}");
    }
}
