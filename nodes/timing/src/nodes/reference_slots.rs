//! `reference_slots`: gesture slots from a reference instead of speech (thesis §7.2 used the
//! ground-truth stroke timings): the strokes of a mocap take found by the kinematic segmenter
//! (`.bvh`), or the stroke intervals of a label file (ELAN `.eaf`, or a CSV of
//! `start,end,label`; rows labelled as strokes, or every row when none is). Each stroke becomes
//! one slot spanning it, anchored where it is `completion` done, so a matched stroke of the
//! same length lands exactly on it.
//!
//! It takes the place of `gesture_slots` in a graph: its `peaks` input may stay connected and
//! is ignored, so a ground-truth-timing graph differs from the speech-timed one by this node.

use std::path::Path;

use ggflow_core::{
    BuildContext, ElementType, Emitter, GestureSlot, Item, Micros, Node, NodeError, NodeKind, PortSpec, Ports, Rate,
    END,
};
use ggflow_motion::segment::{segment, SegmenterParams};
use ggflow_motion::skeleton::{detect, RolePositions, SkeletonMap};
use ggflow_motion::Bvh;
use ggflow_phases::labels::{read_intervals, Phase};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct ReferenceSlotsParams {
    /// A BVH take (segmented kinematically) or a label file (`.eaf`, `.csv`).
    pub path: String,
    /// ELAN tier holding the phases (needed when the file has several).
    pub tier: String,
    /// A skeleton map file (RON) for a BVH take of a skeleton the built-in maps do not know,
    /// detected along with them (tried first); empty = the built-in maps only.
    pub skeleton_map: String,
    /// Fraction of the stroke done at the slot's anchor.
    #[schemars(range(min = 0.0, max = 1.0))]
    pub completion: f64,
}

impl Default for ReferenceSlotsParams {
    fn default() -> Self {
        ReferenceSlotsParams {
            path: String::new(),
            tier: String::new(),
            skeleton_map: String::new(),
            completion: crate::slots::STROKE_COMPLETION_AT_PEAK,
        }
    }
}

pub struct ReferenceSlotsNode {
    slots: Vec<GestureSlot>,
}

fn micros(s: f64) -> Micros {
    (s.max(0.0) * 1e6).round() as Micros
}

/// Stroke intervals (s) of the reference; a BVH's skeleton is detected among `skeleton_map`
/// (when given) and the built-in maps.
pub fn reference_strokes(
    path: &Path,
    tier: Option<&str>,
    skeleton_map: Option<&Path>,
) -> Result<Vec<(f64, f64)>, NodeError> {
    let is_bvh = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("bvh"));
    if is_bvh {
        let bvh = Bvh::read(path).map_err(NodeError::other)?;
        let maps = SkeletonMap::builtin_and(skeleton_map).map_err(NodeError::other)?;
        let (map, skeleton) = detect(&bvh, &maps).map_err(NodeError::other)?;
        let (roles, _) = RolePositions::from_bvh(&bvh, &skeleton, map.units).map_err(NodeError::other)?;
        let fps = bvh.fps();
        let found =
            segment(roles.left.wrist.as_deref(), roles.right.wrist.as_deref(), fps, &SegmenterParams::default());
        return Ok(found.strokes.iter().map(|s| (s.start as f64 / fps, s.end as f64 / fps)).collect());
    }
    let intervals = read_intervals(path, tier).map_err(NodeError::other)?;
    let labelled = intervals.iter().any(|i| Phase::parse(&i.label).is_some());
    let mut strokes: Vec<(f64, f64)> = intervals
        .iter()
        .filter(|i| !labelled || Phase::parse(&i.label) == Some(Phase::Stroke))
        .map(|i| (i.start, i.end))
        .collect();
    strokes.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok(strokes)
}

impl NodeKind for ReferenceSlotsNode {
    type Params = ReferenceSlotsParams;
    const KIND: &'static str = "reference_slots";
    const DOC: &'static str =
        "Gesture slots at the strokes of a reference take (BVH, segmented) or of a label file (ELAN, CSV).";

    fn ports(_: &Self::Params) -> Ports {
        Ports {
            inputs: vec![PortSpec::new(
                "peaks",
                ElementType::PitchPeaks,
                Rate::Irregular,
                "ignored (lets the node replace gesture_slots)",
            )
            .optional()],
            outputs: vec![PortSpec::new(
                "slots",
                ElementType::GestureSlots,
                Rate::Irregular,
                "one slot per reference stroke",
            )],
        }
    }

    fn latency(_: &Self::Params) -> Micros {
        END
    }

    fn build(params: Self::Params, _: &BuildContext) -> Result<Self, NodeError> {
        if params.path.is_empty() {
            return Err(NodeError::input("reference_slots: `path` must name a BVH take or a label file"));
        }
        let tier = (!params.tier.is_empty()).then_some(params.tier.as_str());
        let map = (!params.skeleton_map.is_empty()).then(|| Path::new(&params.skeleton_map));
        let strokes = reference_strokes(Path::new(&params.path), tier, map)?;
        let mut slots = Vec::with_capacity(strokes.len());
        for (start, end) in strokes {
            if !(start.is_finite() && end.is_finite() && end > start) {
                return Err(NodeError::input(format!("{}: stroke {start}..{end} s is not an interval", params.path)));
            }
            let anchor = start + params.completion * (end - start);
            slots.push(GestureSlot { anchor: micros(anchor), start: micros(start), end: micros(end) });
        }
        Ok(ReferenceSlotsNode { slots })
    }
}

impl Node for ReferenceSlotsNode {
    fn on_item(&mut self, _: usize, _: Item, _: &mut Emitter) -> Result<(), NodeError> {
        Ok(())
    }

    fn finish(&mut self, out: &mut Emitter) -> Result<(), NodeError> {
        for slot in std::mem::take(&mut self.slots) {
            let anchor = slot.anchor;
            out.emit(0, anchor, slot);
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

    #[test]
    fn stroke_rows_of_a_label_file_become_slots() {
        let dir = std::env::temp_dir().join(format!("ggflow-reference-slots-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("labels.csv");
        std::fs::write(&path, "start,end,label\n0.5,1.0,preparation\n1.0,2.0,stroke\n3.0,3.4,Stroke\n").unwrap();
        let params = ReferenceSlotsParams { path: path.display().to_string(), ..Default::default() };
        let mut node = ReferenceSlotsNode::build(params, &BuildContext::default()).unwrap();
        let mut out = Emitter::new(vec![ElementType::GestureSlots]);
        node.finish(&mut out).unwrap();
        let mut items = Vec::new();
        out.take(0, &mut items).unwrap();
        let slots: Vec<GestureSlot> = items
            .into_iter()
            .map(|i| match i.payload {
                ggflow_core::Payload::GestureSlot(s) => s,
                _ => panic!("type"),
            })
            .collect();
        assert_eq!(
            slots,
            vec![
                GestureSlot { anchor: 1_550_000, start: 1_000_000, end: 2_000_000 },
                GestureSlot { anchor: 3_220_000, start: 3_000_000, end: 3_400_000 },
            ]
        );
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_missing_file_is_named() {
        let params = ReferenceSlotsParams { path: "/no/such/take.bvh".into(), ..Default::default() };
        let err = ReferenceSlotsNode::build(params, &BuildContext::default()).err().expect("error");
        assert!(err.to_string().contains("/no/such/take.bvh"), "{err}");
    }
}
