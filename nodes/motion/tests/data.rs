//! Tests on the shared real data. They read `GGFLOW_DATA` (default `../shared/data` beside the
//! workspace) and print a reason and return when it is absent. Run with `-- --nocapture` to
//! see the report.

use ggflow_motion::db::{strokes_from_take, BuildConfig, Database, TakeInfo};
use ggflow_motion::params::{ParamConfig, SpeedNorm, PARAM_NAMES};
use ggflow_motion::skeleton::{detect, SkeletonMap, Units};
use ggflow_motion::Bvh;
use ggflow_test_support::shared_data;

const FILES: &[(&str, &str)] = &[
    ("paired/zeggs-067/067_Speech_2_x_1_0.bvh", "zeggs"),
    ("motion/genea2023/sample1.bvh", "genea2023"),
    ("motion/bvhtoolbox/test_freebvh.bvh", "mixamo"),
    ("motion/bvhtoolbox/test_mocapbank.bvh", "mocapbank"),
];

#[test]
fn every_bvh_parses_round_trips_and_is_recognised() {
    let Some(d) = shared_data(&[]) else { return };
    let maps = SkeletonMap::builtin();
    for (f, want) in FILES {
        let p = d.join(f);
        if !p.exists() {
            println!("skipping {f}: not present");
            continue;
        }
        let b = Bvh::read(&p).unwrap_or_else(|e| panic!("{e}"));
        // round trip
        let back = Bvh::parse(&b.to_bvh_string(), "rt").unwrap_or_else(|e| panic!("{f}: {e}"));
        assert_eq!(back.joints.len(), b.joints.len());
        assert_eq!(back.num_frames, b.num_frames);
        let worst = b.motion.iter().zip(&back.motion).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        assert!(worst < 1e-4, "{f}: round trip error {worst}");
        // skeleton
        let (m, r) = detect(&b, &maps).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(m.name, *want, "{f}");
        // bone lengths constant over frames
        let pos = b.forward_kinematics();
        // Joints whose own translation channels vary (a root, GENEA's `b_root` moving
        // relative to `body_world`) have legitimately varying "bones"; all others must not.
        let moving: Vec<bool> = b
            .joints
            .iter()
            .map(|j| {
                j.channels.iter().enumerate().any(|(k, c)| {
                    !c.is_rotation() && {
                        let idx = j.first_channel + k;
                        let v0 = b.motion[idx];
                        (0..b.num_frames).any(|fr| (b.motion[fr * b.num_channels + idx] - v0).abs() > 1e-9)
                    }
                })
            })
            .collect();
        let l0 = b.bone_lengths(&pos, 0);
        let mut worst_bone: f64 = 0.0;
        for fr in 0..b.num_frames {
            for (i, (a, c)) in b.bone_lengths(&pos, fr).iter().zip(&l0).enumerate() {
                if !moving[i] {
                    worst_bone = worst_bone.max((a - c).abs());
                }
            }
        }
        let units = Units::detect(&pos, m.up, f).unwrap_or_else(|e| panic!("{e}"));
        println!(
            "{f}: {} joints, {} frames, {:.1} s, map {} (score {:.2}), units {:?}, height {:.1}, max bone-length drift {:.2e}, missing {:?}",
            b.joints.len(), b.num_frames, b.duration(), m.name, r.score, units,
            ggflow_motion::skeleton::skeleton_height(&pos, m.up), worst_bone, r.missing
        );
        if *want == "zeggs" || *want == "genea2023" {
            assert!(worst_bone < 1e-6, "{f}: bones change length by {worst_bone}");
            assert_eq!(units, Units::Centimetres);
        }
    }
}

#[test]
fn zeggs_strokes_and_parameters() {
    let Some(d) = shared_data(&[]) else { return };
    let p = d.join(FILES[0].0);
    if !p.exists() {
        println!("skipping: {} not present", p.display());
        return;
    }
    let b = Bvh::read(&p).unwrap_or_else(|e| panic!("{e}"));
    let maps = SkeletonMap::builtin();
    let (m, _) = detect(&b, &maps).unwrap_or_else(|e| panic!("{e}"));
    let info = TakeInfo { name: "067_Speech_2".into(), speaker: "zeggs".into() };
    for norm in [SpeedNorm::L1, SpeedNorm::Euclidean] {
        let cfg = BuildConfig { params: ParamConfig { speed: norm, ..Default::default() }, ..BuildConfig::new() };
        let t = strokes_from_take(&b, &info, m, &cfg).unwrap_or_else(|e| panic!("{e}"));
        let rate = t.strokes_per_minute();
        let db = Database::from_takes([t]);
        let i = db.info();
        println!(
            "ZeroEGGS 067 ({norm:?} speed): {} strokes in {:.2} min = {:.1} strokes/min",
            i.strokes, i.minutes, rate
        );
        for n in PARAM_NAMES {
            let h = &i.params[n];
            let a = &i.params_active[n];
            let f = |x: Option<ggflow_motion::db::MeanSd>| {
                x.map(|x| format!("{:7.3} ±{:6.3}", x.mean, x.sd)).unwrap_or("   null".into())
            };
            println!("  {n:22} L {}  R {}   | active only: L {}  R {}", f(h.left), f(h.right), f(a.left), f(a.right));
        }
        assert!((20.0..50.0).contains(&rate), "stroke rate {rate}");
        let vel = i.params["velocity"].right.map(|x| x.mean).unwrap_or(0.0);
        assert!(vel > 0.3 && vel < 5.0);
        assert!(i.params["hand_opening"].left.is_some());
        assert!(i.params["arm_swivel"].left.map(|x| x.mean).unwrap_or(0.0) > 0.0);
        assert!(i.params["arm_swivel"].right.map(|x| x.mean).unwrap_or(0.0) < 0.0);
        // database file round trip
        let bytes = db.to_bytes().unwrap_or_else(|e| panic!("{e}"));
        let back = Database::from_bytes(&bytes, "zeggs.safetensors").unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(back.info(), db.info());
        let clip = back.clip_bvh(0).unwrap_or_else(|e| panic!("{e}"));
        let s = &back.strokes()[0];
        for (k, v) in clip.frame(0).iter().enumerate() {
            assert!((v - b.frame(s.start_frame)[k]).abs() < 1e-3);
        }
    }
}

#[test]
fn other_takes_build() {
    let Some(d) = shared_data(&[]) else { return };
    let maps = SkeletonMap::builtin();
    for (f, _) in &FILES[1..] {
        let p = d.join(f);
        if !p.exists() {
            continue;
        }
        let b = Bvh::read(&p).unwrap_or_else(|e| panic!("{e}"));
        let (m, _) = detect(&b, &maps).unwrap_or_else(|e| panic!("{e}"));
        let t = strokes_from_take(&b, &TakeInfo { name: f.to_string(), speaker: "x".into() }, m, &BuildConfig::new())
            .unwrap_or_else(|e| panic!("{e}"));
        let db = Database::from_takes([t]);
        let i = db.info();
        let j = serde_json::to_value(&i).unwrap_or_default();
        println!(
            "{f}: {} strokes, {:.1}/min; velocity L/R {} / {}; hand_opening L {}",
            i.strokes,
            i.strokes_per_minute,
            j["params"]["velocity"]["left"]["mean"],
            j["params"]["velocity"]["right"]["mean"],
            j["params"]["hand_opening"]["left"]
        );
        if m.name == "mocapbank" {
            assert!(i.params["hand_opening"].left.is_none());
        }
    }
}
