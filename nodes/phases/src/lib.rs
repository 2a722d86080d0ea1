//! Gesture phases: label readers (UCI, ELAN, CSV), the learned phase classifier, F-scores.
//!
//! A pure library (no engine dependency). The pipeline:
//! - labels: [`labels::read_uci_raw`] (UCI raw CSV → [`LabelledSequence`]),
//!   [`labels::read_elan`] / [`labels::read_interval_csv`] / [`labels::read_intervals`]
//!   (→ [`Interval`]s), [`labels::intervals_to_frames`], [`labels::frames_to_intervals`],
//!   [`labels::label_sequence`], [`labelled_bvh`];
//! - motion: [`Sequence`] (joint positions + frame times), [`Sequence::from_bvh`] (the 16 arm
//!   joints of the thesis via ggflow-motion roles, hips-relative, metres);
//! - model: [`train`] (`&[LabelledSequence]`, [`TrainConfig`]) → [`PhaseModel`]
//!   ([`PhaseModel::predict`] → per-frame class names, [`PhaseModel::predict_proba`],
//!   [`PhaseModel::save`] / [`PhaseModel::load`], one safetensors file holding weights,
//!   normalisation and configuration);
//! - decoding ([`Decode`]): argmax, hybrid-HMM Viterbi over [`LabelStats`], or the hidden
//!   semi-Markov decoder of [`hsmm`] over [`DurationStats`] (explicit segment durations);
//! - per-user instead of per-take standardisation (all of a user's takes at once):
//!   [`train_grouped`], [`PhaseModel::predict_ensemble_grouped`];
//! - options tried in `docs/phases.md`'s fourth round, off by default: test-time tempo
//!   augmentation ([`TrainConfig::test_tempo`], [`PhaseModel::set_test_tempo`]) and
//!   hand-swap-invariant features ([`FeatureConfig::hand_invariant`]);
//! - scoring: [`FScores::compute`] (frame-wise per-class P/R/F, support-weighted F).
//!
//! Tasks ([`Task`]): the 1-class stroke model (`stroke` / `no_stroke`) and the 4-class model
//! (`preparation`, `stroke`, `hold`, `other` = retract, partial retract, none/rest).
//!
//! Candle runs on the CPU. Its matrices here are small; `RAYON_NUM_THREADS=1` avoids
//! thread-pool overhead on a loaded machine (the `uci_experiment` example sets it).

pub mod ensemble;
pub mod error;
pub mod fscore;
pub mod hsmm;
pub mod labels;
pub mod model;
pub mod sequence;

pub use ensemble::{train_ensemble, PhaseEnsemble};
pub use error::{PhasesError, Result};
pub use fscore::FScores;
pub use hsmm::DurationStats;
pub use labels::{Interval, Phase};
pub use model::{train, train_grouped, Decode, FeatureConfig, LabelStats, PhaseModel, Task, TrainConfig, TrainReport};
pub use sequence::{labelled_bvh, LabelledSequence, Sequence};

#[cfg(test)]
mod tests;
