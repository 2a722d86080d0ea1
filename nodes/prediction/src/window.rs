//! Pairs gesture slots with the feature frames of their speech segments.
//!
//! Slots arrive at their anchor time but their segment reaches past it, so a slot waits until
//! the input frontier has passed `end + context`. Offline every frame is kept for the whole run
//! (the slots come at the end, once the peaks are calibrated on the whole file, and a segment
//! may start long before its anchor): 25 columns of f32 at 100 frames/s is 36 MB per hour of
//! speech, so past [`IN_MEMORY`] frames the older ones go to a temporary file ([`Spill`]) and
//! come back, bit for bit, when a window reaches them. A live predictor keeps a bounded
//! history instead ([`SlotWindows::forget_before`]).

use std::collections::VecDeque;
use std::sync::Arc;

use ggflow_core::{FeatureFrame, GestureSlot, Micros, NodeError, Spill};

/// Frames kept in memory before the older half is spilled (82 s at 100 frames/s).
const IN_MEMORY: usize = 8192;

/// Slots waiting for their speech, and the frames seen so far.
#[derive(Debug, Default)]
pub struct SlotWindows {
    context: Micros,
    columns: Option<Arc<[String]>>,
    /// The latest frames, in memory, after the spilled ones.
    times: Vec<Micros>,
    values: Vec<f32>,
    /// Offline: the frames before them.
    spilled: Option<SpilledFrames>,
    /// Whether older frames may be spilled (offline) rather than forgotten (live).
    spilling: bool,
    pending: VecDeque<GestureSlot>,
}

#[derive(Debug)]
struct SpilledFrames {
    times: Spill<u64>,
    values: Spill<f32>,
    /// A window that reaches into the spill, read back.
    window_times: Vec<Micros>,
    window_values: Vec<f32>,
    probe: Vec<u64>,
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
    /// `context`: how far past a slot's end its window reaches. Frames stay in memory: a live
    /// predictor bounds them with [`SlotWindows::forget_before`].
    pub fn new(context: Micros) -> Self {
        SlotWindows { context, ..Default::default() }
    }

    /// An offline [`SlotWindows`]: past [`IN_MEMORY`] frames, the older ones are spilled.
    pub fn spilling(context: Micros) -> Self {
        SlotWindows { context, spilling: true, ..Default::default() }
    }

    fn width(&self) -> usize {
        self.columns.as_ref().map_or(0, |c| c.len())
    }

    /// Frames in the spill, before `times[0]`.
    fn spilled_frames(&self) -> usize {
        self.spilled.as_ref().map_or(0, |s| s.times.len() as usize)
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
        if self.spilling && self.times.len() >= IN_MEMORY {
            self.spill_older_half()?;
        }
        Ok(())
    }

    fn spill_older_half(&mut self) -> Result<(), NodeError> {
        let width = self.width();
        let spilled = match &mut self.spilled {
            Some(s) => s,
            None => self.spilled.insert(SpilledFrames {
                times: Spill::new("a predictor's feature frames (times)")?,
                values: Spill::new("a predictor's feature frames (values)")?,
                window_times: Vec::new(),
                window_values: Vec::new(),
                probe: Vec::new(),
            }),
        };
        let n = self.times.len() / 2;
        spilled.times.extend(&self.times[..n])?;
        spilled.values.extend(&self.values[..n * width])?;
        self.times.drain(..n);
        self.values.drain(..n * width);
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

    /// The index, counting spilled frames, of the first frame at or after `time`.
    fn first_at(&mut self, time: Micros) -> Result<usize, NodeError> {
        let base = self.spilled_frames();
        if base == 0 || self.times.first().is_some_and(|&t| t < time) {
            return Ok(base + self.times.partition_point(|&t| t < time));
        }
        let Some(s) = self.spilled.as_mut() else { return Ok(0) };
        let (mut lo, mut hi) = (0usize, base);
        while lo < hi {
            let mid = lo + (hi - lo) / 2;
            s.times.read(mid as u64, 1, &mut s.probe)?;
            if s.probe.first().is_some_and(|&t| t < time) {
                lo = mid + 1;
            } else {
                hi = mid;
            }
        }
        Ok(lo)
    }

    /// Frames with `start ≤ time < end`.
    pub fn window(&mut self, start: Micros, end: Micros) -> Result<Window<'_>, NodeError> {
        let first = self.first_at(start)?;
        let last = self.first_at(end)?.max(first);
        let base = self.spilled_frames();
        let width = self.width();
        let columns = self.columns.as_deref().unwrap_or(&[]);
        match self.spilled.as_mut() {
            Some(s) if first < base => {
                s.times.read(first as u64, last.min(base) - first, &mut s.window_times)?;
                s.values.read((first * width) as u64, (last.min(base) - first) * width, &mut s.window_values)?;
                let from_memory = last.saturating_sub(base);
                s.window_times.extend_from_slice(&self.times[..from_memory]);
                s.window_values.extend_from_slice(&self.values[..from_memory * width]);
                Ok(Window { columns, times: &s.window_times, values: &s.window_values })
            }
            _ => Ok(Window {
                columns,
                times: &self.times[first - base..last - base],
                values: &self.values[(first - base) * width..(last - base) * width],
            }),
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
        let width = self.width();
        self.times.drain(..old);
        self.values.drain(..old * width);
    }

    /// The slot window with its context: `start − context .. end + context`.
    pub fn context_window(&mut self, slot: &GestureSlot) -> Result<Window<'_>, NodeError> {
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
        let win = w.window(slot.start, slot.end).unwrap();
        assert_eq!(win.rows(), 4);
        assert_eq!(win.column(1).collect::<Vec<_>>(), vec![-2.0, -3.0, -4.0, -5.0]);
        assert_eq!(w.context_window(&slot).unwrap().rows(), 16);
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

    #[test]
    fn spilled_frames_come_back_in_any_window() {
        let columns: Arc<[String]> = vec!["a".to_string(), "b".to_string()].into();
        let mut memory = SlotWindows::new(0);
        let mut spilling = SlotWindows::spilling(0);
        let n = 3 * IN_MEMORY as u64 + 17;
        for k in 0..n {
            // Times with gaps and repeats, as a merged stream may have.
            let t = k * 10_000 + (k / 7) * 3_000;
            memory.push_frame(t, &frame(&columns, k as f32)).unwrap();
            spilling.push_frame(t, &frame(&columns, k as f32)).unwrap();
        }
        assert!(spilling.spilled_frames() > IN_MEMORY);
        let end = n * 12_000;
        for (start, stop) in [
            (0, 1),
            (0, end),
            (5_000, 45_000),
            (10_000, 10_000),
            (20_000_000, 60_000_000),
            (40_000_000, 90_000_000),
            (end - 50_000, end + 1),
            (end + 5, Micros::MAX),
        ] {
            let a = memory.window(start, stop).unwrap();
            let (times, values) = (a.times.to_vec(), a.values.to_vec());
            let b = spilling.window(start, stop).unwrap();
            assert_eq!((b.times, b.values), (&times[..], &values[..]), "{start}..{stop}");
        }
    }
}
