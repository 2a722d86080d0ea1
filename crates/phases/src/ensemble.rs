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

use crate::config::{Task, TrainConfig};
use crate::error::{io_err, PhasesError, Result};
use crate::file::{metas_from_json, model_file_err, read_model_file, write_safetensors, ENSEMBLE_KEY};
use crate::model::{ModelMeta, PhaseModel};
use crate::sequence::{LabelledSequence, Sequence};
use crate::train::train;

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
        let bytes = std::fs::read(path).map_err(|e| io_err(path, e))?;
        PhaseEnsemble::from_bytes(&bytes, &path.display().to_string())
    }

    /// [`PhaseEnsemble::load`] from bytes; `source` names the input in errors.
    pub fn from_bytes(bytes: &[u8], source: &str) -> Result<PhaseEnsemble> {
        let merr = |m: String| PhasesError::ModelFile { file: source.to_string(), msg: m };
        let st = read_model_file(bytes, source)?;
        let Some(list) = st.metadata_opt(ENSEMBLE_KEY) else {
            return PhaseEnsemble::new(vec![PhaseModel::from_bytes(bytes, source)?]);
        };
        let metas = metas_from_json(list).map_err(merr)?;
        if metas.is_empty() {
            return Err(merr("an ensemble of no models".into()));
        }
        let members = metas
            .into_iter()
            .enumerate()
            .map(|(k, meta)| PhaseModel::from_tensors(&st, meta, &format!("m{k}."), source))
            .collect::<Result<Vec<_>>>()?;
        PhaseEnsemble::new(members).map_err(|e| merr(e.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::{saved_in_temp, synthetic, tiny};

    #[test]
    fn ensemble_file_round_trip_and_plain_files() {
        let train_set = vec![synthetic(11, 30.0)];
        let test = synthetic(12, 15.0);
        let mut cfg = tiny(Task::FourClass);
        cfg.epochs = 2;
        let ens = train_ensemble(&train_set, &cfg, 2).expect("train");
        assert_eq!(ens.members().len(), 2);
        assert_eq!(ens.members()[1].config().seed, cfg.seed + SEED_STEP);
        // the members differ (different seeds), and the ensemble is their averaged decoding
        let (p0, p1) = (
            ens.members()[0].predict_proba(&test.seq).expect("p"),
            ens.members()[1].predict_proba(&test.seq).expect("p"),
        );
        assert_ne!(p0, p1);
        let labels = ens.predict_indices(&test.seq).expect("predict");
        assert_eq!(labels, PhaseModel::predict_ensemble(ens.members(), &test.seq).expect("predict"));

        let (dir, plain) = saved_in_temp(&ens.members()[0], "ensemble", "one");
        let path = dir.join("two.safetensors");
        ens.save(&path).expect("save");
        let back = PhaseEnsemble::load(&path).expect("load");
        assert_eq!(back.members().len(), 2);
        for (a, b) in back.members().iter().zip(ens.members()) {
            assert_eq!(a.config(), b.config());
            assert_eq!(a.predict_proba(&test.seq).expect("p"), b.predict_proba(&test.seq).expect("p"));
        }
        assert_eq!(back.predict(&test.seq).expect("p"), ens.predict(&test.seq).expect("p"));
        // nothing but the file itself is left in the directory (the write is atomic)
        let names: Vec<String> = std::fs::read_dir(&dir)
            .expect("dir")
            .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names.len(), 2, "{names:?}");

        // a plain model file reads as an ensemble of one; an ensemble of one is written as one
        let one = PhaseEnsemble::load(&plain).expect("load plain");
        assert_eq!(one.members().len(), 1);
        assert_eq!(one.predict(&test.seq).expect("p"), ens.members()[0].predict(&test.seq).expect("p"));
        let single = dir.join("single.safetensors");
        PhaseEnsemble::new(vec![ens.members()[0].clone()]).expect("one").save(&single).expect("save");
        assert!(PhaseModel::load(&single).is_ok());
        // an ensemble file is not a single model, and says so
        match PhaseModel::load(&path) {
            Err(PhasesError::ModelFile { msg, .. }) => assert!(msg.contains("ensemble"), "{msg}"),
            other => panic!("expected a model-file error, got {other:?}"),
        }
        // a member whose tensors are missing is an error naming the tensor
        let bytes = std::fs::read(&path).expect("read");
        let st = safetensors::SafeTensors::deserialize(&bytes).expect("safetensors");
        let (_, md) = safetensors::SafeTensors::read_metadata(&bytes).expect("metadata");
        let kept: Vec<(String, safetensors::tensor::TensorView)> =
            st.tensors().into_iter().filter(|(k, _)| !k.starts_with("m1.norm.std")).collect();
        // cut behind the file's back, the checksum no longer holds
        let tampered = dir.join("tampered.safetensors");
        safetensors::serialize_to_file(kept.clone(), md.metadata().clone(), &tampered).expect("write");
        match PhaseEnsemble::load(&tampered) {
            Err(PhasesError::ModelFile { msg, .. }) => assert!(msg.contains("checksum mismatch"), "{msg}"),
            other => panic!("expected a model-file error, got {other:?}"),
        }
        // written whole without it, the missing tensor is named
        let cut = dir.join("cut.safetensors");
        let blobs = kept.iter().map(|(k, v)| (k.clone(), v.shape().to_vec(), v.data().to_vec())).collect();
        let list = md.metadata().as_ref().and_then(|m| m.get(ENSEMBLE_KEY)).expect("ensemble metadata").clone();
        write_safetensors(&cut, blobs, ENSEMBLE_KEY, list).expect("write");
        match PhaseEnsemble::load(&cut) {
            Err(PhasesError::ModelFile { msg, .. }) => assert!(msg.contains("m1.norm.std"), "{msg}"),
            other => panic!("expected a model-file error, got {other:?}"),
        }
        assert!(train_ensemble(&train_set, &cfg, 0).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
