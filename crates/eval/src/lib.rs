//! Objective evaluation of generated gesture motion (`ggflow eval GENERATED.bvh --reference
//! REF.bvh [--audio IN.wav] [--json]`), after the objective measures of Ferstl's thesis
//! (§5.7.2, Eq. 5.6) plus the beat-alignment score of Li et al. 2021 (AIST++) / Liu et al.
//! 2022 (BEAT).
//!
//! Generated and reference take may use different skeletons (any the builtin skeleton maps
//! recognise) and different frame rates: everything is measured on the two wrists, in metres
//! (units detected from the skeleton height), in seconds.
//!
//! # Measures
//!
//! | field | what | unit |
//! |---|---|---|
//! | `velocity_median` | median over frames and both wrists (pooled) of the per-frame wrist velocity `(\|Δx\| + \|Δy\| + \|Δz\|) × fps` (thesis Eq. 5.6: an **L1** speed, larger than the Euclidean speed by up to √3) in world coordinates, after resampling the take to [`EvalOptions::velocity_fps`] (30 fps) | m/s |
//! | `velocity_hellinger` | Hellinger distance `sqrt(½ Σ (√p − √q)²)` between the generated and reference velocity histograms (same bins: [`EvalOptions::velocity_bins`] over `[0, velocity_max]`, faster samples in the last bin); 0 = same distribution, 1 = disjoint | 0–1 |
//! | `mean_pose_distance` | mean Euclidean distance of each wrist from its mean position, both wrists pooled, **hips-relative** (wrist − hips position per frame): how far the hands move away from their average pose. Relative to the hips so that walking or swaying the whole body does not count as gesturing; the hips' rotation is not removed, so turning the body still does | m |
//! | `gesture_rate` | strokes per minute found by the kinematic segmenter ([`ggflow_motion::segment::segment`], [`EvalOptions::segmenter`]) on the world wrist tracks, as the gesture database is built | strokes/min |
//! | `beat_alignment` | see below | 0–1 |
//! | `arms`, `torso_head` | per joint group (shoulders, elbows, wrists; spine, neck, head), relative to the hips at 30 fps ([`kinematics`]): `mean_speed`, `mean_acceleration`, `mean_jerk` (GENEA's finite differences), `frozen_share` (frames where every joint is slower than 2 cm/s), `beat_rate` (kinematic beats per joint per second), `bc`, `bc_chance`, `bc_above_chance` (Beat Consistency of BEAT and EMAGE against the speech onsets, [`onsets`]) | m/s, m/s², m/s³, 0–1, 1/s, 0–1 |
//! | `arms_speed_hellinger`, `arms_acceleration_hellinger`, `torso_head_…` | Hellinger distances of the groups' speed and acceleration histograms, generated against reference | 0–1 |
//! | `audio_onsets` | speech onsets found (BC's audio beats) | count |
//!
//! Each has a `reference_` twin (null without `--reference`); the report also gives the
//! durations, frame counts, frame rates, skeleton names, stroke and beat counts.
//!
//! # Beat alignment
//!
//! *Speech beats* are the peaks of the F0 contour (Praat autocorrelation pitch, 75–600 Hz,
//! every 10 ms, 0 = unvoiced) chosen with `scipy.signal.find_peaks` semantics and a
//! prominence calibrated so that there is one peak per 1.5 s (`calibrate_prominence`): the
//! same peaks the synthesis places gestures on. *Motion beats* are the kinematic beats of the
//! wrists: local maxima of each wrist's smoothed Euclidean speed (0.1 s moving average) that
//! reach 0.3 m/s with a prominence of 0.2 m/s (the segmenter's stroke-peak thresholds) and lie
//! at least 0.2 s apart per hand; both hands' beats are merged.
//!
//! `beat_alignment = (1/|S|) Σ_{s∈S} exp(−d(s)² / 2σ²)` with `d(s)` the distance from speech
//! beat `s` to the nearest motion beat and σ = 0.1 s. It is 1 when every speech beat has a
//! speed peak exactly on it and falls to ~0 for peaks ≥ 3σ = 0.3 s away; 0 when the motion has
//! no beats. It measures whether the pitch accents are *accompanied* by a movement peak (a
//! recall-like score): motion with very many beats scores high whatever its timing, so read it
//! next to `beat_alignment_chance`, the same score with the motion beats circularly shifted by
//! 20 offsets between 1 s and the duration − 1 s (same beat rate, timing broken). Li et al.
//! average over motion beats (towards the nearest music beat) instead; BEAT, like here, over
//! the beats of one side to the nearest of the other. Speed *maxima* are used rather than the
//! velocity minima of AIST++/BEAT because the synthesis puts the stroke's 55 % point, i.e. its
//! speed peak, on the pitch peak (thesis §7.4). Only speech beats inside the motion's duration
//! count.
//!
//! # The real ZeroEGGS take against itself
//!
//! `ggflow eval 067_Speech_2_x_1_0.bvh --reference 067_Speech_2_x_1_0.bvh --audio
//! 067_Speech_2_x_1_0.wav` (`paired/zeggs-067`: 68.8 s, 2065 frames at 30 fps, default
//! options; checked by `tests/real_data.rs`) gives:
//!
//! | measure | value |
//! |---|---|
//! | `velocity_median` (= reference) | 0.512 m/s (L1; the Euclidean median is 0.353 m/s; hips-relative L1 0.456 m/s) |
//! | `velocity_hellinger` | 0 |
//! | `mean_pose_distance` | 0.253 m |
//! | `gesture_rate` | 33.1 strokes/min (38 strokes; the thesis speakers, §5.2.1: 33.6 and 38.1) |
//! | `speech_beats` / `motion_beats` | 46 (one per 1.5 s) / 134 (both hands) |
//! | `beat_alignment` | 0.569 (σ = 0.1 s; 0.805 with σ = 0.2 s) |
//! | `beat_alignment_chance` | 0.324 |
//!
//! The whole evaluation takes about 0.2 s in a release build, most of it the pitch analysis.
//! For scale: the same motion delayed by 0.5 s against its speech scores 0.440 (chance 0.340)
//! with a velocity Hellinger distance of 0.006 to the original; the damped extreme, both wrists
//! frozen at their mean world position, has velocity median 0, Hellinger distance 0.930 to the
//! real take and beat alignment 0 (its mean pose distance is 0.114 m, not 0, because it is
//! measured relative to the swaying hips).
//!
//! The median frame moves at about a third of the stroke peak speeds (1.4–1.5 m/s, measured
//! by ggflow, not a thesis figure) because the hands rest, hold and prepare for much of the
//! take. Real motion aligns with its own speech clearly above chance but far from 1: speakers
//! do not put a speed peak on every pitch peak, and pitch peaks are only one kind of prosodic
//! beat. So a generated take is "as aligned as the real one" near 0.57 on this take, not near 1.

mod beats;
mod error;
pub mod kinematics;
mod load;
mod measures;
pub mod onsets;

use std::path::Path;

use ggflow_motion::segment::{segment, SegmenterParams};
use ggflow_motion::skeleton::SkeletonMap;
use serde::{Deserialize, Serialize};

pub use beats::{beat_alignment, beat_alignment_chance, f0_contour, motion_beats, speech_beats, speech_beats_from_f0};
pub use error::EvalError;
pub use kinematics::{GroupMeasures, KinematicOptions};
pub use load::{Motion, Speech, MIN_FRAMES};
pub use measures::{hellinger, histogram, l1_velocities, mean_pose_distance, median, resample};
pub use onsets::{speech_onsets, OnsetOptions};

/// How speech beats are picked from the pitch contour (defaults: those of the synthesis).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SpeechBeatOptions {
    /// Lowest F0 considered, Hz (75).
    pub pitch_floor_hz: f64,
    /// Highest F0 considered, Hz (600).
    pub pitch_ceiling_hz: f64,
    /// Pitch frame step, s (0.01).
    pub pitch_step_s: f64,
    /// Peaks per second the prominence is calibrated to when `prominence_hz` is absent
    /// (1/1.5: the thesis speakers' one gesture per 1.5 s).
    pub target_rate_per_s: f64,
    /// A fixed minimum prominence (Hz) instead of the calibration.
    pub prominence_hz: Option<f64>,
    /// Minimum distance between speech beats, s (scipy `distance`; none by default, as the
    /// synthesis).
    pub min_distance_s: Option<f64>,
}

impl Default for SpeechBeatOptions {
    fn default() -> Self {
        SpeechBeatOptions {
            pitch_floor_hz: 75.0,
            pitch_ceiling_hz: 600.0,
            pitch_step_s: 0.01,
            target_rate_per_s: ggflow_timing::slots::DEFAULT_GESTURE_RATE_PER_S,
            prominence_hz: None,
            min_distance_s: None,
        }
    }
}

/// How motion beats are picked from the wrist speed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MotionBeatOptions {
    /// Moving-average window on the Euclidean wrist speed, s (0.1, as the segmenter).
    pub smooth_s: f64,
    /// Minimum speed at a beat, m/s (0.3, the segmenter's `min_peak_speed`): slower bumps are
    /// fidgeting, not beats.
    pub min_speed: f64,
    /// Minimum prominence of a beat, m/s (0.2, the segmenter's `min_prominence`).
    pub min_prominence: f64,
    /// Minimum distance between two beats of one hand, s (0.2).
    pub min_distance_s: f64,
}

impl Default for MotionBeatOptions {
    fn default() -> Self {
        MotionBeatOptions { smooth_s: 0.1, min_speed: 0.3, min_prominence: 0.2, min_distance_s: 0.2 }
    }
}

/// Settings of the evaluation (serde; missing fields take the defaults).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EvalOptions {
    /// Number of velocity histogram bins (60, i.e. 0.05 m/s wide).
    pub velocity_bins: usize,
    /// Upper edge of the velocity histogram, m/s (3.0); faster samples count in the last bin.
    pub velocity_max: f64,
    /// Frame rate both takes are linearly resampled to before velocities are taken (30 fps,
    /// the rate of ZeroEGGS, GENEA and Trinity), since a per-frame L1 velocity depends on the
    /// sampling rate. Rates within 0.5 % of it are left alone. `None`: native rates.
    pub velocity_fps: Option<f64>,
    /// Measure velocities relative to the hips instead of in world space (the thesis' choice).
    pub velocity_relative_to_hips: bool,
    /// σ of the beat-alignment Gaussian, s (0.1, as Li et al. 2021 and BEAT).
    pub beat_sigma_s: f64,
    /// Number of shifted copies averaged for `beat_alignment_chance` (20; 0 = skip).
    pub chance_shifts: usize,
    pub speech_beats: SpeechBeatOptions,
    pub motion_beats: MotionBeatOptions,
    /// Kinematic segmenter settings for the gesture rate.
    pub segmenter: SegmenterParams,
    /// The kinematic measures per joint group and Beat Consistency.
    pub kinematics: KinematicOptions,
    /// The speech onsets Beat Consistency takes as audio beats.
    pub onsets: OnsetOptions,
}

impl Default for EvalOptions {
    fn default() -> Self {
        EvalOptions {
            velocity_bins: 60,
            velocity_max: 3.0,
            velocity_fps: Some(30.0),
            velocity_relative_to_hips: false,
            beat_sigma_s: 0.1,
            chance_shifts: 20,
            speech_beats: SpeechBeatOptions::default(),
            motion_beats: MotionBeatOptions::default(),
            segmenter: SegmenterParams::default(),
            kinematics: KinematicOptions::default(),
            onsets: OnsetOptions::default(),
        }
    }
}

impl EvalOptions {
    /// Rejects settings that would make a measure meaningless (non-positive widths, rates...).
    pub fn validate(&self) -> Result<(), EvalError> {
        let bad = |m: String| Err(EvalError::Options(m));
        if let Some(problem) = self.kinematics.problems() {
            return bad(problem);
        }
        if self.onsets.n_fft < 2 || self.onsets.n_fft > 1 << 16 || self.onsets.hop == 0 || self.onsets.n_mels == 0 {
            return bad("onsets: n_fft must be 2–65536, hop and n_mels ≥ 1".into());
        }
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if self.velocity_bins == 0 || self.velocity_bins > 100_000 {
            return bad(format!("velocity_bins must be 1..=100000, got {}", self.velocity_bins));
        }
        if !pos(self.velocity_max) {
            return bad(format!("velocity_max must be > 0 m/s, got {}", self.velocity_max));
        }
        if let Some(f) = self.velocity_fps {
            if !ggflow_motion::bvh::plausible_fps(f) {
                return bad(format!("velocity_fps must be 1–1000, got {f}"));
            }
        }
        if !pos(self.beat_sigma_s) {
            return bad(format!("beat_sigma_s must be > 0 s, got {}", self.beat_sigma_s));
        }
        let s = &self.speech_beats;
        if !(pos(s.pitch_floor_hz) && pos(s.pitch_ceiling_hz) && s.pitch_ceiling_hz > s.pitch_floor_hz) {
            return bad(format!(
                "pitch range must be 0 < floor < ceiling, got {}–{} Hz",
                s.pitch_floor_hz, s.pitch_ceiling_hz
            ));
        }
        if !(pos(s.pitch_step_s) && s.pitch_step_s <= 1.0) {
            return bad(format!("pitch_step_s must be in (0, 1] s, got {}", s.pitch_step_s));
        }
        if !pos(s.target_rate_per_s) {
            return bad(format!("target_rate_per_s must be > 0, got {}", s.target_rate_per_s));
        }
        if let Some(p) = s.prominence_hz {
            if !(p.is_finite() && p >= 0.0) {
                return bad(format!("prominence_hz must be ≥ 0, got {p}"));
            }
        }
        if let Some(d) = s.min_distance_s {
            if !(d.is_finite() && d >= 0.0) {
                return bad(format!("speech min_distance_s must be ≥ 0, got {d}"));
            }
        }
        let m = &self.motion_beats;
        for (name, v) in [
            ("motion smooth_s", m.smooth_s),
            ("motion min_speed", m.min_speed),
            ("motion min_prominence", m.min_prominence),
            ("motion min_distance_s", m.min_distance_s),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(format!("{name} must be ≥ 0, got {v}"));
            }
        }
        let g = &self.segmenter;
        for (name, v) in [
            ("segmenter smooth_s", g.smooth_s),
            ("segmenter min_peak_distance_s", g.min_peak_distance_s),
            ("segmenter min_stroke_s", g.min_stroke_s),
            ("segmenter max_stroke_s", g.max_stroke_s),
            ("segmenter min_hold_s", g.min_hold_s),
        ] {
            if !(v.is_finite() && (0.0..=3600.0).contains(&v)) {
                return bad(format!("{name} must be 0–3600 s, got {v}"));
            }
        }
        Ok(())
    }
}

/// The result of an evaluation (serialises to the `--json` output). `reference_*` fields are
/// `null` without a reference take, beat fields `null` without audio.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EvalReport {
    pub generated: String,
    pub reference: Option<String>,
    pub audio: Option<String>,
    /// Unit of every velocity field: `"m/s"` (L1 speed, thesis Eq. 5.6).
    pub velocity_unit: &'static str,
    /// Unit of every distance field: `"m"`.
    pub distance_unit: &'static str,
    /// Unit of the gesture rates: `"strokes/min"`.
    pub rate_unit: &'static str,

    /// Skeleton map that recognised the file.
    pub skeleton: String,
    pub reference_skeleton: Option<String>,
    pub fps: f64,
    pub reference_fps: Option<f64>,
    pub frames: usize,
    pub reference_frames: Option<usize>,
    /// Seconds (`frames / fps`).
    pub duration_s: f64,
    pub reference_duration_s: Option<f64>,
    pub audio_duration_s: Option<f64>,

    /// Median per-frame L1 wrist velocity, both wrists pooled (m/s).
    pub velocity_median: f64,
    pub reference_velocity_median: Option<f64>,
    /// Hellinger distance of the two velocity histograms (0 = same, 1 = disjoint).
    pub velocity_hellinger: Option<f64>,

    /// Mean distance of the wrists from their mean (hips-relative) position (m).
    pub mean_pose_distance: f64,
    pub reference_mean_pose_distance: Option<f64>,

    /// Strokes found by the kinematic segmenter.
    pub strokes: usize,
    pub reference_strokes: Option<usize>,
    /// Strokes per minute.
    pub gesture_rate: f64,
    pub reference_gesture_rate: Option<f64>,

    /// Speech beats (pitch peaks) inside the generated take's duration.
    pub speech_beats: Option<usize>,
    pub reference_speech_beats: Option<usize>,
    /// Motion beats (wrist speed peaks, both hands).
    pub motion_beats: usize,
    pub reference_motion_beats: Option<usize>,
    /// Beat alignment score, 0–1 (see the crate docs).
    pub beat_alignment: Option<f64>,
    pub reference_beat_alignment: Option<f64>,
    /// The score with the motion beats shifted away from the speech: the chance level.
    pub beat_alignment_chance: Option<f64>,
    pub reference_beat_alignment_chance: Option<f64>,

    /// Speech onsets (librosa-style spectral flux), the audio beats of Beat Consistency.
    pub audio_onsets: Option<usize>,
    /// Kinematic measures of the arms (shoulders, elbows, wrists) and of the torso and head
    /// (spine, neck, head), relative to the hips at 30 fps; `None` where the skeleton map
    /// finds none of the group's joints.
    pub arms: Option<GroupMeasures>,
    pub reference_arms: Option<GroupMeasures>,
    pub torso_head: Option<GroupMeasures>,
    pub reference_torso_head: Option<GroupMeasures>,
    /// Hellinger distances of the speed and acceleration histograms, generated against reference.
    pub arms_speed_hellinger: Option<f64>,
    pub arms_acceleration_hellinger: Option<f64>,
    pub torso_head_speed_hellinger: Option<f64>,
    pub torso_head_acceleration_hellinger: Option<f64>,

    /// Things worth knowing about how the figures were obtained (missing hips, mismatched
    /// durations, no voiced speech...).
    pub notes: Vec<String>,
    /// The settings used.
    pub options: EvalOptions,
}

/// Measures of one take.
#[derive(Debug, Clone, PartialEq)]
struct TakeMeasures {
    velocities: Vec<f64>,
    velocity_median: f64,
    mean_pose_distance: f64,
    strokes: usize,
    gesture_rate: f64,
    motion_beats: Vec<f64>,
    speech_beats: Option<usize>,
    beat_alignment: Option<f64>,
    chance: Option<f64>,
}

/// Per-frame L1 wrist velocities (m/s) of the left and the right wrist, as every velocity measure
/// of the report sees them: relative to the hips and resampled to
/// [`EvalOptions::velocity_fps`] when the options say so. Returns them with their frame rate.
pub fn wrist_velocities(m: &Motion, o: &EvalOptions) -> (Vec<f64>, Vec<f64>, f64) {
    let fps = m.fps;
    let origin = m.hips.as_deref().filter(|_| o.velocity_relative_to_hips);
    let vfps = match o.velocity_fps {
        Some(target) if ((fps - target) / target).abs() > 0.005 => target,
        _ => fps,
    };
    let prep = |t: &[[f64; 3]]| measures::on_grid(t, origin, fps, vfps);
    let (mut left, mut right) = (Vec::with_capacity(m.num_frames), Vec::with_capacity(m.num_frames));
    measures::l1_velocities(&prep(&m.left_wrist), vfps, &mut left);
    measures::l1_velocities(&prep(&m.right_wrist), vfps, &mut right);
    (left, right, vfps)
}

fn measure(
    m: &Motion,
    speech: Option<(&[f64], f64)>,
    o: &EvalOptions,
    label: &str,
    notes: &mut Vec<String>,
) -> TakeMeasures {
    let fps = m.fps;
    let (left, right, _) = wrist_velocities(m, o);
    let mut velocities = left;
    velocities.extend(right);
    let velocity_median = measures::median(&velocities).unwrap_or(0.0);

    let mean_pose_distance = match &m.hips {
        Some(h) => {
            let (l, r) = (measures::relative_to(&m.left_wrist, h), measures::relative_to(&m.right_wrist, h));
            measures::mean_pose_distance(&[&l, &r])
        }
        None => {
            notes.push(format!("{label}: no hips joint; mean pose distance measured in world space"));
            measures::mean_pose_distance(&[&m.left_wrist, &m.right_wrist])
        }
    };

    let seg = segment(Some(&m.left_wrist), Some(&m.right_wrist), fps, &o.segmenter);
    let duration = m.duration_s();
    let strokes = seg.strokes.len();
    let gesture_rate = strokes as f64 / (duration / 60.0);

    let motion = beats::motion_beats(&m.left_wrist, &m.right_wrist, fps, &o.motion_beats);
    let (speech_beats, beat_alignment, chance) = match speech {
        Some((all, audio_dur)) => {
            // Speech after the end of the motion (or motion after the end of the speech) has
            // no counterpart to align with; scoring it would only measure the length mismatch.
            let span = duration.min(audio_dur);
            let inside: Vec<f64> = all.iter().copied().filter(|&t| t < span).collect();
            let motion_in: Vec<f64> = motion.iter().copied().filter(|&t| t < span).collect();
            let ba = beats::beat_alignment(&inside, &motion_in, o.beat_sigma_s);
            let ch = beats::beat_alignment_chance(&inside, &motion_in, o.beat_sigma_s, span, o.chance_shifts);
            if inside.is_empty() {
                notes.push(format!(
                    "{label}: no pitch peaks inside the take (no voiced speech?); beat alignment not defined"
                ));
            }
            (Some(inside.len()), ba, ch)
        }
        None => (None, None, None),
    };
    TakeMeasures {
        velocities,
        velocity_median,
        mean_pose_distance,
        strokes,
        gesture_rate,
        motion_beats: motion,
        speech_beats,
        beat_alignment,
        chance,
    }
}

/// Evaluate already-loaded motion (and speech). `speech` is decoded audio; its beats are
/// computed once and used for both takes.
pub fn evaluate_motion(
    generated: &Motion,
    reference: Option<&Motion>,
    speech: Option<&Speech>,
    options: &EvalOptions,
) -> Result<EvalReport, EvalError> {
    options.validate()?;
    generated.validate()?;
    if let Some(r) = reference {
        r.validate()?;
    }
    let mut notes = Vec::new();
    let speech_info = match speech {
        Some(s) => {
            s.validate()?;
            Some((beats::speech_beats(s, &options.speech_beats)?, s.duration_s()))
        }
        None => None,
    };
    let sp = speech_info.as_ref().map(|(b, d)| (b.as_slice(), *d));
    if let Some((_, ad)) = sp {
        for (label, m) in std::iter::once(("generated", generated)).chain(reference.map(|r| ("reference", r))) {
            let d = m.duration_s();
            if (d - ad).abs() > 0.5 {
                notes.push(format!(
                    "{label} lasts {d:.2} s but the audio {ad:.2} s; beats are compared over the first {:.2} s",
                    d.min(ad)
                ));
            }
        }
    }
    let g = measure(generated, sp, options, "generated", &mut notes);
    let r = reference.map(|r| measure(r, sp, options, "reference", &mut notes));
    if let (Some(v), Some(target)) = (reference, options.velocity_fps) {
        if (v.fps - generated.fps).abs() > 1e-3 * generated.fps {
            notes.push(format!(
                "frame rates differ ({:.3} vs {:.3} fps); velocities compared after resampling to {target} fps",
                generated.fps, v.fps
            ));
        }
    }
    let onsets = speech.map(|s| onsets::speech_onsets(&s.samples, s.sample_rate, &options.onsets));
    let k = &options.kinematics;
    let groups = |m: &Motion| {
        (
            kinematics::group_measures(m, &m.arms, onsets.as_deref(), k),
            kinematics::group_measures(m, &m.torso_head, onsets.as_deref(), k),
        )
    };
    let (g_arms, g_torso) = groups(generated);
    let (r_arms, r_torso) = reference.map(groups).unwrap_or((None, None));
    let pair = |a: &Option<kinematics::Group>, b: &Option<kinematics::Group>| match (a, b) {
        (Some(a), Some(b)) => Some(a.hellinger(b)),
        _ => None,
    };
    let (arms_h, torso_h) = (pair(&g_arms, &r_arms), pair(&g_torso, &r_torso));
    let hellinger = r.as_ref().map(|r| {
        let hg = measures::histogram(&g.velocities, options.velocity_bins, options.velocity_max);
        let hr = measures::histogram(&r.velocities, options.velocity_bins, options.velocity_max);
        measures::hellinger(&hg, &hr)
    });
    Ok(EvalReport {
        generated: generated.source.display().to_string(),
        reference: reference.map(|r| r.source.display().to_string()),
        audio: speech.map(|s| s.source.display().to_string()),
        velocity_unit: "m/s",
        distance_unit: "m",
        rate_unit: "strokes/min",
        skeleton: generated.skeleton.clone(),
        reference_skeleton: reference.map(|r| r.skeleton.clone()),
        fps: generated.fps,
        reference_fps: reference.map(|r| r.fps),
        frames: generated.num_frames,
        reference_frames: reference.map(|r| r.num_frames),
        duration_s: generated.duration_s(),
        reference_duration_s: reference.map(Motion::duration_s),
        audio_duration_s: speech.map(Speech::duration_s),
        velocity_median: g.velocity_median,
        reference_velocity_median: r.as_ref().map(|r| r.velocity_median),
        velocity_hellinger: hellinger,
        mean_pose_distance: g.mean_pose_distance,
        reference_mean_pose_distance: r.as_ref().map(|r| r.mean_pose_distance),
        strokes: g.strokes,
        reference_strokes: r.as_ref().map(|r| r.strokes),
        gesture_rate: g.gesture_rate,
        reference_gesture_rate: r.as_ref().map(|r| r.gesture_rate),
        speech_beats: g.speech_beats,
        reference_speech_beats: r.as_ref().and_then(|r| r.speech_beats),
        motion_beats: g.motion_beats.len(),
        reference_motion_beats: r.as_ref().map(|r| r.motion_beats.len()),
        beat_alignment: g.beat_alignment,
        reference_beat_alignment: r.as_ref().and_then(|r| r.beat_alignment),
        beat_alignment_chance: g.chance,
        reference_beat_alignment_chance: r.as_ref().and_then(|r| r.chance),
        audio_onsets: onsets.as_ref().map(Vec::len),
        arms: g_arms.map(|g| g.measures),
        reference_arms: r_arms.map(|g| g.measures),
        torso_head: g_torso.map(|g| g.measures),
        reference_torso_head: r_torso.map(|g| g.measures),
        arms_speed_hellinger: arms_h.map(|h| h.0),
        arms_acceleration_hellinger: arms_h.map(|h| h.1),
        torso_head_speed_hellinger: torso_h.map(|h| h.0),
        torso_head_acceleration_hellinger: torso_h.map(|h| h.1),
        notes,
        options: *options,
    })
}

/// Read the files and evaluate: `generated` (BVH), optionally against `reference` (BVH, any
/// recognised skeleton and frame rate) and the speech `audio` (WAV) for beat alignment.
pub fn evaluate(
    generated: &Path,
    reference: Option<&Path>,
    audio: Option<&Path>,
    options: &EvalOptions,
) -> Result<EvalReport, EvalError> {
    evaluate_with_maps(generated, reference, audio, options, &SkeletonMap::builtin())
}

/// [`evaluate`] with both takes' skeletons detected among `maps`.
pub fn evaluate_with_maps(
    generated: &Path,
    reference: Option<&Path>,
    audio: Option<&Path>,
    options: &EvalOptions,
    maps: &[SkeletonMap],
) -> Result<EvalReport, EvalError> {
    // Options first: a typo in the settings should not cost a file read.
    options.validate()?;
    let g = Motion::read_with_maps(generated, maps)?;
    let r = match reference {
        // Evaluating a take against itself is a common sanity check; parse it once.
        Some(p) if p == generated => Some(g.clone()),
        Some(p) => Some(Motion::read_with_maps(p, maps)?),
        None => None,
    };
    let s = audio.map(Speech::read).transpose()?;
    evaluate_motion(&g, r.as_ref(), s.as_ref(), options)
}
