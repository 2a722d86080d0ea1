//! Test-time tempo augmentation ([`crate::Experimental::test_tempo`], lost in
//! `docs/phases.md`'s fourth round): prediction also at `1 - a` and `1 + a` times the tempo,
//! the copies' model-rate probabilities mapped back onto the original steps by time and
//! averaged.

use crate::augment::time_scaled;
use crate::error::{PhasesError, Result};
use crate::features::SeqNorm;
use crate::model::PhaseModel;
use crate::sequence::Sequence;

/// Model-rate rows `p` of a sequence played `k` times as fast, mapped back onto the `n`
/// model-rate steps of the original by time: original step `i` (time `i / fps` after the
/// start) lies at step `i / k` of the copy; rows are interpolated linearly between the two
/// nearest steps (the last one beyond the copy's end). Empty for an empty `p`.
pub(crate) fn tempo_steps_back(p: &[Vec<f32>], n: usize, k: f64) -> Vec<Vec<f32>> {
    let Some(last) = p.len().checked_sub(1) else {
        return vec![];
    };
    (0..n)
        .map(|i| {
            let x = i as f64 / k;
            let j0 = (x.floor().max(0.0) as usize).min(last);
            let j1 = (j0 + 1).min(last);
            let w = (x - j0 as f64).clamp(0.0, 1.0) as f32;
            p[j0].iter().zip(&p[j1]).map(|(a, b)| (1.0 - w) * a + w * b).collect()
        })
        .collect()
}

impl PhaseModel {
    /// The tempos prediction runs at: 1, then (with [`crate::Experimental::test_tempo`] `a` > 0)
    /// `1 - a` and `1 + a`.
    pub fn prediction_tempos(&self) -> Vec<f64> {
        // in f32 first, as the training copies' factors
        let a = self.meta.config.experimental.test_tempo;
        if a > 0.0 && a < 1.0 {
            vec![1.0, (1.0 - a) as f64, (1.0 + a) as f64]
        } else {
            vec![1.0]
        }
    }

    /// Sets the test-time tempo augmentation ([`crate::Experimental::test_tempo`]; a prediction
    /// setting, so it can be changed on a trained or loaded model).
    pub fn set_test_tempo(&mut self, a: f32) -> Result<()> {
        if !(0.0..1.0).contains(&a) {
            return Err(PhasesError::Invalid(format!("test_tempo {a} is not in [0, 1)")));
        }
        self.meta.config.experimental.test_tempo = a;
        Ok(())
    }

    /// Model-rate probabilities of `seq` averaged over `tempos` (the first must be 1): the
    /// sequence played `k` times as fast is predicted (standardised over `norms[i]` when
    /// given) and its steps are mapped back by time, original step `i` lying at step `i / k`
    /// (linear interpolation between the two nearest steps).
    pub(crate) fn step_proba_tta(
        &self,
        seq: &Sequence,
        tempos: &[f64],
        norms: &[Option<SeqNorm>],
    ) -> Result<(Vec<Vec<f32>>, Vec<usize>)> {
        let norm = |i: usize| norms.get(i).and_then(Option::as_ref);
        let (mut acc, at) = self.step_proba_with(seq, norm(0))?;
        if tempos.len() < 2 || acc.is_empty() {
            return Ok((acc, at));
        }
        for (ti, &k) in tempos.iter().enumerate().skip(1) {
            let (p, _) = self.step_proba_with(&time_scaled(seq, k), norm(ti))?;
            if p.is_empty() {
                continue;
            }
            let back = tempo_steps_back(&p, acc.len(), k);
            for (r, q) in acc.iter_mut().zip(&back) {
                r.iter_mut().zip(q).for_each(|(x, y)| *x += y);
            }
        }
        let k = tempos.len() as f32;
        acc.iter_mut().for_each(|r| r.iter_mut().for_each(|x| *x /= k));
        Ok((acc, at))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Task;
    use crate::error::PhasesError;
    use crate::test_support::{rewrite_model, saved_in_temp, synthetic, tiny};
    use crate::train::train;

    #[test]
    fn tempo_steps_back_maps_by_time() {
        // the copy played k times as fast has its step j at original time j·k/fps: rows holding
        // that time map back to the original steps' own times i/fps
        let fps = 20.0;
        for k in [0.8f64, 1.2] {
            let m = (100.0 / k).floor() as usize + 1;
            let p: Vec<Vec<f32>> = (0..m).map(|j| vec![(j as f64 * k / fps) as f32, 1.0]).collect();
            let back = tempo_steps_back(&p, 100, k);
            assert_eq!(back.len(), 100);
            for (i, r) in back.iter().enumerate() {
                let want = i as f32 / fps as f32;
                assert!((r[0] - want).abs() < 1e-5, "k {k} step {i}: {} vs {want}", r[0]);
                assert!((r[1] - 1.0).abs() < 1e-6);
            }
        }
        assert!(tempo_steps_back(&[], 10, 0.8).is_empty());
    }

    #[test]
    fn tta_with_tempo_independent_model_keeps_labels() {
        let train_set = vec![synthetic(14, 20.0)];
        let test = synthetic(15, 12.0);
        let mut cfg = tiny(Task::FourClass);
        cfg.epochs = 1;
        let model = train(&train_set, &cfg).expect("train");
        let (dir, path) = saved_in_temp(&model, "tta", "m");
        // output weights 0: the output is the bias whatever the input, so also at any tempo
        let c = 2 * cfg.hidden;
        let flat = dir.join("flat.safetensors");
        let bias = vec![0.4, -0.3, 0.2, 0.1];
        rewrite_model(&path, &flat, &[], &[("out.w", vec![c, 4], vec![0.0; c * 4]), ("out.b", vec![4], bias)], |_| {});
        let mut m = PhaseModel::load(&flat).expect("load");
        let (p1, at1) = m.step_proba(&test.seq).expect("p");
        let l1 = m.predict_indices(&test.seq).expect("labels");
        assert_eq!(m.prediction_tempos(), vec![1.0]);
        m.set_test_tempo(0.2).expect("set");
        assert_eq!(m.prediction_tempos().len(), 3);
        let (p2, at2) = m.step_proba(&test.seq).expect("p");
        assert_eq!(at1, at2);
        assert_eq!(p1.len(), p2.len());
        for (a, b) in p1.iter().zip(&p2) {
            assert!(a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-6), "{a:?} {b:?}");
        }
        assert_eq!(m.predict_indices(&test.seq).expect("labels"), l1);
        // ensembles and groups take the setting too
        let two = vec![m.clone(), m.clone()];
        assert_eq!(PhaseModel::predict_ensemble(&two, &test.seq).expect("ens"), l1);
        let g = PhaseModel::predict_ensemble_grouped(&two, std::slice::from_ref(&test.seq)).expect("grouped");
        assert_eq!(g, vec![l1]);

        // a trained model: TTA changes the probabilities, keeps shapes and row sums
        let mut t = model.clone();
        let (q1, _) = t.step_proba(&test.seq).expect("p");
        t.set_test_tempo(0.2).expect("set");
        let (q2, _) = t.step_proba(&test.seq).expect("p");
        assert_eq!(q1.len(), q2.len());
        assert_ne!(q1, q2);
        assert!(q2.iter().all(|r| (r.iter().sum::<f32>() - 1.0).abs() < 1e-4));
        assert_eq!(t.predict(&test.seq).expect("p").len(), test.seq.num_frames());
        // the setting is stored
        let tp = dir.join("tta.safetensors");
        t.save(&tp).expect("save");
        assert_eq!(PhaseModel::load(&tp).expect("load").config().experimental.test_tempo, 0.2);
        // out of range: typed errors, in memory and in files
        assert!(matches!(t.set_test_tempo(1.0), Err(PhasesError::Invalid(_))));
        assert!(matches!(t.set_test_tempo(-0.1), Err(PhasesError::Invalid(_))));
        assert!(matches!(t.set_test_tempo(f32::NAN), Err(PhasesError::Invalid(_))));
        let mut bad_cfg = cfg.clone();
        bad_cfg.experimental.test_tempo = 1.5;
        assert!(matches!(train(&train_set, &bad_cfg), Err(PhasesError::Invalid(_))));
        for (k, v) in [("test_tempo", serde_json::json!(1.5)), ("test_tempo", serde_json::json!(-0.5))] {
            let bad = dir.join("bad.safetensors");
            rewrite_model(&path, &bad, &[], &[], |m| m["config"]["experimental"][k] = v.clone());
            assert!(matches!(PhaseModel::load(&bad), Err(PhasesError::ModelFile { .. })));
        }
        let bad = dir.join("bad-axis.safetensors");
        rewrite_model(&path, &bad, &[], &[], |m| m["config"]["experimental"]["lateral_axis"] = 3.into());
        assert!(matches!(PhaseModel::load(&bad), Err(PhasesError::ModelFile { .. })));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
