//! The default library: skeleton, map detection, coverage of the parameter space,
//! kinematic sanity, serialisation and determinism.
use ggflow_library::{
    default_database, family_hands, family_take, rest_pose_channels, standard_skeleton, variant_database, Family,
    DEFAULT_DB_NAME, SPEAKER,
};
use ggflow_motion::db::{Database, Take};
use ggflow_motion::math::dist;
use ggflow_motion::params::Side;
use ggflow_motion::segment::ActiveHands;
use ggflow_motion::skeleton::{detect, SkeletonMap, Units};
use ggflow_motion::Bvh;
use std::sync::OnceLock;

fn db() -> &'static Database {
    static DB: OnceLock<Database> = OnceLock::new();
    DB.get_or_init(|| default_database().expect("default database builds"))
}

#[test]
fn skeleton_layout_and_bvh_round_trip() {
    let b = standard_skeleton();
    assert_eq!(b.num_frames, 1);
    assert!((b.fps() - 30.0).abs() < 1e-9);
    assert_eq!(b.frame(0), rest_pose_channels().as_slice());
    let names: Vec<&str> = b.joints.iter().map(|j| j.name.as_str()).collect();
    for n in [
        "Hips",
        "Spine",
        "Chest",
        "Neck",
        "Head",
        "Head_End",
        "LeftShoulder",
        "LeftArm",
        "LeftForeArm",
        "LeftHand",
        "LeftHandThumb1",
        "LeftHandPinky1_End",
        "RightHandIndex1_End",
    ] {
        assert!(names.contains(&n), "missing {n}");
    }
    // 34 joints incl. End Sites; 6 root channels + 22 joints × 3.
    assert_eq!(b.joints.len(), 34);
    assert_eq!(b.num_channels, 72);
    let hips = &b.joints[0];
    assert_eq!(
        hips.channels.iter().map(|c| c.name()).collect::<Vec<_>>(),
        ["Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"]
    );
    for j in b.joints.iter().skip(1).filter(|j| !j.end_site) {
        assert_eq!(
            j.channels.iter().map(|c| c.name()).collect::<Vec<_>>(),
            ["Zrotation", "Xrotation", "Yrotation"],
            "{}",
            j.name
        );
    }
    let back = Bvh::parse(&b.to_bvh_string(), "rt.bvh").expect("re-parse");
    assert_eq!(back.joints, b.joints);
    // Proportions (cm) in the rest pose.
    let p = b.forward_kinematics();
    let at = |n: &str| p.get(0, b.joint_index(n).expect("joint"));
    assert!((at("Hips")[1] - 95.0).abs() < 1e-9);
    assert!((dist(at("LeftArm"), at("LeftForeArm")) - 28.0).abs() < 1e-9);
    assert!((dist(at("RightForeArm"), at("RightHand")) - 26.0).abs() < 1e-9);
    let head_top = at("Head_End")[1];
    assert!((165.0..185.0).contains(&head_top), "{head_top}");
    // Rest: hands hanging by the sides, arms almost straight (thesis §7.3.4).
    for s in ["Left", "Right"] {
        let (sh, wr) = (at(&format!("{s}Arm")), at(&format!("{s}Hand")));
        let d = [wr[0] - sh[0], wr[1] - sh[1], wr[2] - sh[2]];
        let from_vertical = (d[0].hypot(d[2])).atan2(-d[1]).to_degrees();
        assert!(from_vertical < 10.0, "{s} arm {from_vertical}° from vertical");
        assert!(dist(sh, wr) > 0.97 * 54.0, "{s} arm not extended");
        assert!(wr[0].abs() > sh[0].abs() - 1.0, "{s} hand by the side, not in front of the body");
    }
}

#[test]
fn map_detects_standard_skeleton_with_every_role() {
    let maps = SkeletonMap::builtin();
    let b = standard_skeleton();
    let (m, r) = detect(&b, &maps).expect("detected");
    assert_eq!(m.name, "ggflow");
    assert!(r.missing.is_empty(), "{:?}", r.missing);
    assert!((r.score - 1.0).abs() < 1e-12);
    assert_eq!(m.units, Some(Units::Centimetres));
    for side in [&r.left, &r.right] {
        assert!(side.thumb_tip.is_some() && side.fingertips.iter().all(Option::is_some));
        assert_eq!(side.wrist, side.hand_base);
    }
    // The arm names are shared with Mixamo / ZeroEGGS / CMU: they must score clearly lower.
    for other in maps.iter().filter(|o| o.name != "ggflow") {
        let s = other.resolve(&b).score;
        assert!(s < 0.8, "{} scores {s} on the standard skeleton", other.name);
    }
}

#[test]
fn strokes_span_the_parameter_space() {
    let db = db();
    let n = db.len();
    assert!((400..=800).contains(&n), "{n} strokes");
    assert_eq!(db.takes().len(), Family::ALL.len());
    for t in db.takes() {
        assert_eq!(t.speaker, SPEAKER);
        assert_eq!(t.skeleton, "ggflow");
        assert!(t.name.starts_with("procedural-"));
        assert!(t.missing_roles.is_empty());
    }
    let count = |a: ActiveHands| db.strokes().iter().filter(|s| s.active == a).count();
    for a in [ActiveHands::Left, ActiveHands::Right, ActiveHands::Both] {
        assert!(count(a) >= n / 5, "{a:?}: {}", count(a));
    }
    for side in [Side::Left, Side::Right] {
        let act: Vec<usize> = (0..n)
            .filter(|&i| match db.strokes()[i].active {
                ActiveHands::Both => true,
                ActiveHands::Left => side == Side::Left,
                ActiveHands::Right => side == Side::Right,
            })
            .collect();
        let vals = |f: &dyn Fn(usize) -> Option<f64>| -> (f64, f64) {
            let v: Vec<f64> =
                act.iter().map(|&i| f(i).unwrap_or_else(|| panic!("{side:?} stroke {i}: value missing"))).collect();
            v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)))
        };
        let p = |i: usize| db.strokes()[i].hand(side).to_owned();
        let check = |name: &str, (lo, hi): (f64, f64), lo_at_most: f64, hi_at_least: f64, bounds: (f64, f64)| {
            assert!(
                lo <= lo_at_most && hi >= hi_at_least,
                "{side:?} {name}: {lo}..{hi} does not span {lo_at_most}..{hi_at_least}"
            );
            assert!(lo >= bounds.0 && hi <= bounds.1, "{side:?} {name}: {lo}..{hi} outside {bounds:?}");
        };
        check("velocity (m/s)", vals(&|i| p(i).velocity), 0.8, 6.0, (0.4, 8.0));
        check("path length (m)", vals(&|i| p(i).path_length), 0.3, 1.8, (0.1, 2.6));
        // Mostly fast (faster than the real take's strokes, see `SPEED_TYPICAL`), the slow end still covered.
        let fast = act.iter().filter(|&&i| p(i).velocity.is_some_and(|v| (2.2..=6.8).contains(&v))).count();
        assert!(fast * 10 >= act.len() * 8, "{side:?}: only {fast} of {} peak speeds in 2.2–6.8 m/s", act.len());
        let slow = act.iter().filter(|&&i| p(i).velocity.is_some_and(|v| v < 1.3)).count();
        assert!(slow * 20 >= act.len(), "{side:?}: only {slow} of {} strokes slower than 1.3 m/s", act.len());
        check("hand opening (cm)", vals(&|i| p(i).hand_opening), 9.5, 17.5, (7.0, 20.0));
        // Labelled as the segmenter delimits strokes: where the hand moves at 30 % of its peak.
        check("duration (s)", vals(&|i| db.stroke_time(i).map(|t| t.1)), 0.2, 1.2, (0.15, 1.7));
        // Swivel: outwards is + for the left arm, − for the right (params.rs).
        let sw = vals(&|i| p(i).arm_swivel.map(|v| if side == Side::Left { v } else { -v }));
        // The elbow swings with the hand (`ELBOW_FOLLOWS`): in, below 0, on inward strokes.
        check("arm swivel outwards (deg)", sw, 5.0, 55.0, (-35.0, 85.0));
    }
}

#[test]
fn idle_hand_moves_along_and_stays_idle() {
    let db = db();
    // The measured active hands are the designed ones: the idle hand's sympathetic movement
    // and the torso's share never make a one-handed stroke look two-handed.
    let mut id = 0;
    for f in Family::ALL {
        for (k, h) in family_hands(f).iter().enumerate() {
            let want = match h {
                [true, true] => ActiveHands::Both,
                [true, false] => ActiveHands::Left,
                _ => ActiveHands::Right,
            };
            assert_eq!(db.strokes()[id + k].active, want, "{} stroke {k}", f.name());
        }
        id += family_hands(f).len();
    }
    assert_eq!(id, db.len());
    for s in db.strokes() {
        let (idle, moving) = match s.active {
            ActiveHands::Left => (Some(&s.right), &s.left),
            ActiveHands::Right => (Some(&s.left), &s.right),
            ActiveHands::Both => (None, &s.left),
        };
        let v = moving.velocity.unwrap_or(0.0);
        assert!(v > 0.3, "{v}");
        if let Some(idle) = idle {
            // Moves along (20–35 % of the active hand's excursion, plus the torso), never frozen.
            let w = idle.velocity.unwrap_or(0.0);
            assert!(w > 0.05 && w < 0.45 * v, "idle hand {w} m/s for an active {v} m/s");
        }
    }
}

#[test]
fn upper_body_moves_and_hips_stay() {
    for f in Family::ALL {
        let (b, strokes) = family_take(f);
        let rest = rest_pose_channels();
        let idx = |n: &str| b.joint_index(n).unwrap_or_else(|| panic!("no joint {n}"));
        for frame in (0..b.num_frames).step_by(5) {
            assert_eq!(&b.frame(frame)[..6], &rest[..6], "{}: hips move at frame {frame}", f.name());
        }
        for name in ["Spine", "Chest", "Neck", "Head", "LeftShoulder", "RightShoulder"] {
            let c = b.joints[idx(name)].first_channel;
            let angles = |fr: usize| -> [f64; 3] { b.frame(fr)[c..c + 3].try_into().expect("3 channels") };
            // A few degrees at most, and never still for a second (idle sway and breathing).
            for fr in 0..b.num_frames {
                assert!(angles(fr).iter().all(|a| a.abs() < 12.0), "{} {name} frame {fr}: {:?}", f.name(), angles(fr));
            }
            for start in (0..b.num_frames.saturating_sub(30)).step_by(15) {
                let moved = (start + 1..start + 30)
                    .map(|fr| (0..3).map(|k| (angles(fr)[k] - angles(start)[k]).abs()).fold(0.0, f64::max))
                    .fold(0.0, f64::max);
                assert!(moved > 1e-3, "{} {name} still for 1 s from frame {start}", f.name());
            }
        }
        // The head nods with the strokes: on average further down inside strokes than
        // outside (its pitch in the world: the sum of the chain's forward bends, small angles).
        let pitch: Vec<usize> =
            ["Spine", "Chest", "Neck", "Head"].iter().map(|n| b.joints[idx(n)].first_channel + 1).collect();
        let (mut inside, mut outside) = ((0.0, 0usize), (0.0, 0usize));
        for fr in 0..b.num_frames {
            let t = fr as f64 / 30.0;
            let acc = if strokes.iter().any(|&(a, e)| (a..e).contains(&t)) { &mut inside } else { &mut outside };
            acc.0 += pitch.iter().map(|&c| b.frame(fr)[c]).sum::<f64>();
            acc.1 += 1;
        }
        let (mi, mo) = (inside.0 / inside.1 as f64, outside.0 / outside.1 as f64);
        assert!(mi > mo + 0.3, "{}: head nod {mi:.2}° in strokes vs {mo:.2}° outside", f.name());
    }
}

#[test]
fn bone_lengths_constant_over_frames() {
    for f in Family::ALL {
        let (b, strokes) = family_take(f);
        assert_eq!(strokes.len(), f.count());
        let pos = b.forward_kinematics();
        let l0 = b.bone_lengths(&pos, 0);
        for frame in (0..b.num_frames).step_by(7) {
            let l = b.bone_lengths(&pos, frame);
            for (j, (a, c)) in l0.iter().zip(&l).enumerate() {
                assert!((a - c).abs() < 1e-6, "{}: bone {} frame {frame}: {a} vs {c}", f.name(), b.joints[j].name);
            }
        }
        // Rotation channels are continuous: no ±360° wrap and no Euler branch flip (which
        // would show as a ~180° step). The fastest strokes (2.5 m/s, 8 cm per frame) bend
        // the elbow by up to ~40° per frame.
        let mut worst = (0.0f64, 0usize, 0usize);
        for frame in 1..b.num_frames {
            for (c, (x, y)) in b.frame(frame - 1).iter().zip(b.frame(frame)).enumerate().skip(3) {
                if (x - y).abs() > worst.0 {
                    worst = ((x - y).abs(), c, frame);
                }
            }
        }
        assert!(worst.0 < 60.0, "{}: channel {} jumps {:.1}° at frame {}", f.name(), worst.1, worst.0, worst.2);
    }
}

#[test]
fn database_round_trip_and_clips() {
    let db = db();
    let bytes = db.to_bytes().expect("serialise");
    let back = Database::from_bytes(&bytes, DEFAULT_DB_NAME).expect("parse");
    assert!(back.strokes() == db.strokes(), "strokes differ after the round trip");
    assert_eq!(back.takes().len(), db.takes().len());
    for (a, b) in db.takes().iter().zip(back.takes()) {
        let bad = take_differences(a, b);
        assert!(bad.is_empty(), "take {}: {bad:?} differ after the round trip", a.name);
    }
    assert_eq!(back.len(), db.len());
    assert!(back.info().params == db.info().params, "statistics differ after the round trip");
    let clip = back.clip_bvh(0).expect("channels kept");
    assert_eq!(clip.num_frames, back.strokes()[0].frames());
    assert_eq!(clip.joints, standard_skeleton().joints);
}

#[test]
fn deterministic() {
    let a = default_database().expect("a");
    let b = default_database().expect("b");
    assert_eq!(a.strokes(), b.strokes());
    assert_eq!(a.takes(), b.takes());
    let (ba, bb) = (a.to_bytes().expect("a bytes"), b.to_bytes().expect("b bytes"));
    assert_eq!(ba.len(), bb.len());
    // safetensors writes its header metadata from a HashMap, so the *order* of the header's
    // keys varies between serialisations; the header's content and every tensor byte must not.
    let (ha, da) = split_safetensors(&ba);
    let (hb, db) = split_safetensors(&bb);
    assert!(da == db, "tensor data differs between two builds");
    assert_eq!(ha, hb, "header content differs between two builds");
}

#[test]
fn variant_zero_is_the_library_and_another_variant_draws_other_strokes_of_the_same_design() {
    let (library, zero) = (db(), variant_database(0).expect("variant 0"));
    assert_eq!(library.strokes(), zero.strokes());
    assert_eq!(library.takes(), zero.takes());
    let other = variant_database(1).expect("variant 1");
    // The same families and stroke counts, other strokes.
    assert_eq!(other.takes().len(), library.takes().len());
    assert_eq!(other.strokes().len(), library.strokes().len());
    let durations = |d: &Database| d.strokes().iter().map(|s| s.end_frame - s.start_frame).collect::<Vec<_>>();
    assert_ne!(durations(&other), durations(library), "variant 1 drew the library's strokes again");
}

/// (parsed JSON header, tensor data bytes) of a safetensors file.
fn split_safetensors(bytes: &[u8]) -> (serde_json::Value, &[u8]) {
    let n = u64::from_le_bytes(bytes[..8].try_into().expect("8-byte length prefix")) as usize;
    let header = serde_json::from_slice(&bytes[8..8 + n]).expect("JSON header");
    (header, &bytes[8 + n..])
}

/// Where two takes differ, as JSON paths. Compared through their serde form so that fields
/// added to `Take` later are covered too. Numbers go through JSON in the file, and
/// serde_json's default float parser (without its `float_roundtrip` feature) may return an
/// f64 1 ulp off, so numbers compare within 1e-9 (relative); everything else exactly.
fn take_differences(a: &Take, b: &Take) -> Vec<String> {
    fn walk(x: &serde_json::Value, y: &serde_json::Value, path: String, out: &mut Vec<String>) {
        use serde_json::Value as V;
        match (x, y) {
            (V::Number(p), V::Number(q)) => {
                let (p, q) = (p.as_f64().unwrap_or(f64::NAN), q.as_f64().unwrap_or(f64::NAN));
                // NaN compares false here, so it counts as a difference.
                let same = (p - q).abs() <= 1e-9 * p.abs().max(1.0);
                if !same {
                    out.push(path);
                }
            }
            (V::Array(p), V::Array(q)) if p.len() == q.len() => {
                for (k, (p, q)) in p.iter().zip(q).enumerate() {
                    walk(p, q, format!("{path}[{k}]"), out);
                }
            }
            (V::Object(p), V::Object(q)) if p.len() == q.len() => {
                for (k, v) in p {
                    match q.get(k) {
                        Some(w) => walk(v, w, format!("{path}.{k}"), out),
                        None => out.push(format!("{path}.{k}")),
                    }
                }
            }
            (p, q) if p == q => {}
            _ => out.push(path),
        }
    }
    let mut out = Vec::new();
    let j = |t: &Take| serde_json::to_value(t).expect("Take serialises");
    walk(&j(a), &j(b), String::new(), &mut out);
    out
}
