//! The generator's random source, shared by the gesture shapes and the body's idle motion.

use crate::rig::FPS;
use ggflow_core::rng::SplitMix64;

/// The generator's random choices: SplitMix64 (deterministic on every platform) with the
/// distributions the gesture shapes draw from.
#[derive(Debug, Clone)]
pub(crate) struct Rng(SplitMix64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng(SplitMix64::new(seed))
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0.next_u64()
    }
    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        self.0.unit()
    }
    pub fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.unit()
    }
    /// Log-uniform in [a, b] (a, b > 0): equal weight per octave, so slow and fast strokes
    /// are both well represented.
    pub fn log_range(&mut self, a: f64, b: f64) -> f64 {
        (a.ln() + (b.ln() - a.ln()) * self.unit()).exp()
    }
    /// Triangular on [a, b]: placements prefer the middle of the feasible interval.
    pub fn centred(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * 0.5 * (self.unit() + self.unit())
    }
    pub fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }
    pub fn frames(&mut self, a_s: f64, b_s: f64) -> usize {
        (self.range(a_s, b_s) * FPS).round() as usize
    }
}
