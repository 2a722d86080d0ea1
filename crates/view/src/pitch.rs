//! The pitch lane of the page and of `ggflow plot`: the F0 track, the detected peaks and the
//! gesture slots, computed by the nodes `graphs/offline.ron` runs (`praat_pitch` → `pitch_peaks`
//! → `gesture_slots` with their offline parameters, on the audio at 16 kHz as `wav_source`
//! delivers it), so the lane shows what the gesture timing saw.

use std::path::Path;

use ggflow_core::{time::sample_time, AudioBlock, BuildContext, Item, Micros, NodeHost, Payload, Registry, END};
use serde_json::{json, Value};

use crate::ViewError;

/// F0 rows every `step_s` from 0, and the peaks the gesture timing takes.
#[derive(Debug, Clone, PartialEq)]
pub struct PitchLane {
    pub step_s: f64,
    /// Hz per row; 0 where unvoiced.
    pub f0: Vec<f32>,
    pub peaks: Vec<Peak>,
    pub slots: Vec<Slot>,
    /// Audio duration in seconds.
    pub duration_s: f64,
}

/// A gesture slot: the stroke window and the peak it is anchored to, seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Slot {
    pub start_s: f64,
    pub end_s: f64,
    pub anchor_s: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peak {
    pub time_s: f64,
    pub hz: f32,
    pub prominence: f32,
}

impl PitchLane {
    /// The lane as the page reads it (`/pitch`).
    pub fn to_json(&self) -> Value {
        json!({
            "step_s": self.step_s,
            "duration_s": self.duration_s,
            "f0": self.f0,
            "peaks": self.peaks.iter().map(|p| json!({"t": p.time_s, "hz": p.hz, "prominence": p.prominence})).collect::<Vec<_>>(),
            "slots": self.slots.iter().map(|s| json!({"start_s": s.start_s, "end_s": s.end_s, "anchor_s": s.anchor_s})).collect::<Vec<_>>(),
        })
    }
}

/// Block size fed to `praat_pitch`: 100 ms at 16 kHz, as `graphs/offline.ron`'s source.
const BLOCK: usize = 1600;

/// Runs `praat_pitch` → `pitch_peaks` on `wav`.
pub fn pitch_lane(wav: &Path) -> Result<PitchLane, ViewError> {
    let rate = ggflow_audio::ANALYSIS_RATE;
    let (samples, _, _) = ggflow_audio::decode_file_mono(wav, rate)
        .map_err(|source| ViewError::Audio { file: wav.to_path_buf(), source })?;
    let fail = |msg: String| ViewError::Pitch { file: wav.to_path_buf(), msg };
    let mut registry = Registry::new();
    ggflow_features::nodes::register(&mut registry);
    ggflow_timing::nodes::register(&mut registry);
    let mut pitch = host(&registry, "praat_pitch").map_err(fail)?;
    let mut peaks = host(&registry, "pitch_peaks").map_err(fail)?;
    let mut slots = host(&registry, "gesture_slots").map_err(fail)?;

    let blocks = samples.chunks(BLOCK).enumerate().map(|(k, chunk)| {
        let first = (k * BLOCK) as u64;
        let block = AudioBlock { sample_rate: rate, channels: 1, first_sample: first, samples: chunk.to_vec() };
        Item::new(sample_time(first, f64::from(rate)), block)
    });
    let rows = run_to_end(&mut pitch, blocks.collect()).map_err(fail)?;
    let mut f0 = Vec::with_capacity(rows.len());
    for item in &rows {
        if let Payload::Features(frame) = &item.payload {
            f0.push(frame.values.first().copied().unwrap_or(0.0));
        }
    }
    let found = run_to_end(&mut peaks, rows).map_err(fail)?;
    let placed = run_to_end(&mut slots, found.clone()).map_err(fail)?;
    let slots = placed
        .iter()
        .filter_map(|item| match &item.payload {
            Payload::GestureSlot(s) => {
                Some(Slot { start_s: seconds(s.start), end_s: seconds(s.end), anchor_s: seconds(s.anchor) })
            }
            _ => None,
        })
        .collect();
    let peaks = found
        .iter()
        .filter_map(|item| match &item.payload {
            Payload::PitchPeak(p) => Some(Peak { time_s: seconds(item.time), hz: p.value, prominence: p.prominence }),
            _ => None,
        })
        .collect();
    Ok(PitchLane { step_s: 0.01, f0, peaks, slots, duration_s: samples.len() as f64 / f64::from(rate) })
}

fn host(registry: &Registry, kind: &str) -> Result<NodeHost, String> {
    let factory = registry.get(kind).ok_or_else(|| format!("node kind `{kind}` is not registered"))?;
    let configured = factory.configure(&json!({})).map_err(|problems| format!("{kind}: {problems:?}"))?;
    let node = configured.build(&BuildContext::default()).map_err(|e| format!("{kind}: {e}"))?;
    Ok(NodeHost::new(node, &configured))
}

/// Everything `host` emits on its first output for `items` on its first input, then the end.
fn run_to_end(host: &mut NodeHost, items: Vec<Item>) -> Result<Vec<Item>, String> {
    let mut out = vec![Vec::new()];
    host.push(0, items, END).map_err(|e| e.to_string())?;
    host.close(0);
    host.step_to_end(&mut out).map_err(|e| e.to_string())?;
    Ok(out.swap_remove(0))
}

fn seconds(t: Micros) -> f64 {
    t as f64 / 1e6
}
