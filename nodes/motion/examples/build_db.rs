//! Build a gesture database from BVH files and print `info()` plus the build speed.
//!
//! `cargo run --release -p ggflow-motion --example build_db -- [--seg '{"min_prominence":0.3}']
//!  [--euclidean] [--out db.safetensors] [--speaker NAME] FILE.bvh...`
use ggflow_motion::db::{build_take_file, BuildConfig, Database, StrokeSource, TakeInfo};
use ggflow_motion::params::SpeedNorm;
use ggflow_motion::segment::SegmenterParams;
use ggflow_motion::skeleton::SkeletonMap;
use std::time::Instant;

fn main() {
    let mut args = std::env::args().skip(1);
    let mut cfg = BuildConfig::new();
    let mut out = None;
    let mut speaker = "speaker".to_string();
    let mut files = Vec::new();
    let mut quiet = false;
    while let Some(a) = args.next() {
        match a.as_str() {
            "--seg" => {
                let j = args.next().unwrap_or_default();
                let p: SegmenterParams = serde_json::from_str(&j).unwrap_or_else(|e| panic!("--seg: {e}"));
                cfg.source = StrokeSource::Segment(p);
            }
            "--euclidean" => cfg.params.speed = SpeedNorm::Euclidean,
            "--out" => out = args.next(),
            "--speaker" => speaker = args.next().unwrap_or_default(),
            "--quiet" => quiet = true,
            _ => files.push(a),
        }
    }
    let maps = SkeletonMap::builtin();
    let t0 = Instant::now();
    let mut db = Database::new();
    let mut secs = 0.0;
    for f in &files {
        let name = std::path::Path::new(f).file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_default();
        match build_take_file(f, &TakeInfo { name, speaker: speaker.clone() }, &maps, &cfg) {
            Ok(t) => {
                secs += t.duration_s();
                db.add(t);
            }
            Err(e) => eprintln!("{e}"),
        }
    }
    let el = t0.elapsed().as_secs_f64();
    let info = db.info();
    if !quiet {
        println!("{}", serde_json::to_string_pretty(&info).unwrap_or_default());
    }
    println!(
        "strokes {} in {:.2} min = {:.1}/min; build {:.1} ms for {:.1} s of mocap = {:.0}x real time",
        info.strokes,
        info.minutes,
        info.strokes_per_minute,
        el * 1000.0,
        secs,
        secs / el.max(1e-12)
    );
    if let Some(o) = out {
        db.save(&o).unwrap_or_else(|e| panic!("{e}"));
        println!("wrote {o}");
    }
}
