//! Speech beats (pitch peaks), motion beats (wrist speed peaks) and their alignment score.

use ggflow_features::dsp::praat_pitch::{PraatPitch, PraatPitchConfig};
use ggflow_motion::segment::smoothed_speed;
use ggflow_timing::{calibrate_prominence_with, find_peaks, PeakOptions};

use crate::error::EvalError;
use crate::load::Speech;
use crate::{MotionBeatOptions, SpeechBeatOptions};

/// Shortest audio that yields a pitch contour with peaks at all.
const MIN_AUDIO_S: f64 = 0.1;

/// The F0 contour (Hz, 0 = unvoiced) on the grid `k × step` from 0, as the `praat_pitch`
/// node emits it: Praat's frames are centred in the signal, so each grid row takes the
/// nearest analysis frame within half a step and is 0 where there is none.
pub fn f0_contour(speech: &Speech, o: &SpeechBeatOptions) -> Result<Vec<f64>, EvalError> {
    let file = || speech.source.clone();
    let dur = speech.duration_s();
    if dur < MIN_AUDIO_S {
        return Err(EvalError::TooShort {
            file: file(),
            found: format!("{dur:.3} s of audio"),
            needed: format!("{MIN_AUDIO_S} s"),
        });
    }
    let cfg = PraatPitchConfig {
        time_step: o.pitch_step_s,
        pitch_floor: o.pitch_floor_hz,
        pitch_ceiling: o.pitch_ceiling_hz,
        ..Default::default()
    };
    let mut pitch = PraatPitch::new(f64::from(speech.sample_rate), cfg)
        .map_err(|e| EvalError::Pitch { file: file(), msg: e.to_string() })?;
    let track = pitch.compute(&speech.samples);
    if track.f0.is_empty() {
        return Err(EvalError::TooShort {
            file: file(),
            found: format!("{dur:.3} s of audio"),
            needed: format!("3 periods of the pitch floor ({:.3} s)", 3.0 / o.pitch_floor_hz),
        });
    }
    let step = o.pitch_step_s;
    let rows = (dur / step).floor() as usize;
    let mut out = Vec::with_capacity(rows);
    let mut j = 0;
    for k in 0..rows {
        let t = k as f64 * step;
        while j + 1 < track.times.len() && (track.times[j + 1] - t).abs() <= (track.times[j] - t).abs() {
            j += 1;
        }
        let f0 = match (track.times.get(j), track.f0.get(j)) {
            // Through f32 as the node does, so the peaks are the synthesis' peaks bit for bit.
            (Some(&tj), Some(&f)) if (tj - t).abs() <= 0.5 * step + 1e-9 => f64::from(f as f32),
            _ => 0.0,
        };
        out.push(f0);
    }
    Ok(out)
}

/// Speech beat times (s): peaks of the F0 contour picked with `scipy.signal.find_peaks`
/// semantics, the prominence calibrated on the whole contour to `target_rate_per_s` unless
/// given — exactly the peaks the synthesis (`pitch_peaks` node) places gestures on.
pub fn speech_beats(speech: &Speech, o: &SpeechBeatOptions) -> Result<Vec<f64>, EvalError> {
    let f0 = f0_contour(speech, o)?;
    speech_beats_from_f0(&f0, o).map_err(|msg| EvalError::Pitch { file: speech.source.clone(), msg })
}

/// [`speech_beats`] on a contour sampled every `o.pitch_step_s` from 0.
pub fn speech_beats_from_f0(f0: &[f64], o: &SpeechBeatOptions) -> Result<Vec<f64>, String> {
    let fps = 1.0 / o.pitch_step_s;
    if f0.len() < 3 {
        return Ok(Vec::new());
    }
    let mut opts = PeakOptions {
        height: None,
        prominence: o.prominence_hz,
        distance: o.min_distance_s.map(|d| (d * fps).max(1.0)),
        wlen: None,
    };
    if opts.prominence.is_none() {
        let p = calibrate_prominence_with(f0, fps, o.target_rate_per_s, &opts).map_err(|e| e.to_string())?;
        opts.prominence = Some(p);
    }
    Ok(find_peaks(f0, &opts).iter().map(|p| p.index as f64 / fps).collect())
}

/// Motion beat times (s): per hand, peaks of the wrist's smoothed Euclidean speed with
/// height ≥ `min_speed` and prominence ≥ `min_prominence` (m/s), at least `min_distance_s`
/// apart; the beats of both hands merged and sorted.
pub fn motion_beats(left: &[[f64; 3]], right: &[[f64; 3]], fps: f64, o: &MotionBeatOptions) -> Vec<f64> {
    let mut beats = Vec::new();
    for track in [left, right] {
        let speed = smoothed_speed(track, fps, o.smooth_s);
        let opts = PeakOptions {
            height: Some(o.min_speed),
            prominence: Some(o.min_prominence),
            distance: Some((o.min_distance_s * fps).max(1.0)),
            wlen: None,
        };
        beats.extend(find_peaks(&speed, &opts).iter().map(|p| p.index as f64 / fps));
    }
    beats.sort_by(f64::total_cmp);
    beats
}

/// Distance from `t` to the nearest of the sorted `beats` (infinite when there are none).
fn nearest(beats: &[f64], t: f64) -> f64 {
    let i = beats.partition_point(|&b| b < t);
    let after = beats.get(i).map(|&b| b - t);
    let before = i.checked_sub(1).and_then(|k| beats.get(k)).map(|&b| t - b);
    match (before, after) {
        (Some(a), Some(b)) => a.min(b),
        (Some(a), None) | (None, Some(a)) => a,
        (None, None) => f64::INFINITY,
    }
}

/// Beat alignment: mean over `speech` beats of `exp(−d² / 2σ²)`, `d` the distance to the
/// nearest `motion` beat (sorted). In `[0, 1]`; `None` without speech beats.
pub fn beat_alignment(speech: &[f64], motion: &[f64], sigma_s: f64) -> Option<f64> {
    if speech.is_empty() {
        return None;
    }
    let two_s2 = 2.0 * sigma_s * sigma_s;
    let sum: f64 = speech
        .iter()
        .map(|&t| {
            let d = nearest(motion, t);
            if d.is_finite() {
                (-d * d / two_s2).exp()
            } else {
                0.0
            }
        })
        .sum();
    Some(sum / speech.len() as f64)
}

/// Chance level of [`beat_alignment`] for this take: the mean score after circularly shifting
/// the motion beats by `shifts` offsets spread evenly over `[1 s, duration − 1 s]`. The shift
/// keeps the motion's beat rate and rhythm and only breaks its timing relative to the speech,
/// so the gap between score and chance is what the timing contributes. `None` for takes under
/// 3 s or without speech beats.
pub fn beat_alignment_chance(
    speech: &[f64],
    motion: &[f64],
    sigma_s: f64,
    duration_s: f64,
    shifts: usize,
) -> Option<f64> {
    if speech.is_empty() || shifts == 0 || duration_s.is_nan() || duration_s < 3.0 {
        return None;
    }
    let (lo, hi) = (1.0, duration_s - 1.0);
    let mut shifted = Vec::with_capacity(motion.len());
    let mut total = 0.0;
    for k in 0..shifts {
        let s = if shifts == 1 { 0.5 * (lo + hi) } else { lo + (hi - lo) * k as f64 / (shifts - 1) as f64 };
        shifted.clear();
        shifted.extend(motion.iter().map(|&t| (t + s).rem_euclid(duration_s)));
        shifted.sort_by(f64::total_cmp);
        total += beat_alignment(speech, &shifted, sigma_s)?;
    }
    Some(total / shifts as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alignment_exact_shifted_and_empty() {
        let s = [1.0, 2.5, 4.0];
        assert_eq!(beat_alignment(&s, &s, 0.1), Some(1.0));
        let m: Vec<f64> = s.iter().map(|t| t + 0.1).collect();
        let v = beat_alignment(&s, &m, 0.1).unwrap_or(0.0);
        assert!((v - (-0.5f64).exp()).abs() < 1e-12);
        assert_eq!(beat_alignment(&s, &[], 0.1), Some(0.0));
        assert_eq!(beat_alignment(&[], &s, 0.1), None);
    }

    #[test]
    fn nearest_picks_either_side() {
        let b = [1.0, 2.0, 4.0];
        assert_eq!(nearest(&b, 0.0), 1.0);
        assert_eq!(nearest(&b, 2.9), 2.9 - 2.0);
        assert_eq!(nearest(&b, 3.5), 0.5);
        assert_eq!(nearest(&b, 9.0), 5.0);
    }

    #[test]
    fn chance_is_below_a_perfect_match() {
        let s: Vec<f64> = (0..20).map(|k| 0.7 + 1.5 * k as f64).collect();
        let c = beat_alignment_chance(&s, &s, 0.1, 30.0, 20).unwrap_or(1.0);
        assert!(c < 0.5, "{c}");
    }
}
