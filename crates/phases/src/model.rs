//! The trained phase classifier ([`PhaseModel`], thesis ch. 5.3): what it holds (weights,
//! feature normalisation, label statistics for decoding, configuration), one pass of the
//! network over a sequence at the model rate, and the decoding of its class probabilities by
//! the configured [`Decode`]. Built by [`crate::train()`]; predictions (with test-time tempo
//! augmentation and ensembles) are in `predict` and `tta`, model files in `file`.

use crate::config::{Decode, Task, TrainConfig};
use crate::decode::{argmax, LabelStats};
use crate::error::{PhasesError, Result};
use crate::features::{raw_features, SeqNorm};
use crate::hsmm::DurationStats;
use crate::network::Net;
use crate::sequence::Sequence;
use candle_core::{Device, Tensor};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// What training did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainReport {
    /// Mean training loss per epoch.
    pub epoch_loss: Vec<f32>,
    pub windows: usize,
    pub steps: usize,
    pub seconds: f64,
}

/// What is stored with the weights (JSON in the model file's metadata, written and read by `file`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct ModelMeta {
    pub(crate) format: String,
    pub(crate) config: TrainConfig,
    pub(crate) joint_names: Vec<String>,
    pub(crate) feature_dim: usize,
}

/// The model-file format written: 2 holds the [`crate::Experimental`] fields under
/// `config.experimental` (format 1 held them at the top level and under `config.features`).
pub(crate) const FORMAT: &str = "ggflow-phases/2";

impl ModelMeta {
    /// The metadata of a model of the current format.
    pub(crate) fn new(config: TrainConfig, joint_names: Vec<String>, feature_dim: usize) -> ModelMeta {
        ModelMeta { format: FORMAT.into(), config, joint_names, feature_dim }
    }
}

/// A trained phase classifier.
#[derive(Debug, Clone)]
pub struct PhaseModel {
    pub(crate) meta: ModelMeta,
    pub(crate) params: BTreeMap<String, Tensor>,
    pub(crate) mean: Vec<f32>,
    pub(crate) std: Vec<f32>,
    /// Training label statistics (absent in models written before they were stored).
    pub(crate) stats: Option<LabelStats>,
    /// Training segment-duration distributions for [`Decode::Hsmm`] (absent in models
    /// written before they were stored).
    pub(crate) durations: Option<DurationStats>,
    /// Present on a freshly trained model.
    pub train_report: Option<TrainReport>,
}

impl PhaseModel {
    pub(crate) fn meta(&self) -> &ModelMeta {
        &self.meta
    }
    pub fn config(&self) -> &TrainConfig {
        &self.meta.config
    }
    pub fn task(&self) -> Task {
        self.meta.config.task
    }
    /// Class names in output order.
    pub fn classes(&self) -> &'static [&'static str] {
        self.meta.config.task.classes()
    }
    /// The joints the model expects, in order.
    pub fn joint_names(&self) -> &[String] {
        &self.meta.joint_names
    }

    /// One pass of the network over `seq` ([`PhaseModel::step_proba`] without test-time
    /// tempo augmentation), with the per-sequence standardisation over `norm` (a group's
    /// statistics) instead of `seq`'s own.
    pub(crate) fn step_proba_with(
        &self,
        seq: &Sequence,
        norm: Option<&SeqNorm>,
    ) -> Result<(Vec<Vec<f32>>, Vec<usize>)> {
        seq.validate()?;
        if seq.joint_names != self.meta.joint_names {
            return Err(PhasesError::Invalid(format!(
                "sequence {} has joints {:?}; the model expects {:?}",
                seq.name, seq.joint_names, self.meta.joint_names
            )));
        }
        let cfg = &self.meta.config;
        let nclass = cfg.task.classes().len();
        if seq.num_frames() == 0 {
            return Ok((vec![], vec![]));
        }
        let r = seq.resample(cfg.fps);
        let n = r.num_frames();
        let probs20: Vec<Vec<f32>> = if n < 2 {
            vec![vec![1.0 / nclass as f32; nclass]; n]
        } else {
            let (mut feats, f) = raw_features(&r, cfg, norm);
            if f != self.meta.feature_dim {
                return Err(PhasesError::Invalid("feature size differs from the model's".into()));
            }
            for row in feats.chunks_mut(f) {
                for k in 0..f {
                    row[k] = (row[k] - self.mean[k]) / self.std[k];
                }
            }
            let w = cfg.window.min(n);
            let hop = (w / 2).max(1);
            let mut starts: Vec<usize> = (0..).map(|i| i * hop).take_while(|s| s + w <= n).collect();
            if starts.last().map(|s| s + w < n).unwrap_or(true) {
                starts.push(n - w);
            }
            let taper: Vec<f32> =
                (0..w).map(|t| (std::f32::consts::PI * (t as f32 + 0.5) / w as f32).sin() + 0.05).collect();
            let mut acc = vec![0f32; n * nclass];
            let mut wsum = vec![0f32; n];
            let net = Net::new(&self.params, cfg);
            for batch in starts.chunks(64) {
                let b = batch.len();
                let mut x = vec![0f32; w * b * f];
                for (bi, &s0) in batch.iter().enumerate() {
                    for t in 0..w {
                        let src = &feats[(s0 + t) * f..(s0 + t + 1) * f];
                        x[(t * b + bi) * f..(t * b + bi + 1) * f].copy_from_slice(src);
                    }
                }
                let xt = Tensor::from_vec(x, (w, b, f), &Device::Cpu)?;
                let logits = net.forward(&xt, None)?;
                for (t, lg) in logits.iter().enumerate() {
                    let p: Vec<Vec<f32>> = match cfg.task {
                        Task::Stroke => candle_nn::ops::sigmoid(lg)?.to_vec2::<f32>()?,
                        Task::FourClass => candle_nn::ops::softmax(lg, 1)?.to_vec2::<f32>()?,
                    };
                    for (bi, &s0) in batch.iter().enumerate() {
                        let fr = s0 + t;
                        let row = &p[bi];
                        match cfg.task {
                            Task::Stroke => {
                                let ps = row.first().copied().unwrap_or(0.5);
                                acc[fr * nclass] += taper[t] * ps;
                                acc[fr * nclass + 1] += taper[t] * (1.0 - ps);
                            }
                            Task::FourClass => {
                                for c in 0..nclass {
                                    acc[fr * nclass + c] += taper[t] * row.get(c).copied().unwrap_or(0.0);
                                }
                            }
                        }
                        wsum[fr] += taper[t];
                    }
                }
            }
            (0..n).map(|i| (0..nclass).map(|c| acc[i * nclass + c] / wsum[i].max(1e-9)).collect()).collect()
        };
        let t0 = r.times.first().copied().unwrap_or(0.0);
        let at = seq
            .times
            .iter()
            .map(|&t| (((t - t0) * cfg.fps).round().max(0.0) as usize).min(probs20.len().saturating_sub(1)))
            .collect();
        Ok((probs20, at))
    }

    /// The training label statistics stored with the model (`None` for older files).
    pub fn label_stats(&self) -> Option<&LabelStats> {
        self.stats.as_ref()
    }

    /// The training segment-duration distributions stored with the model (`None` for files
    /// written before they were stored).
    pub fn duration_stats(&self) -> Option<&DurationStats> {
        self.durations.as_ref()
    }

    /// Labels (class indices) of model-rate probabilities by the configured [`Decode`].
    pub fn decode(&self, probs: &[Vec<f32>]) -> Vec<usize> {
        let cfg = &self.meta.config;
        match (cfg.decode, &self.stats, &self.durations) {
            (Decode::Hsmm, Some(st), Some(du)) => du.decode(st, probs, cfg.prior_power),
            // (Hsmm without durations cannot be loaded; a model built in memory has both)
            (Decode::Viterbi | Decode::Hsmm, Some(st), _) => {
                st.viterbi_min_duration(probs, cfg.prior_power, cfg.min_duration)
            }
            _ => probs.iter().map(|r| argmax(r)).collect(),
        }
    }
}
