//! How fast captured speakers prepare and retract, relative to their strokes: the quantity the
//! transition synthesis' `speed_ratio` sets (a blend lasts the larger wrist's distance divided by
//! `speed_ratio` × the stroke's mean wrist speed, `plan::PlanOptions`).
//!
//! Each take is segmented as `ggflow db build` segments it (the kinematic segmenter with its
//! default settings). For every preparation that leads into a stroke and every retraction that
//! follows one, the ratio is the larger wrist's straight-line displacement over the phase divided
//! by its duration, over the stroke's mean wrist speed (its more active hand's path length over
//! its duration); positions relative to the hips, Euclidean, as the plan measures them.
//!
//!     cargo run --release -p ggflow-synthesis --example transition_pace -- TAKE.bvh...
use ggflow_motion::segment::{segment, Phase, SegmenterParams};
use ggflow_motion::skeleton::{detect, RolePositions, SkeletonMap};
use ggflow_motion::Bvh;

fn main() {
    let paths: Vec<String> = std::env::args().skip(1).collect();
    if paths.is_empty() {
        eprintln!("usage: transition_pace TAKE.bvh...");
        std::process::exit(2);
    }
    let mut all = Vec::new();
    for path in &paths {
        match ratios(path) {
            Ok(r) => {
                report(path, &r);
                all.extend(r);
            }
            Err(e) => eprintln!("{path}: {e}"),
        }
    }
    if paths.len() > 1 {
        report("all takes", &all);
    }
}

fn report(what: &str, ratios: &[f64]) {
    let mut sorted = ratios.to_vec();
    sorted.sort_by(f64::total_cmp);
    if sorted.is_empty() {
        println!("{what}: no preparation or retraction next to a stroke");
        return;
    }
    let mean = sorted.iter().sum::<f64>() / sorted.len() as f64;
    let median = sorted[sorted.len() / 2];
    let quartile = |q: f64| sorted[((sorted.len() - 1) as f64 * q).round() as usize];
    println!(
        "{what}: {} phases; pace / stroke speed median {median:.3}, mean {mean:.3}, quartiles {:.3}–{:.3}",
        sorted.len(),
        quartile(0.25),
        quartile(0.75)
    );
}

fn ratios(path: &str) -> Result<Vec<f64>, String> {
    let bvh = Bvh::read(path).map_err(|e| e.to_string())?;
    let (_, skeleton) = detect(&bvh, &SkeletonMap::builtin()).map_err(|e| e.to_string())?;
    let (roles, _) = RolePositions::from_bvh(&bvh, &skeleton, None).map_err(|e| e.to_string())?;
    let (Some(left), Some(right)) = (roles.left.wrist.as_deref(), roles.right.wrist.as_deref()) else {
        return Err("the skeleton map names no wrist on one side".into());
    };
    let fps = roles.fps;
    let seg = segment(Some(left), Some(right), fps, &SegmenterParams::default());
    let hips = roles.hips.as_deref();
    let at = |hand: &[[f64; 3]], f: usize| -> [f64; 3] {
        let h = hips.and_then(|h| h.get(f)).copied().unwrap_or([0.0; 3]);
        std::array::from_fn(|k| hand[f][k] - h[k])
    };
    let distance = |a: [f64; 3], b: [f64; 3]| (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt();
    let hands = [left, right];
    let stroke_speed = |from: usize, to: usize| -> f64 {
        hands
            .iter()
            .map(|h| {
                (from + 1..to).map(|f| distance(at(h, f - 1), at(h, f))).sum::<f64>() * fps / (to - from - 1) as f64
            })
            .fold(0.0, f64::max)
    };
    let pace = |from: usize, to: usize| -> f64 {
        hands.iter().map(|h| distance(at(h, from), at(h, to - 1))).fold(0.0, f64::max) * fps / (to - from - 1) as f64
    };
    // Runs of one phase: (phase, first frame, end frame).
    let mut runs: Vec<(Phase, usize, usize)> = Vec::new();
    for (f, &p) in seg.phases.iter().enumerate() {
        match runs.last_mut() {
            Some((q, _, end)) if *q == p => *end = f + 1,
            _ => runs.push((p, f, f + 1)),
        }
    }
    let mut out = Vec::new();
    for (k, &(phase, from, to)) in runs.iter().enumerate() {
        let stroke = match phase {
            Phase::Preparation => runs.get(k + 1),
            Phase::Retraction => k.checked_sub(1).and_then(|i| runs.get(i)),
            _ => None,
        };
        let Some(&(Phase::Stroke, s0, s1)) = stroke else { continue };
        if to - from < 2 || s1 - s0 < 2 {
            continue;
        }
        let speed = stroke_speed(s0, s1);
        if speed > 0.0 {
            out.push(pace(from, to) / speed);
        }
    }
    Ok(out)
}
