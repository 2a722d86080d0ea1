//! `learned_predictor`: the network of thesis Fig. 6.1 (trained with `ggflow train`) predicts
//! each slot's five parameters per hand from the GeMAPS frames over the slot ±1 s.
//!
//! Live (`lookahead_ms` a number) a slot arrives when it is decided, past its peak, and is
//! answered at once from the frames heard by then: the context window is cut at the slot's
//! arrival (the network pools over time, so a shorter window is still a valid input).

use std::sync::Arc;

use ggflow_core::{
    BuildContext, ElementType, Emitter, GestureParams, GestureSlot, Item, Lookahead, Micros, Node, NodeError, NodeKind,
    Payload, PortSpec, Ports, Rate, END,
};
use ggflow_param_model::ParamModel;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::window::SlotWindows;
use crate::PARAM_NAMES;

#[derive(Debug, Clone, Default, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct LearnedPredictorParams {
    /// The model file written by `ggflow train` (safetensors).
    pub model: String,
    /// Unbounded (offline): each slot waits for its speech ±1 s. A number (ms): live, a slot is
    /// answered when it arrives, from the speech heard so far.
    pub lookahead_ms: Lookahead,
}

pub struct LearnedPredictorNode {
    model: ParamModel,
    windows: SlotWindows,
    names: Arc<[String]>,
    live: bool,
}

/// How much speech a live predictor keeps: more than any slot's context reaches back.
const LIVE_HISTORY: Micros = 30_000_000;

/// Speech context on each side of the slot (thesis §6.3: the stroke ±1 s).
const CONTEXT_US: Micros = 1_000_000;

impl NodeKind for LearnedPredictorNode {
    type Params = LearnedPredictorParams;
    const KIND: &'static str = "learned_predictor";
    const DOC: &'static str =
        "Thesis Fig. 6.1 network: GeMAPS frames over the slot ±1 s → the five gesture parameters per hand.";

    fn ports(_: &Self::Params) -> Ports {
        Ports {
            inputs: vec![
                PortSpec::new("features", ElementType::Features, Rate::Hz(100.0), "GeMAPS (or eGeMAPS) frames"),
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

    fn latency(p: &Self::Params) -> Micros {
        if p.lookahead_ms.is_bounded() {
            0
        } else {
            END
        }
    }

    fn build(params: Self::Params, _: &BuildContext) -> Result<Self, NodeError> {
        if params.model.is_empty() {
            return Err(NodeError::input("learned_predictor: `model` must name a model file from `ggflow train`"));
        }
        let model = ParamModel::load(&params.model).map_err(NodeError::other)?;
        Ok(LearnedPredictorNode {
            model,
            windows: if params.lookahead_ms.is_bounded() {
                SlotWindows::new(CONTEXT_US)
            } else {
                SlotWindows::spilling(CONTEXT_US)
            },
            names: PARAM_NAMES.iter().map(|s| s.to_string()).collect(),
            live: params.lookahead_ms.is_bounded(),
        })
    }
}

impl LearnedPredictorNode {
    fn emit_ready(&mut self, frontier: Micros, out: &mut Emitter) -> Result<(), NodeError> {
        while let Some(slot) = self.windows.pop_ready(frontier) {
            let anchor = slot.anchor;
            self.answer(slot, END, anchor, out)?;
        }
        Ok(())
    }

    /// Emits the parameters of `slot` at `time` from its context window's frames before `heard`.
    fn answer(&mut self, slot: GestureSlot, heard: Micros, time: Micros, out: &mut Emitter) -> Result<(), NodeError> {
        let start = slot.start.saturating_sub(CONTEXT_US);
        let end = slot.end.saturating_add(CONTEXT_US).min(heard);
        let window = self.windows.window(start, end)?;
        let duration_s = slot.end.saturating_sub(slot.start) as f64 / 1e6;
        let values = if window.rows() == 0 {
            [f32::NAN; 12]
        } else {
            self.model.predict(window.columns, window.values, duration_s).map_err(NodeError::other)?
        };
        out.emit(
            0,
            time,
            GestureParams { slot, names: self.names.clone(), left: values[..6].to_vec(), right: values[6..].to_vec() },
        );
        Ok(())
    }
}

impl Node for LearnedPredictorNode {
    fn on_item(&mut self, port: usize, item: Item, out: &mut Emitter) -> Result<(), NodeError> {
        match (port, item.payload) {
            (0, Payload::Features(frame)) => {
                self.windows.push_frame(item.time, &frame)?;
                if self.live {
                    self.windows.forget_before(item.time.saturating_sub(LIVE_HISTORY));
                } else {
                    self.emit_ready(item.time, out)?;
                }
            }
            // Live: every frame before the slot's arrival has been delivered.
            (1, Payload::GestureSlot(slot)) if self.live => self.answer(slot, item.time, item.time, out)?,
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
