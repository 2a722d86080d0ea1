//! The real ZeroEGGS take evaluated against itself with its own speech. Runs when the data
//! folder (`$GGFLOW_DATA`, default `../shared/data` next to the workspace) is present;
//! otherwise it prints why it is skipped.

use std::time::Instant;

use ggflow_eval::{evaluate, EvalOptions};

#[test]
fn zeggs_take_against_itself() {
    let take = ["paired/zeggs-067/067_Speech_2_x_1_0.bvh", "paired/zeggs-067/067_Speech_2_x_1_0.wav"];
    let Some(data) = ggflow_test_support::shared_data(&take) else { return };
    let (bvh, wav) = (data.join(take[0]), data.join(take[1]));
    let t0 = Instant::now();
    let rep = evaluate(&bvh, Some(&bvh), Some(&wav), &EvalOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    let elapsed = t0.elapsed().as_secs_f64();
    println!("{}", serde_json::to_string_pretty(&rep).unwrap_or_default());
    println!("evaluation took {elapsed:.3} s");

    assert_eq!(rep.skeleton, "zeggs");
    assert_eq!(rep.frames, 2065);
    assert!((rep.duration_s - 68.83).abs() < 0.05, "{}", rep.duration_s);
    assert_eq!(rep.velocity_hellinger, Some(0.0));
    assert_eq!(rep.reference_velocity_median, Some(rep.velocity_median));
    // Conversational motion with rests: a median frame well below the stroke peak speeds.
    assert!((0.02..0.6).contains(&rep.velocity_median), "{}", rep.velocity_median);
    assert!((0.02..0.5).contains(&rep.mean_pose_distance), "{}", rep.mean_pose_distance);
    // ~34 strokes/min on this take from the kinematic segmenter (ggflow's measure; thesis §5.2.1 speakers: 33.6, 38.1).
    assert!((20.0..50.0).contains(&rep.gesture_rate), "{}", rep.gesture_rate);
    // One pitch peak per 1.5 s.
    let beats = rep.speech_beats.unwrap_or(0);
    assert!((38..=55).contains(&beats), "{beats}");
    let ba = rep.beat_alignment.unwrap_or(-1.0);
    let chance = rep.beat_alignment_chance.unwrap_or(-1.0);
    assert!((0.0..=1.0).contains(&ba) && (0.0..=1.0).contains(&chance), "{ba} {chance}");
    assert!(ba > 0.1, "{ba}");
    assert_eq!(rep.reference_beat_alignment, rep.beat_alignment);
}
