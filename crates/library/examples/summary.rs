//! Counts, parameter ranges and generation time of the default library.
//!
//! `cargo run -p ggflow-library --release --example summary [--repeat N]`
use ggflow_library::{default_database, family_take, Family};
use ggflow_motion::db::{strokes_from_take, BuildConfig, StrokeSource, TakeInfo};
use ggflow_motion::params::{Side, PARAM_NAMES};
use ggflow_motion::segment::ActiveHands;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let repeat: usize = match args.iter().position(|a| a == "--repeat") {
        Some(i) => args.get(i + 1).ok_or("--repeat needs a number")?.parse()?,
        None => 5,
    };
    let mut times = Vec::new();
    let mut db = default_database()?; // warm-up (page faults, thread start)
    for _ in 0..repeat.max(1) {
        let t = Instant::now();
        db = default_database()?;
        times.push(t.elapsed().as_secs_f64());
    }
    times.sort_by(f64::total_cmp);
    let info = db.info();
    println!("strokes {}  takes {}  minutes {:.2}", info.strokes, info.takes, info.minutes);
    for t in &info.per_take {
        println!("  {:<22} {:>4} strokes  {:.2} min", t.name, t.strokes, t.minutes);
    }
    let count = |a: ActiveHands| db.strokes().iter().filter(|s| s.active == a).count();
    println!(
        "active: left-only {}  right-only {}  both {}",
        count(ActiveHands::Left),
        count(ActiveHands::Right),
        count(ActiveHands::Both)
    );
    for side in [Side::Left, Side::Right] {
        println!("{side:?} hand (strokes where it is active):");
        let act: Vec<usize> = (0..db.len())
            .filter(|&i| {
                let a = db.strokes()[i].active;
                a == ActiveHands::Both || (side == Side::Left) == (a == ActiveHands::Left)
            })
            .collect();
        for (k, name) in PARAM_NAMES.iter().enumerate() {
            let v: Vec<f64> = act.iter().filter_map(|&i| db.strokes()[i].hand(side).to_array()[k]).collect();
            if v.is_empty() {
                println!("  {name:<22} none");
                continue;
            }
            let (lo, hi) = v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
            let mean = v.iter().sum::<f64>() / v.len() as f64;
            println!("  {name:<22} n {:>4}  min {lo:>8.3}  mean {mean:>8.3}  max {hi:>8.3}", v.len());
        }
        let speeds: Vec<f64> = act.iter().filter_map(|&i| db.strokes()[i].hand(side).velocity).collect();
        let typical = speeds.iter().filter(|v| (2.2..=6.8).contains(*v)).count();
        println!(
            "  velocity in 2.2-6.8 m/s: {typical} of {} ({:.0} %)",
            speeds.len(),
            100.0 * typical as f64 / speeds.len().max(1) as f64
        );
        let d: Vec<f64> = act.iter().filter_map(|&i| db.stroke_time(i).map(|t| t.1)).collect();
        let (lo, hi) = d.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
        println!(
            "  {:<22} n {:>4}  min {lo:>8.3}  mean {:>8.3}  max {hi:>8.3}",
            "duration_s",
            d.len(),
            d.iter().sum::<f64>() / d.len().max(1) as f64
        );
    }
    // The idle hand of one-handed strokes: its velocity against the active hand's.
    let mut ratios: Vec<f64> = db
        .strokes()
        .iter()
        .filter_map(|s| {
            let (a, i) = match s.active {
                ActiveHands::Left => (&s.left, &s.right),
                ActiveHands::Right => (&s.right, &s.left),
                ActiveHands::Both => return None,
            };
            Some(i.velocity? / a.velocity?)
        })
        .collect();
    ratios.sort_by(f64::total_cmp);
    if !ratios.is_empty() {
        println!(
            "idle hand of {} one-handed strokes: {:.0}-{:.0} % (median {:.0} %) of the active hand's velocity",
            ratios.len(),
            100.0 * ratios[0],
            100.0 * ratios[ratios.len() - 1],
            100.0 * ratios[ratios.len() / 2]
        );
    }
    // Where in its stroke the active hand moves fastest (the synthesis puts a stroke's 55 % point
    // on the pitch peak), and how fast it moves at the stroke's ends.
    let mut peaks = Vec::new();
    let mut ends = Vec::new();
    for s in db.strokes() {
        let hand = match s.active {
            ActiveHands::Right => 1,
            _ => 0,
        };
        let step = |w: &[[f32; 6]]| -> f64 {
            (0..3).map(|k| f64::from(w[1][3 * hand + k] - w[0][3 * hand + k]).powi(2)).sum::<f64>().sqrt()
        };
        let v: Vec<f64> = s.wrists.windows(2).map(step).collect();
        let Some((k, top)) = v.iter().copied().enumerate().max_by(|a, b| a.1.total_cmp(&b.1)) else { continue };
        if top > 0.0 {
            peaks.push((k as f64 + 0.5) / v.len() as f64);
            ends.push(v[0].min(v[v.len() - 1]) / top);
        }
    }
    let quartiles = |v: &mut Vec<f64>| -> [f64; 3] {
        v.sort_by(f64::total_cmp);
        [0.25, 0.5, 0.75]
            .map(|q| v.get(((v.len().max(1) - 1) as f64 * q).round() as usize).copied().unwrap_or(f64::NAN))
    };
    let [p25, p50, p75] = quartiles(&mut peaks);
    let [e25, e50, e75] = quartiles(&mut ends);
    println!(
        "fastest frame of the active hand at {:.0} % of its stroke (quartiles {:.0}-{:.0} %); speed at the slower end {:.0} % of the peak (quartiles {:.0}-{:.0} %)",
        100.0 * p50,
        100.0 * p25,
        100.0 * p75,
        100.0 * e50,
        100.0 * e25,
        100.0 * e75
    );
    println!(
        "generation time over {} runs: min {:.1} ms  median {:.1} ms  max {:.1} ms",
        times.len(),
        times[0] * 1e3,
        times[times.len() / 2] * 1e3,
        times[times.len() - 1] * 1e3
    );
    // Breakdown on one thread: motion synthesis (IK → channels) vs the database build
    // (FK, role tracks, parameters, indexes).
    let map = ggflow_library::skeleton_map()?;
    let (mut synth, mut build) = (0.0, 0.0);
    for f in Family::ALL {
        let t = Instant::now();
        let (bvh, strokes) = family_take(f);
        synth += t.elapsed().as_secs_f64();
        let t = Instant::now();
        let info = TakeInfo { name: bvh.source.clone(), speaker: "x".into() };
        let cfg = BuildConfig { source: StrokeSource::Labels(strokes), keep_channels: true, ..BuildConfig::new() };
        std::hint::black_box(strokes_from_take(&bvh, &info, &map, &cfg)?);
        build += t.elapsed().as_secs_f64();
    }
    println!("single thread: synthesis {:.1} ms + strokes_from_take {:.1} ms", synth * 1e3, build * 1e3);
    println!("database bytes {}", db.to_bytes()?.len());
    Ok(())
}
