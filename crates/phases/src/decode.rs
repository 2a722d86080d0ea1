//! Hybrid-HMM decoding ([`crate::Decode::Viterbi`]): label statistics counted on the training
//! labels at the model rate ([`LabelStats`]: transition matrix and class prior) and the Viterbi
//! decoders over them (plain, and with an explicit minimum segment duration). The
//! explicit-duration decoder built on the same statistics is in [`crate::hsmm`].

/// Checks a probability distribution read from a file: finite, non-negative entries summing
/// to 1 (to 1e-3); the error names it as `name`.
pub(crate) fn check_distribution(name: &str, row: &[f32]) -> std::result::Result<(), String> {
    if row.iter().any(|p| !p.is_finite() || *p < 0.0) {
        return Err(format!("{name} holds a negative or non-finite value"));
    }
    let z: f64 = row.iter().map(|&p| f64::from(p)).sum();
    if (z - 1.0).abs() > 1e-3 {
        return Err(format!("{name} sums to {z}, not 1"));
    }
    Ok(())
}

/// Label statistics of the training data at the model rate, for [`crate::Decode::Viterbi`].
#[derive(Debug, Clone, PartialEq)]
pub struct LabelStats {
    /// `trans[i][j]` = P(class j at step t+1 | class i at step t) (rows sum to 1).
    pub trans: Vec<Vec<f32>>,
    /// Class frequencies (sum to 1).
    pub prior: Vec<f32>,
}

impl LabelStats {
    /// Counts transitions and frequencies of class sequences (one per take), with add-½
    /// smoothing of the counts so that no transition is impossible.
    pub fn count(seqs: &[Vec<usize>], nclass: usize) -> LabelStats {
        let mut t = vec![vec![0.5f64; nclass]; nclass];
        let mut p = vec![0.5f64; nclass];
        for s in seqs {
            for w in s.windows(2) {
                t[w[0]][w[1]] += 1.0;
            }
            for &c in s {
                p[c] += 1.0;
            }
        }
        let norm = |v: &[f64]| -> Vec<f32> {
            let z: f64 = v.iter().sum();
            v.iter().map(|x| (x / z) as f32).collect()
        };
        LabelStats { trans: t.iter().map(|r| norm(r)).collect(), prior: norm(&p) }
    }

    /// Checks stats read from a file: an `nclass` × `nclass` transition matrix and `nclass`
    /// prior entries, finite and non-negative, the prior and every row summing to 1.
    pub fn check(&self, nclass: usize) -> std::result::Result<(), String> {
        if self.prior.len() != nclass || self.trans.len() != nclass || self.trans.iter().any(|r| r.len() != nclass) {
            return Err(format!("hmm.trans / hmm.prior do not match {nclass} classes"));
        }
        check_distribution("hmm.prior", &self.prior)?;
        self.trans.iter().try_for_each(|r| check_distribution("hmm.trans row", r))
    }

    /// Log transition matrix and log prior (floored at 1e-12 so that unseen moves stay finite).
    fn log_probs(&self) -> (Vec<Vec<f32>>, Vec<f32>) {
        let lt = self.trans.iter().map(|r| r.iter().map(|x| x.max(1e-12).ln()).collect()).collect();
        let lp = self.prior.iter().map(|x| x.max(1e-12).ln()).collect();
        (lt, lp)
    }

    /// The most probable class sequence given per-step posteriors `probs` (rows over classes):
    /// emissions `log p(c|x) - prior_power · log prior(c)`.
    pub fn viterbi(&self, probs: &[Vec<f32>], prior_power: f32) -> Vec<usize> {
        let n = probs.len();
        let c = self.prior.len();
        if n == 0 || c == 0 {
            return vec![];
        }
        let (lt, lp) = self.log_probs();
        let em = |t: usize, k: usize| probs[t].get(k).copied().unwrap_or(0.0).max(1e-9).ln() - prior_power * lp[k];
        let mut score: Vec<f32> = (0..c).map(|k| lp[k] + em(0, k)).collect();
        let mut back = vec![0usize; n * c];
        let mut next = vec![0f32; c];
        for t in 1..n {
            for j in 0..c {
                let (mut best, mut arg) = (f32::NEG_INFINITY, 0);
                for i in 0..c {
                    let v = score[i] + lt[i][j];
                    if v > best {
                        best = v;
                        arg = i;
                    }
                }
                next[j] = best + em(t, j);
                back[t * c + j] = arg;
            }
            std::mem::swap(&mut score, &mut next);
        }
        let mut k = (0..c).fold(0, |b, i| if score[i] > score[b] { i } else { b });
        let mut out = vec![0usize; n];
        for t in (0..n).rev() {
            out[t] = k;
            k = back[t * c + k];
        }
        out
    }

    /// [`LabelStats::viterbi`] with an explicit minimum duration: every segment except the
    /// first (which may have begun before the sequence) and the last lasts at least
    /// `min_duration` steps. Each class becomes a chain of `min_duration` states: the first
    /// `min_duration - 1` advance with certainty, the last loops with the counted
    /// self-transition and leaves with the counted transitions. `min_duration` ≤ 1 is the
    /// plain decoder.
    pub fn viterbi_min_duration(&self, probs: &[Vec<f32>], prior_power: f32, min_duration: usize) -> Vec<usize> {
        let d = min_duration;
        let n = probs.len();
        let c = self.prior.len();
        if d <= 1 || n == 0 || c == 0 {
            return self.viterbi(probs, prior_power);
        }
        let (lt, lp) = self.log_probs();
        let em = |t: usize, k: usize| probs[t].get(k).copied().unwrap_or(0.0).max(1e-9).ln() - prior_power * lp[k];
        // state (class j, steps so far k) = j * d + k; k = d - 1 means "at least d"
        let s_n = c * d;
        let last = |j: usize| j * d + d - 1;
        let mut score = vec![f32::NEG_INFINITY; s_n];
        for j in 0..c {
            score[last(j)] = lp[j] + em(0, j);
        }
        let mut back = vec![0usize; n * s_n];
        let mut next = vec![f32::NEG_INFINITY; s_n];
        for t in 1..n {
            for j in 0..c {
                let e = em(t, j);
                // entering class j from the end of another class's chain
                let (mut best, mut arg) = (f32::NEG_INFINITY, last(j));
                for i in (0..c).filter(|&i| i != j) {
                    let v = score[last(i)] + lt[i][j];
                    if v > best {
                        best = v;
                        arg = last(i);
                    }
                }
                next[j * d] = best + e;
                back[t * s_n + j * d] = arg;
                for k in 1..d {
                    let s = j * d + k;
                    let (mut best, mut arg) = (score[s - 1], s - 1);
                    if k == d - 1 {
                        let stay = score[s] + lt[j][j];
                        if stay > best {
                            best = stay;
                            arg = s;
                        }
                    }
                    next[s] = best + e;
                    back[t * s_n + s] = arg;
                }
            }
            std::mem::swap(&mut score, &mut next);
        }
        let mut s = (0..s_n).fold(0, |b, i| if score[i] > score[b] { i } else { b });
        let mut out = vec![0usize; n];
        for t in (0..n).rev() {
            out[t] = s / d;
            s = back[t * s_n + s];
        }
        out
    }
}

/// Index of the largest entry (the first of equal ones); 0 for an empty row.
pub(crate) fn argmax(r: &[f32]) -> usize {
    r.iter().enumerate().fold((0, f32::MIN), |b, (i, &v)| if v > b.1 { (i, v) } else { b }).0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn viterbi_smooths_flicker() {
        // sticky 2-state chain: a one-step dip of the posterior does not switch the state
        let st = LabelStats::count(&[vec![0; 50].into_iter().chain(vec![1; 50]).collect()], 2);
        assert!((st.prior.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        assert!(st.trans.iter().all(|r| (r.iter().sum::<f32>() - 1.0).abs() < 1e-6));
        assert!(st.trans[0][0] > 0.9 && st.trans[1][1] > 0.9);
        let mut probs: Vec<Vec<f32>> = (0..40).map(|t| if t < 20 { vec![0.8, 0.2] } else { vec![0.2, 0.8] }).collect();
        probs[10] = vec![0.4, 0.6];
        let path = st.viterbi(&probs, 1.0);
        let want: Vec<usize> = (0..40).map(|t| usize::from(t >= 20)).collect();
        assert_eq!(path, want);
        assert!(st.viterbi(&[], 1.0).is_empty());
    }

    #[test]
    fn viterbi_minimum_duration() {
        // weakly sticky chain: a 2-step excursion survives plain decoding, not a minimum of 4
        let st = LabelStats { trans: vec![vec![0.7, 0.3], vec![0.3, 0.7]], prior: vec![0.5, 0.5] };
        let mut probs: Vec<Vec<f32>> = vec![vec![0.97, 0.03]; 30];
        for p in &mut probs[10..12] {
            *p = vec![0.05, 0.95];
        }
        let plain = st.viterbi(&probs, 1.0);
        assert_eq!(plain[10..12], [1, 1]);
        assert_eq!(st.viterbi_min_duration(&probs, 1.0, 1), plain);
        assert_eq!(st.viterbi_min_duration(&probs, 1.0, 0), plain);
        let min4 = st.viterbi_min_duration(&probs, 1.0, 4);
        assert!(min4.iter().all(|&c| c == 0), "{min4:?}");
        // a long excursion is kept, and every inner segment lasts at least 4 steps
        for p in &mut probs[12..20] {
            *p = vec![0.05, 0.95];
        }
        let min4 = st.viterbi_min_duration(&probs, 1.0, 4);
        assert_eq!(min4[10..20], [1; 10]);
        assert!(st.viterbi_min_duration(&[], 1.0, 4).is_empty());
    }
}
