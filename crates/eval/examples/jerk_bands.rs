//! Where in frequency a take's arm acceleration and jerk lie: the `arms` measures of
//! `ggflow eval` on the joint positions as they are and smoothed by centred moving averages of
//! 3, 5 and 7 frames (at 30 fps the first zero of their response lies at 10, 6 and 4.3 Hz).
//! Jerk grows with the cube of frequency, so a little motion above the band of voluntary
//! movement (tremor, capture noise) weighs much in it; the smoothed figures show how much.
//!
//!     cargo run --release -p ggflow-eval --example jerk_bands -- TAKE.bvh...
use std::path::Path;

use ggflow_eval::kinematics::group_measures;
use ggflow_eval::{KinematicOptions, Motion};

fn main() {
    let paths: Vec<String> = std::env::args().skip(1).collect();
    if paths.is_empty() {
        eprintln!("usage: jerk_bands TAKE.bvh...");
        std::process::exit(2);
    }
    for path in &paths {
        let motion = match Motion::read(Path::new(path)) {
            Ok(m) => m,
            Err(e) => {
                eprintln!("{path}: {e}");
                continue;
            }
        };
        let mut row = Vec::new();
        for width in [1usize, 3, 5, 7] {
            let mut smoothed = motion.clone();
            smoothed.hips = motion.hips.as_deref().map(|h| moving_average(h, width));
            smoothed.arms = motion.arms.iter().map(|t| moving_average(t, width)).collect();
            let Some(g) = group_measures(&smoothed, &smoothed.arms, None, &KinematicOptions::default()) else {
                eprintln!("{path}: no arm joints");
                break;
            };
            let m = g.measures;
            let band = if width == 1 { "as is".to_string() } else { format!("{width}-frame mean") };
            row.push(format!(
                "{band}: speed {:.3} m/s, acceleration {:.2} m/s², jerk {:.1} m/s³",
                m.mean_speed, m.mean_acceleration, m.mean_jerk
            ));
        }
        println!("{path}\n  {}", row.join("\n  "));
    }
}

/// Centred moving average over `width` frames (odd), the window shortened at the ends.
fn moving_average(track: &[[f64; 3]], width: usize) -> Vec<[f64; 3]> {
    let half = width / 2;
    (0..track.len())
        .map(|i| {
            let (a, b) = (i.saturating_sub(half), (i + half + 1).min(track.len()));
            let n = (b - a) as f64;
            std::array::from_fn(|k| track[a..b].iter().map(|p| p[k]).sum::<f64>() / n)
        })
        .collect()
}
