//! Frame-wise per-class precision / recall / F1 and the support-weighted F.

use crate::error::{PhasesError, Result};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Frame-wise scores. Serialises as
/// `{"f_scores": {"<class>": f, ...}, "weighted_f": f, "frames": n, "precision": {..},
/// "recall": {..}, "support": {..}}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FScores {
    /// F1 per class (every class seen in truth or prediction).
    pub f_scores: BTreeMap<String, f64>,
    /// Mean of the class F1s weighted by their support (true frame count).
    pub weighted_f: f64,
    /// Frames scored.
    pub frames: usize,
    pub precision: BTreeMap<String, f64>,
    pub recall: BTreeMap<String, f64>,
    /// True frames per class.
    pub support: BTreeMap<String, usize>,
}

impl FScores {
    /// Scores `pred` against `truth` (same length). A class with no predicted (or no true)
    /// frames has precision (recall) 0; F is 0 where precision + recall is 0.
    pub fn compute<S: AsRef<str>, T: AsRef<str>>(truth: &[S], pred: &[T]) -> Result<FScores> {
        if truth.len() != pred.len() {
            return Err(PhasesError::Invalid(format!(
                "F-scores: {} true labels but {} predicted",
                truth.len(),
                pred.len()
            )));
        }
        // (tp, true count, predicted count)
        let mut c: BTreeMap<String, (usize, usize, usize)> = BTreeMap::new();
        for (t, p) in truth.iter().zip(pred) {
            let (t, p) = (t.as_ref(), p.as_ref());
            c.entry(t.to_string()).or_default().1 += 1;
            c.entry(p.to_string()).or_default().2 += 1;
            if t == p {
                c.entry(t.to_string()).or_default().0 += 1;
            }
        }
        let mut out = FScores {
            f_scores: BTreeMap::new(),
            weighted_f: 0.0,
            frames: truth.len(),
            precision: BTreeMap::new(),
            recall: BTreeMap::new(),
            support: BTreeMap::new(),
        };
        let mut wsum = 0.0;
        for (k, (tp, nt, np)) in c {
            let p = if np > 0 { tp as f64 / np as f64 } else { 0.0 };
            let r = if nt > 0 { tp as f64 / nt as f64 } else { 0.0 };
            let f = if p + r > 0.0 { 2.0 * p * r / (p + r) } else { 0.0 };
            wsum += f * nt as f64;
            out.precision.insert(k.clone(), p);
            out.recall.insert(k.clone(), r);
            out.support.insert(k.clone(), nt);
            out.f_scores.insert(k, f);
        }
        if !truth.is_empty() {
            out.weighted_f = wsum / truth.len() as f64;
        }
        Ok(out)
    }

    /// Scores of several (truth, prediction) pairs pooled frame-wise (their concatenation).
    pub fn compute_many<S: AsRef<str> + Clone, T: AsRef<str> + Clone>(pairs: &[(Vec<S>, Vec<T>)]) -> Result<FScores> {
        let mut a: Vec<S> = Vec::new();
        let mut b: Vec<T> = Vec::new();
        for (t, p) in pairs {
            if t.len() != p.len() {
                return Err(PhasesError::Invalid("F-scores: length mismatch".into()));
            }
            a.extend_from_slice(t);
            b.extend_from_slice(p);
        }
        FScores::compute(&a, &b)
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_confusion() {
        // truth: 4 a, 2 b; pred: a a a b | b a
        let t = ["a", "a", "a", "a", "b", "b"];
        let p = ["a", "a", "a", "b", "b", "a"];
        let s = FScores::compute(&t, &p).expect("scores");
        // a: tp 3, P 3/4, R 3/4, F .75; b: tp 1, P 1/2, R 1/2, F .5
        assert!((s.f_scores["a"] - 0.75).abs() < 1e-12);
        assert!((s.f_scores["b"] - 0.5).abs() < 1e-12);
        assert!((s.weighted_f - (0.75 * 4.0 + 0.5 * 2.0) / 6.0).abs() < 1e-12);
        assert_eq!(s.frames, 6);
        let j: serde_json::Value = serde_json::from_str(&s.to_json()).expect("json");
        assert!(j["f_scores"]["a"].is_number() && j["weighted_f"].is_number() && j["frames"] == 6);
    }

    #[test]
    fn class_only_predicted() {
        let s = FScores::compute(&["a", "a"], &["a", "c"]).expect("scores");
        assert_eq!(s.f_scores["c"], 0.0);
        assert_eq!(s.support["c"], 0);
        assert!((s.f_scores["a"] - 2.0 / 3.0).abs() < 1e-12);
        assert!(FScores::compute(&["a"], &["a", "b"]).is_err());
    }
}
