//! Measure `Database::add` of one take against rebuilding, at 20,000 strokes.
//!
//! `cargo run --release -p ggflow-motion --example incremental_add [-- FILE.bvh] [--strokes N]`
//!
//! The database is filled with copies of one take's strokes (the ZeroEGGS take from
//! `GGFLOW_DATA` by default, else a synthetic take) until it holds N (20,000) strokes. Then it
//! times (a) `add` of one more take, (b) `rebuild_indexes` (re-sorting every per-parameter
//! index, ranges and statistics from the stroke list) and (c) rebuilding from mocap (the
//! per-take build time × number of takes), and prints the ratios.
use ggflow_motion::db::{strokes_from_take, BuildConfig, Database, TakeInfo, TakeStrokes};
use ggflow_motion::skeleton::{detect, SkeletonMap};
use ggflow_motion::Bvh;
use std::time::Instant;

fn synthetic_bvh() -> Bvh {
    // a 2-arm skeleton waving at 1 Hz
    let mut s = String::from("HIERARCHY\nROOT Hips\n{\nOFFSET 0 100 0\nCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n");
    for side in ["Left", "Right"] {
        let x = if side == "Left" { 20 } else { -20 };
        s.push_str(&format!("JOINT {side}Arm\n{{\nOFFSET {x} 40 0\nCHANNELS 3 Zrotation Xrotation Yrotation\nJOINT {side}ForeArm\n{{\nOFFSET 0 -30 0\nCHANNELS 3 Zrotation Xrotation Yrotation\nJOINT {side}Hand\n{{\nOFFSET 0 -25 0\nCHANNELS 3 Zrotation Xrotation Yrotation\nEnd Site\n{{\nOFFSET 0 -18 0\n}}\n}}\n}}\n}}\n"));
    }
    s.push_str("JOINT Head\n{\nOFFSET 0 60 0\nCHANNELS 3 Zrotation Xrotation Yrotation\nEnd Site\n{\nOFFSET 0 10 0\n}\n}\n}\nMOTION\nFrames: 1800\nFrame Time: 0.0333333\n");
    for f in 0..1800 {
        let t = f as f64 / 30.0;
        let a = 40.0 * (2.0 * std::f64::consts::PI * 0.6 * t).sin().powi(3);
        s.push_str(&format!("0 100 0 0 0 0 0 {a} 0 0 {} 0 0 0 0 {} 0 0 0 {a} 0 0 0 0 0 0 0\n", -a, a / 2.0));
    }
    Bvh::parse(&s, "synthetic").expect("synthetic")
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let mut target = 20_000usize;
    let mut file = None;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        if a == "--strokes" {
            target = args.next().and_then(|s| s.parse().ok()).unwrap_or(target);
        } else {
            file = Some(a);
        }
    }
    let default = ggflow_test_support::data_dir().join("paired/zeggs-067/067_Speech_2_x_1_0.bvh");
    let path = file.map(std::path::PathBuf::from).unwrap_or(default);
    let bvh = match Bvh::read(&path) {
        Ok(b) => b,
        Err(e) => {
            println!("{e}; using a synthetic take");
            synthetic_bvh()
        }
    };
    let maps = SkeletonMap::builtin();
    let (map, _) = match detect(&bvh, &maps) {
        Ok(x) => x,
        Err(e) => {
            println!("{e}");
            return;
        }
    };
    // Clips are not kept: their size does not change the index work (strokes are moved,
    // not copied) and 20,000 full clips would take ~0.7 GB.
    let cfg = BuildConfig { keep_channels: false, ..BuildConfig::new() };
    let info = TakeInfo { name: "take".into(), speaker: "spk".into() };
    let t0 = Instant::now();
    let take = strokes_from_take(&bvh, &info, map, &cfg).expect("build");
    let build_one = t0.elapsed().as_secs_f64();
    let k = take.strokes.len().max(1);
    println!(
        "one take: {} strokes, {:.1} s of mocap, built (FK + segmentation + parameters) in {:.2} ms",
        take.strokes.len(),
        take.duration_s(),
        build_one * 1e3
    );
    let mut db = Database::new();
    let mut i = 0;
    while db.len() < target {
        let mut t: TakeStrokes = take.clone();
        t.take.name = format!("take{i}");
        t.take.speaker = format!("spk{}", i % 4);
        db.add(t);
        i += 1;
    }
    let takes = db.takes().len();
    println!("database: {} strokes in {} takes", db.len(), takes);
    let mut adds = Vec::new();
    for r in 0..15 {
        let t = take.clone();
        let s = Instant::now();
        db.add(t);
        adds.push(s.elapsed().as_secs_f64());
        let _ = r;
    }
    let mut rebuilds = Vec::new();
    for _ in 0..5 {
        let s = Instant::now();
        db.rebuild_indexes();
        rebuilds.push(s.elapsed().as_secs_f64());
    }
    let (a, r) = (median(adds), median(rebuilds));
    let from_mocap = build_one * (db.takes().len() as f64) + r;
    println!("add one take ({k} strokes): {:.3} ms (median of 15)", a * 1e3);
    println!("rebuild indexes/ranges/stats of {} strokes: {:.2} ms (median of 5)", db.len(), r * 1e3);
    println!("ratio add / rebuild-indexes = {:.3} %", 100.0 * a / r);
    println!("ratio add / rebuild-from-mocap (est. {:.1} s) = {:.5} %", from_mocap, 100.0 * a / from_mocap);
}
