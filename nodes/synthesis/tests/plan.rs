//! The synthesis plan and node on the embedded default library.

use ggflow_core::{
    AudioBlock, BuildContext, ChosenGesture, ElementType, Emitter, GestureSlot, Item, Node, NodeKind, Payload,
};
use ggflow_matching::catalog::stroke_endpoints;
use ggflow_matching::database;
use ggflow_motion::Bvh;
use ggflow_synthesis::accents::Accents;
use ggflow_synthesis::nodes::transition_synth::{TransitionSynthNode, TransitionSynthParams};
use ggflow_synthesis::plan::{
    joint_speeds, open_timeline, plan, render, render_with_accents, Clip, Plan, PlanOptions, Segment,
};
use ggflow_synthesis::rig::Rig;

fn clips(db: &ggflow_motion::db::Database, ids: &[usize]) -> Vec<Clip<'static>> {
    let db: &'static ggflow_motion::db::Database = Box::leak(Box::new(db.clone()));
    let take = &db.takes()[0];
    let skeleton = Bvh::parse(&format!("{}MOTION\nFrames: 0\nFrame Time: 0.0333333\n", take.hierarchy), "t").unwrap();
    ids.iter()
        .map(|&id| {
            let s = &db.strokes()[id];
            let t = &db.takes()[s.take];
            let (start_wrists, end_wrists) = stroke_endpoints(&skeleton, t, s).unwrap();
            Clip { channels: &s.channels, fps: t.fps, frames: s.frames(), mean_speed: 1.0, start_wrists, end_wrists }
        })
        .collect()
}

fn check_plan(plan: &Plan, duration: f64) {
    let mut t = 0.0;
    for s in &plan.segments {
        let (t0, t1) = match *s {
            Segment::Still { t0, t1, .. } | Segment::Blend { t0, t1, .. } | Segment::Play { t0, t1, .. } => (t0, t1),
        };
        assert!((t0 - t).abs() < 1e-9 && t1 >= t0, "segments must tile the timeline: {s:?} after {t}");
        t = t1;
    }
    assert!((t - duration).abs() < 1e-9, "ends at {t}, not {duration}");
    for w in plan.placed.windows(2) {
        assert!(w[0].start <= w[1].start && w[0].end <= w[1].start, "{:?}", w);
    }
}

#[test]
fn crowded_and_sparse_strokes_make_a_continuous_plan_within_the_speed_limits() {
    let db = database::open("default").unwrap();
    let rig = Rig::new(&db, &db.takes()[0].hierarchy).unwrap();
    let ids: Vec<usize> = (0..db.len()).step_by(37).take(12).collect();
    let clips = clips(&db, &ids);
    for (name, spacing) in [("crowded", 0.3), ("normal", 1.5), ("sparse", 12.0)] {
        let requests: Vec<(usize, f64)> = (0..clips.len()).map(|k| (k, 0.5 + spacing * k as f64)).collect();
        let duration = 1.0 + spacing * clips.len() as f64 + 2.0;
        let p = plan(&rig, &clips, &requests, duration, PlanOptions::default());
        check_plan(&p, duration);
        assert_eq!(p.placed.len() + p.dropped.len(), clips.len(), "{name}");
        let holds = p
            .segments
            .iter()
            .filter(|s| matches!(s, Segment::Still { key: ggflow_synthesis::plan::Key::Stroke { .. }, .. }))
            .count();
        let rests = p
            .segments
            .iter()
            .filter(|s| matches!(s, Segment::Still { key: ggflow_synthesis::plan::Key::Rest, .. }))
            .count();
        match name {
            // Overlapping requests must be trimmed or dropped.
            "crowded" => assert!(
                !p.dropped.is_empty()
                    || p.placed.iter().any(|q| q.clip_in > 0.0 || q.end - q.start < clips[q.clip].duration() - 1e-9),
                "{name}: {:?}",
                p.placed
            ),
            "normal" => {
                let partials = p
                    .segments
                    .iter()
                    .filter(|s| matches!(s, Segment::Blend { to: ggflow_synthesis::plan::Key::Partial { .. }, .. }))
                    .count();
                assert!(holds + partials > 0, "{name}: gaps too short for rest get partial retractions or holds");
            }
            "sparse" => assert!(rests >= clips.len(), "{name}: every gap retracts to rest ({rests} rests)"),
            _ => {}
        }
        let fps = 30.0;
        let frames = (duration * fps) as usize;
        let values = render(&rig, &clips, &p, fps, frames);
        assert_eq!(values.len(), frames * rig.num_channels());
        for (j, (&speed, &limit)) in joint_speeds(&rig, &values, fps).iter().zip(&rig.limits).enumerate() {
            assert!(speed <= limit * 1.001 + 1e-6, "{name}: joint {j} at {speed:.1}°/s, limit {limit:.1}°/s");
        }
    }
}

#[test]
fn placed_gestures_come_out_in_time_order_even_when_their_anchors_are_not() {
    let db = database::open("default").unwrap();
    let long = (0..db.len()).max_by_key(|&i| db.strokes()[i].frames()).unwrap();
    let short = (0..db.len()).min_by_key(|&i| db.strokes()[i].frames()).unwrap();
    let gesture = |id: usize, start_s: f64, anchor_s: f64| {
        let s = &db.strokes()[id];
        let take = &db.takes()[s.take];
        let micros = |x: f64| (x * 1e6) as u64;
        let length = s.frames() as f64 / take.fps;
        ChosenGesture {
            slot: GestureSlot { anchor: micros(anchor_s), start: micros(start_s), end: micros(start_s + length) },
            stroke_id: id as u64,
            take: take.name.clone(),
            speaker: take.speaker.clone(),
            start: micros(start_s),
            end: micros(start_s + length),
            predicted: None,
            names: Vec::new().into(),
            matched_left: Vec::new(),
            matched_right: Vec::new(),
        }
    };
    let mut node = TransitionSynthNode::build(TransitionSynthParams::default(), &BuildContext::default()).unwrap();
    let mut out = Emitter::new(vec![ElementType::Motion, ElementType::ChosenGestures]);
    // The long stroke starts first but is anchored after the short one.
    node.on_item(0, Item::new(0, gesture(long, 1.0, 2.2)), &mut out).unwrap();
    node.on_item(0, Item::new(0, gesture(short, 1.2, 1.3)), &mut out).unwrap();
    let block = AudioBlock { sample_rate: 16000, channels: 1, first_sample: 0, samples: vec![0.0; 16000 * 5] };
    node.on_item(1, Item::new(0, block), &mut out).unwrap();
    // Offline, the motion goes out in chunks, the placed gestures after the last.
    node.finish(&mut out).unwrap();
    while node.more_to_finish() {
        node.finish(&mut out).unwrap();
    }
    let (mut motion, mut placed) = (Vec::new(), Vec::new());
    out.take(0, &mut motion).unwrap();
    out.take(1, &mut placed).unwrap();
    assert_eq!(motion.len(), 150);
    assert!(placed.windows(2).all(|w| w[0].time <= w[1].time));
    assert!(placed.iter().all(|i| matches!(&i.payload, Payload::ChosenGesture(g) if g.start == i.time)));
}

/// Live synthesis through the engine's host: frames go out as soon as the input is the
/// lookahead past them (not at the end), the output does not depend on how the input is
/// delivered, every gesture with room is placed, and the host's latency check holds throughout.
#[test]
fn live_frames_go_out_with_the_input_whatever_the_delivery() {
    use ggflow_core::{Micros, NodeHost, Registry, END};
    let db = database::open("default").unwrap();
    let fitting: Vec<usize> = (0..db.len())
        .filter(|&i| db.strokes()[i].frames() as f64 / db.takes()[db.strokes()[i].take].fps < 0.4)
        .take(6)
        .collect();
    assert!(fitting.len() >= 3);
    let gestures: Vec<(Micros, ChosenGesture)> = fitting
        .iter()
        .enumerate()
        .map(|(k, &id)| {
            let s = &db.strokes()[id];
            let take = &db.takes()[s.take];
            let length = (s.frames() as f64 / take.fps * 1e6) as Micros;
            let anchor = 1_000_000 + k as Micros * 1_300_000;
            let start = anchor - length * 55 / 100;
            let g = ChosenGesture {
                slot: GestureSlot { anchor, start: anchor - 400_000, end: anchor + 300_000 },
                stroke_id: id as u64,
                take: take.name.clone(),
                speaker: take.speaker.clone(),
                start,
                end: start + length,
                predicted: None,
                names: Vec::new().into(),
                matched_left: Vec::new(),
                matched_right: Vec::new(),
            };
            // Stamped when the slot was decided: its anchor plus the slots' share.
            (anchor + 75_000, g)
        })
        .collect();
    let mut registry = Registry::new();
    ggflow_synthesis::nodes::register(&mut registry);
    let configured =
        registry.get("transition_synth").unwrap().configure(&serde_json::json!({"lookahead_ms": 500})).unwrap();
    assert_eq!(configured.latency, 340_000, "the slots' share and the reach");
    let seconds = 9.0;
    let run = |block_ms: u64, all_at_once: bool| {
        let mut host = NodeHost::new(configured.build(&BuildContext::default()).unwrap(), &configured);
        host.close(2); // no accents: the port is unconnected
        let mut out = vec![Vec::new(), Vec::new()];
        let block = (16 * block_ms) as usize;
        let total = (16000.0 * seconds) as usize;
        let mut progress = Vec::new();
        let mut pending = gestures.iter().peekable();
        let mut first = 0;
        while first < total {
            let n = block.min(total - first);
            let time = first as Micros * 1_000_000 / 16000;
            let end = (first + n) as Micros * 1_000_000 / 16000;
            let mut items = Vec::new();
            while let Some((t, g)) = pending.peek() {
                if *t >= end {
                    break;
                }
                items.push(Item::new(*t, g.clone()));
                pending.next();
            }
            let audio = Item::new(
                time,
                AudioBlock { sample_rate: 16000, channels: 1, first_sample: first as u64, samples: vec![0.0; n] },
            );
            host.push(0, items, if all_at_once { 0 } else { end }).unwrap();
            host.push(1, [audio], if all_at_once { 0 } else { end }).unwrap();
            if !all_at_once {
                host.step(&mut out).unwrap();
                progress.push((end, out[0].len()));
            }
            first += n;
        }
        host.close(0);
        host.close(1);
        assert_eq!(host.step(&mut out).unwrap(), END);
        (out, progress)
    };
    let (streamed, progress) = run(10, false);
    let (other, _) = run(100, false);
    let (whole, _) = run(10, true);
    let frames = |o: &Vec<Vec<Item>>| o[0].iter().map(|i| (i.time, format!("{:?}", i.payload))).collect::<Vec<_>>();
    let placed = |o: &Vec<Vec<Item>>| o[1].iter().map(|i| format!("{:?}", i.payload)).collect::<Vec<_>>();
    assert_eq!(streamed[0].len(), (seconds * 30.0) as usize);
    assert!(
        frames(&streamed) == frames(&other) && frames(&streamed) == frames(&whole),
        "frames depend on the delivery"
    );
    assert_eq!(placed(&streamed), placed(&other));
    assert_eq!(placed(&streamed), placed(&whole));
    assert_eq!(streamed[1].len(), gestures.len(), "every gesture fits");
    // Once the input reaches F, every frame before F − 340 ms is out.
    for &(input, emitted) in &progress {
        let due = input.saturating_sub(340_000);
        let expected = (0..).take_while(|&k: &u64| (((k as f64 / 30.0) * 1e6).round() as Micros) < due).count();
        assert_eq!(emitted, expected, "at input {input} µs");
    }
}

/// The wrist speed (m/s, faster hand) of rendered channel values, frame to frame.
fn wrist_speeds(rig: &Rig, values: &[f64], fps: f64) -> Vec<f64> {
    let nc = rig.num_channels();
    let mut bvh = rig.skeleton.clone();
    bvh.num_frames = values.len() / nc;
    bvh.motion = values.to_vec();
    let map = ggflow_motion::skeleton::SkeletonMap::builtin_named("ggflow").unwrap().resolve(&bvh);
    let positions = bvh.forward_kinematics();
    let wrists = [map.left.wrist.unwrap(), map.right.wrist.unwrap()];
    (1..bvh.num_frames)
        .map(|f| {
            wrists
                .iter()
                .map(|&w| {
                    let (a, b) = (positions.get(f - 1, w), positions.get(f, w));
                    ggflow_motion::math::dist(a, b) * rig.metres_per_unit() * fps
                })
                .fold(0.0, f64::max)
        })
        .collect()
}

#[test]
fn an_accent_in_a_rest_is_a_kinematic_beat_on_its_pitch_accent_within_the_speed_limits() {
    let db = database::open("default").unwrap();
    let rig = Rig::new(&db, &db.takes()[0].hierarchy).unwrap().with_accents(&db, 1.0);
    assert!(!rig.accents.is_none());
    let p = open_timeline(&rig, &[], Vec::new(), PlanOptions::default());
    let fps = 30.0;
    let frames = 150;
    let mut accents = Accents::default();
    // 1.2 s is too close after 1.0 s; 3.0 s plays.
    for t in [1.0, 1.2, 3.0] {
        accents.push(t);
    }
    let values = render_with_accents(&rig, &[], &p, fps, frames, &mut accents);
    assert_eq!(accents.count(), 2);
    let nc = rig.num_channels();
    let frame = |k: usize| &values[k * nc..(k + 1) * nc];
    // Still before the first accent begins (0.7 s) and between the two.
    assert!((0..20).all(|k| frame(k) == frame(0)), "the rest is still before the accent");
    assert!((42..68).all(|k| frame(k) == frame(0)), "and back at rest after it");
    let speed = wrist_speeds(&rig, &values, fps);
    // speed[k] is between frames k and k + 1. The dip at 1.0 s (frame 30) is a kinematic beat
    // as the field counts them: the slowest within ±7 frames, and the hand still moves there (a
    // beat, not a stop).
    for centre in [30usize, 90] {
        let m = (centre - 2..=centre + 2).min_by(|&a, &b| speed[a].total_cmp(&speed[b])).unwrap();
        let around: Vec<f64> = (m - 7..=m + 7).filter(|&k| k != m).map(|k| speed[k]).collect();
        assert!(around.iter().all(|&v| v > speed[m]), "no beat at frame {m}: {:.3} against {around:.3?}", speed[m]);
        let peak = around.iter().copied().fold(0.0, f64::max);
        assert!(speed[m] > 0.2 * peak && peak > 0.05, "dip {:.3} m/s under a peak of {peak:.3} m/s", speed[m]);
    }
    for (j, (&speed, &limit)) in joint_speeds(&rig, &values, fps).iter().zip(&rig.limits).enumerate() {
        assert!(speed <= 0.4 * limit + 1e-6, "joint {j} at {speed:.1}°/s, limit {limit:.1}°/s");
    }
}

#[test]
fn no_accent_plays_on_a_stroke() {
    let db = database::open("default").unwrap();
    let rig = Rig::new(&db, &db.takes()[0].hierarchy).unwrap().with_accents(&db, 1.0);
    let clips = clips(&db, &[0]);
    let p = plan(&rig, &clips, &[(0, 1.0)], 4.0, PlanOptions::default());
    let stroke = p.placed[0];
    let mut accents = Accents::default();
    accents.push((stroke.start + stroke.end) / 2.0);
    let with = render_with_accents(&rig, &clips, &p, 30.0, 120, &mut accents);
    assert_eq!(accents.count(), 0);
    assert!(with == render(&rig, &clips, &p, 30.0, 120));
    // Scale 0 is no layer at all.
    assert!(Rig::new(&db, &db.takes()[0].hierarchy).unwrap().with_accents(&db, 0.0).accents.is_none());
}

/// The library's fastest stroke (its more active hand's velocity).
fn fastest_stroke(db: &ggflow_motion::db::Database) -> usize {
    let v = |i: usize| db.strokes()[i].right.velocity.or(db.strokes()[i].left.velocity).unwrap_or(0.0);
    (0..db.len()).max_by(|&a, &b| v(a).total_cmp(&v(b))).unwrap()
}

#[test]
fn a_stroke_cut_mid_motion_carries_its_velocity_across_its_seams_instead_of_stopping() {
    let db = database::open("default").unwrap();
    // The fastest stroke's middle half: its clip begins and ends with the hand moving fast.
    let id = fastest_stroke(&db);
    let whole = &clips(&db, &[id])[0];
    let nc = db.takes()[0].num_channels;
    let (a, b) = (whole.frames / 4, 3 * whole.frames / 4);
    let clip = Clip { channels: &whole.channels[a * nc..b * nc], frames: b - a, ..whole.clone() };
    let fps = 30.0;
    let render_with = |carry_s: f64| {
        let mut rig = Rig::new(&db, &db.takes()[0].hierarchy).unwrap();
        rig.idle.carry_s = carry_s;
        let p = plan(&rig, std::slice::from_ref(&clip), &[(0, 2.0)], 5.0, PlanOptions::default());
        let placed = p.placed[0];
        let values = render(&rig, std::slice::from_ref(&clip), &p, fps, 150);
        let speeds = wrist_speeds(&rig, &values, fps);
        for (j, (&speed, &limit)) in joint_speeds(&rig, &values, fps).iter().zip(&rig.limits).enumerate() {
            assert!(speed <= limit * 1.001 + 1e-6, "carry {carry_s}: joint {j} at {speed:.1}°/s, limit {limit:.1}°/s");
        }
        // speed[k] is between frames k and k + 1: the steps into the stroke's first frame and
        // out of its last, and the stroke's own first and last steps.
        let (first, last) = ((placed.start * fps).round() as usize, (placed.end * fps).round() as usize - 1);
        (speeds[first - 1], speeds[first], speeds[last - 1], speeds[last])
    };
    let (into, first, last, out_of) = render_with(0.0);
    assert!(
        into < 0.1 * first && out_of < 0.1 * last,
        "the thesis' seams stop: {into:.3} → {first:.3}, {last:.3} → {out_of:.3}"
    );
    // Carried, each joint at most a quarter of its limit: this stroke, the library's fastest,
    // enters at 24 % of its first step's speed and leaves at 70 % of its last's.
    let (into, first, last, out_of) = render_with(ggflow_synthesis::plan::CARRY_S);
    eprintln!(
        "carried: enters at {:.0} % of its first step's speed, leaves at {:.0} % of its last's",
        100.0 * into / first,
        100.0 * out_of / last
    );
    assert!(into > 0.2 * first && out_of > 0.2 * last, "carried: {into:.3} → {first:.3}, {last:.3} → {out_of:.3} m/s");
}

#[test]
fn a_stroke_played_to_its_end_off_the_frame_grid_does_not_stop_for_a_frame() {
    let db = database::open("default").unwrap();
    // The fastest stroke, played whole: its last frame is shown one step before it ends.
    let id = fastest_stroke(&db);
    let clip = &clips(&db, &[id])[0];
    let fps = 30.0;
    let mut rig = Rig::new(&db, &db.takes()[0].hierarchy).unwrap();
    rig.idle.carry_s = ggflow_synthesis::plan::CARRY_S;
    // Placed between two output frames, as a pitch peak places it.
    let p = plan(&rig, std::slice::from_ref(clip), &[(0, 2.0 + 0.4 / fps)], 5.0, PlanOptions::default());
    let end = p.placed[0].end;
    let values = render(&rig, std::slice::from_ref(clip), &p, fps, 150);
    let speeds = wrist_speeds(&rig, &values, fps);
    // speed[k] is the step from frame k to k + 1: none of the steps into and out of the stroke's
    // end is a one-step dip under half its neighbours (the hand held on the last frame, then
    // jumping on with the carried velocity). (Later, the carry slows to a stop as designed.)
    let around = (end * fps).floor() as usize;
    eprintln!("wrist speeds around the end: {:.3?}", &speeds[around - 3..=around + 3]);
    for k in around - 2..=around + 1 {
        let (before, at, after) = (speeds[k - 1], speeds[k], speeds[k + 1]);
        assert!(
            at >= 0.5 * before.min(after),
            "step {k}: {before:.3} → {at:.3} → {after:.3} m/s around the end at {end:.3} s"
        );
    }
}
