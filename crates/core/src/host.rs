//! Runs one node for an executor: orders its inputs by time, tracks frontiers, checks its
//! outputs. Both executors drive nodes only through [`NodeHost`], which is what makes a node's
//! output independent of the executor and of thread timing.

use crate::node::{Emitter, Node, NodeError, Produced};
use crate::queue::InputQueue;
use crate::registry::Configured;
use crate::stream::Item;
use crate::time::{Micros, END};

pub struct NodeHost {
    node: Box<dyn Node>,
    latency: Micros,
    /// Per input: what waits for delivery (past a bound, in a temporary file).
    queues: Vec<InputQueue>,
    /// Per input: no element earlier than this will be pushed any more.
    frontiers: Vec<Micros>,
    delivered: Micros,
    emitter: Emitter,
    output_frontier: Micros,
    last_emitted: Vec<Micros>,
    finished: bool,
}

impl NodeHost {
    pub fn new(node: Box<dyn Node>, configured: &Configured) -> Self {
        let types = configured.ports.outputs.iter().map(|p| p.element).collect::<Vec<_>>();
        let outputs = types.len();
        let inputs = configured.ports.inputs.len();
        NodeHost {
            node,
            latency: configured.latency,
            queues: (0..inputs).map(|_| InputQueue::default()).collect(),
            frontiers: vec![0; inputs],
            delivered: 0,
            emitter: Emitter::new(types),
            output_frontier: 0,
            last_emitted: vec![0; outputs],
            finished: false,
        }
    }

    pub fn is_source(&self) -> bool {
        self.queues.is_empty()
    }

    pub fn is_finished(&self) -> bool {
        self.finished
    }

    pub fn output_frontier(&self) -> Micros {
        self.output_frontier
    }

    pub fn node(&self) -> &dyn Node {
        self.node.as_ref()
    }

    /// Queues elements that arrived on input `port` and records the port's new frontier
    /// ([`END`] once its upstream has finished). Elements must come in time order per port.
    pub fn push(
        &mut self,
        port: usize,
        items: impl IntoIterator<Item = Item>,
        frontier: Micros,
    ) -> Result<(), NodeError> {
        let Some(queue) = self.queues.get_mut(port) else {
            return Err(NodeError::Bug(format!("input {port} does not exist")));
        };
        let mut last = self.frontiers[port];
        for item in items {
            if item.time < last {
                return Err(NodeError::Bug(format!("input {port} went back in time ({} after {last})", item.time)));
            }
            last = item.time;
            queue.push_back(item)?;
        }
        self.frontiers[port] = self.frontiers[port].max(frontier).max(last);
        Ok(())
    }

    /// Marks input `port` as ended (its upstream is finished or unconnected).
    pub fn close(&mut self, port: usize) {
        if let Some(f) = self.frontiers.get_mut(port) {
            *f = END;
        }
    }

    /// Delivers every element that can be delivered in order, advances the node's time, and
    /// moves its output to `outputs` (one vector per output port). Returns the output frontier.
    pub fn step(&mut self, outputs: &mut [Vec<Item>]) -> Result<Micros, NodeError> {
        if self.finished {
            return Ok(END);
        }
        loop {
            let mut best: Option<(Micros, usize)> = None;
            for (port, queue) in self.queues.iter().enumerate() {
                if let Some(head) = queue.front() {
                    if best.is_none_or(|(t, _)| head.time < t) {
                        best = Some((head.time, port));
                    }
                }
            }
            let Some((time, port)) = best else { break };
            let releasable = self
                .frontiers
                .iter()
                .enumerate()
                .all(|(q, &f)| q == port || !self.queues[q].is_empty() || f > time || (f == time && q > port));
            if !releasable {
                break;
            }
            let Some(item) = self.queues[port].pop_front()? else { break };
            self.node.on_item(port, item, &mut self.emitter)?;
        }
        let input_frontier = self
            .queues
            .iter()
            .zip(&self.frontiers)
            .map(|(q, &f)| q.front().map_or(f, |head| head.time.min(f)))
            .min()
            .unwrap_or(END);
        // What the declared latency promises; a node may promise more, never less.
        let declared = input_frontier.saturating_sub(self.latency);
        if input_frontier > self.delivered && input_frontier != END {
            self.delivered = input_frontier;
            self.node.on_frontier(input_frontier, &mut self.emitter)?;
        }
        let all_done = input_frontier == END && self.queues.iter().all(InputQueue::is_empty);
        let mut finished = false;
        if all_done {
            self.node.finish(&mut self.emitter)?;
            finished = !self.node.more_to_finish();
        }
        let next = if finished {
            END
        } else if all_done {
            // Finishing in chunks: no promise beyond what the node makes.
            self.node.output_frontier(END).unwrap_or(self.output_frontier)
        } else {
            self.node.output_frontier(input_frontier).map_or(declared, |own| own.max(declared))
        };
        self.collect(outputs)?;
        self.output_frontier = self.output_frontier.max(next);
        self.finished = finished;
        Ok(self.output_frontier)
    }

    /// Once every input has ended ([`close`](Self::close), or [`END`] pushed): steps until the
    /// node has finished, appending everything it emits to `outputs`. A node that finishes in
    /// chunks ([`Node::more_to_finish`]) needs several steps, so a caller that wants the whole
    /// output at once (a figure, a test, an example) calls this rather than one `step`.
    pub fn step_to_end(&mut self, outputs: &mut [Vec<Item>]) -> Result<(), NodeError> {
        if self.frontiers.iter().any(|&f| f != END) {
            return Err(NodeError::Bug("step_to_end before every input has ended".into()));
        }
        while self.step(outputs)? != END {}
        Ok(())
    }

    /// Sources: lets the node produce its next chunk. Returns the output frontier ([`END`] when
    /// the source is exhausted, after its `finish`).
    pub fn produce(&mut self, outputs: &mut [Vec<Item>]) -> Result<Micros, NodeError> {
        if self.finished {
            return Ok(END);
        }
        let produced = self.node.produce(&mut self.emitter)?;
        if produced == Produced::Done {
            self.node.finish(&mut self.emitter)?;
            self.emitter.finish_all();
        }
        self.collect(outputs)?;
        self.output_frontier = self.output_frontier.max(self.emitter.advanced());
        self.finished = produced == Produced::Done;
        Ok(self.output_frontier)
    }

    /// Ends a source early (Ctrl-C): it finishes as if exhausted.
    pub fn stop(&mut self, outputs: &mut [Vec<Item>]) -> Result<Micros, NodeError> {
        if !self.finished {
            self.node.finish(&mut self.emitter)?;
            self.collect(outputs)?;
            self.finished = true;
            self.output_frontier = END;
        }
        Ok(END)
    }

    fn collect(&mut self, outputs: &mut [Vec<Item>]) -> Result<(), NodeError> {
        for (port, out) in outputs.iter_mut().enumerate() {
            let start = out.len();
            self.emitter.take(port, out)?;
            let mut last = self.last_emitted[port].max(self.output_frontier);
            for item in &out[start..] {
                if item.time < last {
                    return Err(NodeError::Bug(format!(
                        "emitted an element at {} µs on output {port} after promising nothing before {last} µs \
                         (its declared latency is too small, or its output is not in time order)",
                        item.time
                    )));
                }
                last = item.time;
            }
            self.last_emitted[port] = last;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::node::{BuildContext, NodeKind, PortSpec, Ports};
    use crate::registry::Registry;
    use crate::stream::{ElementType, FeatureFrame, Payload, Rate};
    use std::sync::Arc;

    /// Records the order in which elements reach it and re-emits them.
    struct Recorder;

    #[derive(Default, Clone, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
    struct NoParams {}

    impl NodeKind for Recorder {
        type Params = NoParams;
        const KIND: &'static str = "recorder";
        const DOC: &'static str = "test";
        fn ports(_: &NoParams) -> Ports {
            let p = |n| PortSpec::new(n, ElementType::Features, Rate::Irregular, "");
            Ports { inputs: vec![p("a"), p("b")], outputs: vec![p("out")] }
        }
        fn latency(_: &NoParams) -> Micros {
            0
        }
        fn build(_: NoParams, _: &BuildContext) -> Result<Self, NodeError> {
            Ok(Recorder)
        }
    }

    impl Node for Recorder {
        fn on_item(&mut self, port: usize, item: Item, out: &mut Emitter) -> Result<(), NodeError> {
            let Payload::Features(mut f) = item.payload else { return Ok(()) };
            f.values.push(port as f32);
            out.emit(0, item.time, f);
            Ok(())
        }
    }

    fn frame(t: Micros) -> Item {
        Item::new(t, FeatureFrame { columns: Arc::from(vec!["x".to_string()]), values: vec![t as f32] })
    }

    fn host() -> NodeHost {
        let mut r = Registry::new();
        r.add::<Recorder>("test");
        let c = r.get("recorder").unwrap().configure(&serde_json::Value::Null).unwrap();
        NodeHost::new(c.build(&BuildContext::default()).unwrap(), &c)
    }

    fn delivered(out: &[Vec<Item>]) -> Vec<(Micros, f32)> {
        out[0]
            .iter()
            .map(|i| match &i.payload {
                Payload::Features(f) => (i.time, f.values[1]),
                _ => unreachable!(),
            })
            .collect()
    }

    #[test]
    fn inputs_are_merged_in_time_order_whatever_the_arrival_order() {
        let mut a = host();
        let mut out = vec![Vec::new()];
        a.push(0, [frame(10), frame(30)], 30).unwrap();
        a.step(&mut out).unwrap();
        assert!(out[0].is_empty(), "b may still send something before 10");
        a.push(1, [frame(20), frame(30)], 40).unwrap();
        a.step(&mut out).unwrap();
        // Ties go to the lower port first; b's element at 30 waits until a cannot send at 30 any more.
        assert_eq!(delivered(&out), vec![(10, 0.0), (20, 1.0), (30, 0.0)]);
        a.push(0, [], 31).unwrap();
        a.step(&mut out).unwrap();
        assert_eq!(delivered(&out), vec![(10, 0.0), (20, 1.0), (30, 0.0), (30, 1.0)]);
    }

    #[test]
    fn a_silent_input_that_advances_its_frontier_does_not_stall_the_other() {
        let mut h = host();
        let mut out = vec![Vec::new()];
        h.push(0, [frame(10), frame(20)], 20).unwrap();
        // Port b emits nothing but promises time 25: both elements of a can go.
        h.push(1, [], 25).unwrap();
        let frontier = h.step(&mut out).unwrap();
        assert_eq!(delivered(&out).len(), 2);
        assert_eq!(frontier, 20);
        h.close(0);
        h.close(1);
        assert_eq!(h.step(&mut out).unwrap(), END);
        assert!(h.is_finished());
    }

    #[test]
    fn going_back_in_time_is_an_error() {
        let mut h = host();
        h.push(0, [frame(10)], 10).unwrap();
        assert!(h.push(0, [frame(5)], 10).is_err());
    }

    /// Holds what it gets for 10 µs of input, but claims it may emit everything at once.
    struct Late {
        held: Vec<Item>,
    }

    impl NodeKind for Late {
        type Params = NoParams;
        const KIND: &'static str = "late";
        const DOC: &'static str = "test";
        fn ports(_: &NoParams) -> Ports {
            let p = |n| PortSpec::new(n, ElementType::Features, Rate::Irregular, "");
            Ports { inputs: vec![p("a")], outputs: vec![p("out")] }
        }
        fn latency(_: &NoParams) -> Micros {
            5
        }
        fn build(_: NoParams, _: &BuildContext) -> Result<Self, NodeError> {
            Ok(Late { held: Vec::new() })
        }
    }

    impl Node for Late {
        fn on_item(&mut self, _: usize, item: Item, out: &mut Emitter) -> Result<(), NodeError> {
            let due: Vec<Item> = self.held.drain(..).collect();
            for i in due {
                out.emit(0, i.time, i.payload);
            }
            self.held.push(item);
            Ok(())
        }
        fn output_frontier(&self, _: Micros) -> Option<Micros> {
            Some(0)
        }
    }

    #[test]
    fn a_node_is_held_to_its_declared_latency_whatever_frontier_it_claims() {
        let mut r = Registry::new();
        r.add::<Late>("test");
        let c = r.get("late").unwrap().configure(&serde_json::Value::Null).unwrap();
        let mut h = NodeHost::new(c.build(&BuildContext::default()).unwrap(), &c);
        let mut out = vec![Vec::new()];
        h.push(0, [frame(10)], 10).unwrap();
        h.step(&mut out).unwrap();
        // The element at 10 is held; time moves to 30, so the node has promised nothing
        // before 25 (its own claim of 0 does not count) and may not emit it any more.
        h.push(0, [], 30).unwrap();
        h.step(&mut out).unwrap();
        h.push(0, [frame(40)], 40).unwrap();
        let err = h.step(&mut out).unwrap_err();
        assert!(err.to_string().contains("declared latency"), "{err}");
    }

    #[test]
    fn emitting_on_an_output_that_does_not_exist_is_a_contract_error() {
        // What the host's `collect` sees after a node emitted on output 1 of its one output.
        let mut out = Emitter::new(vec![ElementType::Features]);
        out.emit(0, 10, frame(10).payload);
        out.emit(1, 10, frame(10).payload);
        let err = out.take(0, &mut Vec::new()).unwrap_err();
        assert!(matches!(err, NodeError::Bug(_)), "{err:?}");
        assert!(err.to_string().contains("output 1, which does not exist (the node declares 1 output)"), "{err}");
    }
}
