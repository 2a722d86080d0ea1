//! `gesture_slots`: one gesture slot per pitch peak (SPEC §3). The stroke is 55 % complete at
//! the peak and lasts at most twice the time to the nearest neighbouring peak (a lone peak:
//! `single_peak_duration_s`). A slot needs its later neighbour, so the node decides at the end
//! of its input. Each slot is emitted at its anchor (peak) time; its `start` is clamped at 0.

use ggflow_core::{
    BuildContext, ElementType, Emitter, GestureSlot, Item, Micros, Node, NodeError, NodeKind,
    Payload, PortSpec, Ports, Rate, END,
};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::slots::{
    slots_from_peaks, SlotOptions, DEFAULT_SINGLE_PEAK_DURATION_S, STROKE_COMPLETION_AT_PEAK,
};

#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct GestureSlotsParams {
    /// Fraction of the stroke completed at the peak.
    #[schemars(range(min = 0.0, max = 1.0))]
    pub completion: f64,
    /// Maximum stroke duration (seconds) of a peak without neighbours.
    #[schemars(range(min = 0.01, max = 60.0))]
    pub single_peak_duration_s: f64,
}

impl Default for GestureSlotsParams {
    fn default() -> Self {
        GestureSlotsParams {
            completion: STROKE_COMPLETION_AT_PEAK,
            single_peak_duration_s: DEFAULT_SINGLE_PEAK_DURATION_S,
        }
    }
}

pub struct GestureSlotsNode {
    opts: SlotOptions,
    anchors: Vec<Micros>,
}

impl NodeKind for GestureSlotsNode {
    type Params = GestureSlotsParams;
    const KIND: &'static str = "gesture_slots";
    const DOC: &'static str =
        "One gesture slot per pitch peak: stroke 55 % done at the peak, at most twice the time to the nearest peak.";

    fn ports(_: &Self::Params) -> Ports {
        Ports {
            inputs: vec![PortSpec::new(
                "peaks",
                ElementType::PitchPeaks,
                Rate::Irregular,
                "pitch peaks",
            )],
            outputs: vec![PortSpec::new(
                "slots",
                ElementType::GestureSlots,
                Rate::Irregular,
                "one slot per peak, at the peak time",
            )],
        }
    }

    fn latency(_: &Self::Params) -> Micros {
        END
    }

    fn build(params: Self::Params, _: &BuildContext) -> Result<Self, NodeError> {
        let opts = SlotOptions {
            completion: params.completion,
            single_peak_duration_s: params.single_peak_duration_s,
        };
        // Validate the options once (an empty peak list only checks them).
        slots_from_peaks(&[], &opts).map_err(NodeError::other)?;
        Ok(GestureSlotsNode {
            opts,
            anchors: Vec::new(),
        })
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

impl Node for GestureSlotsNode {
    fn on_item(&mut self, _: usize, item: Item, _: &mut Emitter) -> Result<(), NodeError> {
        let Payload::PitchPeak(_) = &item.payload else {
            return Ok(());
        };
        // Two peaks at the same time make one slot.
        if self.anchors.last() != Some(&item.time) {
            self.anchors.push(item.time);
        }
        Ok(())
    }

    fn finish(&mut self, out: &mut Emitter) -> Result<(), NodeError> {
        let times: Vec<f64> = self.anchors.iter().map(|&t| t as f64 / 1e6).collect();
        let slots = slots_from_peaks(&times, &self.opts)
            .map_err(|e| NodeError::input(format!("gesture_slots: {e}")))?;
        for (&anchor, slot) in self.anchors.iter().zip(slots) {
            let gs = GestureSlot {
                anchor,
                start: to_micros(slot.start_s),
                end: to_micros(slot.end_s),
            };
            out.emit(0, anchor, gs);
        }
        Ok(())
    }

    fn output_frontier(&self, _: Micros) -> Option<Micros> {
        Some(0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ggflow_core::PitchPeak;

    #[test]
    fn slots_at_peak_times() {
        let mut node =
            GestureSlotsNode::build(GestureSlotsParams::default(), &BuildContext::default())
                .unwrap();
        let mut out = Emitter::new(vec![ElementType::GestureSlots]);
        for t in [1_000_000u64, 2_000_000, 2_000_000, 4_000_000] {
            node.on_item(
                0,
                Item::new(
                    t,
                    PitchPeak {
                        value: 1.0,
                        prominence: 1.0,
                    },
                ),
                &mut out,
            )
            .unwrap();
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
            vec![
                (0, 1_000_000, 1_900_000),
                (900_000, 2_000_000, 2_900_000),
                (1_800_000, 4_000_000, 5_800_000)
            ]
        );
        assert_eq!(
            items.iter().map(|i| i.time).collect::<Vec<_>>(),
            vec![1_000_000, 2_000_000, 4_000_000]
        );
    }

    #[test]
    fn bad_params_fail_to_build() {
        let p = GestureSlotsParams {
            completion: 2.0,
            ..Default::default()
        };
        assert!(GestureSlotsNode::build(p, &BuildContext::default()).is_err());
    }
}
