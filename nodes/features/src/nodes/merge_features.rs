//! `merge_features`: joins two feature streams row by row (same timestamps), columns of `a` first.

use std::collections::VecDeque;
use std::sync::Arc;

use ggflow_core::{
    BuildContext, ElementType, Emitter, FeatureFrame, Item, Micros, Node, NodeError, NodeKind, Payload, PortSpec,
    Ports, Rate,
};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Default, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct MergeFeaturesParams {
    /// Output columns to keep, in this order (empty: all, `a`'s then `b`'s).
    pub columns: Vec<String>,
}

pub struct MergeFeaturesNode {
    select: Vec<String>,
    pending: [VecDeque<Item>; 2],
    layout: Option<(Arc<[String]>, Vec<usize>)>,
}

impl NodeKind for MergeFeaturesNode {
    type Params = MergeFeaturesParams;
    const KIND: &'static str = "merge_features";
    const DOC: &'static str =
        "Joins two feature streams on equal frame times (a row missing from either input is dropped).";

    fn ports(_: &Self::Params) -> Ports {
        let port = |n| PortSpec::new(n, ElementType::Features, Rate::AsInput, "feature rows");
        Ports { inputs: vec![port("a"), port("b")], outputs: vec![port("features")] }
    }

    fn latency(_: &Self::Params) -> Micros {
        0
    }

    fn build(params: Self::Params, _: &BuildContext) -> Result<Self, NodeError> {
        Ok(MergeFeaturesNode { select: params.columns, pending: Default::default(), layout: None })
    }
}

impl MergeFeaturesNode {
    fn join(&mut self, out: &mut Emitter) -> Result<(), NodeError> {
        loop {
            let inputs = [0usize, 1];
            if inputs.iter().any(|&p| self.pending[p].is_empty()) {
                return Ok(());
            }
            let newest = inputs.iter().filter_map(|&p| self.pending[p].front().map(|i| i.time)).max().unwrap_or(0);
            // Rows older than the newest head can no longer be matched: drop them.
            let mut dropped = false;
            for &p in &inputs {
                while self.pending[p].front().is_some_and(|i| i.time < newest) {
                    self.pending[p].pop_front();
                    dropped = true;
                }
            }
            if dropped {
                continue;
            }
            let rows: [Option<FeatureFrame>; 2] =
                inputs.map(|p| match self.pending[p].pop_front().map(|i| i.payload) {
                    Some(Payload::Features(f)) => Some(f),
                    _ => None,
                });
            let rows = rows.iter().flatten();
            if self.layout.is_none() {
                let all: Vec<String> = rows.clone().flat_map(|r| r.columns.iter().cloned()).collect();
                let picks: Vec<usize> = if self.select.is_empty() {
                    (0..all.len()).collect()
                } else {
                    self.select
                        .iter()
                        .map(|c| {
                            all.iter()
                                .position(|a| a == c)
                                .ok_or_else(|| NodeError::input(format!("no input has a column `{c}`")))
                        })
                        .collect::<Result<_, _>>()?
                };
                let names: Vec<String> = picks.iter().map(|&i| all[i].clone()).collect();
                self.layout = Some((names.into(), picks));
            }
            let Some((columns, picks)) = &self.layout else { return Ok(()) };
            // column `i` of the rows side by side
            let value = |mut i: usize| {
                for r in rows.clone() {
                    match r.values.get(i) {
                        Some(&v) => return v,
                        None => i -= r.values.len(),
                    }
                }
                f32::NAN
            };
            let values = picks.iter().map(|&i| value(i)).collect();
            out.emit(0, newest, FeatureFrame { columns: Arc::clone(columns), values });
        }
    }
}

impl Node for MergeFeaturesNode {
    fn on_item(&mut self, port: usize, item: Item, out: &mut Emitter) -> Result<(), NodeError> {
        let Some(queue) = self.pending.get_mut(port) else { return Ok(()) };
        queue.push_back(item);
        self.join(out)
    }

    fn output_frontier(&self, input_frontier: Micros) -> Option<Micros> {
        let held = self.pending.iter().filter_map(|q| q.front().map(|i| i.time)).min();
        Some(held.map_or(input_frontier, |h| h.min(input_frontier)))
    }
}
