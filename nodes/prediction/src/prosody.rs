//! The default predictor: prosody within the slot mapped monotonically to the gesture
//! parameters. It needs no training data, so the system runs out of the box.
//!
//! Three cues are measured over the slot's speech segment (the window of thesis §7.4):
//! * **loudness** `L` — the mean loudness of the voiced frames in the segment, as a percentile
//!   (0–1) of the voiced frames of the utterance up to the segment's end (louder than usual →
//!   higher);
//! * **pitch range** `R` — the 10th–90th percentile spread of F0 over the voiced frames of the
//!   segment, in semitones, divided by 12 and clipped at 1 (an octave of excursion = 1);
//! * **duration** `D` — the segment length divided by 2 s, clipped at 1.
//!
//! Every parameter (normalised 0–1 by the database, so 0.5 is a middling stroke) is an affine,
//! increasing function of these cues, the same for both hands (the right arm's swivel is
//! mirrored: it is negative outwards):
//!
//! | parameter | value |
//! |---|---|
//! | velocity | 0.15 + 0.70 L |
//! | initial acceleration | 0.15 + 0.60 L + 0.10 R |
//! | path length | 0.10 + 0.40 D + 0.40 R |
//! | major axis length | 0.10 + 0.35 D + 0.45 R |
//! | arm swivel (left; right = 1 − left) | 0.30 + 0.40 L |
//! | hand opening | 0.30 + 0.50 R |
//!
//! Why these: louder speech goes with faster, more energetic and more open-armed gestures, and
//! longer segments and wider pitch excursions with larger ones (thesis §6.4 found velocity and
//! size the best predicted from prosody; Table 6.2 shows path length follows segment length).
//! The coefficients keep every output inside 0.1–0.9 so the matcher never asks for the extreme
//! strokes of a database.

use crate::window::Window;

/// Which feature columns the cues come from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProsodyColumns {
    pub loudness: usize,
    pub pitch: usize,
    /// The pitch column is in semitones (else Hz).
    pub pitch_in_semitones: bool,
}

/// The cues of one segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cues {
    pub loudness: f32,
    pub pitch_range: f32,
    pub duration: f32,
}

/// Loudness distribution of the voiced frames heard so far, on log-spaced bins (percentiles in
/// O(bins) without keeping the frames sorted).
#[derive(Debug, Clone)]
pub struct LoudnessHistogram {
    counts: Vec<u64>,
    total: u64,
}

const BINS: usize = 512;
const LOG_MIN: f32 = -4.0; // 1e-4 sone
const LOG_MAX: f32 = 2.0; // 100 sone

impl Default for LoudnessHistogram {
    fn default() -> Self {
        LoudnessHistogram { counts: vec![0; BINS], total: 0 }
    }
}

impl LoudnessHistogram {
    fn bin(v: f32) -> usize {
        let x = (v.max(1e-6).log10() - LOG_MIN) / (LOG_MAX - LOG_MIN);
        ((x * BINS as f32) as isize).clamp(0, BINS as isize - 1) as usize
    }

    pub fn push(&mut self, loudness: f32) {
        if loudness.is_finite() {
            self.counts[Self::bin(loudness)] += 1;
            self.total += 1;
        }
    }

    /// Undoes a [`LoudnessHistogram::push`] of the same value.
    pub fn remove(&mut self, loudness: f32) {
        if loudness.is_finite() {
            let bin = &mut self.counts[Self::bin(loudness)];
            if *bin > 0 {
                *bin -= 1;
                self.total -= 1;
            }
        }
    }

    /// Fraction of the values below `v` (half of its own bin counted): 0.5 when empty.
    pub fn percentile(&self, v: f32) -> f32 {
        if self.total == 0 || !v.is_finite() {
            return 0.5;
        }
        let b = Self::bin(v);
        let below: u64 = self.counts[..b].iter().sum();
        (below as f32 + 0.5 * self.counts[b] as f32) / self.total as f32
    }
}

fn semitones(f0: f32, in_semitones: bool) -> Option<f32> {
    if !(f0.is_finite() && f0 > 0.0) {
        return None;
    }
    Some(if in_semitones { f0 } else { 12.0 * (f0 / 27.5).log2() })
}

/// Is the frame voiced (F0 present)?
pub fn voiced(pitch: f32) -> bool {
    pitch.is_finite() && pitch > 0.0
}

/// The cues of a segment. `scratch` is reused between calls.
pub fn cues(
    segment: &Window,
    columns: &ProsodyColumns,
    history: &LoudnessHistogram,
    duration_s: f64,
    scratch: &mut Vec<f32>,
) -> Cues {
    scratch.clear();
    let mut loud_sum = 0.0f64;
    let mut loud_n = 0usize;
    for (loud, pitch) in segment.column(columns.loudness).zip(segment.column(columns.pitch)) {
        if let Some(st) = semitones(pitch, columns.pitch_in_semitones) {
            scratch.push(st);
            if loud.is_finite() {
                loud_sum += f64::from(loud);
                loud_n += 1;
            }
        }
    }
    let loudness = if loud_n > 0 { history.percentile((loud_sum / loud_n as f64) as f32) } else { 0.0 };
    let pitch_range = if scratch.len() >= 2 {
        scratch.sort_by(f32::total_cmp);
        let q = |p: f32| scratch[((scratch.len() - 1) as f32 * p).round() as usize];
        ((q(0.9) - q(0.1)) / 12.0).clamp(0.0, 1.0)
    } else {
        0.0
    };
    Cues { loudness, pitch_range, duration: (duration_s / 2.0).clamp(0.0, 1.0) as f32 }
}

/// The parameters (left hand then right, in [`crate::PARAM_NAMES`] order) for the cues.
pub fn parameters(c: Cues) -> [f32; 12] {
    let (l, r, d) = (c.loudness, c.pitch_range, c.duration);
    let swivel = 0.30 + 0.40 * l;
    let left = [
        0.15 + 0.70 * l,
        0.15 + 0.60 * l + 0.10 * r,
        0.10 + 0.40 * d + 0.40 * r,
        0.10 + 0.35 * d + 0.45 * r,
        swivel,
        0.30 + 0.50 * r,
    ];
    let mut out = [0.0; 12];
    out[..6].copy_from_slice(&left);
    out[6..].copy_from_slice(&left);
    out[10] = 1.0 - swivel;
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn window<'a>(columns: &'a [String], times: &'a [u64], values: &'a [f32]) -> Window<'a> {
        Window { columns, times, values }
    }

    #[test]
    fn louder_and_wider_pitch_give_faster_and_larger_gestures() {
        let columns = vec!["loud".to_string(), "f0".to_string()];
        let cols = ProsodyColumns { loudness: 0, pitch: 1, pitch_in_semitones: false };
        let mut history = LoudnessHistogram::default();
        for k in 0..1000 {
            history.push(0.2 + k as f32 * 0.001);
        }
        let times: Vec<u64> = (0..50).map(|k| k * 10_000).collect();
        // Quiet and flat at 100 Hz.
        let quiet: Vec<f32> = (0..50).flat_map(|_| [0.25, 100.0]).collect();
        // Loud with a pitch sweep of an octave.
        let loud: Vec<f32> = (0..50).flat_map(|k| [1.19, 100.0 * 2f32.powf(k as f32 / 49.0)]).collect();
        let mut scratch = Vec::new();
        let a = cues(&window(&columns, &times, &quiet), &cols, &history, 0.5, &mut scratch);
        let b = cues(&window(&columns, &times, &loud), &cols, &history, 0.5, &mut scratch);
        assert!(a.loudness < 0.1 && b.loudness > 0.9, "{a:?} {b:?}");
        assert!(a.pitch_range < 0.01 && (b.pitch_range - 0.8).abs() < 0.05, "{a:?} {b:?}");
        let (pa, pb) = (parameters(a), parameters(b));
        for k in [0, 1, 2, 3, 5] {
            assert!(pb[k] > pa[k], "parameter {k}: {} vs {}", pb[k], pa[k]);
        }
        // Swivel: left grows outwards (up), right outwards is down.
        assert!(pb[4] > pa[4] && pb[10] < pa[10]);
        assert!(pa.iter().chain(&pb).all(|v| (0.1..=0.9).contains(v)));
    }

    #[test]
    fn unvoiced_segment_gives_calm_small_gestures() {
        let columns = vec!["loud".to_string(), "f0".to_string()];
        let cols = ProsodyColumns { loudness: 0, pitch: 1, pitch_in_semitones: true };
        let times = [0u64, 10_000];
        let values = [0.5, 0.0, 0.6, 0.0];
        let c = cues(&window(&columns, &times, &values), &cols, &LoudnessHistogram::default(), 0.2, &mut Vec::new());
        assert_eq!((c.loudness, c.pitch_range), (0.0, 0.0));
        assert!((c.duration - 0.1).abs() < 1e-6);
    }
}
