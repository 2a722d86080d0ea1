//! Synthetic takes with known answers, built as in-memory BVH text on simple skeletons the
//! builtin maps recognise (no external data).

use std::f64::consts::PI;
use std::path::Path;

use ggflow_eval::{evaluate, evaluate_motion, EvalError, EvalOptions, Motion, Speech};
use ggflow_test_support::{pcm16, write_wav};

/// Joint names of a simple skeleton: hips, chest, chest2, neck, head, then per side collar,
/// shoulder, elbow, wrist, then hip, knee, ankle.
struct Names([&'static str; 16]);

const MOCAPBANK: Names = Names([
    "Hips",
    "Chest",
    "Chest2",
    "Neck",
    "Head",
    "LeftCollar",
    "LeftShoulder",
    "LeftElbow",
    "LeftWrist",
    "RightCollar",
    "RightShoulder",
    "RightElbow",
    "RightWrist",
    "LeftHip",
    "LeftKnee",
    "LeftAnkle",
]);
const ZEGGS: Names = Names([
    "Hips",
    "Spine2",
    "Spine3",
    "Neck",
    "Head",
    "LeftShoulder",
    "LeftArm",
    "LeftForeArm",
    "LeftHand",
    "RightShoulder",
    "RightArm",
    "RightForeArm",
    "RightHand",
    "LeftUpLeg",
    "LeftLeg",
    "LeftFoot",
]);

/// One frame: hips position (m) and each wrist's offset from its elbow (m). Every rotation is
/// zero, so a wrist's world position is hips + fixed bone offsets + that offset.
struct Frame {
    hips: [f64; 3],
    left: [f64; 3],
    right: [f64; 3],
}

/// BVH text in centimetres (165 cm tall). The wrists have position channels only, which
/// replace their OFFSET.
fn bvh(names: &Names, fps: f64, n: usize, frame: impl Fn(usize) -> Frame) -> String {
    let j = &names.0;
    let rot = "CHANNELS 3 Zrotation Xrotation Yrotation";
    let mut s = format!("HIERARCHY\nROOT {}\n{{\n OFFSET 0 90 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n", j[0]);
    s += &format!(
        " JOINT {}\n {{\n  OFFSET 0 20 0\n  {rot}\n  JOINT {}\n  {{\n   OFFSET 0 15 0\n   {rot}\n",
        j[1], j[2]
    );
    s += &format!("   JOINT {}\n   {{\n    OFFSET 0 15 0\n    {rot}\n    JOINT {}\n    {{\n     OFFSET 0 10 0\n     {rot}\n     End Site\n     {{\n      OFFSET 0 15 0\n     }}\n    }}\n   }}\n", j[3], j[4]);
    for (k, x) in [(5usize, 1.0f64), (9, -1.0)] {
        s += &format!(
            "   JOINT {}\n   {{\n    OFFSET {} 10 0\n    {rot}\n    JOINT {}\n    {{\n     OFFSET {} 0 0\n     {rot}\n     JOINT {}\n     {{\n      OFFSET 0 -28 0\n      {rot}\n      JOINT {}\n      {{\n       OFFSET 0 -25 0\n       CHANNELS 3 Xposition Yposition Zposition\n       End Site\n       {{\n        OFFSET 0 -10 0\n       }}\n      }}\n     }}\n    }}\n   }}\n",
            j[k], 5.0 * x, j[k + 1], 12.0 * x, j[k + 2], j[k + 3]
        );
    }
    s += "  }\n }\n";
    s += &format!(" JOINT {}\n {{\n  OFFSET 10 0 0\n  {rot}\n  JOINT {}\n  {{\n   OFFSET 0 -45 0\n   {rot}\n   JOINT {}\n   {{\n    OFFSET 0 -40 0\n    {rot}\n    End Site\n    {{\n     OFFSET 0 -5 0\n    }}\n   }}\n  }}\n }}\n}}\n", j[13], j[14], j[15]);
    s += &format!("MOTION\nFrames: {n}\nFrame Time: {}\n", 1.0 / fps);
    for f in 0..n {
        let fr = frame(f);
        let cm = |v: [f64; 3]| v.map(|x| x * 100.0);
        let mut row: Vec<f64> = Vec::with_capacity(54);
        row.extend(cm(fr.hips).iter().zip([0.0, 90.0, 0.0]).map(|(a, b)| a + b));
        row.extend([0.0; 3 + 7 * 3]); // hips rotation; chest … left elbow
        row.extend(cm(fr.left));
        row.extend([0.0; 9]);
        row.extend(cm(fr.right));
        row.extend([0.0; 9]);
        let line: Vec<String> = row.iter().map(|v| format!("{v:.6}")).collect();
        s += &line.join(" ");
        s.push('\n');
    }
    s
}

fn motion(text: &str, name: &str) -> Motion {
    Motion::parse(text, Path::new(name)).unwrap_or_else(|e| panic!("{e}"))
}

/// Resting wrist offset from the elbow (m).
const REST: [f64; 3] = [0.0, -0.25, 0.0];

fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// Triangle wave in steps: 0, 1, …, half, half − 1, …: every frame moves exactly one step.
fn tri(f: usize, half: usize) -> f64 {
    let p = f % (2 * half);
    (if p <= half { p } else { 2 * half - p }) as f64
}

/// Both wrists at an L1 speed of `v` m/s: the left along x, the right diagonally in x and y.
fn constant_speed(names: &Names, fps: f64, seconds: f64, v: f64) -> String {
    let n = (seconds * fps) as usize + 1;
    let half = fps as usize; // turn every second, on a frame
    let step = v / fps;
    bvh(names, fps, n, |f| {
        let d = tri(f, half) * step;
        Frame { hips: [0.0; 3], left: add(REST, [d, 0.0, 0.0]), right: add(REST, [-0.5 * d, 0.5 * d, 0.0]) }
    })
}

#[test]
fn known_speed_gives_known_velocity_median() {
    let g = motion(&constant_speed(&MOCAPBANK, 30.0, 10.0, 0.4), "g.bvh");
    assert_eq!(g.skeleton, "mocapbank");
    let r = evaluate_motion(&g, None, None, &EvalOptions::default()).expect("eval");
    assert!((r.velocity_median - 0.4).abs() < 1e-6, "{}", r.velocity_median);
    assert_eq!(r.frames, 301);
    assert!((r.duration_s - 301.0 / 30.0).abs() < 1e-9);
    assert_eq!(r.reference_velocity_median, None);
    assert_eq!(r.velocity_hellinger, None);
    assert_eq!(r.beat_alignment, None);
}

#[test]
fn identical_takes_on_other_skeleton_and_rate_give_hellinger_zero() {
    let g = motion(&constant_speed(&MOCAPBANK, 30.0, 10.0, 0.4), "g.bvh");
    // Same path on a ZeroEGGS-named skeleton at 60 fps: resampled to 30 fps it is the same.
    let r = motion(&constant_speed(&ZEGGS, 60.0, 10.0, 0.4), "r.bvh");
    assert_ne!(r.skeleton, "mocapbank");
    let rep = evaluate_motion(&g, Some(&r), None, &EvalOptions::default()).expect("eval");
    assert!((rep.reference_velocity_median.unwrap_or(0.0) - 0.4).abs() < 1e-6);
    assert!(rep.velocity_hellinger.unwrap_or(1.0) < 1e-9, "{:?}", rep.velocity_hellinger);
    assert!(rep.notes.iter().any(|n| n.contains("frame rates differ")), "{:?}", rep.notes);
    // Exactly the same take: exactly 0.
    let same = evaluate_motion(&g, Some(&g), None, &EvalOptions::default()).expect("eval");
    assert_eq!(same.velocity_hellinger, Some(0.0));
    assert_eq!(same.reference_mean_pose_distance, Some(same.mean_pose_distance));
}

#[test]
fn disjoint_velocity_distributions_give_hellinger_one() {
    let slow = motion(&constant_speed(&MOCAPBANK, 30.0, 10.0, 0.2), "slow.bvh");
    let fast = motion(&constant_speed(&MOCAPBANK, 30.0, 10.0, 2.0), "fast.bvh");
    let rep = evaluate_motion(&slow, Some(&fast), None, &EvalOptions::default()).expect("eval");
    let h = rep.velocity_hellinger.unwrap_or(0.0);
    assert!((h - 1.0).abs() < 1e-9, "{h}");
}

#[test]
fn mean_pose_distance_is_hips_relative() {
    // Walking at 1 m/s with the arms still: world velocity 1 m/s, but no distance from the
    // mean pose.
    let fps = 30.0;
    let walk = bvh(&MOCAPBANK, fps, 301, |f| Frame { hips: [f as f64 / fps, 0.0, 0.0], left: REST, right: REST });
    let rep = evaluate_motion(&motion(&walk, "walk.bvh"), None, None, &EvalOptions::default()).expect("eval");
    assert!(rep.mean_pose_distance < 1e-9, "{}", rep.mean_pose_distance);
    assert!((rep.velocity_median - 1.0).abs() < 1e-6);
    // Relative to the hips the same walk has no velocity.
    let o = EvalOptions { velocity_relative_to_hips: true, ..Default::default() };
    let rel = evaluate_motion(&motion(&walk, "walk.bvh"), None, None, &o).expect("eval");
    assert!(rel.velocity_median < 1e-6);
    // Wrists circling with radius 0.15 m (while walking): distance 0.15 m.
    let circle = bvh(&MOCAPBANK, fps, 360, |f| {
        let a = (f as f64).to_radians();
        let c = [0.15 * a.cos(), 0.15 * a.sin(), 0.0];
        Frame { hips: [f as f64 / fps, 0.0, 0.0], left: add(REST, c), right: add(REST, c) }
    });
    let rep = evaluate_motion(&motion(&circle, "circle.bvh"), None, None, &EvalOptions::default()).expect("eval");
    assert!((rep.mean_pose_distance - 0.15).abs() < 1e-6, "{}", rep.mean_pose_distance);
}

/// Pitch-peak times of the synthetic speech: one every 1.5 s, on 30 fps frames.
fn beat_times() -> Vec<f64> {
    (0..6).map(|k| 0.8 + 1.5 * k as f64).collect()
}

/// 9 s of a harmonic tone whose F0 is 120 Hz with 60 Hz bumps at `beat_times`, 16 kHz.
fn speech() -> Speech {
    let rate = 16_000u32;
    let n = 9 * rate as usize;
    let beats = beat_times();
    let mut phase = 0.0f64;
    let mut samples = Vec::with_capacity(n);
    for i in 0..n {
        let t = i as f64 / f64::from(rate);
        let f0 = 120.0 + beats.iter().map(|b| 60.0 * (-(t - b).powi(2) / (2.0 * 0.08f64.powi(2))).exp()).sum::<f64>();
        phase += 2.0 * PI * f0 / f64::from(rate);
        let s: f64 = (1..=5).map(|h| (h as f64 * phase).sin() / h as f64).sum();
        samples.push((0.3 * s) as f32);
    }
    Speech { source: "tone.wav".into(), samples, sample_rate: rate }
}

/// Right wrist making one raised-cosine speed bump (peak 1 m/s, 0.6 s long) centred on each
/// of `times`, alternating direction; left wrist still.
fn beat_motion(times: &[f64], fps: f64, seconds: f64) -> String {
    let (vmax, h) = (1.0, 0.3);
    let n = (seconds * fps) as usize;
    bvh(&MOCAPBANK, fps, n, |f| {
        let t = f as f64 / fps;
        let mut x = 0.0;
        for (k, &c) in times.iter().enumerate() {
            let u = (t - c).clamp(-h, h);
            let dir = if k % 2 == 0 { 1.0 } else { -1.0 };
            x += dir * vmax * 0.5 * (u + h + h / PI * (PI * u / h).sin());
        }
        Frame { hips: [0.0; 3], left: REST, right: add(REST, [x, 0.0, 0.0]) }
    })
}

#[test]
fn beats_on_the_pitch_peaks_align_and_shifted_beats_do_not() {
    let sp = speech();
    let beats = ggflow_eval::speech_beats(&sp, &Default::default()).expect("beats");
    assert_eq!(beats.len(), 6, "{beats:?}");
    for (a, b) in beats.iter().zip(beat_times()) {
        assert!((a - b).abs() <= 0.021, "{a} vs {b}");
    }
    let on = motion(&beat_motion(&beat_times(), 30.0, 9.0), "on.bvh");
    let shifted: Vec<f64> = beat_times().iter().map(|t| t + 0.5).collect();
    let off = motion(&beat_motion(&shifted, 30.0, 9.0), "off.bvh");
    let rep = evaluate_motion(&on, Some(&off), Some(&sp), &EvalOptions::default()).expect("eval");
    let ba = rep.beat_alignment.unwrap_or(0.0);
    let rba = rep.reference_beat_alignment.unwrap_or(1.0);
    assert!(ba > 0.95, "aligned: {ba}");
    assert!(rba < 0.05, "shifted by 0.5 s: {rba}");
    assert_eq!(rep.speech_beats, Some(6));
    assert_eq!(rep.motion_beats, 6);
    assert!(rep.beat_alignment_chance.unwrap_or(1.0) < 0.5, "{:?}", rep.beat_alignment_chance);
    // Six strokes in 9 s.
    assert_eq!(rep.strokes, 6);
    assert!((rep.gesture_rate - 40.0).abs() < 1e-9, "{}", rep.gesture_rate);
}

#[test]
fn json_has_the_documented_fields() {
    let g = motion(&constant_speed(&MOCAPBANK, 30.0, 4.0, 0.4), "g.bvh");
    let rep = evaluate_motion(&g, None, None, &EvalOptions::default()).expect("eval");
    let v = serde_json::to_value(&rep).expect("json");
    for k in [
        "velocity_median",
        "reference_velocity_median",
        "velocity_hellinger",
        "mean_pose_distance",
        "reference_mean_pose_distance",
        "gesture_rate",
        "reference_gesture_rate",
        "beat_alignment",
        "reference_beat_alignment",
        "duration_s",
        "frames",
        "velocity_unit",
    ] {
        assert!(v.get(k).is_some(), "missing {k}");
    }
    assert!(v["reference_velocity_median"].is_null() && v["beat_alignment"].is_null());
    assert_eq!(v["velocity_unit"], "m/s");
    // Options round-trip, with defaults for missing fields.
    let o: EvalOptions =
        serde_json::from_str(r#"{"beat_sigma_s": 0.2, "motion_beats": {"min_speed": 0.5}}"#).expect("opts");
    assert_eq!(o.beat_sigma_s, 0.2);
    assert_eq!(o.motion_beats.min_speed, 0.5);
    assert_eq!(o.velocity_bins, EvalOptions::default().velocity_bins);
    assert!(serde_json::from_str::<EvalOptions>(r#"{"sigma": 0.2}"#).is_err());
}

#[test]
fn evaluate_reads_files() {
    let dir = tempfile::tempdir().expect("tempdir");
    let g = dir.path().join("g.bvh");
    let a = dir.path().join("a.wav");
    std::fs::write(&g, beat_motion(&beat_times(), 30.0, 9.0)).expect("write");
    let sp = speech();
    write_wav(&a, sp.sample_rate, 1, &sp.samples.iter().map(|&x| pcm16(x)).collect::<Vec<_>>());
    let rep = evaluate(&g, Some(&g), Some(&a), &EvalOptions::default()).expect("eval");
    assert_eq!(rep.velocity_hellinger, Some(0.0));
    assert!(rep.beat_alignment.unwrap_or(0.0) > 0.95);
    assert_eq!(rep.beat_alignment, rep.reference_beat_alignment);
    assert!((rep.audio_duration_s.unwrap_or(0.0) - 9.0).abs() < 1e-3);
}

#[test]
fn bad_inputs_are_typed_errors_naming_the_file() {
    let dir = tempfile::tempdir().expect("tempdir");
    let good = dir.path().join("good.bvh");
    std::fs::write(&good, constant_speed(&MOCAPBANK, 30.0, 2.0, 0.4)).expect("write");
    let o = EvalOptions::default();
    let check = |e: EvalError, file: &Path, what: &str| {
        let msg = e.to_string();
        assert!(msg.contains(&file.display().to_string()), "{msg}");
        assert!(msg.contains(what), "{msg}");
        assert_eq!(e.file(), Some(file));
    };

    let missing = dir.path().join("missing.bvh");
    let e = evaluate(&missing, None, None, &o).unwrap_err();
    assert!(matches!(e, EvalError::Io { .. }), "{e}");
    check(e, &missing, "cannot read");

    let mp3 = dir.path().join("song.bvh");
    std::fs::write(&mp3, [0x49, 0x44, 0x33, 0x04, 0x00, 0x00, 0xFF, 0xFB, 0x90, 0x64, 0xC3]).expect("write");
    let e = evaluate(&mp3, None, None, &o).unwrap_err();
    assert!(matches!(e, EvalError::NotBvh { .. }), "{e}");
    check(e, &mp3, "not a BVH file");

    let txt = dir.path().join("notes.bvh");
    std::fs::write(&txt, "just some notes\n").expect("write");
    let e = evaluate(&txt, None, None, &o).unwrap_err();
    check(e, &txt, "HIERARCHY");

    let broken = dir.path().join("broken.bvh");
    let text = constant_speed(&MOCAPBANK, 30.0, 2.0, 0.4);
    let cut = text.rfind('\n').and_then(|i| text[..i].rfind(' ')).unwrap_or(0);
    std::fs::write(&broken, format!("{}\n", &text[..cut])).expect("write");
    let e = evaluate(&broken, None, None, &o).unwrap_err();
    assert!(matches!(e, EvalError::Bvh { .. }), "{e}");
    check(e, &broken, "values");

    let alien = dir.path().join("alien.bvh");
    std::fs::write(&alien, "HIERARCHY\nROOT foo\n{\nOFFSET 0 0 0\nCHANNELS 3 Xrotation Yrotation Zrotation\nJOINT bar\n{\nOFFSET 0 1 0\nCHANNELS 3 Xrotation Yrotation Zrotation\n}\n}\nMOTION\nFrames: 3\nFrame Time: 0.0333\n0 0 0 0 0 0\n0 0 0 0 0 0\n0 0 0 0 0 0\n").expect("write");
    let e = evaluate(&alien, None, None, &o).unwrap_err();
    assert!(matches!(e, EvalError::UnknownSkeleton { .. }), "{e}");
    check(e, &alien, "no recognisable skeleton");

    let nowrist = dir.path().join("nowrist.bvh");
    std::fs::write(&nowrist, text.replace("RightWrist", "RightPaw")).expect("write");
    let e = evaluate(&nowrist, None, None, &o).unwrap_err();
    assert!(matches!(&e, EvalError::MissingWrists { missing, .. } if missing == &["right.wrist".to_string()]), "{e}");
    check(e, &nowrist, "right.wrist");

    let short = dir.path().join("short.bvh");
    std::fs::write(&short, constant_speed(&MOCAPBANK, 30.0, 0.04, 0.4)).expect("write");
    let e = evaluate(&short, None, None, &o).unwrap_err();
    assert!(matches!(e, EvalError::TooShort { .. }), "{e}");
    check(e, &short, "too short");

    // A bad reference is reported as the reference's error.
    let e = evaluate(&good, Some(&alien), None, &o).unwrap_err();
    check(e, &alien, "skeleton");

    let fake_wav = dir.path().join("speech.wav");
    std::fs::write(&fake_wav, "this is text, not audio").expect("write");
    let e = evaluate(&good, None, Some(&fake_wav), &o).unwrap_err();
    assert!(matches!(e, EvalError::Audio { .. }), "{e}");
    check(e, &fake_wav, "unreadable audio");

    let tiny_wav = dir.path().join("tiny.wav");
    write_wav(&tiny_wav, 16_000, 1, &[pcm16(0.1); 160]);
    let e = evaluate(&good, None, Some(&tiny_wav), &o).unwrap_err();
    assert!(matches!(e, EvalError::TooShort { .. }), "{e}");
    check(e, &tiny_wav, "audio");

    let bad = EvalOptions { beat_sigma_s: 0.0, ..Default::default() };
    assert!(matches!(evaluate(&good, None, None, &bad), Err(EvalError::Options(_))));
    let bad = EvalOptions { velocity_max: f64::NAN, ..Default::default() };
    assert!(matches!(evaluate(&good, None, None, &bad), Err(EvalError::Options(_))));
}

#[test]
fn silent_audio_gives_no_beat_alignment_and_a_note() {
    let g = motion(&constant_speed(&MOCAPBANK, 30.0, 3.0, 0.4), "g.bvh");
    let sp = Speech { source: "silence.wav".into(), samples: vec![0.0; 48_000], sample_rate: 16_000 };
    let rep = evaluate_motion(&g, None, Some(&sp), &EvalOptions::default()).expect("eval");
    assert_eq!(rep.beat_alignment, None);
    assert_eq!(rep.speech_beats, Some(0));
    assert!(rep.notes.iter().any(|n| n.contains("no pitch peaks")), "{:?}", rep.notes);
}

#[test]
fn hand_built_inputs_are_checked_not_trusted() {
    let g = motion(&constant_speed(&MOCAPBANK, 30.0, 2.0, 0.4), "g.bvh");
    let o = EvalOptions::default();
    let mut short_track = g.clone();
    short_track.right_wrist.truncate(10);
    assert!(matches!(evaluate_motion(&short_track, None, None, &o), Err(EvalError::TooShort { .. })));
    let mut nan = g.clone();
    nan.left_wrist[5][1] = f64::NAN;
    assert!(matches!(evaluate_motion(&g, Some(&nan), None, &o), Err(EvalError::NonFinite { frame: 5, .. })));
    let mut zero_fps = g.clone();
    zero_fps.fps = 0.0;
    assert!(matches!(evaluate_motion(&zero_fps, None, None, &o), Err(EvalError::FrameRate { .. })));
    let sp = Speech { source: "x.wav".into(), samples: vec![f32::NAN; 16_000], sample_rate: 16_000 };
    assert!(matches!(evaluate_motion(&g, None, Some(&sp), &o), Err(EvalError::Pitch { .. })));
    let sp = Speech { source: "x.wav".into(), samples: vec![0.0; 16_000], sample_rate: 0 };
    assert!(evaluate_motion(&g, None, Some(&sp), &o).is_err());
}
