//! Prediction: per-frame class probabilities and labels of a sequence, for one model or an
//! ensemble (model-rate probabilities averaged, then decoded as the first member says), per take
//! or with a group of takes standardised together.

use crate::augment::time_scaled;
use crate::error::{PhasesError, Result};
use crate::features::{group_norm, SeqNorm};
use crate::model::PhaseModel;
use crate::sequence::Sequence;

/// The first member of an ensemble, or the error for an empty one.
fn ensemble_first(models: &[PhaseModel]) -> Result<&PhaseModel> {
    models.first().ok_or_else(|| PhasesError::Invalid("an ensemble of no models".into()))
}

impl PhaseModel {
    /// Per-frame class probabilities for the frames of `seq` (each row sums to 1; for the
    /// stroke model `[p(stroke), 1 - p(stroke)]`). Windows of `window` steps with 50 %
    /// overlap, averaged with a tapered weight.
    pub fn predict_proba(&self, seq: &Sequence) -> Result<Vec<Vec<f32>>> {
        let (probs, at) = self.step_proba(seq)?;
        let nclass = self.classes().len();
        Ok(at.iter().map(|&i| probs.get(i).cloned().unwrap_or_else(|| vec![1.0 / nclass as f32; nclass])).collect())
    }

    /// Class probabilities at the model rate (`fps` of the configuration) over the span of
    /// `seq`, and for each frame of `seq` the index of its model-rate step. With
    /// [`crate::Experimental::test_tempo`] they are the mean over the tempos of
    /// [`PhaseModel::prediction_tempos`].
    pub fn step_proba(&self, seq: &Sequence) -> Result<(Vec<Vec<f32>>, Vec<usize>)> {
        let tempos = self.prediction_tempos();
        self.step_proba_tta(seq, &tempos, &vec![None; tempos.len()])
    }

    /// Per-frame class indices for the frames of `seq`: the model-rate probabilities decoded
    /// by the configured [`crate::Decode`] (argmax: for the stroke model `p(stroke) > 0.5` → 0).
    pub fn predict_indices(&self, seq: &Sequence) -> Result<Vec<usize>> {
        PhaseModel::predict_ensemble(std::slice::from_ref(self), seq)
    }

    /// Per-frame class indices of an ensemble: the model-rate probabilities of `models` (same
    /// task and rate) averaged, then decoded as the first model's configuration says.
    pub fn predict_ensemble(models: &[PhaseModel], seq: &Sequence) -> Result<Vec<usize>> {
        let first = ensemble_first(models)?;
        if models.iter().any(|m| m.task() != first.task() || m.config().fps != first.config().fps) {
            return Err(PhasesError::Invalid("ensemble members differ in task or rate".into()));
        }
        let tempos = first.prediction_tempos();
        PhaseModel::ensemble_labels(models, seq, &tempos, &vec![None; tempos.len()])
    }

    /// The ensemble's decoded per-frame labels of `seq` (members checked by the caller) at
    /// the first member's prediction tempos, standardised per sequence over `norms[i]` (the
    /// group's statistics at tempo `i`) when given.
    fn ensemble_labels(
        models: &[PhaseModel],
        seq: &Sequence,
        tempos: &[f64],
        norms: &[Option<SeqNorm>],
    ) -> Result<Vec<usize>> {
        let first = ensemble_first(models)?;
        let (mut acc, at) = first.step_proba_tta(seq, tempos, norms)?;
        for m in &models[1..] {
            let (p, _) = m.step_proba_tta(seq, tempos, norms)?;
            for (r, q) in acc.iter_mut().zip(&p) {
                r.iter_mut().zip(q).for_each(|(x, y)| *x += y);
            }
        }
        let k = models.len() as f32;
        acc.iter_mut().for_each(|r| r.iter_mut().for_each(|x| *x /= k));
        let lab = first.decode(&acc);
        Ok(at.iter().map(|&i| lab.get(i).copied().unwrap_or(0)).collect())
    }

    /// Per-frame class indices of an ensemble for each of the takes `seqs`, which are
    /// standardised together over all their frames (per-user standardisation: for a model
    /// trained by [`crate::train_grouped`] on users' takes, `seqs` are all takes of the user to
    /// label). Otherwise as [`PhaseModel::predict_ensemble`]; members must share the task,
    /// rate and features. With test-time tempo augmentation each tempo's copies of the takes
    /// are standardised together.
    pub fn predict_ensemble_grouped(models: &[PhaseModel], seqs: &[Sequence]) -> Result<Vec<Vec<usize>>> {
        let cfg = ensemble_first(models)?.config();
        let differs =
            |m: &PhaseModel| m.task() != cfg.task || m.config().fps != cfg.fps || !m.config().same_features(cfg);
        if models.iter().any(differs) {
            return Err(PhasesError::Invalid("ensemble members differ in task, rate or features".into()));
        }
        for s in seqs {
            s.validate()?;
            if s.joint_names != *models[0].joint_names() {
                return Err(PhasesError::Invalid(format!(
                    "sequence {} has joints {:?}; the model expects {:?}",
                    s.name,
                    s.joint_names,
                    models[0].joint_names()
                )));
            }
        }
        // the group's statistics (none if no take has 2 model-rate frames: each then
        // standardises itself, as it would alone)
        let tempos = models[0].prediction_tempos();
        let norms: Vec<Option<SeqNorm>> = tempos
            .iter()
            .map(|&k| {
                let scaled: Vec<Sequence> = seqs.iter().map(|s| time_scaled(s, k)).collect();
                group_norm(scaled.iter(), cfg)
            })
            .collect();
        seqs.iter().map(|s| PhaseModel::ensemble_labels(models, s, &tempos, &norms)).collect()
    }

    /// Per-frame class names (see [`crate::Task::classes`]) for the frames of `seq`.
    pub fn predict(&self, seq: &Sequence) -> Result<Vec<String>> {
        let cl = self.classes();
        Ok(self.predict_indices(seq)?.into_iter().map(|i| cl[i].to_string()).collect())
    }
}
