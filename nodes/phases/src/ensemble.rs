//! Several phase models of one configuration, trained with different seeds and kept in one
//! file. Their model-rate class probabilities are averaged and decoded as the first member's
//! configuration says ([`PhaseModel::predict_ensemble`]). Seeds alone move the UCI F-scores
//! by a few hundredths (`docs/phases.md`), and the average of three is steadier and usually
//! better than a single model, so `ggflow train-phases` writes three by default.
//!
//! ## File format (safetensors)
//! Member `k`'s tensors under the names a single model file uses, prefixed `m{k}.`; the
//! metadata entry `ggflow_phases_ensemble` holds the members' metadata (configuration, joint
//! names, feature size) as a JSON list. A file of one member is written as a plain model file,
//! and a plain model file reads as an ensemble of one.

use std::path::Path;

use crate::error::{PhasesError, Result};
use crate::model::{model_file_err, train, write_safetensors, ModelMeta, PhaseModel, Task, TrainConfig, ENSEMBLE_KEY};
use crate::sequence::{LabelledSequence, Sequence};

/// Seed step between members: member `k` trains with `config.seed + SEED_STEP · k` (the
/// seeds of the reported UCI ensembles: 1, 1001, 2001).
pub const SEED_STEP: u64 = 1000;

/// An ensemble of phase models sharing task, frame rate and joints.
#[derive(Debug, Clone)]
pub struct PhaseEnsemble {
    members: Vec<PhaseModel>,
}

/// Trains `members` models on `data` with `config`, member `k` with seed
/// `config.seed + SEED_STEP · k`.
pub fn train_ensemble(data: &[LabelledSequence], config: &TrainConfig, members: usize) -> Result<PhaseEnsemble> {
    if members == 0 {
        return Err(PhasesError::Invalid("an ensemble needs at least one member".into()));
    }
    let models = (0..members as u64)
        .map(|k| train(data, &TrainConfig { seed: config.seed + SEED_STEP * k, ..config.clone() }))
        .collect::<Result<Vec<_>>>()?;
    PhaseEnsemble::new(models)
}

impl PhaseEnsemble {
    /// The ensemble of `members` (at least one; all of one task, rate and joint list).
    pub fn new(members: Vec<PhaseModel>) -> Result<PhaseEnsemble> {
        let first = members.first().ok_or_else(|| PhasesError::Invalid("an ensemble of no models".into()))?;
        let differs = |m: &PhaseModel| {
            m.task() != first.task() || m.config().fps != first.config().fps || m.joint_names() != first.joint_names()
        };
        if members.iter().any(differs) {
            return Err(PhasesError::Invalid("ensemble members differ in task, rate or joints".into()));
        }
        Ok(PhaseEnsemble { members })
    }

    pub fn members(&self) -> &[PhaseModel] {
        &self.members
    }

    pub fn into_members(self) -> Vec<PhaseModel> {
        self.members
    }

    pub fn task(&self) -> Task {
        self.members[0].task()
    }

    /// Per-frame class indices (into [`Task::classes`]) for the frames of `seq`.
    pub fn predict_indices(&self, seq: &Sequence) -> Result<Vec<usize>> {
        PhaseModel::predict_ensemble(&self.members, seq)
    }

    /// Per-frame class names for the frames of `seq`.
    pub fn predict(&self, seq: &Sequence) -> Result<Vec<String>> {
        let classes = self.task().classes();
        Ok(self.predict_indices(seq)?.into_iter().map(|i| classes[i].to_string()).collect())
    }

    /// Writes the ensemble (one member: a plain model file); atomically.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        if let [only] = &self.members[..] {
            return only.save(path);
        }
        let mut blobs = Vec::new();
        for (k, m) in self.members.iter().enumerate() {
            blobs.extend(m.tensor_blobs(&format!("m{k}."))?);
        }
        let metas: Vec<&ModelMeta> = self.members.iter().map(PhaseModel::meta).collect();
        let meta = serde_json::to_string(&metas).map_err(|e| model_file_err(path, e))?;
        write_safetensors(path, blobs, ENSEMBLE_KEY, meta)
    }

    /// Reads a file written by [`PhaseEnsemble::save`] or [`PhaseModel::save`].
    pub fn load(path: impl AsRef<Path>) -> Result<PhaseEnsemble> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|e| crate::error::io_err(path, e))?;
        PhaseEnsemble::from_bytes(&bytes, &path.display().to_string())
    }

    /// [`PhaseEnsemble::load`] from bytes; `source` names the input in errors.
    pub fn from_bytes(bytes: &[u8], source: &str) -> Result<PhaseEnsemble> {
        let merr = |m: String| PhasesError::ModelFile { file: source.to_string(), msg: m };
        let (_, md) = safetensors::SafeTensors::read_metadata(bytes).map_err(|e| merr(e.to_string()))?;
        let Some(list) = md.metadata().as_ref().and_then(|m| m.get(ENSEMBLE_KEY)) else {
            return PhaseEnsemble::new(vec![PhaseModel::from_bytes(bytes, source)?]);
        };
        let metas: Vec<ModelMeta> =
            serde_json::from_str(list).map_err(|e| merr(format!("{ENSEMBLE_KEY} metadata: {e}")))?;
        if metas.is_empty() {
            return Err(merr("an ensemble of no models".into()));
        }
        let st = safetensors::SafeTensors::deserialize(bytes).map_err(|e| merr(e.to_string()))?;
        let members = metas
            .into_iter()
            .enumerate()
            .map(|(k, meta)| PhaseModel::from_tensors(&st, meta, &format!("m{k}."), source))
            .collect::<Result<Vec<_>>>()?;
        PhaseEnsemble::new(members).map_err(|e| merr(e.to_string()))
    }
}
