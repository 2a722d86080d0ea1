//! The kinematic measures and Beat Consistency on synthetic motion and sound with known answers.

use std::f64::consts::PI;
use std::path::PathBuf;

use ggflow_eval::kinematics::{beat_consistency, group_measures, kinematic_beats, KinematicOptions};
use ggflow_eval::{speech_onsets, Motion, OnsetOptions};

const FPS: f64 = 30.0;

/// A take whose arm group is `tracks` (metres), hips fixed at the origin.
fn take(tracks: Vec<Vec<[f64; 3]>>) -> Motion {
    let n = tracks[0].len();
    Motion {
        source: PathBuf::from("synthetic"),
        skeleton: "synthetic".into(),
        fps: FPS,
        num_frames: n,
        left_wrist: tracks[0].clone(),
        right_wrist: tracks[0].clone(),
        hips: Some(vec![[0.0; 3]; n]),
        arms: tracks,
        torso_head: Vec::new(),
    }
}

fn frames(seconds: f64) -> usize {
    (seconds * FPS) as usize
}

#[test]
fn a_joint_on_a_circle_has_its_speed_acceleration_and_jerk() {
    // Radius 0.2 m at 0.5 turns per second: speed rω, acceleration rω², jerk rω³.
    let (r, w) = (0.2, 2.0 * PI * 0.5);
    let track: Vec<[f64; 3]> =
        (0..frames(10.0)).map(|i| i as f64 / FPS).map(|t| [r * (w * t).cos(), 1.0 + r * (w * t).sin(), 0.0]).collect();
    let g = group_measures(&take(vec![track]), &[], None, &KinematicOptions::default());
    assert!(g.is_none(), "no joints, no group");
    let track2 = (0..frames(10.0))
        .map(|i| i as f64 / FPS)
        .map(|t| [r * (w * t).cos(), 1.0 + r * (w * t).sin(), 0.0])
        .collect::<Vec<_>>();
    let m = take(vec![track2.clone()]);
    let g = group_measures(&m, &m.arms, None, &KinematicOptions::default()).unwrap().measures;
    // Finite differences of a sampled circle: within 1 % at 30 fps for ω = π.
    let close = |got: f64, want: f64| (got / want - 1.0).abs() < 0.01;
    assert!(close(g.mean_speed, r * w), "{} vs {}", g.mean_speed, r * w);
    assert!(close(g.mean_acceleration, r * w * w), "{} vs {}", g.mean_acceleration, r * w * w);
    assert!(close(g.mean_jerk, r * w * w * w), "{} vs {}", g.mean_jerk, r * w * w * w);
    assert_eq!(g.frozen_share, 0.0);
    assert!(g.bc.is_none());
}

#[test]
fn a_body_still_half_the_time_is_half_frozen() {
    // 5 s still, then 5 s moving at 0.1 m/s; the second joint always moves.
    let n = frames(10.0);
    let a: Vec<[f64; 3]> =
        (0..n).map(|i| [if i < n / 2 { 0.0 } else { (i - n / 2) as f64 * 0.1 / FPS }, 0.0, 0.0]).collect();
    let b: Vec<[f64; 3]> = (0..n).map(|i| [0.0, i as f64 * 0.1 / FPS, 0.0]).collect();
    let o = KinematicOptions::default();
    let one = take(vec![a.clone()]);
    let g = group_measures(&one, &one.arms, None, &o).unwrap().measures;
    assert!((g.frozen_share - 0.5).abs() < 0.01, "{}", g.frozen_share);
    // A frame is frozen only when every joint of the group is.
    let two = take(vec![a, b]);
    assert_eq!(group_measures(&two, &two.arms, None, &o).unwrap().measures.frozen_share, 0.0);
}

/// A joint moving along x whose speed is v0 · (1 + 0.5 sin 2πft): speed minima (beats) once per
/// period at t = (3/4 + k) / f, where speed / mean = 0.5 > 0.3.
fn pulsing(f: f64, seconds: f64) -> Vec<[f64; 3]> {
    let v0 = 0.3;
    (0..frames(seconds))
        .map(|i| i as f64 / FPS)
        .map(|t| [v0 * (t - 0.5 / (2.0 * PI * f) * (2.0 * PI * f * t).cos()), 1.0, 0.0])
        .collect()
}

#[test]
fn kinematic_beats_are_the_speed_minima_above_the_threshold() {
    let f = 1.0;
    let m = take(vec![pulsing(f, 20.0)]);
    let g = group_measures(&m, &m.arms, None, &KinematicOptions::default()).unwrap().measures;
    // 20 minima in 20 s, less the one that may fall at the very end.
    assert!((g.beat_rate - f).abs() <= 0.06, "{} beats/s", g.beat_rate);

    // The threshold: minima near standstill are not beats.
    let speed: Vec<f64> = (0..600).map(|i| (2.0 * PI * i as f64 / 60.0).sin().abs()).collect();
    assert!(kinematic_beats(&speed, 7, 0.3).is_empty(), "minima at zero speed are rests, not beats");
    assert_eq!(kinematic_beats(&speed, 7, 0.0).len(), 19, "without the threshold: every interior zero");
    // Strictly below all of ±order: a plateau is no beat, the end frames never are.
    assert!(kinematic_beats(&[3.0, 2.0, 1.0, 1.0, 2.0, 3.0], 2, 0.0).is_empty());
    assert_eq!(kinematic_beats(&[3.0, 2.0, 1.0, 2.0, 3.0], 2, 0.0), vec![2]);
    assert!(kinematic_beats(&[1.0, 2.0, 3.0], 1, 0.0).is_empty());
}

#[test]
fn beat_consistency_is_one_on_the_beats_and_falls_with_distance() {
    assert_eq!(beat_consistency(&[1.0, 2.0], &[1.0, 2.0], 0.3), Some(1.0));
    let half = beat_consistency(&[1.5], &[1.0, 2.0], 0.3).unwrap();
    assert!((half - (-(0.25f64) / 0.18).exp()).abs() < 1e-12, "{half}");
    assert_eq!(beat_consistency(&[], &[1.0], 0.3), None);
    assert_eq!(beat_consistency(&[1.0], &[], 0.3), Some(0.0), "a joint without beats scores 0");

    // On a take: audio beats at the motion's speed minima give BC near 1, far above chance.
    let f = 1.0;
    let m = take(vec![pulsing(f, 20.0)]);
    let audio: Vec<f64> = (0..19).map(|k| (0.75 + k as f64) / f).collect();
    let g = group_measures(&m, &m.arms, Some(&audio), &KinematicOptions::default()).unwrap().measures;
    let (bc, chance) = (g.bc.unwrap(), g.bc_chance.unwrap());
    assert!(bc > 0.99, "BC {bc}");
    // Shifts spread over the take land anywhere in the 1 s period: chance is the mean of
    // exp(−d²/2σ²) for d uniform in [0, 0.5] s, about 0.62.
    assert!((0.5..0.75).contains(&chance), "chance {chance}");
    assert!((g.bc_above_chance.unwrap() - (bc - chance)).abs() < 1e-12);
    // Audio beats half a period off score exp(−0.5²/2σ²).
    let off: Vec<f64> = audio.iter().map(|t| t - 0.5).collect();
    let g = group_measures(&m, &m.arms, Some(&off), &KinematicOptions::default()).unwrap().measures;
    assert!((g.bc.unwrap() - (-(0.25f64) / 0.18).exp()).abs() < 0.03, "{:?}", g.bc);
}

#[test]
fn histograms_of_the_same_motion_are_at_distance_zero_and_of_disjoint_speeds_one() {
    let o = KinematicOptions::default();
    let slow: Vec<[f64; 3]> = (0..300).map(|i| [i as f64 * 0.2 / FPS, 0.0, 0.0]).collect();
    let fast: Vec<[f64; 3]> = (0..300).map(|i| [i as f64 * 2.0 / FPS, 0.0, 0.0]).collect();
    let (a, b) = (take(vec![slow.clone()]), take(vec![fast]));
    let ga = group_measures(&a, &a.arms, None, &o).unwrap();
    let gb = group_measures(&b, &b.arms, None, &o).unwrap();
    assert_eq!(ga.hellinger(&ga), (0.0, 0.0));
    let (speed, acc) = ga.hellinger(&gb);
    assert!((speed - 1.0).abs() < 1e-12, "disjoint speeds: {speed}");
    assert!(acc.abs() < 1e-12, "both at constant velocity: {acc}");
}

#[test]
fn onsets_are_found_at_the_start_of_each_tone_burst() {
    let rate = 16000u32;
    let starts = [0.5, 1.3, 2.0, 2.9, 3.6];
    let mut x = vec![0f32; (4.5 * f64::from(rate)) as usize];
    for &s in &starts {
        let first = (s * f64::from(rate)) as usize;
        // A 5 ms attack, then a decay to silence: the onset is the attack, nothing else.
        for i in 0..(0.4 * f64::from(rate)) as usize {
            let t = i as f64 / f64::from(rate);
            let envelope = (t / 0.005).min(1.0) * (-t * 15.0).exp();
            x[first + i] = (0.4 * (2.0 * PI * 440.0 * t).sin() * envelope) as f32;
        }
    }
    let onsets = speech_onsets(&x, rate, &OnsetOptions::default());
    // Each burst gives onsets within one hop (32 ms) plus librosa's two-frame delay of its start,
    // and nothing else.
    for &s in &starts {
        assert!(onsets.iter().any(|&o| (o - s).abs() <= 0.1), "no onset near {s}: {onsets:?}");
    }
    for &o in &onsets {
        assert!(starts.iter().any(|&s| (o - s).abs() <= 0.1), "onset {o} is no burst start: {onsets:?}");
    }
    assert!(speech_onsets(&vec![0.0; 32000], rate, &OnsetOptions::default()).is_empty(), "silence has no onsets");
}
