//! Explicit-duration (hidden semi-Markov) decoding: per-class segment-duration distributions
//! counted on the training labels at the model rate replace the geometric durations that the
//! HMM's self-transitions imply ([`crate::Decode::Hsmm`]).
//!
//! The decoder runs on the expanded chain whose states are (class, steps spent in the
//! segment so far), capped at the stored maximum: from (c, k) the segment goes on with
//! probability S(k + 1) / S(k) (S = the duration survival function) or ends with the
//! hazard p(k) / S(k) and moves to (c′, 1), c′ ≠ c, with the counted transition
//! probabilities renormalised without the self-transition. The last state (c, max) stands for
//! "max steps or more" and loops with the counted self-transition (a geometric tail), so
//! segments longer than the cap stay possible. Because a segment that is still running at the
//! end only pays the survival S(k), the last segment is treated as cut off, and the chain
//! starts in its stationary distribution (class prior × residual duration), so the first is
//! too. Cost O(T · C · max); back-pointers O(T · C).

use crate::decode::{check_distribution, LabelStats};

/// The longest segment duration modelled explicitly, in seconds (longer ones continue in the
/// geometric tail state).
pub const MAX_DURATION_S: f64 = 10.0;

/// Share of every duration distribution spread uniformly over 1..=max, so that a duration
/// the training labels never showed stays possible (costing about ln(max / 0.01) ≈ 10 nats
/// at 200 steps rather than ruling a segmentation out).
const FLOOR: f64 = 0.01;

/// Smallest kernel width in log-duration units (±20 %): a class with one or a few equal
/// segments still gets a distribution rather than a spike.
const MIN_BANDWIDTH: f64 = 0.2;

/// Per-class segment-duration distributions at the model rate, for [`crate::Decode::Hsmm`].
#[derive(Debug, Clone, PartialEq)]
pub struct DurationStats {
    /// `pmf[c][d - 1]` = P(a segment of class c lasts d steps), d = 1..=max; the last entry is
    /// P(d ≥ max). Rows sum to 1; all rows have the same length.
    pub pmf: Vec<Vec<f32>>,
}

impl DurationStats {
    /// The longest explicitly modelled duration in model-rate steps at `fps`.
    pub fn max_steps(fps: f64) -> usize {
        ((MAX_DURATION_S * fps).round() as usize).max(1)
    }

    /// Duration distributions of class sequences (one per take, at the model rate), up to
    /// `max` steps. Only complete segments count: the first and last segment of a take were
    /// cut by the recording and would bias durations short. Each class's distribution is a
    /// histogram of its durations smoothed with kernels of a width proportional to the
    /// duration (Gaussian in log duration, see `log_kernel_density`), the mass from `max` on
    /// folded into the last entry, mixed with [`FLOOR`] of a uniform distribution. A class without complete
    /// segments gets the geometric distribution of its counted self-transition in `hmm`
    /// (what the HMM assumes).
    pub fn count(seqs: &[Vec<usize>], nclass: usize, max: usize, hmm: &LabelStats) -> DurationStats {
        let max = max.max(1);
        let mut logs: Vec<Vec<f64>> = vec![Vec::new(); nclass];
        for s in seqs {
            let runs = runs(s);
            if runs.len() < 3 {
                continue;
            }
            for &(c, d) in &runs[1..runs.len() - 1] {
                if let Some(v) = logs.get_mut(c) {
                    v.push((d as f64).ln());
                }
            }
        }
        let pmf = logs
            .iter()
            .enumerate()
            .map(|(c, x)| {
                let p = if x.is_empty() {
                    let stay = hmm.trans.get(c).and_then(|r| r.get(c)).copied().unwrap_or(0.5);
                    geometric(f64::from(stay), max)
                } else {
                    log_kernel_density(x, max)
                };
                let u = FLOOR / max as f64;
                p.iter().map(|&q| ((1.0 - FLOOR) * q + u) as f32).collect()
            })
            .collect();
        DurationStats { pmf }
    }

    /// The explicitly modelled maximum duration (steps): the length of the rows.
    pub fn max(&self) -> usize {
        self.pmf.first().map_or(0, Vec::len)
    }

    /// Checks stats read from a file: `nclass` rows of one positive length, finite
    /// non-negative entries, each row summing to 1.
    pub fn check(&self, nclass: usize) -> Result<(), String> {
        if self.pmf.len() != nclass {
            return Err(format!("{} duration rows for {nclass} classes", self.pmf.len()));
        }
        let d = self.max();
        if d == 0 || self.pmf.iter().any(|r| r.len() != d) {
            return Err("duration rows are empty or of different lengths".into());
        }
        for (c, r) in self.pmf.iter().enumerate() {
            check_distribution(&format!("duration row {c}"), r)?;
        }
        Ok(())
    }

    /// The most probable class sequence given per-step posteriors `probs` (rows over classes)
    /// under the explicit-duration chain of the module doc: emissions
    /// `log p(c|x) - prior_power · log prior(c)` as in [`LabelStats::viterbi`], transitions and
    /// prior from `hmm`, durations from `self`. Rows of `probs` shorter than the class count
    /// read as probability 0 for the missing classes.
    pub fn decode(&self, hmm: &LabelStats, probs: &[Vec<f32>], prior_power: f32) -> Vec<usize> {
        let n = probs.len();
        let c = hmm.prior.len();
        let d = self.max();
        let square = hmm.trans.len() == c && hmm.trans.iter().all(|r| r.len() == c);
        if n == 0 || c == 0 || d == 0 || self.pmf.len() != c || !square {
            return vec![0; n];
        }
        let ch = Chain::new(hmm, self);
        let log_prior: Vec<f32> = hmm.prior.iter().map(|p| p.max(1e-12).ln()).collect();
        let mut em = vec![0f32; c];
        let emissions = |t: usize, em: &mut [f32]| {
            for (k, e) in em.iter_mut().enumerate() {
                let p = probs[t].get(k).copied().unwrap_or(0.0).max(1e-9);
                *e = p.ln() - prior_power * log_prior[k];
            }
        };
        // state (class j, k + 1 steps so far) = j * d + k
        emissions(0, &mut em);
        let mut score: Vec<f32> = (0..c * d).map(|s| ch.init[s] + em[s / d]).collect();
        let mut next = vec![f32::NEG_INFINITY; c * d];
        // per step and class: the state left when the class was entered, and whether the tail
        // state (j, d) came from itself
        let mut enter_from = vec![0u32; n * c];
        let mut tail_self = vec![false; n * c];
        let mut exit = vec![(f32::NEG_INFINITY, 0usize); c];
        for t in 1..n {
            emissions(t, &mut em);
            for (j, e) in exit.iter_mut().enumerate() {
                *e = (0..d).fold((f32::NEG_INFINITY, j * d), |b, k| {
                    let v = score[j * d + k] + ch.exit[j * d + k];
                    if v > b.0 {
                        (v, j * d + k)
                    } else {
                        b
                    }
                });
            }
            for j in 0..c {
                let (mut enter, mut from) = (f32::NEG_INFINITY, j * d);
                for (i, &(v, s)) in exit.iter().enumerate() {
                    let v = v + ch.switch[i * c + j];
                    if i != j && v > enter {
                        enter = v;
                        from = s;
                    }
                }
                enter_from[t * c + j] = from as u32;
                let base = j * d;
                next[base] = enter;
                for k in 1..d {
                    next[base + k] = score[base + k - 1] + ch.stay[base + k - 1];
                }
                let tail = base + d - 1;
                let looped = score[tail] + ch.stay[tail];
                if looped > next[tail] {
                    next[tail] = looped;
                    tail_self[t * c + j] = true;
                }
                for v in &mut next[base..base + d] {
                    *v += em[j];
                }
            }
            std::mem::swap(&mut score, &mut next);
        }
        let mut s = (0..c * d).fold(0, |b, i| if score[i] > score[b] { i } else { b });
        let mut out = vec![0usize; n];
        for t in (1..n).rev() {
            let (j, k) = (s / d, s % d);
            out[t] = j;
            s = if k == d - 1 && tail_self[t * c + j] {
                s
            } else if k == 0 {
                enter_from[t * c + j] as usize
            } else {
                s - 1
            };
        }
        out[0] = s / d;
        out
    }
}

/// Log-domain tables of the expanded chain, flat over states `j * d + k`.
struct Chain {
    /// Going on from (j, k + 1) to (j, k + 2) (for the tail: staying).
    stay: Vec<f32>,
    /// Ending the segment at (j, k + 1).
    exit: Vec<f32>,
    /// Stationary start: prior(j) × occupancy of (j, k + 1) / mean duration of j.
    init: Vec<f32>,
    /// `switch[i * c + j]`: class i → class j ≠ i once a segment ends (−∞ for i = j).
    switch: Vec<f32>,
}

impl Chain {
    fn new(hmm: &LabelStats, dur: &DurationStats) -> Chain {
        let c = hmm.prior.len();
        let d = dur.max();
        let ln = |x: f64| x.max(1e-30).ln() as f32;
        let (mut stay, mut exit, mut init) = (vec![0f32; c * d], vec![0f32; c * d], vec![0f32; c * d]);
        for j in 0..c {
            let p: Vec<f64> = dur.pmf[j].iter().map(|&x| f64::from(x)).collect();
            // survival S[k] = P(duration ≥ k + 1)
            let mut surv = vec![0f64; d];
            let mut acc = 0.0;
            for k in (0..d).rev() {
                acc += p[k];
                surv[k] = acc;
            }
            let a = f64::from(hmm.trans.get(j).and_then(|r| r.get(j)).copied().unwrap_or(0.5)).clamp(1e-6, 1.0 - 1e-6);
            let mut occ = vec![0f64; d];
            for k in 0..d {
                let s = j * d + k;
                if k + 1 < d {
                    stay[s] = ln(surv[k + 1] / surv[k].max(1e-30));
                    exit[s] = ln(p[k] / surv[k].max(1e-30));
                    occ[k] = surv[k];
                } else {
                    stay[s] = ln(a);
                    exit[s] = ln(1.0 - a);
                    occ[k] = surv[k] / (1.0 - a);
                }
            }
            let mean: f64 = occ.iter().sum();
            let lp = f64::from(hmm.prior.get(j).copied().unwrap_or(0.0));
            for k in 0..d {
                init[j * d + k] = ln(lp) + ln(occ[k] / mean.max(1e-30));
            }
        }
        let mut switch = vec![f32::NEG_INFINITY; c * c];
        for i in 0..c {
            let leave = 1.0 - f64::from(hmm.trans[i][i]);
            for j in (0..c).filter(|&j| j != i) {
                switch[i * c + j] = ln(f64::from(hmm.trans[i][j]) / leave.max(1e-30));
            }
        }
        Chain { stay, exit, init, switch }
    }
}

/// Runs of equal values: (value, length), in order.
fn runs(s: &[usize]) -> Vec<(usize, usize)> {
    let mut out: Vec<(usize, usize)> = Vec::new();
    for &c in s {
        match out.last_mut() {
            Some((v, n)) if *v == c => *n += 1,
            _ => out.push((c, 1)),
        }
    }
    out
}

/// P(d) = (1 - a) a^(d - 1) for d < max, the rest of the mass at `max`.
fn geometric(a: f64, max: usize) -> Vec<f64> {
    let a = a.clamp(0.0, 1.0 - 1e-9);
    let mut p: Vec<f64> = (0..max).map(|k| (1.0 - a) * a.powi(k as i32)).collect();
    let head: f64 = p[..max - 1].iter().sum();
    p[max - 1] = (1.0 - head).max(0.0);
    p
}

/// Smoothed histogram of durations with log-normal-shaped kernels: each observed duration
/// `e^x` spreads one unit of mass over whole durations 1..=4·max with weights
/// `exp(-½ (ln(d) - x)² / h²)` (bandwidth `h` by Silverman's rule on the log durations, at
/// least [`MIN_BANDWIDTH`]), so the kernel width grows with the duration and its peak stays
/// at the observed one. Normalised, with everything from `max` on folded into the last of
/// `max` entries.
fn log_kernel_density(x: &[f64], max: usize) -> Vec<f64> {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let sd = (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n).sqrt();
    let h = (1.06 * sd * n.powf(-0.2)).max(MIN_BANDWIDTH);
    let span = 4 * max;
    let log_d: Vec<f64> = (1..=span).map(|d| (d as f64).ln()).collect();
    let mut dens = vec![0f64; span];
    let mut kernel = vec![0f64; span];
    for &v in x {
        for (k, &l) in kernel.iter_mut().zip(&log_d) {
            *k = (-0.5 * ((l - v) / h).powi(2)).exp();
        }
        let z: f64 = kernel.iter().sum::<f64>().max(1e-300);
        for (dd, k) in dens.iter_mut().zip(&kernel) {
            *dd += k / z;
        }
    }
    let mut p: Vec<f64> = dens[..max].iter().map(|v| v / n).collect();
    p[max - 1] += dens[max..].iter().sum::<f64>() / n;
    p
}

#[cfg(test)]
mod tests {
    use super::*;
    use ggflow_core::rng::SplitMix64 as Rng;

    /// Alternating segments of class 0 and 1, each `len` steps, `segments` of them.
    fn alternating(len: usize, segments: usize) -> Vec<usize> {
        (0..segments).flat_map(|s| std::iter::repeat_n(s % 2, len)).collect()
    }

    #[test]
    fn duration_stats_count_complete_segments() {
        // complete segments: class 0 lasts 10, class 1 lasts 30; the cut first and last
        // segments (4 and 2 steps) must not count
        let mut s = vec![1; 4];
        for _ in 0..6 {
            s.extend(std::iter::repeat_n(0, 10));
            s.extend(std::iter::repeat_n(1, 30));
        }
        s.extend(std::iter::repeat_n(0, 2));
        let hmm = LabelStats::count(std::slice::from_ref(&s), 3);
        let du = DurationStats::count(&[s], 3, 200, &hmm);
        assert_eq!(du.max(), 200);
        du.check(3).expect("valid");
        let mode = |r: &[f32]| r.iter().enumerate().fold(0, |b, (i, &p)| if p > r[b] { i } else { b }) + 1;
        assert_eq!(mode(&du.pmf[0]), 10);
        assert_eq!(mode(&du.pmf[1]), 30);
        assert!(du.pmf[0][1] < 0.01 * du.pmf[0][9], "a cut 2-step segment must not count");
        // class 2 never occurs: the geometric distribution of its (smoothed) self-transition
        assert!(du.pmf[2].windows(2).take(198).all(|w| w[1] <= w[0]));
        // malformed stats are rejected
        assert!(du.check(2).is_err());
        let mut bad = du.clone();
        bad.pmf[1][0] += 0.5;
        assert!(bad.check(3).is_err());
        bad.pmf[1][0] = f32::NAN;
        assert!(bad.check(3).is_err());
        bad.pmf[1] = vec![1.0];
        assert!(bad.check(3).is_err());
    }

    #[test]
    fn hsmm_keeps_segments_the_hmm_breaks_up() {
        // truth: segments of 20 steps; the posteriors point strongly the wrong way for 3 steps
        // in the middle of every segment. The HMM's geometric durations make two short extra
        // segments cheap; the learnt durations (all 20) make them very unlikely.
        let truth = alternating(20, 12);
        let hmm = LabelStats::count(std::slice::from_ref(&truth), 2);
        let du = DurationStats::count(std::slice::from_ref(&truth), 2, 200, &hmm);
        let probs: Vec<Vec<f32>> = truth
            .iter()
            .enumerate()
            .map(|(t, &c)| {
                // the true class at 0.85, or during the excursion the other class at 0.95
                let p0 = match ((9..12).contains(&(t % 20)), c == 0) {
                    (false, true) => 0.85,
                    (false, false) => 0.15,
                    (true, true) => 0.05,
                    (true, false) => 0.95,
                };
                vec![p0, 1.0 - p0]
            })
            .collect();
        let plain = hmm.viterbi(&probs, 1.0);
        assert_ne!(plain, truth, "the HMM should break the segments up");
        assert_eq!(du.decode(&hmm, &probs, 1.0), truth);
        // a genuinely long segment is not cut into 20-step pieces: the tail state continues it
        let long: Vec<Vec<f32>> = vec![vec![0.9, 0.1]; 500];
        assert!(du.decode(&hmm, &long, 1.0).iter().all(|&c| c == 0));
        assert!(du.decode(&hmm, &[], 1.0).is_empty());
    }

    #[test]
    fn hsmm_with_one_duration_state_is_the_hmm() {
        // max 1: every step is the tail state, which loops with the self-transition and leaves
        // with the others, so the chain is exactly the HMM
        let hmm = LabelStats {
            trans: vec![vec![0.8, 0.15, 0.05], vec![0.1, 0.7, 0.2], vec![0.3, 0.1, 0.6]],
            prior: vec![0.5, 0.3, 0.2],
        };
        let du = DurationStats { pmf: vec![vec![1.0]; 3] };
        let mut rng = Rng::seeded(3);
        let probs: Vec<Vec<f32>> = (0..300)
            .map(|_| {
                let v: Vec<f32> = (0..3).map(|_| 0.05 + rng.uniform_f32()).collect();
                let z: f32 = v.iter().sum();
                v.iter().map(|x| x / z).collect()
            })
            .collect();
        assert_eq!(du.decode(&hmm, &probs, 1.0), hmm.viterbi(&probs, 1.0));
    }
}
