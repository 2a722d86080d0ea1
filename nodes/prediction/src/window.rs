//! Pairs gesture slots with the feature frames of their speech segments.
//!
//! Slots arrive at their anchor time but their segment reaches past it, so a slot waits until
//! the input frontier has passed `end + context`. Frames are kept for the whole run (a slot's
//! segment may start long before its anchor when peaks are far apart): 25 columns of f32 at
//! 100 frames/s is 36 MB per hour of speech.

use std::collections::VecDeque;
use std::sync::Arc;

use ggflow_core::{FeatureFrame, GestureSlot, Micros, NodeError};

/// Slots waiting for their speech, and every frame seen so far.
#[derive(Debug, Default)]
pub struct SlotWindows {
    context: Micros,
    columns: Option<Arc<[String]>>,
    times: Vec<Micros>,
    values: Vec<f32>,
    pending: VecDeque<GestureSlot>,
}

/// The frames of one window: `values` is row-major, `times.len()` rows × `columns.len()`.
#[derive(Debug, Clone, Copy)]
pub struct Window<'a> {
    pub columns: &'a [String],
    pub times: &'a [Micros],
    pub values: &'a [f32],
}

impl<'a> Window<'a> {
    pub fn rows(&self) -> usize {
        self.times.len()
    }

    /// The values of one column, one per frame.
    pub fn column(&self, index: usize) -> impl Iterator<Item = f32> + 'a {
        let width = self.columns.len();
        self.values.iter().skip(index).step_by(width.max(1)).copied()
    }

    pub fn column_index(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }
}

impl SlotWindows {
    /// `context`: how far past a slot's end its window reaches.
    pub fn new(context: Micros) -> Self {
        SlotWindows { context, ..Default::default() }
    }

    pub fn push_frame(&mut self, time: Micros, frame: &FeatureFrame) -> Result<(), NodeError> {
        match &self.columns {
            None => self.columns = Some(frame.columns.clone()),
            Some(columns) if !Arc::ptr_eq(columns, &frame.columns) && **columns != *frame.columns => {
                return Err(NodeError::input(format!(
                    "feature columns changed at {:.3} s: {} columns, then {}",
                    time as f64 / 1e6,
                    columns.len(),
                    frame.columns.len()
                )));
            }
            Some(_) => {}
        }
        if frame.values.len() != frame.columns.len() {
            return Err(NodeError::input(format!(
                "feature frame at {:.3} s has {} values for {} columns",
                time as f64 / 1e6,
                frame.values.len(),
                frame.columns.len()
            )));
        }
        self.times.push(time);
        self.values.extend_from_slice(&frame.values);
        Ok(())
    }

    pub fn push_slot(&mut self, slot: GestureSlot) {
        self.pending.push_back(slot);
    }

    /// The oldest slot whose window the input has passed (`None` at `frontier` = END means
    /// every slot is ready: the input has ended).
    pub fn pop_ready(&mut self, frontier: Micros) -> Option<GestureSlot> {
        let ready = self.pending.front().is_some_and(|s| s.end.saturating_add(self.context) <= frontier);
        if ready {
            self.pending.pop_front()
        } else {
            None
        }
    }

    /// Frames with `start ≤ time < end`.
    pub fn window(&self, start: Micros, end: Micros) -> Window<'_> {
        let first = self.times.partition_point(|&t| t < start);
        let last = self.times.partition_point(|&t| t < end).max(first);
        let width = self.columns.as_ref().map_or(0, |c| c.len());
        Window {
            columns: self.columns.as_deref().unwrap_or(&[]),
            times: &self.times[first..last],
            values: &self.values[first * width..last * width],
        }
    }

    /// Forgets the frames before `time` (a live predictor keeps a bounded history). The
    /// storage is compacted only once the forgotten part is the larger, so each frame is moved
    /// at most once on average.
    pub fn forget_before(&mut self, time: Micros) {
        let old = self.times.partition_point(|&t| t < time);
        if old == 0 || old * 2 < self.times.len() {
            return;
        }
        let width = self.columns.as_ref().map_or(0, |c| c.len());
        self.times.drain(..old);
        self.values.drain(..old * width);
    }

    /// Every frame seen so far.
    pub fn all(&self) -> Window<'_> {
        self.window(0, Micros::MAX)
    }

    /// The slot window with its context: `start − context .. end + context`.
    pub fn context_window(&self, slot: &GestureSlot) -> Window<'_> {
        self.window(slot.start.saturating_sub(self.context), slot.end.saturating_add(self.context))
    }

    pub fn columns(&self) -> Option<&Arc<[String]>> {
        self.columns.as_ref()
    }

    /// Time before which no output is due: the oldest waiting slot's anchor.
    pub fn output_frontier(&self, input_frontier: Micros) -> Micros {
        self.pending.front().map_or(input_frontier, |s| s.anchor.min(input_frontier))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(columns: &Arc<[String]>, v: f32) -> FeatureFrame {
        FeatureFrame { columns: columns.clone(), values: vec![v, -v] }
    }

    #[test]
    fn a_slot_waits_for_its_context_and_sees_its_frames() {
        let columns: Arc<[String]> = vec!["a".to_string(), "b".to_string()].into();
        let mut w = SlotWindows::new(100_000);
        w.push_slot(GestureSlot { anchor: 50_000, start: 20_000, end: 60_000 });
        for k in 0..20u64 {
            w.push_frame(k * 10_000, &frame(&columns, k as f32)).unwrap();
        }
        assert_eq!(w.output_frontier(190_000), 50_000);
        assert!(w.pop_ready(150_000).is_none());
        let slot = w.pop_ready(160_000).expect("ready at end + context");
        let win = w.window(slot.start, slot.end);
        assert_eq!(win.rows(), 4);
        assert_eq!(win.column(1).collect::<Vec<_>>(), vec![-2.0, -3.0, -4.0, -5.0]);
        assert_eq!(w.context_window(&slot).rows(), 16);
        assert_eq!(w.output_frontier(190_000), 190_000);
    }

    #[test]
    fn changing_columns_is_an_error() {
        let a: Arc<[String]> = vec!["a".to_string(), "b".to_string()].into();
        let b: Arc<[String]> = vec!["x".to_string(), "y".to_string()].into();
        let mut w = SlotWindows::new(0);
        w.push_frame(0, &frame(&a, 1.0)).unwrap();
        assert!(w.push_frame(10_000, &frame(&b, 1.0)).is_err());
    }
}
