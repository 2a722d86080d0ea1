//! The idle layer from a database's own idle spans, on the embedded library's skeleton given
//! idle spans of known motion.

use ggflow_matching::database;
use ggflow_motion::db::Database;
use ggflow_synthesis::idle::{IdleSource, DATABASE_BOUNDS_DEG};
use ggflow_synthesis::plan::{joint_speeds, open_timeline, render, PlanOptions};
use ggflow_synthesis::rig::Rig;

const FPS: f64 = 30.0;
/// The spine's sway in the idle spans: degrees about its first rotation channel, and Hz.
const SWAY_DEG: f64 = 1.0;
const SWAY_HZ: f64 = 0.25;

/// The embedded library with idle spans of `seconds` each on its first take: the rest pose with
/// the spine swaying `SWAY_DEG` at `SWAY_HZ`, everything else still.
fn library_with_idle(seconds: &[f64]) -> (Database, usize, usize) {
    let db = database::open("default").unwrap();
    let mut takes = (*db).clone().into_takes();
    let take = &mut takes[0].take;
    let skeleton =
        ggflow_motion::Bvh::parse(&format!("{}MOTION\nFrames: 0\nFrame Time: 0.0333333\n", take.hierarchy), "t")
            .unwrap();
    let spine = skeleton.joints.iter().position(|j| j.name == "Spine").expect("a Spine joint");
    let channel = skeleton.joints[spine].rotation_channels()[0].1;
    let (mut spans, mut idle, mut at) = (Vec::new(), Vec::new(), 0);
    for &s in seconds {
        let frames = (s * FPS) as usize;
        for f in 0..frames {
            let mut row = take.rest_pose.clone();
            let t = f as f64 / FPS;
            row[channel] += (SWAY_DEG * (std::f64::consts::TAU * SWAY_HZ * t).sin()) as f32;
            idle.extend(row);
        }
        spans.push((at, at + frames));
        at += frames + 30;
    }
    take.idle_spans = spans;
    take.idle = idle;
    (Database::from_takes(takes), spine, channel)
}

#[test]
fn the_database_idle_layer_plays_the_takes_own_idle_motion_within_the_speed_limits() {
    let (db, spine, _) = library_with_idle(&[8.0, 8.0]);
    let hierarchy = db.takes()[0].hierarchy.clone();
    let rig = Rig::new(&db, &hierarchy).unwrap().with_idle(&db, IdleSource::Auto, 1.0).unwrap();
    assert!(rig.idle.from_database(), "8 + 8 s of idle spans: the database is the source");
    let plan = open_timeline(&rig, &[], Vec::new(), PlanOptions::default());
    let frames = 300;
    let values = render(&rig, &[], &plan, FPS, frames);
    let nc = rig.num_channels();
    let pose = |f: usize| rig.pose_of(&values[f * nc..(f + 1) * nc], None);
    let rest = rig.rest.clone();
    // Inside the first span (before its crossfade into the second, 7.5 s), the spine turns from
    // the rest pose as the span's spine turns from its mean: the sway itself.
    let mut worst: f64 = 0.0;
    for f in 0..frames {
        let p = pose(f);
        if (15..225).contains(&f) {
            let turn = rest.rotations[spine].angle_to(p.rotations[spine]);
            let want = (SWAY_DEG * (std::f64::consts::TAU * SWAY_HZ * f as f64 / FPS).sin()).abs();
            worst = worst.max((turn - want).abs());
        }
        for (j, q) in p.rotations.iter().enumerate() {
            if j != spine && j != 0 {
                assert!(rest.rotations[j].angle_to(*q) < 1e-6, "joint {j} moves at frame {f}: its spans are still");
            }
        }
    }
    assert!(worst < 0.05, "the spine strays {worst:.3}° from the span's sway");
    // Every joint within its share of the source speed limit, and within the layer's bound.
    for (j, (&speed, &limit)) in joint_speeds(&rig, &values, FPS).iter().zip(&rig.limits).enumerate() {
        assert!(speed <= 0.3 * limit + 1e-6, "joint {j} at {speed:.2}°/s, limit {limit:.1}°/s");
    }
    let widest = (0..frames).map(|f| rest.rotations[spine].angle_to(pose(f).rotations[spine])).fold(0.0, f64::max);
    assert!(widest <= DATABASE_BOUNDS_DEG[0] + 1e-9 && widest > 0.9 * SWAY_DEG, "{widest:.2}°");
}

#[test]
fn the_loop_crossfades_from_span_to_span_and_keeps_turning_at_its_seams() {
    // Spans of 3 s: the sway's phase jumps from 3 s back to 0 s at each seam, which the
    // crossfade smooths; the loop is 2 × (3 − 0.5) s long.
    let (db, spine, _) = library_with_idle(&[3.0, 3.0]);
    let hierarchy = db.takes()[0].hierarchy.clone();
    let rig = Rig::new(&db, &hierarchy).unwrap().with_idle(&db, IdleSource::Database, 1.0).unwrap();
    let plan = open_timeline(&rig, &[], Vec::new(), PlanOptions::default());
    let values = render(&rig, &[], &plan, FPS, 360);
    let nc = rig.num_channels();
    let spine_at = |f: usize| rig.pose_of(&values[f * nc..(f + 1) * nc], None).rotations[spine];
    // The loop repeats every 5 s.
    for f in 0..150 {
        assert!(spine_at(f).angle_to(spine_at(f + 150)) < 1e-6, "frame {f} and {}", f + 150);
    }
    // No step at the seams (a jump between the phases would be 20–50°/s for a frame): the spine
    // turns at most as fast as the sway plus the 0.5 s smoothstep between two phases at most
    // 2 × SWAY_DEG apart.
    let fastest = SWAY_DEG * std::f64::consts::TAU * SWAY_HZ + 1.5 / 0.5 * 2.0 * SWAY_DEG;
    for f in 0..359 {
        let rate = spine_at(f).angle_to(spine_at(f + 1)) * FPS;
        assert!(rate < fastest, "frame {f}: {rate:.2}°/s");
    }
}

#[test]
fn too_little_idle_material_falls_back_to_the_procedural_layer_and_none_is_an_error_if_asked_for() {
    let (short, _, _) = library_with_idle(&[1.5, 1.5]);
    let hierarchy = short.takes()[0].hierarchy.clone();
    let auto = Rig::new(&short, &hierarchy).unwrap().with_idle(&short, IdleSource::Auto, 1.0).unwrap();
    assert!(!auto.idle.from_database() && !auto.idle.is_none(), "3 s of spans: procedural");
    let asked = Rig::new(&short, &hierarchy).unwrap().with_idle(&short, IdleSource::Database, 1.0).unwrap();
    assert!(asked.idle.from_database(), "asked for, the database's 3 s play");
    // The embedded library stores no idle spans: procedural, and an error where the database is asked for.
    let library = database::open("default").unwrap();
    assert!(library.takes().iter().all(|t| t.idle_spans.is_empty()));
    let rig = || Rig::new(&library, &hierarchy).unwrap();
    assert!(!rig().with_idle(&library, IdleSource::Auto, 1.0).unwrap().idle.from_database());
    let err = rig().with_idle(&library, IdleSource::Database, 1.0).map(|_| ()).unwrap_err().to_string();
    assert!(err.contains("no idle spans") && err.contains("procedural"), "{err}");
    // Off is off, whatever the source.
    let (db, _, _) = library_with_idle(&[8.0]);
    let off = Rig::new(&db, &hierarchy).unwrap().with_idle(&db, IdleSource::Database, 0.0).unwrap();
    assert!(off.idle.is_none());
}
