//! Matcher benchmark: the rank matcher (bounds, then exact ranks; and the walk outward)
//! against the straightforward sort-per-slot version, side by side on one synthetic
//! 100,000-stroke database.
//!
//! Run: `cargo run --release -p ggflow-matching --example bench_matcher [STROKES] [SLOTS] [SHAPE]`
//! (or `bash benches/matcher.sh`). Durations follow a log-normal around 0.6 s like real
//! kinematic strokes; parameters are uniform (or, with a third argument, `correlated` and
//! skewed, or `quantized` on a 0.01 grid); 5 % of hand openings are missing.

use std::time::Instant;

use ggflow_matching::nodes::candidate_range;
use ggflow_matching::rank::{column_weights, rank_by_sorting, RankIndex, Scratch, WEIGHTS_SPEECH_TIMING};
use ggflow_test_support::Lcg;

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(100_000);
    let slots: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(200);
    let mut rng = Lcg::new(42);
    let shape = args.next().unwrap_or_else(|| "uniform".to_string());
    let values: Vec<[f64; 12]> = (0..n)
        .map(|_| {
            // `correlated`: one shared "energy" drives every parameter of a stroke, skewed
            // towards small values as real velocities and sizes are; `quantized`: the same on
            // a 0.01 grid (long runs of equal values, the matcher's hardest case).
            let (energy, own): (f64, [f64; 6]) = (rng.unit(), std::array::from_fn(|_| rng.unit()));
            std::array::from_fn(|c| {
                let u = rng.unit();
                if c % 6 == 5 && u < 0.05 {
                    return f64::NAN;
                }
                let skewed = (0.6 * energy + 0.3 * own[c % 6] + 0.1 * u).powi(3);
                match shape.as_str() {
                    "correlated" => skewed,
                    "quantized" => (skewed * 100.0).round() / 100.0,
                    _ => u,
                }
            })
        })
        .collect();
    let durations: Vec<f64> = (0..n).map(|_| (0.6f64.ln() + 0.45 * rng.normal()).exp().clamp(0.1, 4.0)).collect();
    let build = Instant::now();
    let index = RankIndex::new(&values, &durations);
    let build_s = build.elapsed().as_secs_f64();
    let weights = column_weights(&WEIGHTS_SPEECH_TIMING);
    // Slot windows as the speech timing makes them: twice the gap to the nearest peak.
    let queries: Vec<([f64; 12], f64)> = (0..slots)
        .map(|_| (std::array::from_fn(|_| rng.unit()), (1.5 * (0.4 * rng.normal()).exp()).clamp(0.3, 4.0)))
        .collect();
    let ranges: Vec<_> = queries.iter().map(|(_, w)| candidate_range(&index, *w, 0.75, 10)).collect();
    let mean_candidates = ranges.iter().map(|r| r.len()).sum::<usize>() as f64 / slots as f64;

    let mut scratch = Scratch::default();
    let mut out = Vec::new();
    let mut fast = Vec::with_capacity(slots);
    // Warm-up, then timed.
    index.top_k(&queries[0].0, &weights, ranges[0].clone(), 10, &mut scratch, &mut out);
    let warm = scratch.stats();
    let t = Instant::now();
    for ((q, _), range) in queries.iter().zip(&ranges) {
        index.top_k(q, &weights, range.clone(), 10, &mut scratch, &mut out);
        fast.push(out.clone());
    }
    let fast_s = t.elapsed().as_secs_f64();
    let stats = scratch.stats();
    let (bounded, survivors) = (stats.bounded - warm.bounded, stats.survivors - warm.survivors);

    let t = Instant::now();
    let mut walked = Vec::with_capacity(slots);
    for ((q, _), range) in queries.iter().zip(&ranges) {
        index.top_k_by_walking(q, &weights, range.clone(), 10, &mut scratch, &mut out);
        walked.push(out.clone());
    }
    let walk_s = t.elapsed().as_secs_f64();

    let t = Instant::now();
    let mut sorted = Vec::with_capacity(slots);
    for ((q, _), range) in queries.iter().zip(&ranges) {
        sorted.push(rank_by_sorting(&values, index.candidates(range.clone()), q, &weights, 10));
    }
    let sort_s = t.elapsed().as_secs_f64();

    // The thesis's literal reading: rank every stroke of the database, then pick among the
    // candidates (different ranks, so only timed, not compared).
    let everyone: Vec<u32> = (0..n as u32).collect();
    let whole_slots = slots.min(20);
    let t = Instant::now();
    for (q, _) in queries.iter().take(whole_slots) {
        std::hint::black_box(rank_by_sorting(&values, &everyone, q, &weights, 10));
    }
    let whole_s = t.elapsed().as_secs_f64() / whole_slots as f64 * slots as f64;

    let same = fast == sorted && walked == sorted;
    let per_slot = |s: f64| s * 1e3 / slots as f64;
    println!("strokes {n} ({shape} parameters), slots {slots}, mean candidates per slot {mean_candidates:.0}, index build {:.1} ms", build_s * 1e3);
    println!(
        "bounds, then exact ranks for the few (RankIndex::top_k)  {:8.3} ms per slot  ({} of {slots} slots bounded, {:.1} exact per slot)",
        per_slot(fast_s),
        bounded,
        survivors as f64 / bounded.max(1) as f64
    );
    println!("walk outward, every candidate (top_k_by_walking)        {:8.3} ms per slot", per_slot(walk_s));
    println!("sort per slot, candidates only                          {:8.3} ms per slot", per_slot(sort_s));
    println!("sort per slot, whole database                           {:8.3} ms per slot", per_slot(whole_s));
    println!("speed-up vs sorting the candidates  {:8.1}x", sort_s / fast_s);
    println!("speed-up vs sorting the database    {:8.1}x", whole_s / fast_s);
    println!("speed-up vs walking                 {:8.1}x", walk_s / fast_s);
    println!("identical top 10 on every slot (all four): {same}");
    if !same {
        std::process::exit(1);
    }
}
