//! Weighted rank matching (thesis §7.2, SPEC §6).
//!
//! For a slot with predicted parameters `q` (12 values: six per hand, normalised 0–1), every
//! candidate stroke `g` gets, per parameter column `p`, the rank of `|q_p − g_p|` (in f32) among
//! the candidates (1 = closest; equal distances share the lower rank; a stroke without the value
//! ranks last, at the candidate count). Its score is `Σ_p w_p · rank_p(g)`; the best strokes have
//! the lowest score, ties going to the lower stroke index. The candidates are the strokes whose
//! duration lies in the slot's range (the duration constraint), so ranks run from 1 to the
//! number of candidates — over the whole database when the range admits every stroke, as in
//! the thesis (rank 1 … 23,700).
//!
//! [`RankIndex`] needs no sort per slot: each column is sorted once, and the ranks of a query
//! follow from walking outward from `q`'s position in the sorted column, taking the nearer of
//! the next value above and below. The candidates of a slot are marked in a bitset over
//! sorted positions, read off it nearest-first on each side with bit scans, and the two sides
//! merged by distance: O(candidates + n/64) per column, with no comparison sort.
//! [`rank_by_sorting`] is the straightforward version (sort the candidates' distances per
//! column); the two give identical results (tested), and `examples/bench_matcher.rs` measures
//! them side by side.

use std::ops::Range;

/// Parameter weights (in `PARAM_NAMES` order), applied to both hands.
pub type Weights = [f64; 6];

/// Weights for stroke timings taken from motion (thesis §7.2: velocity 0.6, acceleration 0.8,
/// size 2, swivel 1.5, hand 1). Size has two measures, path length and major axis length;
/// each gets half of the size weight so that size as a whole weighs what the thesis gives it.
pub const WEIGHTS_MOTION_TIMING: Weights = [0.6, 0.8, 1.0, 1.0, 1.5, 1.0];
/// Weights for timings from speech (thesis §7.4: velocity 0.6, acceleration 0.8, size 1.1,
/// swivel 1.3, hand 1), size split the same way.
pub const WEIGHTS_SPEECH_TIMING: Weights = [0.6, 0.8, 0.55, 0.55, 1.3, 1.0];

/// The twelve column weights (left hand then right) for parameter weights `w`.
pub fn column_weights(w: &Weights) -> [f64; 12] {
    std::array::from_fn(|i| w[i % 6])
}

/// One parameter column, sorted once. Strokes are referred to by their place in duration
/// order, so a slot's candidates are a contiguous range and both the marking pass and the
/// score array stay compact (the walk is memory-bound otherwise).
#[derive(Debug, Clone, Default)]
struct Column {
    /// The values in ascending order (strokes with the value only), to place the query.
    sorted: Vec<f32>,
    /// Per stroke in duration order: its sorted position (`u32::MAX` when it has no value)
    /// and its value. A slot's candidates are a contiguous run of this array, read in order.
    by_duration: Vec<(u32, f32)>,
    /// The duration-order index of the stroke at each sorted position.
    at: Vec<u32>,
    /// Duration-order indices of the strokes without the value, ascending.
    missing: Vec<u32>,
    /// Prefix bitsets: block `k` (`words` u64 each) marks the sorted positions of the strokes
    /// with duration-order index below `k ·` [`prefix_block`]. A slot's candidates are then the
    /// XOR of two of them plus the few strokes at the range's ragged ends.
    prefix: Vec<u64>,
}

/// Strokes per prefix bitset: at least 1,024, and large enough that a column holds at most 64
/// bitsets (memory 64 · n bits per column: 9.6 MB for 100,000 strokes in all).
fn prefix_block(len: usize) -> usize {
    len.div_ceil(64).max(1024)
}

/// Pre-sorted columns and durations of a set of strokes.
#[derive(Debug, Clone)]
pub struct RankIndex {
    len: usize,
    columns: Vec<Column>,
    /// Stroke indices in ascending duration, and the durations in that order.
    by_duration: Vec<u32>,
    sorted_durations: Vec<f64>,
}

/// Reusable per-query memory (no allocation per slot once warmed up).
#[derive(Debug, Clone, Default)]
pub struct Scratch {
    bits: Vec<u64>,
    score: Vec<f64>,
    order: Vec<(f64, u32)>,
}

fn by_score(a: &(f64, u32), b: &(f64, u32)) -> std::cmp::Ordering {
    a.0.total_cmp(&b.0).then(a.1.cmp(&b.1))
}

impl RankIndex {
    /// `values[i]`: the 12 normalised parameters of stroke `i` (NaN = missing);
    /// `durations[i]` its duration in seconds.
    pub fn new(values: &[[f64; 12]], durations: &[f64]) -> RankIndex {
        let len = values.len().min(durations.len());
        let mut by_duration: Vec<u32> = (0..len as u32).collect();
        by_duration.sort_by(|&a, &b| durations[a as usize].total_cmp(&durations[b as usize]).then(a.cmp(&b)));
        let sorted_durations = by_duration.iter().map(|&i| durations[i as usize]).collect();
        let columns = (0..12)
            .map(|c| {
                let value = |j: u32| values[by_duration[j as usize] as usize][c] as f32;
                let mut order: Vec<u32> = (0..len as u32).filter(|&j| value(j).is_finite()).collect();
                order.sort_by(|&a, &b| value(a).total_cmp(&value(b)).then(by_duration[a as usize].cmp(&by_duration[b as usize])));
                let mut by_duration: Vec<(u32, f32)> = (0..len as u32).map(|j| (u32::MAX, value(j))).collect();
                for (p, &j) in order.iter().enumerate() {
                    by_duration[j as usize].0 = p as u32;
                }
                let words = len.div_ceil(64);
                let block = prefix_block(len);
                let blocks = len / block + 1;
                let mut prefix = vec![0u64; blocks * words];
                let mut running = vec![0u64; words];
                for k in 0..blocks {
                    prefix[k * words..(k + 1) * words].copy_from_slice(&running);
                    for &(p, _) in by_duration.iter().skip(k * block).take(block) {
                        if p != u32::MAX {
                            running[p as usize / 64] |= 1 << (p % 64);
                        }
                    }
                }
                let missing = (0..len as u32).filter(|&j| by_duration[j as usize].0 == u32::MAX).collect();
                Column { sorted: order.iter().map(|&j| value(j)).collect(), by_duration, at: order, missing, prefix }
            })
            .collect();
        RankIndex { len, columns, by_duration, sorted_durations }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The candidates with `lo ≤ duration ≤ hi`, as a range of [`RankIndex::candidates`].
    pub fn duration_range(&self, lo: f64, hi: f64) -> Range<usize> {
        let a = self.sorted_durations.partition_point(|&d| d < lo);
        let b = self.sorted_durations.partition_point(|&d| d <= hi).max(a);
        a..b
    }

    /// Stroke indices in ascending duration.
    pub fn candidates(&self, range: Range<usize>) -> &[u32] {
        &self.by_duration[range]
    }

    /// The `k` best candidates of `range` for `query`: `(score, stroke)` in ascending score.
    pub fn top_k(&self, query: &[f64; 12], weights: &[f64; 12], range: Range<usize>, k: usize, scratch: &mut Scratch, out: &mut Vec<(f64, u32)>) {
        out.clear();
        let m = range.len();
        if m == 0 || k == 0 || range.end > self.len {
            return;
        }
        scratch.score.clear();
        scratch.score.resize(m, 0.0);
        scratch.bits.clear();
        scratch.bits.resize(self.len.div_ceil(64), 0);
        let first = range.start as u32;
        for (column, (&q, &w)) in self.columns.iter().zip(query.iter().zip(weights)) {
            if !q.is_finite() || w == 0.0 {
                continue;
            }
            // Mark the candidates' sorted positions (the walk reads them off in value order):
            // whole prefix blocks by one XOR, the ragged ends one by one.
            let candidates = &column.by_duration[range.clone()];
            let words = scratch.bits.len();
            let block = prefix_block(self.len);
            let (ka, kb) = (range.start.div_ceil(block), range.end / block);
            let ragged: [Range<usize>; 2] = if ka < kb {
                let (low, high) = (&column.prefix[ka * words..(ka + 1) * words], &column.prefix[kb * words..(kb + 1) * words]);
                for ((b, &x), &y) in scratch.bits.iter_mut().zip(low).zip(high) {
                    *b = x ^ y;
                }
                [range.start..ka * block, kb * block..range.end]
            } else {
                [range.clone(), 0..0]
            };
            for part in ragged {
                for &(p, _) in &column.by_duration[part] {
                    if p != u32::MAX {
                        scratch.bits[p as usize / 64] |= 1 << (p % 64);
                    }
                }
            }
            let lo = column.missing.partition_point(|&j| (j as usize) < range.start);
            let hi = column.missing.partition_point(|&j| (j as usize) < range.end);
            for &j in &column.missing[lo..hi] {
                scratch.score[j as usize - range.start] += w * m as f64;
            }
            let with_value = m - (hi - lo);
            // Marked positions belong to candidates, so `j` is always inside the range.
            let value_of = |j: u32| candidates[j as usize].1;
            let q = q as f32;
            let start = column.sorted.partition_point(|&v| v < q);
            // Walk outward from q: the next marked position above and below, read off the
            // bitset as needed; the nearer one is next; equal distances share the lower rank.
            let bits = &scratch.bits[..];
            let words = bits.len();
            let split = start / 64;
            let (mut wu, mut up_word) = (split, bits.get(split).map_or(0, |&x| x & (!0u64 << (start % 64))));
            let (mut wd, mut down_word) = (split, bits.get(split).map_or(0, |&x| x & ((1u64 << (start % 64)) - 1)));
            // An exhausted side reads as infinitely far (real distances are finite).
            const NONE: (f32, u32) = (f32::INFINITY, 0);
            let mut next_up = || -> (f32, u32) {
                while up_word == 0 {
                    wu += 1;
                    if wu >= words {
                        return NONE;
                    }
                    up_word = bits[wu];
                }
                let p = wu * 64 + up_word.trailing_zeros() as usize;
                up_word &= up_word - 1;
                let at = column.at[p].wrapping_sub(first);
                (value_of(at) - q, at)
            };
            let mut next_down = || -> (f32, u32) {
                while down_word == 0 {
                    if wd == 0 {
                        return NONE;
                    }
                    wd -= 1;
                    down_word = bits[wd];
                }
                let bit = 63 - down_word.leading_zeros();
                down_word &= !(1u64 << bit);
                let at = column.at[wd * 64 + bit as usize].wrapping_sub(first);
                (q - value_of(at), at)
            };
            let (mut up, mut down) = (next_up(), next_down());
            // `points` = w · rank, recomputed only when the rank changes.
            let (mut last_distance, mut points) = (f32::NAN, 0.0f64);
            for emitted in 0..with_value {
                let (d, at) = if up.0 <= down.0 {
                    let head = up;
                    up = next_up();
                    head
                } else {
                    let head = down;
                    down = next_down();
                    head
                };
                if d != last_distance {
                    points = w * (emitted + 1) as f64;
                    last_distance = d;
                }
                scratch.score[at as usize] += points;
            }
            scratch.bits.fill(0);
        }
        scratch.order.clear();
        scratch.order.extend(scratch.score.iter().zip(&self.by_duration[range]).map(|(&s, &i)| (s, i)));
        let k = k.min(m);
        if k < m {
            scratch.order.select_nth_unstable_by(k - 1, by_score);
            scratch.order.truncate(k);
        }
        scratch.order.sort_by(by_score);
        out.extend_from_slice(&scratch.order);
    }
}

/// The straightforward version of [`RankIndex::top_k`]: per column, sort the candidates by
/// distance and read the ranks off the sorted order. Same results, O(m log m) per column.
pub fn rank_by_sorting(values: &[[f64; 12]], candidates: &[u32], query: &[f64; 12], weights: &[f64; 12], k: usize) -> Vec<(f64, u32)> {
    let m = candidates.len();
    let mut score = vec![0.0f64; m];
    for c in 0..12 {
        let (q, w) = (query[c], weights[c]);
        if !q.is_finite() || w == 0.0 {
            continue;
        }
        let mut distances: Vec<(f32, usize)> = Vec::with_capacity(m);
        for (j, &i) in candidates.iter().enumerate() {
            let v = values[i as usize][c] as f32;
            if v.is_finite() {
                distances.push(((v - q as f32).abs(), j));
            } else {
                score[j] += w * m as f64;
            }
        }
        distances.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (mut last_distance, mut last_rank) = (f32::NAN, 0usize);
        for (emitted, &(d, j)) in distances.iter().enumerate() {
            if d != last_distance {
                last_rank = emitted + 1;
                last_distance = d;
            }
            score[j] += w * last_rank as f64;
        }
    }
    let mut order: Vec<(f64, u32)> = candidates.iter().zip(&score).map(|(&i, &s)| (s, i)).collect();
    order.sort_by(by_score);
    order.truncate(k);
    order
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    fn database(n: usize, rng: &mut Lcg, coarse: bool) -> (Vec<[f64; 12]>, Vec<f64>) {
        let values = (0..n)
            .map(|_| {
                std::array::from_fn(|c| {
                    let v = rng.next();
                    if c == 11 && v < 0.2 {
                        f64::NAN
                    } else if coarse {
                        // Many exact ties.
                        (v * 8.0).floor() / 8.0
                    } else {
                        v
                    }
                })
            })
            .collect();
        let durations = (0..n).map(|_| 0.2 + 1.5 * rng.next()).collect();
        (values, durations)
    }

    #[test]
    fn walking_outward_equals_sorting() {
        let mut rng = Lcg(3);
        for (n, coarse) in [(1, false), (70, false), (500, true), (3000, false), (3000, true)] {
            let (values, durations) = database(n, &mut rng, coarse);
            let index = RankIndex::new(&values, &durations);
            let mut scratch = Scratch::default();
            let mut got = Vec::new();
            for trial in 0..40 {
                let mut query: [f64; 12] = std::array::from_fn(|_| rng.next());
                if trial % 5 == 0 {
                    query[3] = f64::NAN;
                }
                if trial % 7 == 0 {
                    query[0] = -0.5; // outside the range
                }
                let weights = column_weights(&WEIGHTS_SPEECH_TIMING);
                let (lo, hi) = if trial % 3 == 0 { (0.0, 10.0) } else { (0.4 + rng.next(), 1.8) };
                let range = index.duration_range(lo, hi);
                let want = rank_by_sorting(&values, index.candidates(range.clone()), &query, &weights, 10);
                index.top_k(&query, &weights, range, 10, &mut scratch, &mut got);
                assert_eq!(got, want, "n {n} coarse {coarse} trial {trial}");
            }
        }
    }

    #[test]
    fn the_exact_stroke_wins_and_ranks_are_the_thesis_ranks() {
        let values: Vec<[f64; 12]> = (0..5).map(|i| [i as f64 / 4.0; 12]).collect();
        let durations = vec![1.0; 5];
        let index = RankIndex::new(&values, &durations);
        let weights = column_weights(&WEIGHTS_MOTION_TIMING);
        let mut got = Vec::new();
        index.top_k(&[0.5; 12], &weights, index.duration_range(0.0, 2.0), 5, &mut Scratch::default(), &mut got);
        let total: f64 = weights.iter().sum();
        // Stroke 2 is rank 1 everywhere; strokes 1 and 3 tie at distance 0.25 (rank 2).
        assert_eq!(got[0], (total, 2));
        assert_eq!(got[1], (2.0 * total, 1));
        assert_eq!(got[2], (2.0 * total, 3));
        assert_eq!(got[3].0, 4.0 * total);
    }

    #[test]
    fn the_duration_constraint_selects_candidates() {
        let values: Vec<[f64; 12]> = (0..4).map(|_| [0.5; 12]).collect();
        let index = RankIndex::new(&values, &[0.3, 0.9, 0.5, 1.2]);
        let range = index.duration_range(0.4, 1.0);
        assert_eq!(index.candidates(range), &[2, 1]);
    }
}
