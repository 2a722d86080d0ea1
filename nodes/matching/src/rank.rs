//! Weighted rank matching (thesis §7.2).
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
//! [`RankIndex`] needs no sort per slot. Each column is sorted once. A query is answered in
//! two steps ([`RankIndex::top_k`]): first every candidate's distance in each column goes into
//! one of a few thousand equal-width buckets, which bounds its rank by the counts of the
//! nearer buckets and so bounds its score; the `k`-th smallest upper bound rules out all but
//! a dozen or so candidates, and only those get exact ranks, from the handful of strokes that
//! share their bucket next to them in the sorted column. That is O(candidates) per column in
//! a few branch-free passes. Where the bounds rule out too little (many equal values), the
//! ranks of all candidates follow from walking outward from `q`'s position in the sorted
//! column ([`RankIndex::top_k_by_walking`]), taking the nearer of the next value above and
//! below: the candidates are marked in a bitset over sorted positions, read off it
//! nearest-first on each side with bit scans, and the two sides merged by distance.
//! [`rank_by_sorting`] is the straightforward version (sort the candidates' distances per
//! column); all three give identical results (tested), and `examples/bench_matcher.rs`
//! measures them side by side.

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
    /// Every [`SAMPLE`]th sorted value: a small index searched before the sorted values, so a
    /// binary search touches a few cache lines instead of one per step.
    sampled: Vec<f32>,
    /// The values alone in duration order (NaN when missing), for the bounding passes.
    values: Vec<f32>,
    /// The duration-order index of the stroke at each sorted position.
    at: Vec<u32>,
    /// Duration-order indices of the strokes without the value, ascending.
    missing: Vec<u32>,
    /// Prefix bitsets: block `k` (`words` u64 each) marks the sorted positions of the strokes
    /// with duration-order index below `k ·` [`prefix_block`]. A slot's candidates are then the
    /// XOR of two of them plus the few strokes at the range's ragged ends.
    prefix: Vec<u64>,
}

/// Sorted values per entry of [`Column::sampled`].
const SAMPLE: usize = 32;

impl Column {
    /// `sorted.partition_point(pred)` for a predicate that holds on a prefix of the sorted
    /// values, searched first among the samples.
    fn partition_point(&self, pred: impl Fn(f32) -> bool) -> usize {
        let block = self.sampled.partition_point(|&v| pred(v));
        if block == 0 {
            return 0;
        }
        let from = (block - 1) * SAMPLE + 1;
        let to = (block * SAMPLE).min(self.sorted.len());
        from + self.sorted[from..to].partition_point(|&v| pred(v))
    }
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
    /// Per active column and candidate: its distance bucket.
    bucket: Vec<u16>,
    /// Per active column: candidates in buckets below `b` (`buckets + 2` entries each).
    below: Vec<u32>,
    counts: Vec<u32>,
    /// Per active column: its index, the query value, its weight and the bucket scale.
    active: Vec<(usize, f32, f64, f32)>,
    /// Per candidate: lower and upper bound of its score.
    bounds: Vec<[f64; 2]>,
    /// Per bucket: the points of the nearest and the farthest rank it may hold.
    points: Vec<[f64; 2]>,
    /// Candidates (local index) that may be among the best, and their exact scores.
    survivors: Vec<u32>,
    exact: Vec<f64>,
    /// Per survivor: the candidates in its bucket nearer than it (one column at a time).
    nearer: Vec<u32>,
    /// Buckets holding a survivor, and the candidates sharing them: (bucket, distance).
    flagged: Vec<bool>,
    sharing: Vec<(u16, f32)>,
    stats: Stats,
}

/// How the queries run with one [`Scratch`] were answered.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stats {
    /// Answered from bounds, exact ranks only for the few that could be among the best.
    pub bounded: u64,
    /// Answered by walking every candidate (too many could be among the best).
    pub walked: u64,
    /// Per column of a bounded query: nearer candidates found next to each survivor in the
    /// sorted column, or by one pass over all candidates (long runs of one value).
    pub columns_scanned: u64,
    pub columns_counted: u64,
    /// Candidates that needed exact ranks, summed over the bounded queries.
    pub survivors: u64,
}

impl Scratch {
    pub fn stats(&self) -> Stats {
        self.stats
    }
}

/// The distance bucket of value `v` for query `q`: `|v − q| · scale`, clamped to `[0, last]`
/// and rounded to the nearest integer by adding 2²³ and reading the mantissa (exact for
/// values below 2²², and unlike a float-to-int cast it vectorises). Rounding instead of
/// truncating does not matter: the bounds need only a bucket that never decreases with the
/// distance. A missing value (NaN) lands in `last` (`min` returns the other operand).
#[inline]
fn bucket_of(v: f32, q: f32, scale: f32, last: f32) -> u16 {
    let y = ((v - q).abs() * scale).min(last);
    ((y + 8_388_608.0).to_bits() & 0xffff) as u16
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
                order.sort_by(|&a, &b| {
                    value(a).total_cmp(&value(b)).then(by_duration[a as usize].cmp(&by_duration[b as usize]))
                });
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
                let values = by_duration.iter().map(|&(p, v)| if p == u32::MAX { f32::NAN } else { v }).collect();
                let sorted: Vec<f32> = order.iter().map(|&j| value(j)).collect();
                let sampled = sorted.iter().step_by(SAMPLE).copied().collect();
                Column { sorted, sampled, by_duration, values, at: order, missing, prefix }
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
    pub fn top_k(
        &self,
        query: &[f64; 12],
        weights: &[f64; 12],
        range: Range<usize>,
        k: usize,
        scratch: &mut Scratch,
        out: &mut Vec<(f64, u32)>,
    ) {
        out.clear();
        if range.is_empty() || k == 0 || range.end > self.len {
            return;
        }
        if self.top_k_by_bounds(query, weights, range.clone(), k, scratch, out) {
            scratch.stats.bounded += 1;
            scratch.stats.survivors += scratch.survivors.len() as u64;
        } else {
            scratch.stats.walked += 1;
            self.top_k_by_walking(query, weights, range, k, scratch, out);
        }
    }

    /// Ranks bounded first, exact only where it matters. Per column, one pass puts every
    /// candidate's distance `|q − v|` into one of `B` equal-width buckets and counts them;
    /// a candidate in bucket `b` then has a rank between `1 + below(b)` and `below(b + 1)`,
    /// since bucketing is monotone in the distance. Summed over the columns, these bound each
    /// candidate's score; the `k`-th smallest upper bound `T` excludes every candidate whose
    /// lower bound exceeds it (`k` others are certainly better). The few that remain get exact
    /// ranks, counting only the candidates that share their bucket. Exact in floating point
    /// too: rounding is monotone, and bounds and scores add the same terms in the same order.
    /// Returns false, having written nothing, when too many candidates remain (many equal
    /// values); [`RankIndex::top_k`] then walks.
    fn top_k_by_bounds(
        &self,
        query: &[f64; 12],
        weights: &[f64; 12],
        range: Range<usize>,
        k: usize,
        scratch: &mut Scratch,
        out: &mut Vec<(f64, u32)>,
    ) -> bool {
        const MAX_SURVIVORS: usize = 256;
        let m = range.len();
        if k >= m || k > MAX_SURVIVORS / 2 {
            return false;
        }
        let buckets = (m / 8).max(self.len / 64).clamp(16, 4096);
        let stride = buckets + 2;
        let last = (buckets - 1) as f32;
        scratch.active.clear();
        for (c, (&q, &w)) in query.iter().zip(weights).enumerate() {
            if !q.is_finite() || w == 0.0 {
                continue;
            }
            if !w.is_finite() {
                return false;
            }
            let q = q as f32;
            let reach = match (self.columns[c].sorted.first(), self.columns[c].sorted.last()) {
                (Some(&lo), Some(&hi)) => (hi - q).abs().max((lo - q).abs()),
                _ => 0.0,
            };
            let scale = if reach > 0.0 && reach.is_finite() { buckets as f32 / reach } else { 0.0 };
            scratch.active.push((c, q, w, scale));
        }
        let columns = scratch.active.len();
        scratch.bucket.resize(columns * m, 0);
        scratch.below.clear();
        scratch.below.resize(columns * stride, 0);
        scratch.bounds.clear();
        scratch.bounds.resize(m, [0.0; 2]);
        for (a, &(c, q, w, scale)) in scratch.active.iter().enumerate() {
            let column = &self.columns[c];
            let bucket = &mut scratch.bucket[a * m..(a + 1) * m];
            let below = &mut scratch.below[a * stride..(a + 1) * stride];
            // Counts go one place up so that the running sum leaves `below(b)` at `b`;
            // missing values count at `buckets + 1`, outside the sum.
            // Branch-free: a missing value (NaN) lands in the last bucket here (NaN.min is the
            // other operand) and is moved out below.
            for (id, &v) in bucket.iter_mut().zip(&column.values[range.clone()]) {
                *id = bucket_of(v, q, scale, last);
            }
            // Four interleaved counters: consecutive increments of one counter array stall
            // on each other (the processor predicts they may alias), four do not.
            scratch.counts.clear();
            scratch.counts.resize(4 * buckets, 0);
            let (c0, rest) = scratch.counts.split_at_mut(buckets);
            let (c1, rest) = rest.split_at_mut(buckets);
            let (c2, c3) = rest.split_at_mut(buckets);
            let quads = bucket.chunks_exact(4);
            for &id in quads.remainder() {
                c0[id as usize] += 1;
            }
            for quad in quads {
                c0[quad[0] as usize] += 1;
                c1[quad[1] as usize] += 1;
                c2[quad[2] as usize] += 1;
                c3[quad[3] as usize] += 1;
            }
            for (b, count) in below[1..=buckets].iter_mut().enumerate() {
                *count = c0[b] + c1[b] + c2[b] + c3[b];
            }
            let lo = column.missing.partition_point(|&j| (j as usize) < range.start);
            let hi = column.missing.partition_point(|&j| (j as usize) < range.end);
            for &j in &column.missing[lo..hi] {
                let id = &mut bucket[j as usize - range.start];
                below[*id as usize + 1] -= 1;
                below[buckets + 1] += 1;
                *id = buckets as u16;
            }
            let mut running = 0;
            for x in &mut below[..=buckets] {
                running += *x;
                *x = running;
            }
            scratch.points.clear();
            for b in 0..buckets {
                let (nearest, farthest) = (w * (1 + below[b]) as f64, w * below[b + 1] as f64);
                scratch.points.push([nearest.min(farthest), nearest.max(farthest)]);
            }
            scratch.points.push([w * m as f64; 2]);
            // Lower and upper bound side by side: one load and one paired add per candidate.
            let points = &scratch.points[..];
            for (bound, &id) in scratch.bounds.iter_mut().zip(bucket.iter()) {
                let add = points[id as usize];
                *bound = [bound[0] + add[0], bound[1] + add[1]];
            }
        }
        // The k-th smallest upper bound (`score` is free here and serves as scratch).
        scratch.score.clear();
        scratch.score.extend(scratch.bounds.iter().map(|b| b[1]));
        let (_, &mut threshold, _) = scratch.score.select_nth_unstable_by(k - 1, f64::total_cmp);
        scratch.survivors.clear();
        for (j, &[low, _]) in scratch.bounds.iter().enumerate() {
            if low <= threshold {
                if scratch.survivors.len() == MAX_SURVIVORS {
                    return false;
                }
                scratch.survivors.push(j as u32);
            }
        }
        scratch.exact.clear();
        scratch.exact.resize(scratch.survivors.len(), 0.0);
        for (a, &(c, q, w, scale)) in scratch.active.iter().enumerate() {
            let column = &self.columns[c];
            let bucket = &scratch.bucket[a * m..(a + 1) * m];
            let below = &scratch.below[a * stride..(a + 1) * stride];
            let layout = Buckets { q, scale, last, missing: buckets as u16 };
            if nearer_by_scanning(column, &layout, range.clone(), bucket, &scratch.survivors, &mut scratch.nearer) {
                scratch.stats.columns_scanned += 1;
            } else {
                scratch.stats.columns_counted += 1;
                let values = &column.values[range.clone()];
                nearer_by_sharing(
                    values,
                    &layout,
                    bucket,
                    &scratch.survivors,
                    &mut scratch.flagged,
                    &mut scratch.sharing,
                    &mut scratch.nearer,
                );
            }
            for ((&s, exact), &nearer) in scratch.survivors.iter().zip(scratch.exact.iter_mut()).zip(&scratch.nearer) {
                let id = bucket[s as usize];
                let rank = if id == layout.missing { m } else { 1 + below[id as usize] as usize + nearer as usize };
                *exact += w * rank as f64;
            }
        }
        scratch.order.clear();
        let strokes = &self.by_duration[range];
        scratch.order.extend(scratch.survivors.iter().zip(&scratch.exact).map(|(&s, &e)| (e, strokes[s as usize])));
        scratch.order.sort_by(by_score);
        scratch.order.truncate(k);
        out.extend_from_slice(&scratch.order);
        true
    }

    /// As [`RankIndex::top_k`], by walking outward in every column (see the module docs):
    /// exact ranks for every candidate. `top_k` falls back to it; public for the benchmark.
    pub fn top_k_by_walking(
        &self,
        query: &[f64; 12],
        weights: &[f64; 12],
        range: Range<usize>,
        k: usize,
        scratch: &mut Scratch,
        out: &mut Vec<(f64, u32)>,
    ) {
        out.clear();
        if range.is_empty() || k == 0 || range.end > self.len {
            return;
        }
        let m = range.len();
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
                let (low, high) =
                    (&column.prefix[ka * words..(ka + 1) * words], &column.prefix[kb * words..(kb + 1) * words]);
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

/// How the bounding pass put one column's distances into buckets for a query.
struct Buckets {
    q: f32,
    scale: f32,
    last: f32,
    /// The bucket of the candidates without the value.
    missing: u16,
}

impl Buckets {
    fn of(&self, v: f32) -> u16 {
        bucket_of(v, self.q, self.scale, self.last)
    }
}

/// Per survivor, the candidates in its bucket strictly nearer to `q` than it, found in the
/// sorted column: on its own side of `q` they sit next to it (past those at the same
/// distance), on the other side next to the farthest value nearer than it (one binary
/// search). Returns false when the scans run longer than counting over all candidates would
/// (long runs of one value); `nearer` is then incomplete.
fn nearer_by_scanning(
    column: &Column,
    buckets: &Buckets,
    range: Range<usize>,
    bucket: &[u16],
    survivors: &[u32],
    nearer: &mut Vec<u32>,
) -> bool {
    nearer.clear();
    let (sorted, q) = (&column.sorted[..], buckets.q);
    let start = column.partition_point(|v| v < q);
    let (first, m) = (range.start as u32, range.len() as u32);
    let candidate = |p: usize| (column.at[p].wrapping_sub(first) < m) as u32;
    let distance = |v: f32| (v - q).abs();
    let mut budget = range.len();
    for &s in survivors {
        let id = bucket[s as usize];
        if id == buckets.missing {
            nearer.push(0);
            continue;
        }
        // Its sorted position and value (read in duration order: that stretch is in cache).
        let (own, value) = column.by_duration[range.start + s as usize];
        let (own, d) = (own as usize, distance(value));
        // The strictly nearer values are the positions `down..up` (around `start`). Above q
        // the distance grows with the value, below q it falls; on the survivor's own side the
        // boundary is where its run of equal distances ends, usually right next to it.
        // `up` = first position above q at distance ≥ d; `down` = first position below q
        // nearer than d (both predicates hold on a prefix of the sorted column).
        let before_up = |v: f32| v < q || distance(v) < d;
        let before_down = |v: f32| v < q && distance(v) >= d;
        let (down, up) = if own >= start {
            // Past a few equal distances by steps, past a long run by binary search.
            let mut p = own;
            let mut steps = 0;
            while p > start && distance(sorted[p - 1]) == d && steps < 8 {
                p -= 1;
                steps += 1;
            }
            let up = if p > start && distance(sorted[p - 1]) == d { column.partition_point(before_up) } else { p };
            (column.partition_point(before_down), up)
        } else {
            let mut p = own + 1;
            let mut steps = 0;
            while p < start && distance(sorted[p]) == d && steps < 8 {
                p += 1;
                steps += 1;
            }
            let down = if p < start && distance(sorted[p]) == d { column.partition_point(before_down) } else { p };
            (down, column.partition_point(before_up))
        };
        // Of those, the ones in the survivor's bucket are the farthest on each side.
        let mut count = 0;
        let mut p = up;
        while p > start && budget > 0 && buckets.of(sorted[p - 1]) == id {
            p -= 1;
            budget -= 1;
            count += candidate(p);
        }
        let mut p = down;
        while p < start && budget > 0 && buckets.of(sorted[p]) == id {
            count += candidate(p);
            p += 1;
            budget -= 1;
        }
        if budget == 0 {
            return false;
        }
        nearer.push(count);
    }
    true
}

/// As [`nearer_by_scanning`], by one pass over all candidates' buckets: those sharing a
/// survivor's bucket are collected, sorted, and counted by binary search.
fn nearer_by_sharing(
    values: &[f32],
    buckets: &Buckets,
    bucket: &[u16],
    survivors: &[u32],
    flagged: &mut Vec<bool>,
    sharing: &mut Vec<(u16, f32)>,
    nearer: &mut Vec<u32>,
) {
    let distance = |v: f32| (v - buckets.q).abs();
    flagged.clear();
    flagged.resize(buckets.missing as usize + 1, false);
    for &s in survivors {
        flagged[bucket[s as usize] as usize] = true;
    }
    flagged[buckets.missing as usize] = false;
    sharing.clear();
    for (&id, &v) in bucket.iter().zip(values) {
        if flagged[id as usize] {
            sharing.push((id, distance(v)));
        }
    }
    sharing.sort_unstable_by(|x, y| x.0.cmp(&y.0).then(x.1.total_cmp(&y.1)));
    nearer.clear();
    for &s in survivors {
        let id = bucket[s as usize];
        let count = if id == buckets.missing {
            0
        } else {
            let d = distance(values[s as usize]);
            let first = sharing.partition_point(|x| x.0 < id);
            sharing[first..].partition_point(|x| x.0 == id && x.1 < d)
        };
        nearer.push(count as u32);
    }
}

/// The straightforward version of [`RankIndex::top_k`]: per column, sort the candidates by
/// distance and read the ranks off the sorted order. Same results, O(m log m) per column.
pub fn rank_by_sorting(
    values: &[[f64; 12]],
    candidates: &[u32],
    query: &[f64; 12],
    weights: &[f64; 12],
    k: usize,
) -> Vec<(f64, u32)> {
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
    fn bounds_agree_with_sorting_on_every_kind_of_data() {
        let mut rng = Lcg(11);
        let mut scratch = Scratch::default();
        let mut got = Vec::new();
        // (strokes, value levels: 0 = continuous, few levels = long runs of equal values)
        for (n, levels) in [(2000, 0), (2000, 1000), (2000, 50), (20000, 0), (20000, 300), (20000, 7)] {
            let values: Vec<[f64; 12]> = (0..n)
                .map(|_| {
                    std::array::from_fn(|c| {
                        let v = rng.next();
                        if c % 6 == 5 && v < 0.1 {
                            f64::NAN
                        } else if levels > 0 {
                            (v * levels as f64).floor() / levels as f64
                        } else {
                            v
                        }
                    })
                })
                .collect();
            let durations: Vec<f64> = (0..n).map(|_| 0.2 + 1.5 * rng.next()).collect();
            let index = RankIndex::new(&values, &durations);
            for trial in 0..30 {
                let mut query: [f64; 12] = std::array::from_fn(|_| rng.next());
                if trial % 4 == 0 {
                    query = values[trial]; // exactly on a stroke (distance 0, and ties)
                }
                if trial % 5 == 1 {
                    query[2] = f64::NAN;
                    query[7] = 1.5; // outside the values
                }
                let mut weights =
                    column_weights(if trial % 2 == 0 { &WEIGHTS_SPEECH_TIMING } else { &WEIGHTS_MOTION_TIMING });
                if trial % 7 == 3 {
                    weights[4] = 0.0;
                    weights[9] = -0.7; // the library takes any finite weight
                }
                let from = 0.2 + 1.4 * rng.next();
                let (lo, hi) = match trial % 3 {
                    0 => (0.0, 10.0),
                    1 => (from, from + 0.1),
                    _ => (from, from + 0.02), // a few candidates among many strokes
                };
                let range = index.duration_range(lo, hi);
                let want = rank_by_sorting(&values, index.candidates(range.clone()), &query, &weights, 10);
                index.top_k(&query, &weights, range, 10, &mut scratch, &mut got);
                assert_eq!(got, want, "n {n} levels {levels} trial {trial}");
            }
        }
        // Every path was taken: bounds with both ways of counting, and the walk.
        let stats = scratch.stats();
        assert!(
            stats.bounded > 0 && stats.walked > 0 && stats.columns_scanned > 0 && stats.columns_counted > 0,
            "{stats:?}"
        );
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
    fn a_best_stroke_with_exact_bounds_is_kept() {
        // Twelve strokes, each alone in its distance bucket: their bounds are exact, and the
        // best one's lower bound equals the threshold.
        let values: Vec<[f64; 12]> = (0..12).map(|i| [i as f64 / 11.0; 12]).collect();
        let index = RankIndex::new(&values, &[1.0; 12]);
        let weights = column_weights(&WEIGHTS_SPEECH_TIMING);
        let total: f64 = weights.iter().sum();
        let mut scratch = Scratch::default();
        let mut got = Vec::new();
        index.top_k(&[0.0; 12], &weights, index.duration_range(0.0, 2.0), 1, &mut scratch, &mut got);
        assert_eq!(got, vec![(total, 0)]);
        index.top_k(&[0.0; 12], &weights, index.duration_range(0.0, 2.0), 3, &mut scratch, &mut got);
        assert_eq!(got, vec![(total, 0), (2.0 * total, 1), (3.0 * total, 2)]);
        assert_eq!(scratch.stats().bounded, 2);
    }

    #[test]
    fn the_duration_constraint_selects_candidates() {
        let values: Vec<[f64; 12]> = (0..4).map(|_| [0.5; 12]).collect();
        let index = RankIndex::new(&values, &[0.3, 0.9, 0.5, 1.2]);
        let range = index.duration_range(0.4, 1.0);
        assert_eq!(index.candidates(range), &[2, 1]);
    }
}
