//! The field's kinematic measures, per joint group (arms: shoulders, elbows, wrists; torso and
//! head: spine, neck, head), on joint positions relative to the hips, resampled to 30 fps:
//!
//! - **mean speed, acceleration and jerk**: the GENEA numerical evaluation's finite
//!   differences of positions (first, second, third), the norm of each 3-D vector averaged over
//!   frames and joints (m/s, m/s², m/s³);
//! - **Hellinger distances** between the generated and the reference histograms of speed and of
//!   acceleration (the group's joints pooled; the last bin holds everything above its range);
//! - **frozen share**: the frames in which every joint of the group moves slower than 2 cm/s;
//! - **kinematic beats** (the motion beats of BEAT's and EMAGE's Beat Consistency): local minima
//!   of a joint's speed, strictly below every frame within ±7 frames, where the speed divided by
//!   its mean over the take exceeds 0.3 (so a joint at rest does not beat); their **rate** per
//!   joint per second;
//! - **Beat Consistency (BC)**: over the audio beats (speech onsets, [`crate::onsets`]), the mean
//!   of exp(−d²/2σ²), σ = 0.3 s, d = the distance to the joint's nearest motion beat (0 where
//!   the joint has none), averaged over the joints; **BC above chance**: BC minus its mean over
//!   the same motion circularly shifted by `shifts` offsets spread over the take.

use serde::{Deserialize, Serialize};

use crate::load::Motion;
use crate::measures::{hellinger, histogram, on_grid};

/// Settings of the kinematic measures (serde; missing fields take the defaults).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct KinematicOptions {
    /// Frame rate the positions are resampled to first (30 fps).
    pub fps: f64,
    /// A frame is frozen when every joint of the group is slower than this, m/s (0.02).
    pub frozen_speed: f64,
    /// Half-width of the neighbourhood a speed minimum must be strictly below, frames (7).
    pub beat_order: usize,
    /// A minimum is a beat only where speed / mean speed exceeds this (0.3).
    pub beat_threshold: f64,
    /// σ of Beat Consistency, s (0.3).
    pub bc_sigma_s: f64,
    /// Circular shifts averaged for BC's chance level (10).
    pub bc_shifts: usize,
    /// Speed histogram: bins over [0, speed_max] m/s (60 over 3 m/s).
    pub speed_bins: usize,
    pub speed_max: f64,
    /// Acceleration histogram: bins over [0, acceleration_max] m/s² (60 over 30 m/s²).
    pub acceleration_bins: usize,
    pub acceleration_max: f64,
}

impl Default for KinematicOptions {
    fn default() -> Self {
        KinematicOptions {
            fps: 30.0,
            frozen_speed: 0.02,
            beat_order: 7,
            beat_threshold: 0.3,
            bc_sigma_s: 0.3,
            bc_shifts: 10,
            speed_bins: 60,
            speed_max: 3.0,
            acceleration_bins: 60,
            acceleration_max: 30.0,
        }
    }
}

impl KinematicOptions {
    pub fn problems(&self) -> Option<String> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if !ggflow_motion::bvh::plausible_fps(self.fps) {
            return Some(format!("kinematics.fps must be 1–1000, got {}", self.fps));
        }
        if !pos(self.frozen_speed) || !pos(self.bc_sigma_s) || !pos(self.speed_max) || !pos(self.acceleration_max) {
            return Some("kinematics: frozen_speed, bc_sigma_s, speed_max and acceleration_max must be > 0".into());
        }
        if self.beat_order == 0 || self.speed_bins == 0 || self.acceleration_bins == 0 {
            return Some("kinematics: beat_order and the bin counts must be ≥ 1".into());
        }
        if !(self.beat_threshold.is_finite() && self.beat_threshold >= 0.0) {
            return Some(format!("kinematics.beat_threshold must be ≥ 0, got {}", self.beat_threshold));
        }
        if self.speed_bins > 100_000 || self.acceleration_bins > 100_000 || self.bc_shifts > 10_000 {
            return Some("kinematics: at most 100000 bins and 10000 shifts".into());
        }
        None
    }
}

/// The measures of one joint group of one take.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GroupMeasures {
    pub joints: usize,
    /// m/s, m/s², m/s³.
    pub mean_speed: f64,
    pub mean_acceleration: f64,
    pub mean_jerk: f64,
    /// 0–1.
    pub frozen_share: f64,
    /// Kinematic beats per joint per second.
    pub beat_rate: f64,
    /// `None` without audio (or without audio beats).
    pub bc: Option<f64>,
    pub bc_chance: Option<f64>,
    pub bc_above_chance: Option<f64>,
}

/// The group measures of a take, and the histograms they compare with another take's.
#[derive(Debug, Clone, PartialEq)]
pub struct Group {
    pub measures: GroupMeasures,
    speed_hist: Vec<f64>,
    acceleration_hist: Vec<f64>,
}

impl Group {
    /// Hellinger distances of (speed, acceleration) histograms between two takes' groups.
    pub fn hellinger(&self, other: &Group) -> (f64, f64) {
        (hellinger(&self.speed_hist, &other.speed_hist), hellinger(&self.acceleration_hist, &other.acceleration_hist))
    }
}

/// Finite-difference derivative (per second) of a 3-D track.
fn derivative(track: &[[f64; 3]], fps: f64) -> Vec<[f64; 3]> {
    track
        .windows(2)
        .map(|w| [(w[1][0] - w[0][0]) * fps, (w[1][1] - w[0][1]) * fps, (w[1][2] - w[0][2]) * fps])
        .collect()
}

fn norm(v: &[f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

fn mean(values: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    if n == 0 {
        0.0
    } else {
        sum / n as f64
    }
}

/// Kinematic beats of one joint's speed series: indices `i` of `speed` (speed `i` is the motion
/// from frame `i` to `i + 1`) strictly below every value within ±`order`, neighbours past the
/// ends counting as the end value (scipy's `argrelextrema`, mode "clip", so the end frames are
/// never beats), where speed / mean speed exceeds `threshold`.
pub fn kinematic_beats(speed: &[f64], order: usize, threshold: f64) -> Vec<usize> {
    let n = speed.len();
    let m = mean(speed.iter().copied());
    if n == 0 || m <= 0.0 {
        return Vec::new();
    }
    let at = |j: isize| speed[j.clamp(0, n as isize - 1) as usize];
    (0..n)
        .filter(|&i| {
            let (x, i) = (speed[i], i as isize);
            (1..=order as isize).all(|k| x < at(i + k) && x < at(i - k)) && x / m > threshold
        })
        .collect()
}

/// Beat Consistency of `audio` beats against one joint's `motion` beats (seconds).
pub fn beat_consistency(audio: &[f64], motion: &[f64], sigma_s: f64) -> Option<f64> {
    if audio.is_empty() {
        return None;
    }
    let score = audio
        .iter()
        .map(|&a| {
            let d = motion.iter().map(|&m| (m - a).abs()).fold(f64::INFINITY, f64::min);
            if d.is_finite() {
                (-(d * d) / (2.0 * sigma_s * sigma_s)).exp()
            } else {
                0.0
            }
        })
        .sum::<f64>();
    Some(score / audio.len() as f64)
}

/// The measures of `tracks` (world positions of one group, at `motion`'s frame rate), with
/// `audio_beats` (s) for BC when given.
pub fn group_measures(
    motion: &Motion,
    tracks: &[Vec<[f64; 3]>],
    audio_beats: Option<&[f64]>,
    o: &KinematicOptions,
) -> Option<Group> {
    if tracks.is_empty() {
        return None;
    }
    let fps = o.fps;
    let joints: Vec<Vec<[f64; 3]>> =
        tracks.iter().map(|t| on_grid(t, motion.hips.as_deref(), motion.fps, fps)).collect();
    let velocity: Vec<Vec<[f64; 3]>> = joints.iter().map(|t| derivative(t, fps)).collect();
    let acceleration: Vec<Vec<[f64; 3]>> = velocity.iter().map(|t| derivative(t, fps)).collect();
    let jerk: Vec<Vec<[f64; 3]>> = acceleration.iter().map(|t| derivative(t, fps)).collect();
    let speed: Vec<Vec<f64>> = velocity.iter().map(|t| t.iter().map(norm).collect()).collect();
    let acc: Vec<Vec<f64>> = acceleration.iter().map(|t| t.iter().map(norm).collect()).collect();
    let frames = speed.iter().map(Vec::len).min().unwrap_or(0);
    let duration = frames as f64 / fps;
    let frozen = (0..frames).filter(|&f| speed.iter().all(|s| s[f] < o.frozen_speed)).count();
    let beats: Vec<Vec<f64>> = speed
        .iter()
        .map(|s| {
            kinematic_beats(s, o.beat_order, o.beat_threshold).into_iter().map(|i| (i as f64 + 0.5) / fps).collect()
        })
        .collect();
    let beat_rate = if duration > 0.0 {
        beats.iter().map(Vec::len).sum::<usize>() as f64 / (beats.len() as f64 * duration)
    } else {
        0.0
    };

    let (bc, bc_chance) = match audio_beats {
        Some(audio) => {
            let inside: Vec<f64> = audio.iter().copied().filter(|&t| t < duration).collect();
            let score = |shift: f64| -> Option<f64> {
                let per_joint: Option<Vec<f64>> = beats
                    .iter()
                    .map(|b| {
                        let shifted: Vec<f64> = b.iter().map(|&t| (t + shift).rem_euclid(duration)).collect();
                        beat_consistency(&inside, &shifted, o.bc_sigma_s)
                    })
                    .collect();
                per_joint.map(|v| mean(v.into_iter()))
            };
            let bc = score(0.0);
            let chance = if o.bc_shifts == 0 || bc.is_none() {
                None
            } else {
                let shifts: Vec<f64> =
                    (1..=o.bc_shifts).filter_map(|k| score(duration * k as f64 / (o.bc_shifts + 1) as f64)).collect();
                (!shifts.is_empty()).then(|| mean(shifts.into_iter()))
            };
            (bc, chance)
        }
        None => (None, None),
    };
    let pooled = |series: &[Vec<f64>]| -> Vec<f64> { series.iter().flatten().copied().collect() };
    Some(Group {
        measures: GroupMeasures {
            joints: joints.len(),
            mean_speed: mean(speed.iter().flatten().copied()),
            mean_acceleration: mean(acc.iter().flatten().copied()),
            mean_jerk: mean(jerk.iter().flatten().map(norm)),
            frozen_share: if frames > 0 { frozen as f64 / frames as f64 } else { 0.0 },
            beat_rate,
            bc,
            bc_chance,
            bc_above_chance: bc.zip(bc_chance).map(|(b, c)| b - c),
        },
        speed_hist: histogram(&pooled(&speed), o.speed_bins, o.speed_max),
        acceleration_hist: histogram(&pooled(&acc), o.acceleration_bins, o.acceleration_max),
    })
}
