//! End-to-end tests on a synthetic BVH (no external data).
use ggflow_motion::augment::Augmentation;
use ggflow_motion::db::{strokes_from_take, BuildConfig, Database, StrokeSource, TakeInfo};
use ggflow_motion::params::Side;
use ggflow_motion::segment::ActiveHands;
use ggflow_motion::skeleton::{detect, SkeletonMap, Units};
use ggflow_motion::Bvh;

/// ZeroEGGS-named arms (no fingers), the right arm waving about its shoulder at 0.5 Hz
/// with holds, the left arm still; centimetres.
fn take() -> Bvh {
    let mut s = String::from("HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 90 0\n\tCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n\tJOINT Spine2\n\t{\n\t\tOFFSET 0 30 0\n\t\tCHANNELS 3 Zrotation Yrotation Xrotation\n");
    s.push_str("JOINT Neck\n{\nOFFSET 0 20 0\nCHANNELS 3 Zrotation Yrotation Xrotation\nJOINT Head\n{\nOFFSET 0 10 0\nCHANNELS 3 Zrotation Yrotation Xrotation\nJOINT HeadEnd\n{\nOFFSET 0 10 0\nCHANNELS 3 Zrotation Yrotation Xrotation\nEnd Site\n{\nOFFSET 0 0 0\n}\n}\n}\n}\n");
    for (side, x) in [("Left", 18.0), ("Right", -18.0)] {
        s.push_str(&format!("JOINT {side}Arm\n{{\nOFFSET {x} 15 0\nCHANNELS 3 Zrotation Yrotation Xrotation\nJOINT {side}ForeArm\n{{\nOFFSET 0 -30 0\nCHANNELS 3 Zrotation Yrotation Xrotation\nJOINT {side}Hand\n{{\nOFFSET 0 -25 0\nCHANNELS 3 Zrotation Yrotation Xrotation\nEnd Site\n{{\nOFFSET 0 -10 0\n}}\n}}\n}}\n}}\n"));
    }
    s.push_str("}\n");
    // legs so that the height is human
    s.push_str("JOINT LeftUpLeg\n{\nOFFSET 10 0 0\nCHANNELS 3 Zrotation Yrotation Xrotation\nEnd Site\n{\nOFFSET 0 -88 0\n}\n}\n}\nMOTION\n");
    let n = 300;
    s.push_str(&format!("Frames: {n}\nFrame Time: 0.0333333333\n"));
    for f in 0..n {
        let t = f as f64 / 30.0;
        // 1 s of motion (one 60° raise-and-lower of the forearm) every 2 s
        let ph = t % 2.0;
        let a = if ph < 1.0 { 60.0 * (std::f64::consts::PI * ph).sin().powi(2) } else { 0.0 };
        // forearm bent 90° forward (X rotation) plus a stroke raising it
        let mut row = vec![0.0, 90.0, 0.0, 0.0, 0.0, 0.0];
        row.extend([0.0; 3 * 4]); // spine, neck, head, headend
        row.extend([0.0, 0.0, 0.0, 0.0, 0.0, -60.0, 0.0, 0.0, 0.0]); // left arm still, forearm bent
        row.extend([0.0, 0.0, 0.0, 0.0, 0.0, -60.0 - a, 0.0, 0.0, 0.0]); // right
        row.extend([0.0; 3]); // leg
        let line: Vec<String> = row.iter().map(|v| format!("{v:.6}")).collect();
        s.push_str(&line.join(" "));
        s.push('\n');
    }
    Bvh::parse(&s, "synthetic.bvh").expect("synthetic")
}

#[test]
fn segments_and_builds_synthetic_take() {
    let b = take();
    let maps = SkeletonMap::builtin();
    let (m, r) = detect(&b, &maps).expect("detect");
    assert_eq!(m.name, "zeggs");
    assert!(r.missing.contains(&"left.index_tip".to_string()));
    let info = TakeInfo { name: "syn".into(), speaker: "s".into() };
    let t = strokes_from_take(&b, &info, m, &BuildConfig::new()).expect("build");
    assert_eq!(t.take.units, Units::Centimetres);
    // 5 motions of the right forearm in 10 s; each raise-and-lower has two speed peaks
    assert!(!t.strokes.is_empty() && t.strokes.len() <= 10, "{}", t.strokes.len());
    for s in &t.strokes {
        assert_eq!(s.active, ActiveHands::Right);
        assert!(s.right.velocity.unwrap_or(0.0) > 0.3);
        assert!(s.left.velocity.unwrap_or(1.0) < 1e-6);
        assert_eq!(s.right.hand_opening, None); // no fingers: never guessed
    }
    // labels
    let cfg = BuildConfig { source: StrokeSource::Labels(vec![(0.0, 1.0), (2.0, 3.0)]), ..BuildConfig::new() };
    let t2 = strokes_from_take(&b, &info, m, &cfg).expect("labels");
    assert_eq!(t2.strokes.len(), 2);
    assert_eq!(t2.strokes[1].start_frame, 60);
    // forearm (25 cm + 10 cm hand) swings 60° and back: path = 2 * 0.35 * pi/3 (Euclidean)
    let cfg = BuildConfig {
        source: StrokeSource::Labels(vec![(0.0, 1.0)]),
        params: ggflow_motion::params::ParamConfig {
            speed: ggflow_motion::params::SpeedNorm::Euclidean,
            ..Default::default()
        },
        ..BuildConfig::new()
    };
    let t3 = strokes_from_take(&b, &info, m, &cfg).expect("labels");
    let want = 2.0 * 0.25 * std::f64::consts::PI / 3.0;
    let got = t3.strokes[0].right.path_length.unwrap_or(0.0);
    assert!((got - want).abs() < 0.01 * want, "path {got} vs {want}");
    let bad = BuildConfig { source: StrokeSource::Labels(vec![(50.0, 60.0)]), ..BuildConfig::new() };
    assert!(strokes_from_take(&b, &info, m, &bad).is_err());
}

#[test]
fn mirrored_take_swaps_hands() {
    let b = take();
    let maps = SkeletonMap::builtin();
    let (m, _) = detect(&b, &maps).expect("detect");
    let info = TakeInfo { name: "syn".into(), speaker: "s".into() };
    let t = strokes_from_take(&b, &info, m, &BuildConfig::new()).expect("build");
    let cfg = BuildConfig { augmentation: Augmentation { mirror: true, ..Default::default() }, ..BuildConfig::new() };
    let mt = strokes_from_take(&b, &info, m, &cfg).expect("mirror");
    assert!(mt.take.augmentation.mirror);
    assert_eq!(t.strokes.len(), mt.strokes.len());
    for (a, c) in t.strokes.iter().zip(&mt.strokes) {
        assert_eq!(c.active, ActiveHands::Left);
        let (x, y) = (a.right.velocity.unwrap_or(0.0), c.left.velocity.unwrap_or(0.0));
        assert!((x - y).abs() < 1e-9);
        match (a.right.arm_swivel, c.left.arm_swivel) {
            (Some(x), Some(y)) => assert!((x + y).abs() < 1e-6, "{x} {y}"),
            (None, None) => {}
            other => panic!("{other:?}"),
        }
    }
    let db = Database::from_takes([t, mt]);
    assert_eq!(db.info().takes, 2);
    assert!(db.range(Side::Left, 0).is_some());
    // time warp 2x: half the speed, on the same frames (labels are in the recording's seconds)
    let cfg = BuildConfig {
        augmentation: Augmentation { time_warp: 2.0, ..Default::default() },
        source: StrokeSource::Labels(vec![(0.0, 1.0)]),
        ..BuildConfig::new()
    };
    let slow = strokes_from_take(&b, &info, m, &cfg).expect("warp");
    let cfg1 = BuildConfig { source: StrokeSource::Labels(vec![(0.0, 1.0)]), ..BuildConfig::new() };
    let fast = strokes_from_take(&b, &info, m, &cfg1).expect("fast");
    let (s2, s1) = (&slow.strokes[0], &fast.strokes[0]);
    assert_eq!((s2.start_frame, s2.end_frame), (s1.start_frame, s1.end_frame));
    let (v2, v1) = (s2.right.velocity.unwrap_or(0.0), s1.right.velocity.unwrap_or(0.0));
    assert!((v2 - v1 / 2.0).abs() < 1e-9, "{v2} {v1}");
}

#[test]
fn the_runs_between_strokes_of_a_second_or_more_are_stored_as_idle_spans() {
    let b = take();
    let maps = SkeletonMap::builtin();
    let (m, _) = detect(&b, &maps).expect("detect");
    let info = TakeInfo { name: "syn".into(), speaker: "s".into() };
    // Strokes at 0–1 s, 1.5–2.5 s and 6–7 s of the 10 s take: 1–1.5 s is too short a gap.
    let cfg =
        BuildConfig { source: StrokeSource::Labels(vec![(0.0, 1.0), (1.5, 2.5), (6.0, 7.0)]), ..BuildConfig::new() };
    let t = strokes_from_take(&b, &info, m, &cfg).expect("labels");
    assert_eq!(t.take.idle_spans, vec![(75, 180), (210, 300)]);
    let nc = b.num_channels;
    assert_eq!(t.take.idle.len(), (105 + 90) * nc);
    // The first span's first frame is frame 75, the second span's last frame is frame 299.
    let as_f32 = |f: usize| b.frame(f).iter().map(|&v| v as f32).collect::<Vec<_>>();
    assert_eq!(&t.take.idle[..nc], as_f32(75).as_slice());
    assert_eq!(&t.take.idle[t.take.idle.len() - nc..], as_f32(299).as_slice());
    // Stored and read back; an outline carries the spans but not their values.
    let db = Database::from_takes([t.clone()]);
    let back = Database::from_bytes(&db.to_bytes().unwrap(), "mem").unwrap();
    assert_eq!(back.takes()[0].idle_spans, t.take.idle_spans);
    assert_eq!(back.takes()[0].idle, t.take.idle);
    // Without channels nothing is kept.
    let lean = BuildConfig { keep_channels: false, ..cfg };
    let t = strokes_from_take(&b, &info, m, &lean).expect("labels");
    assert!(t.take.idle_spans.is_empty() && t.take.idle.is_empty());
}

#[test]
fn a_long_take_keeps_its_first_thirty_seconds_of_idle_spans() {
    // The synthetic take repeated to 150 s, one stroke in its first second: 149 s between strokes.
    let mut b = take();
    let one = b.motion.clone();
    for _ in 1..15 {
        b.motion.extend_from_slice(&one);
    }
    b.num_frames *= 15;
    let maps = SkeletonMap::builtin();
    let (m, _) = detect(&b, &maps).expect("detect");
    let info = TakeInfo { name: "long".into(), speaker: "s".into() };
    let cfg = BuildConfig { source: StrokeSource::Labels(vec![(0.0, 1.0)]), ..BuildConfig::new() };
    let t = strokes_from_take(&b, &info, m, &cfg).expect("labels");
    assert_eq!(t.take.idle_spans, vec![(30, 30 + 900)], "30 s of the 149 s");
    assert_eq!(t.take.idle.len(), 900 * b.num_channels);
}
