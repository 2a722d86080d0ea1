//! The synthesis plan and node on the embedded default library.

use ggflow_core::{AudioBlock, BuildContext, ChosenGesture, ElementType, Emitter, GestureSlot, Item, Node, NodeKind, Payload};
use ggflow_matching::catalog::stroke_endpoints;
use ggflow_matching::database;
use ggflow_motion::Bvh;
use ggflow_synthesis::nodes::transition_synth::{TransitionSynthNode, TransitionSynthParams};
use ggflow_synthesis::plan::{joint_speeds, plan, render, Clip, Plan, PlanOptions, Segment};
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
    for (name, spacing) in [("crowded", 0.3), ("normal", 1.5), ("sparse", 8.0)] {
        let requests: Vec<(usize, f64)> = (0..clips.len()).map(|k| (k, 0.5 + spacing * k as f64)).collect();
        let duration = 1.0 + spacing * clips.len() as f64 + 2.0;
        let p = plan(&rig, &clips, &requests, duration, PlanOptions::default());
        check_plan(&p, duration);
        assert_eq!(p.placed.len() + p.dropped.len(), clips.len(), "{name}");
        let holds = p.segments.iter().filter(|s| matches!(s, Segment::Still { key: ggflow_synthesis::plan::Key::Stroke { .. }, .. })).count();
        let rests = p.segments.iter().filter(|s| matches!(s, Segment::Still { key: ggflow_synthesis::plan::Key::Rest, .. })).count();
        match name {
            // Overlapping requests must be trimmed or dropped.
            "crowded" => assert!(
                !p.dropped.is_empty() || p.placed.iter().any(|q| q.clip_in > 0.0 || q.end - q.start < clips[q.clip].duration() - 1e-9),
                "{name}: {:?}",
                p.placed
            ),
            "normal" => {
                let partials = p.segments.iter().filter(|s| matches!(s, Segment::Blend { to: ggflow_synthesis::plan::Key::Partial { .. }, .. })).count();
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
    node.finish(&mut out).unwrap();
    let (mut motion, mut placed) = (Vec::new(), Vec::new());
    out.take(0, &mut motion).unwrap();
    out.take(1, &mut placed).unwrap();
    assert_eq!(motion.len(), 150);
    assert!(placed.windows(2).all(|w| w[0].time <= w[1].time));
    assert!(placed.iter().all(|i| matches!(&i.payload, Payload::ChosenGesture(g) if g.start == i.time)));
}
