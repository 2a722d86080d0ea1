//! A node's input queue, which keeps a bounded number of elements in memory and the rest in a
//! [`Spill`].
//!
//! Elements wait here until the node may have them in time order across its inputs. A node
//! with one input that decides at the end of the utterance (pitch, gesture slots) holds back
//! every other input of the nodes it feeds: `merge_features` waits for the pitch with all of
//! the loudness rows queued, `transition_synth` for its gestures with all of the audio and the
//! pitch accents. So past [`IN_MEMORY`] elements, audio blocks, feature rows and pitch peaks go
//! to a temporary file and come back, the same values bit for bit, in chunks as the queue
//! drains. Other elements stay in memory.

use std::collections::VecDeque;
use std::sync::Arc;

use crate::node::NodeError;
use crate::spill::{Spill, SpillError};
use crate::stream::{AudioBlock, FeatureFrame, Item, Payload, PitchPeak};
use crate::time::Micros;

/// Elements kept in memory before the queue spills: 10 s of 10 ms rows, 100 s of 100 ms audio
/// blocks (6.5 MB at 16 kHz).
const IN_MEMORY: usize = 256;
/// Elements read back at a time.
const READ_BACK: usize = 256;
/// Per spilled element: time, kind, two fields of the kind, the number of values.
const HEADER: usize = 5;
const FEATURES: u64 = 0;
const AUDIO: u64 = 1;
const PEAKS: u64 = 2;

/// The elements a queue can write to its spill: audio blocks, feature rows and pitch peaks.
fn spillable(payload: &Payload) -> bool {
    matches!(payload, Payload::Audio(_) | Payload::Features(_) | Payload::PitchPeak(_))
}

#[derive(Default)]
pub(crate) struct InputQueue {
    /// The oldest elements. Empty only when the whole queue is.
    head: VecDeque<Item>,
    /// Then these, oldest first.
    spilled: Option<SpilledItems>,
    /// Then these: elements that came while the spill held some and could not join it.
    tail: VecDeque<Item>,
}

struct SpilledItems {
    headers: Spill<u64>,
    values: Spill<f32>,
    /// The columns of the spilled feature rows (one set per spill, shared as it came).
    columns: Option<Arc<[String]>>,
    /// Elements spilled, and read back.
    items: u64,
    read: u64,
    /// Values read back.
    values_read: u64,
    scratch_headers: Vec<u64>,
    scratch_values: Vec<f32>,
}

impl SpilledItems {
    fn new() -> Result<Self, SpillError> {
        Ok(SpilledItems {
            headers: Spill::new("a node's queued input (element headers)")?,
            values: Spill::new("a node's queued input (samples and feature values)")?,
            columns: None,
            items: 0,
            read: 0,
            values_read: 0,
            scratch_headers: Vec::new(),
            scratch_values: Vec::new(),
        })
    }

    fn pending(&self) -> u64 {
        self.items - self.read
    }

    /// Whether `item` can be spilled here: a [`spillable`] element, and rows only with this
    /// spill's columns.
    fn accepts(&self, item: &Item) -> bool {
        match &item.payload {
            Payload::Features(f) => self.columns.as_ref().is_none_or(|c| Arc::ptr_eq(c, &f.columns)),
            other => spillable(other),
        }
    }

    fn push(&mut self, item: Item) -> Result<(), SpillError> {
        match item.payload {
            Payload::Audio(block) => {
                let format = u64::from(block.sample_rate) | (u64::from(block.channels) << 32);
                self.push_values(item.time, AUDIO, format, block.first_sample, &block.samples)
            }
            Payload::Features(f) => {
                self.columns.get_or_insert(f.columns);
                self.push_values(item.time, FEATURES, 0, 0, &f.values)
            }
            Payload::PitchPeak(peak) => self.push_values(item.time, PEAKS, 0, 0, &[peak.value, peak.prominence]),
            // `accepts` keeps the others out.
            _ => Ok(()),
        }
    }

    fn push_values(&mut self, time: Micros, kind: u64, a: u64, b: u64, values: &[f32]) -> Result<(), SpillError> {
        self.headers.extend(&[time, kind, a, b, values.len() as u64])?;
        self.values.extend(values)?;
        self.items += 1;
        Ok(())
    }

    /// Reads up to `count` elements back into `into`.
    fn read_back(&mut self, count: usize, into: &mut VecDeque<Item>) -> Result<(), SpillError> {
        let count = (count as u64).min(self.pending()) as usize;
        self.headers.read(self.read * HEADER as u64, count * HEADER, &mut self.scratch_headers)?;
        let total: u64 = self.scratch_headers.chunks_exact(HEADER).map(|h| h[4]).sum();
        self.values.read(self.values_read, total as usize, &mut self.scratch_values)?;
        let mut at = 0usize;
        for h in self.scratch_headers.chunks_exact(HEADER) {
            let n = h[4] as usize;
            let values = &self.scratch_values[at..at + n];
            at += n;
            let payload = match h[1] {
                AUDIO => Payload::Audio(AudioBlock {
                    sample_rate: h[2] as u32,
                    channels: (h[2] >> 32) as u16,
                    first_sample: h[3],
                    samples: values.to_vec(),
                }),
                PEAKS => Payload::PitchPeak(PitchPeak {
                    value: values.first().copied().unwrap_or(f32::NAN),
                    prominence: values.get(1).copied().unwrap_or(f32::NAN),
                }),
                _ => {
                    let columns = self.columns.clone().unwrap_or_else(|| Arc::from(Vec::new()));
                    Payload::Features(FeatureFrame { columns, values: values.to_vec() })
                }
            };
            into.push_back(Item { time: h[0], payload });
        }
        self.read += count as u64;
        self.values_read += total;
        if self.pending() == 0 {
            // Drained: start again from an empty file.
            self.headers.clear()?;
            self.values.clear()?;
            self.columns = None;
            self.items = 0;
            self.read = 0;
            self.values_read = 0;
        }
        Ok(())
    }
}

impl InputQueue {
    pub(crate) fn is_empty(&self) -> bool {
        self.head.is_empty()
    }

    pub(crate) fn front(&self) -> Option<&Item> {
        self.head.front()
    }

    pub(crate) fn push_back(&mut self, item: Item) -> Result<(), NodeError> {
        let spilling = self.spilled.as_ref().is_some_and(|s| s.pending() > 0);
        if !spilling && self.head.len() < IN_MEMORY {
            self.head.push_back(item);
            return Ok(());
        }
        if self.tail.is_empty() && spillable(&item.payload) {
            let spill = match &mut self.spilled {
                Some(s) => s,
                None => self.spilled.insert(SpilledItems::new()?),
            };
            if spill.accepts(&item) {
                spill.push(item)?;
                return Ok(());
            }
        }
        if spilling {
            self.tail.push_back(item);
        } else {
            self.head.push_back(item);
        }
        Ok(())
    }

    pub(crate) fn pop_front(&mut self) -> Result<Option<Item>, NodeError> {
        let item = self.head.pop_front();
        if self.head.is_empty() {
            if let Some(spill) = self.spilled.as_mut().filter(|s| s.pending() > 0) {
                spill.read_back(READ_BACK, &mut self.head)?;
            }
            if self.spilled.as_ref().is_none_or(|s| s.pending() == 0) {
                self.head.append(&mut self.tail);
            }
        }
        Ok(item)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stream::GestureSlot;

    fn same(a: &Item, b: &Item) -> bool {
        a.time == b.time
            && match (&a.payload, &b.payload) {
                (Payload::Audio(x), Payload::Audio(y)) => {
                    (x.sample_rate, x.channels, x.first_sample) == (y.sample_rate, y.channels, y.first_sample)
                        && x.samples.iter().map(|v| v.to_bits()).eq(y.samples.iter().map(|v| v.to_bits()))
                }
                (Payload::Features(x), Payload::Features(y)) => {
                    x.columns == y.columns
                        && x.values.iter().map(|v| v.to_bits()).eq(y.values.iter().map(|v| v.to_bits()))
                }
                (x, y) => format!("{x:?}") == format!("{y:?}"),
            }
    }

    /// Pushes far past the in-memory bound, draining part of the way between, and checks
    /// that every element comes back in order, bit for bit; returns the most ever spilled.
    fn round_trip(item: impl Fn(u64) -> Item) -> u64 {
        let mut q = InputQueue::default();
        let (mut pushed, mut popped, mut most) = (0u64, 0u64, 0u64);
        for round in 0..4 {
            for _ in 0..(IN_MEMORY as u64 * 2 + 77) {
                q.push_back(item(pushed)).unwrap();
                pushed += 1;
            }
            most = most.max(q.spilled.as_ref().map_or(0, |s| s.pending()));
            for _ in 0..(IN_MEMORY as u64 + round * (IN_MEMORY as u64 / 3)) {
                let got = q.pop_front().unwrap().expect("an element");
                assert!(same(&got, &item(popped)), "element {popped}");
                popped += 1;
            }
        }
        while let Some(got) = q.pop_front().unwrap() {
            assert!(same(&got, &item(popped)), "element {popped}");
            popped += 1;
        }
        assert_eq!(popped, pushed);
        assert!(q.is_empty() && q.front().is_none());
        most
    }

    #[test]
    fn elements_come_back_in_order_and_bit_for_bit_whatever_was_spilled() {
        let columns: Arc<[String]> = Arc::from(vec!["a".to_string(), "b".to_string()]);
        let other: Arc<[String]> = Arc::from(vec!["c".to_string()]);
        let rows = |k: u64| Item {
            time: k * 10,
            payload: Payload::Features(FeatureFrame {
                columns: Arc::clone(&columns),
                values: vec![k as f32 * 0.1, f32::NAN, -0.0],
            }),
        };
        assert!(round_trip(rows) > IN_MEMORY as u64);
        let audio = |k: u64| Item {
            time: k * 10,
            payload: Payload::Audio(AudioBlock {
                sample_rate: 16000 + k as u32 % 3,
                channels: 1 + (k % 2) as u16,
                first_sample: k * 160,
                samples: (0..(k % 5) * 3).map(|i| -(i as f32) * 1e-3).collect(),
            }),
        };
        assert!(round_trip(audio) > IN_MEMORY as u64);
        // A row with other columns now and then: it and what follows it wait in memory.
        let mixed = |k: u64| {
            if k % 5000 == 4999 {
                Item {
                    time: k * 10,
                    payload: Payload::Features(FeatureFrame { columns: Arc::clone(&other), values: vec![1.0] }),
                }
            } else {
                rows(k)
            }
        };
        assert!(round_trip(mixed) > 0);
        let peaks = |k: u64| Item {
            time: k * 10,
            payload: Payload::PitchPeak(PitchPeak { value: k as f32 * 1.5, prominence: f32::from_bits(k as u32) }),
        };
        assert!(round_trip(peaks) > IN_MEMORY as u64);
        // Other elements are never spilled.
        let slots = |k: u64| Item {
            time: k * 10,
            payload: Payload::GestureSlot(GestureSlot { anchor: k, start: k, end: k + 1 }),
        };
        assert_eq!(round_trip(slots), 0);
    }
}
