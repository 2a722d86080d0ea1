//! Synthetic corpora with planted speech → parameter relations (synthetic LLD windows, not
//! WAVs: the feature path has its own tests against openSMILE, and training on windows keeps
//! these tests at seconds).

#![allow(dead_code)]

use ggflow_features::dsp::gemaps::GEMAPS_COLUMNS;
use ggflow_param_model::{Example, TrainingSet, OUTPUTS};
use ggflow_test_support::Lcg;
use std::f32::consts::TAU;

pub fn gemaps_columns() -> Vec<String> {
    GEMAPS_COLUMNS.iter().map(|s| s.to_string()).collect()
}

pub const LOUD: usize = 0; // Loudness_sma3
pub const F0: usize = 5; // F0semitoneFrom27.5Hz_sma3nz

/// The unrelated columns are white noise per frame. (An earlier version also gave each
/// example its own random offset per column: 16 such offsets fingerprint every window, and
/// with 240 examples the network memorised the training targets through them instead of
/// learning the window length, so the duration plant did not generalise.)
///
/// Planted slots (left, right hand): velocity = mean loudness over the window, hand opening =
/// F0 range over the window, path length = stroke duration; the others are independent
/// uniform noise. Left hand opening is missing (NaN) in every fifth example.
pub fn planted_set(n: usize, seed: u64, takes: usize) -> TrainingSet {
    let cols = gemaps_columns();
    let nc = cols.len();
    let mut rng = Lcg::seeded(seed);
    let mut set = TrainingSet::new(cols, 550, [Some((0.0, 1.0)); OUTPUTS]);
    for i in 0..n {
        let dur = 0.3 + 1.2 * rng.uniform_f32() as f64;
        let t = ((dur + 2.0) / 0.01).round() as usize;
        let level = rng.uniform_f32();
        let range = rng.uniform_f32();
        let period = 20.0 + 30.0 * rng.uniform_f32(); // frames
        let phase = TAU * rng.uniform_f32();
        let mut frames = vec![0f32; t * nc];
        for r in 0..t {
            for c in 0..nc {
                frames[r * nc + c] = rng.uniform_f32() - 0.5;
            }
            frames[r * nc + LOUD] = 0.3 + 1.5 * level + 0.6 * (rng.uniform_f32() - 0.5);
            frames[r * nc + F0] =
                30.0 + 10.0 * range * (phase + TAU * r as f32 / period).sin() + 0.2 * (rng.uniform_f32() - 0.5);
        }
        let mean_loud = (0..t).map(|r| frames[r * nc + LOUD]).sum::<f32>() / t as f32;
        let (lo, hi) = (0..t).map(|r| frames[r * nc + F0]).fold((f32::MAX, f32::MIN), |(a, b), v| (a.min(v), b.max(v)));
        let vel = ((mean_loud - 0.3) / 1.5).clamp(0.0, 1.0);
        let open = ((hi - lo) / 20.0).clamp(0.0, 1.0);
        let path = ((dur - 0.3) / 1.2) as f32;
        let mut targets = [0f32; OUTPUTS];
        for (k, v) in targets.iter_mut().enumerate() {
            *v = rng.uniform_f32();
            match k % 6 {
                0 => *v = vel,
                2 => *v = path,
                5 => *v = open,
                _ => {}
            }
        }
        if i % 5 == 0 {
            targets[5] = f32::NAN;
        }
        set.push(Example { frames, targets, duration_s: dur, take: i % takes.max(1) }).expect("valid example");
    }
    set
}
