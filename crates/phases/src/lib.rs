//! Gesture phases: label readers (UCI, ELAN, CSV), the learned phase classifier, F-scores.
//!
//! A pure library (no engine dependency). The pipeline:
//! - labels: [`labels::read_uci_raw`] (UCI raw CSV → [`LabelledSequence`]),
//!   [`labels::read_elan`] / [`labels::read_interval_csv`] / [`labels::read_intervals`]
//!   (→ [`Interval`]s), [`labels::intervals_to_frames`], [`labels::frames_to_intervals`],
//!   [`labels::label_sequence`], [`labelled_bvh`]; the label type [`Phase`];
//! - motion: [`Sequence`] (joint positions + frame times), [`Sequence::from_bvh`] (the 16 arm
//!   joints of the thesis via ggflow-motion roles, hips-relative, metres);
//! - configuration ([`config`]): [`TrainConfig`] with [`FeatureConfig`], [`Decode`] and, apart,
//!   the [`Experimental`] variants that lost in `docs/phases.md` (kept to reproduce its
//!   tables, all off by default);
//! - training ([`train()`]): `&[LabelledSequence]`, [`TrainConfig`] → [`PhaseModel`]
//!   ([`PhaseModel::predict`] → per-frame class names, [`PhaseModel::predict_proba`],
//!   [`PhaseModel::save`] / [`PhaseModel::load`], one safetensors file holding weights,
//!   normalisation and configuration);
//! - decoding ([`Decode`]): argmax, hybrid-HMM Viterbi over [`LabelStats`] ([`decode`]), or the
//!   hidden semi-Markov decoder of [`hsmm`] over [`DurationStats`] (explicit segment durations);
//! - per-user instead of per-take standardisation (all of a user's takes at once):
//!   [`train_grouped`], [`PhaseModel::predict_ensemble_grouped`];
//! - ensembles of seeds in one file: [`train_ensemble`], [`PhaseEnsemble`];
//! - options tried in `docs/phases.md`'s fourth round, off by default: test-time tempo
//!   augmentation ([`Experimental::test_tempo`], [`PhaseModel::set_test_tempo`]) and
//!   hand-swap-invariant features ([`Experimental::hand_invariant`]);
//! - scoring: [`FScores::compute`] (frame-wise per-class P/R/F, support-weighted F).
//!
//! Tasks ([`Task`]): the 1-class stroke model (`stroke` / `no_stroke`) and the 4-class model
//! (`preparation`, `stroke`, `hold`, `other` = retract, partial retract, none/rest).
//!
//! Modules, each one concern, none importing another that imports it back: [`phase`] (the
//! label type) ← [`sequence`] ← [`labels`]; [`config`] ← `features` ← `augment`, `network`;
//! [`decode`] ← [`hsmm`]; [`model`] (the trained model, one network pass, decoding) ← `tta`
//! (test-time tempo augmentation) ← `predict` (prediction, ensembles' averaging); `file`
//! (model files) and `train` build on [`model`]; [`ensemble`] on both.
//!
//! Candle runs on the CPU. Its matrices here are small; `RAYON_NUM_THREADS=1` avoids
//! thread-pool overhead on a loaded machine (the `uci_experiment` example sets it).

mod augment;
pub mod config;
pub mod decode;
pub mod ensemble;
pub mod error;
mod features;
mod file;
pub mod fscore;
pub mod hsmm;
pub mod labels;
pub mod model;
mod network;
pub mod phase;
mod predict;
pub mod sequence;
mod train;
mod tta;

#[cfg(test)]
mod test_support;

pub use config::{Decode, Experimental, FeatureConfig, Task, TrainConfig};
pub use decode::LabelStats;
pub use ensemble::{train_ensemble, PhaseEnsemble};
pub use error::{PhasesError, Result};
pub use fscore::FScores;
pub use hsmm::DurationStats;
pub use labels::{labelled_bvh, Interval};
pub use model::{PhaseModel, TrainReport};
pub use phase::Phase;
pub use sequence::{LabelledSequence, Sequence};
pub use train::{train, train_grouped};
