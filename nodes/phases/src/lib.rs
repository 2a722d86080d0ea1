//! Gesture phases: label readers (UCI, ELAN, CSV), the learned phase classifier, F-scores.
//!
//! A pure library (no engine dependency). The pipeline:
//! labels ([`labels::read_uci_raw`], [`labels::read_elan`], [`labels::read_interval_csv`] +
//! [`labels::intervals_to_frames`]) and joint trajectories ([`Sequence`], e.g.
//! [`Sequence::from_bvh`]) → [`LabelledSequence`] → [`train`] → [`PhaseModel`]
//! ([`PhaseModel::save`], [`PhaseModel::load`], [`PhaseModel::predict`]) → [`FScores`].

pub mod error;
pub mod fscore;
pub mod labels;
pub mod model;
pub mod sequence;
mod rng;

pub use error::{PhasesError, Result};
pub use fscore::FScores;
pub use labels::{Interval, Phase};
pub use model::{train, FeatureConfig, PhaseModel, Task, TrainConfig, TrainReport};
pub use sequence::{labelled_bvh, LabelledSequence, Sequence};

#[cfg(test)]
mod tests;
