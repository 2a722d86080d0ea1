//! Model files: a [`ggflow_model_file::ModelFile`] of format `ggflow-phase-model` (version 1;
//! written atomically, with a checksum) holding the tensors of a [`PhaseModel`] (weights,
//! `norm.mean` / `norm.std`, `hmm.trans` / `hmm.prior`, `hsmm.dur`) and its metadata (layout,
//! configuration, joint names, feature size) as JSON under the metadata key `ggflow_phases`.
//! Files written before model files carried a checksum (no `format` entry) still load.
//! Ensemble files (`crate::ensemble`) reuse these pieces.
//!
//! Metadata layouts: `ggflow-phases/2` (written now) keeps the [`crate::Experimental`] settings under
//! `config.experimental`; `ggflow-phases/1` (files written before that section existed) held
//! them at the top level of `config` (`conv_kernel`, `lstm_layers`, `scale_augment`,
//! `input_noise`, `test_tempo`) and under `config.features` (`rest_relative`,
//! `rest_quantile`, `hand_invariant`, `lateral_axis`). Format-1 metadata is moved into the
//! current layout when read, so such files load and predict as before; any other format is an
//! error that says how to rebuild the model.

use crate::config::Decode;
use crate::decode::LabelStats;
use crate::error::{io_err, PhasesError, Result};
use crate::hsmm::DurationStats;
use crate::model::{ModelMeta, PhaseModel, FORMAT};
use crate::network::param_shapes;
use candle_core::{Device, Tensor};
use ggflow_model_file::{Dtype, ModelFile};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;

/// Metadata key of a single model file: its [`ModelMeta`] as JSON.
const META_KEY: &str = "ggflow_phases";
/// Metadata key of an ensemble file: the members' metadata as a JSON list.
pub(crate) const ENSEMBLE_KEY: &str = "ggflow_phases_ensemble";

/// The format of files written before the experimental section existed.
const FORMAT_V1: &str = "ggflow-phases/1";
/// Fields of [`crate::Experimental`] that format 1 held at the top level of the configuration.
const V1_TOP_LEVEL: [&str; 5] = ["conv_kernel", "lstm_layers", "scale_augment", "input_noise", "test_tempo"];
/// Fields of [`crate::Experimental`] that format 1 held in the configuration's `features`.
const V1_FEATURES: [&str; 4] = ["rest_relative", "rest_quantile", "hand_invariant", "lateral_axis"];

/// The error for metadata of a format this version does not read.
fn unknown_format(format: &str) -> String {
    format!(
        "format {format:?}, expected {FORMAT:?} (or the older {FORMAT_V1:?}): written by another version of \
         ggflow-phases; rebuild the model from its training data with this version (`ggflow train-phases`, \
         or `ggflow_phases::train`)"
    )
}

/// A model's metadata from its JSON: current-format metadata as it is, format-1 metadata moved
/// into the current layout first ([`upgrade_v1`]).
pub(crate) fn meta_from_json(json: &str) -> std::result::Result<ModelMeta, String> {
    let v: Value = serde_json::from_str(json).map_err(|e| format!("metadata: {e}"))?;
    meta_from_value(v)
}

/// The members' metadata of an ensemble file (a JSON list), each as [`meta_from_json`] reads it.
pub(crate) fn metas_from_json(json: &str) -> std::result::Result<Vec<ModelMeta>, String> {
    let list: Vec<Value> = serde_json::from_str(json).map_err(|e| format!("{ENSEMBLE_KEY} metadata: {e}"))?;
    list.into_iter().map(meta_from_value).collect()
}

fn meta_from_value(mut v: Value) -> std::result::Result<ModelMeta, String> {
    match v.get("format").and_then(Value::as_str) {
        Some(FORMAT) => {}
        Some(FORMAT_V1) => upgrade_v1(&mut v),
        Some(other) => return Err(unknown_format(other)),
        None => return Err("metadata: no `format` string: not a ggflow phase model".into()),
    }
    serde_json::from_value(v).map_err(|e| format!("metadata: {e}"))
}

/// Format-1 metadata in the current layout: the fields of [`V1_TOP_LEVEL`] and (from
/// `features`) [`V1_FEATURES`] that are present move into `config.experimental`, and the
/// format becomes the current one. Fields that are absent keep their defaults, which are what
/// files written before each field existed were trained and predicted with.
fn upgrade_v1(meta: &mut Value) {
    if let Some(config) = meta.get_mut("config").and_then(Value::as_object_mut) {
        let mut experimental = serde_json::Map::new();
        for k in V1_TOP_LEVEL {
            if let Some(x) = config.remove(k) {
                experimental.insert(k.to_string(), x);
            }
        }
        if let Some(features) = config.get_mut("features").and_then(Value::as_object_mut) {
            for k in V1_FEATURES {
                if let Some(x) = features.remove(k) {
                    experimental.insert(k.to_string(), x);
                }
            }
        }
        config.insert("experimental".into(), Value::Object(experimental));
    }
    meta["format"] = FORMAT.into();
}

/// A [`PhasesError::ModelFile`] naming `path`.
pub(crate) fn model_file_err(path: &Path, e: impl std::fmt::Display) -> PhasesError {
    PhasesError::ModelFile { file: path.display().to_string(), msg: e.to_string() }
}

/// A tensor to write: name, shape, little-endian F32 bytes.
pub(crate) type TensorBlob = (String, Vec<usize>, Vec<u8>);

/// The model-file format of phase models and ensembles.
const FILE_FORMAT: &str = "ggflow-phase-model";
const FILE_VERSION: u32 = 1;
const REBUILD: &str = "train it again with `ggflow train-phases`";

/// Writes F32 tensors and one metadata entry as a model file, atomically.
pub(crate) fn write_safetensors(path: &Path, blobs: Vec<TensorBlob>, key: &str, meta: String) -> Result<()> {
    let mut file = ModelFile::new(FILE_FORMAT, FILE_VERSION);
    file.set_metadata(key, meta);
    for (name, shape, bytes) in blobs {
        file.add_tensor(&name, Dtype::F32, shape, bytes);
    }
    file.write(path).map_err(|e| model_file_err(path, e.message()))
}

/// A phase model or ensemble file: checked (format, version, checksum) when it carries a
/// `format`, as every file written since; read as it is when it predates that.
pub(crate) fn read_model_file(bytes: &[u8], source: &str) -> Result<ModelFile> {
    let merr = |e: ggflow_model_file::ModelFileError| PhasesError::ModelFile { file: source.into(), msg: e.message() };
    match ModelFile::has_format(bytes) {
        Some(true) => ModelFile::from_bytes(bytes, source, FILE_FORMAT, FILE_VERSION, Some(REBUILD)).map_err(merr),
        _ => ModelFile::from_legacy_bytes(bytes, source, FILE_FORMAT).map_err(merr),
    }
}

/// Tensor of the duration distributions ([`DurationStats::pmf`], classes × max steps).
const DUR_KEY: &str = "hsmm.dur";
/// Largest duration table accepted from a file (steps; 10 s at 1 kHz): bounds the decoder's
/// work and memory for a corrupt file.
const MAX_DUR_STEPS: usize = 10_000;

impl PhaseModel {
    /// Writes weights, normalisation (`norm.mean`, `norm.std`) and configuration (JSON in the
    /// safetensors metadata under `ggflow_phases`). The file appears under its name only when
    /// complete.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        let meta = serde_json::to_string(&self.meta).map_err(|e| model_file_err(path, e))?;
        write_safetensors(path, self.tensor_blobs("")?, META_KEY, meta)
    }

    /// This model's tensors (little-endian F32), named with `prefix`.
    pub(crate) fn tensor_blobs(&self, prefix: &str) -> Result<Vec<TensorBlob>> {
        let f32_bytes = |v: &mut dyn Iterator<Item = f32>| v.flat_map(f32::to_le_bytes).collect::<Vec<u8>>();
        let mut blobs: Vec<TensorBlob> = Vec::new();
        for (k, t) in &self.params {
            let v = t.flatten_all()?.to_vec1::<f32>()?;
            blobs.push((format!("{prefix}{k}"), t.dims().to_vec(), f32_bytes(&mut v.into_iter())));
        }
        if let Some(st) = &self.stats {
            let nc = st.prior.len();
            let trans = f32_bytes(&mut st.trans.iter().flatten().copied());
            blobs.push((format!("{prefix}hmm.trans"), vec![nc, nc], trans));
            blobs.push((format!("{prefix}hmm.prior"), vec![nc], f32_bytes(&mut st.prior.iter().copied())));
        }
        if let Some(du) = &self.durations {
            let pmf = f32_bytes(&mut du.pmf.iter().flatten().copied());
            blobs.push((format!("{prefix}{DUR_KEY}"), vec![du.pmf.len(), du.max()], pmf));
        }
        for (k, v) in [("norm.mean", &self.mean), ("norm.std", &self.std)] {
            blobs.push((format!("{prefix}{k}"), vec![v.len()], f32_bytes(&mut v.iter().copied())));
        }
        Ok(blobs)
    }

    /// Reads a model written by [`PhaseModel::save`].
    pub fn load(path: impl AsRef<Path>) -> Result<PhaseModel> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|e| io_err(path, e))?;
        PhaseModel::from_bytes(&bytes, &path.display().to_string())
    }

    /// [`PhaseModel::load`] from bytes; `source` names the input in errors. An ensemble file
    /// (from [`crate::PhaseEnsemble::save`]) is an error here: read it with
    /// [`crate::PhaseEnsemble::from_bytes`].
    pub fn from_bytes(bytes: &[u8], source: &str) -> Result<PhaseModel> {
        let merr = |m: String| PhasesError::ModelFile { file: source.to_string(), msg: m };
        let file = read_model_file(bytes, source)?;
        if file.metadata_opt(ENSEMBLE_KEY).is_some() {
            return Err(merr("an ensemble of phase models: read it as an ensemble".into()));
        }
        let meta_json = file
            .metadata_opt(META_KEY)
            .ok_or_else(|| merr(format!("no `{META_KEY}` metadata: not a ggflow phase model")))?;
        let meta = meta_from_json(meta_json).map_err(merr)?;
        PhaseModel::from_tensors(&file, meta, "", source)
    }

    /// The model stored under `prefix` in `st`, described by `meta`.
    pub(crate) fn from_tensors(st: &ModelFile, meta: ModelMeta, prefix: &str, source: &str) -> Result<PhaseModel> {
        let merr = |m: String| PhasesError::ModelFile { file: source.to_string(), msg: m };
        if meta.format != FORMAT {
            return Err(merr(unknown_format(&meta.format)));
        }
        let read = |k: &str, shape: &[usize]| -> Result<Vec<f32>> {
            let k = format!("{prefix}{k}");
            let v = st.tensor_data(&k).ok_or_else(|| merr(format!("{k}: tensor not found")))?;
            if v.dtype != Dtype::F32 || v.shape != shape {
                return Err(merr(format!("{k}: {:?} {:?}, expected F32 {shape:?}", v.dtype, v.shape)));
            }
            Ok(v.bytes.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect())
        };
        let has = |k: &str| st.tensor_data(&format!("{prefix}{k}")).ok_or(());
        let cfg = &meta.config;
        cfg.check_architecture().map_err(|e| merr(format!("configuration: {e}")))?;
        let mut params = BTreeMap::new();
        for (name, shape) in param_shapes(meta.feature_dim, cfg) {
            let v = read(&name, &shape)?;
            params.insert(name, Tensor::from_vec(v, shape, &Device::Cpu)?);
        }
        let nc = cfg.task.classes().len();
        let stats = match (has("hmm.trans"), has("hmm.prior")) {
            (Ok(_), Ok(_)) => {
                let t = read("hmm.trans", &[nc, nc])?;
                Some(LabelStats { trans: t.chunks(nc).map(|r| r.to_vec()).collect(), prior: read("hmm.prior", &[nc])? })
            }
            _ => None,
        };
        if let Some(s) = &stats {
            s.check(nc).map_err(&merr)?;
        }
        let durations = match has(DUR_KEY) {
            Ok(v) => {
                let shape = v.shape.clone();
                if shape.len() != 2 || shape[0] != nc || shape[1] == 0 || shape[1] > MAX_DUR_STEPS {
                    return Err(merr(format!("{DUR_KEY}: shape {shape:?}, expected [{nc}, 1..={MAX_DUR_STEPS}]")));
                }
                let flat = read(DUR_KEY, &shape)?;
                let du = DurationStats { pmf: flat.chunks(shape[1]).map(<[f32]>::to_vec).collect() };
                du.check(nc).map_err(|e| merr(format!("{DUR_KEY}: {e}")))?;
                Some(du)
            }
            Err(_) => None,
        };
        if matches!(cfg.decode, Decode::Viterbi | Decode::Hsmm) && stats.is_none() {
            return Err(merr(format!(
                "the configuration asks for {:?} decoding but the file holds no \
                 `hmm.trans` / `hmm.prior`",
                cfg.decode
            )));
        }
        if cfg.decode == Decode::Hsmm && durations.is_none() {
            return Err(merr(format!("the configuration asks for HSMM decoding but the file holds no `{DUR_KEY}`")));
        }
        let mean = read("norm.mean", &[meta.feature_dim])?;
        let std = read("norm.std", &[meta.feature_dim])?;
        if std.iter().any(|s| !s.is_finite() || *s <= 0.0) {
            return Err(merr("norm.std holds non-positive values".into()));
        }
        Ok(PhaseModel { meta, params, mean, std, stats, durations, train_report: None })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Experimental, Task, TrainConfig};
    use crate::ensemble::PhaseEnsemble;
    use crate::test_support::{rewrite_model, saved_in_temp, synthetic, tiny};
    use crate::train::train;

    #[test]
    fn files_written_before_the_model_file_type_still_load() {
        let train_set = vec![synthetic(8, 30.0)];
        let test = synthetic(9, 15.0);
        let mut cfg = tiny(Task::FourClass);
        cfg.epochs = 1;
        let model = train(&train_set, &cfg).expect("train");
        let (dir, path) = saved_in_temp(&model, "legacy", "m");
        // The same tensors and `ggflow_phases` metadata as plain safetensors, with no `format`,
        // `version` or `checksum` entry: what `save` wrote before.
        let file = read_model_file(&std::fs::read(&path).expect("read"), "m").expect("model file");
        let blobs: Vec<(String, Vec<usize>, Vec<u8>)> = file
            .tensor_names()
            .map(|k| {
                let t = file.tensor_data(k).expect("listed");
                (k.to_string(), t.shape.clone(), t.bytes.clone())
            })
            .collect();
        let views: Vec<(String, safetensors::tensor::TensorView)> = blobs
            .iter()
            .map(|(k, s, b)| (k.clone(), safetensors::tensor::TensorView::new(Dtype::F32, s.clone(), b).expect("view")))
            .collect();
        let md = std::collections::HashMap::from([(
            META_KEY.to_string(),
            file.metadata_opt(META_KEY).expect("meta").to_string(),
        )]);
        let legacy = dir.join("legacy.safetensors");
        safetensors::serialize_to_file(views, Some(md), &legacy).expect("write");
        let back = PhaseModel::load(&legacy).expect("a legacy file loads");
        assert_eq!(back.predict(&test.seq).expect("p"), model.predict(&test.seq).expect("p"));
        assert!(PhaseEnsemble::load(&legacy).is_ok(), "and reads as an ensemble of one");
        // A current file whose bytes changed fails its checksum.
        let mut bytes = std::fs::read(&path).expect("read");
        let last = bytes.len() - 1;
        bytes[last] ^= 1;
        match PhaseModel::from_bytes(&bytes, "flipped") {
            Err(PhasesError::ModelFile { msg, .. }) => assert!(msg.contains("checksum mismatch"), "{msg}"),
            other => panic!("expected a model-file error, got {other:?}"),
        }
    }

    #[test]
    fn hsmm_model_file_round_trip_and_old_files() {
        let train_set = vec![synthetic(8, 30.0)];
        let test = synthetic(9, 15.0);
        let mut cfg = tiny(Task::FourClass);
        cfg.epochs = 1;
        let model = train(&train_set, &cfg).expect("train");
        let du = model.duration_stats().expect("durations").clone();
        du.check(4).expect("valid");
        assert_eq!(du.max(), DurationStats::max_steps(cfg.fps));
        let (dir, path) = saved_in_temp(&model, "hsmm", "m");
        let back = PhaseModel::load(&path).expect("load");
        assert_eq!(back.duration_stats(), Some(&du));

        // HSMM decoding through the configuration, after a round trip
        let set_decode = |d: &'static str| move |v: &mut serde_json::Value| v["config"]["decode"] = d.into();
        let hsmm_path = dir.join("hsmm.safetensors");
        rewrite_model(&path, &hsmm_path, &[], &[], set_decode("hsmm"));
        let hs = PhaseModel::load(&hsmm_path).expect("load hsmm");
        assert_eq!(hs.config().decode, Decode::Hsmm);
        let (probs, at) = hs.step_proba(&test.seq).expect("p");
        let want = du.decode(model.label_stats().expect("stats"), &probs, 1.0);
        let got = hs.predict_indices(&test.seq).expect("predict");
        assert_eq!(got, at.iter().map(|&i| want[i]).collect::<Vec<_>>());

        // a file written before the durations were stored loads and decodes as before
        let old = dir.join("old.safetensors");
        rewrite_model(&path, &old, &["hsmm.dur"], &[], |_| {});
        let o = PhaseModel::load(&old).expect("old file loads");
        assert!(o.duration_stats().is_none());
        assert_eq!(o.config().decode, Decode::Viterbi);
        assert_eq!(o.predict(&test.seq).expect("p"), model.predict(&test.seq).expect("p"));
        // ... but cannot be decoded by HSMM
        let old_hsmm = dir.join("old-hsmm.safetensors");
        rewrite_model(&path, &old_hsmm, &["hsmm.dur"], &[], set_decode("hsmm"));
        assert!(matches!(PhaseModel::load(&old_hsmm), Err(PhasesError::ModelFile { .. })));

        // malformed or inconsistent duration tables are typed errors
        let d = du.max();
        let mut unnormalised: Vec<f32> = du.pmf.iter().flatten().copied().collect();
        unnormalised[0] += 0.5;
        let mut nan = unnormalised.clone();
        nan[0] = f32::NAN;
        let bad: Vec<(&str, Vec<usize>, Vec<f32>)> = vec![
            ("hsmm.dur", vec![3, d], vec![1.0 / d as f32; 3 * d]),
            ("hsmm.dur", vec![4 * d], vec![0.25 / d as f32; 4 * d]),
            ("hsmm.dur", vec![4, 0], vec![]),
            ("hsmm.dur", vec![4, d], unnormalised),
            ("hsmm.dur", vec![4, d], nan),
            ("hmm.prior", vec![4], vec![0.5, 0.5, 0.5, 0.5]),
        ];
        for (k, shape, v) in bad {
            let p = dir.join("bad.safetensors");
            rewrite_model(&path, &p, &[], &[(k, shape.clone(), v)], |_| {});
            assert!(matches!(PhaseModel::load(&p), Err(PhasesError::ModelFile { .. })), "{k} {shape:?} accepted");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// Metadata of the current format in the layout of format 1 (files written before the
    /// experimental section existed): the experimental fields at the top level of the
    /// configuration and under `features`.
    fn to_format_1(meta: &mut Value) {
        meta["format"] = FORMAT_V1.into();
        let c = meta["config"].as_object_mut().expect("config");
        let Some(Value::Object(ex)) = c.remove("experimental") else { panic!("no experimental section") };
        for (k, v) in ex {
            if V1_FEATURES.contains(&k.as_str()) {
                c["features"][k.as_str()] = v;
            } else {
                assert!(V1_TOP_LEVEL.contains(&k.as_str()), "{k} is in neither format-1 list");
                c.insert(k, v);
            }
        }
    }

    /// The configuration the `uci_experiment` example printed for `TrainConfig::default()` before
    /// the experimental section existed (format-1 layout).
    const V1_DEFAULT_CONFIG: &str = r#"{"task":"four_class","fps":20.0,"window":100,"train_hop":10,"features":{"velocities":true,"positions":true,"speeds":false,"smooth":0,"accelerations":false,"per_sequence":true,"rest_relative":false,"rest_quantile":0.25,"hand_invariant":false,"lateral_axis":0},"dense":16,"hidden":16,"dropout":0.2,"epochs":10,"batch_size":16,"learning_rate":0.003,"weight_decay":0.01,"class_weighting":false,"scale_augment":0.0,"mirror_augment":false,"mirror_axis":0,"tempo_augment":0.2,"input_noise":0.0,"conv_kernel":1,"lstm_layers":1,"label_smoothing":0.1,"min_duration":0,"test_tempo":0.0,"seed":1,"decode":"viterbi","prior_power":1.0,"verbose":false}"#;

    #[test]
    fn format_1_metadata_reads_into_the_experimental_section() {
        let meta = format!(
            r#"{{"format":"ggflow-phases/1","config":{V1_DEFAULT_CONFIG},"joint_names":["l","r"],"feature_dim":12}}"#
        );
        let m = meta_from_json(&meta).expect("format-1 metadata");
        assert_eq!(m.format, FORMAT);
        assert_eq!(m.config, TrainConfig::default());
        assert_eq!((m.joint_names.len(), m.feature_dim), (2, 12));
        // the old layout with every experimental field set: each lands in `experimental`
        let mut v: Value = serde_json::from_str(&meta).expect("json");
        let set = [
            ("conv_kernel", serde_json::json!(3)),
            ("lstm_layers", serde_json::json!(2)),
            ("scale_augment", serde_json::json!(0.25)),
            ("input_noise", serde_json::json!(0.5)),
            ("test_tempo", serde_json::json!(0.2)),
        ];
        for (k, x) in set {
            v["config"][k] = x;
        }
        v["config"]["features"]["rest_relative"] = true.into();
        v["config"]["features"]["rest_quantile"] = 0.5.into();
        v["config"]["features"]["hand_invariant"] = true.into();
        v["config"]["features"]["lateral_axis"] = 2.into();
        let m = meta_from_json(&v.to_string()).expect("format-1 metadata");
        let want = Experimental {
            rest_relative: true,
            rest_quantile: 0.5,
            hand_invariant: true,
            lateral_axis: 2,
            conv_kernel: 3,
            lstm_layers: 2,
            scale_augment: 0.25,
            input_noise: 0.5,
            test_tempo: 0.2,
        };
        assert_eq!(m.config.experimental, want);
        assert_eq!(m.config.features, TrainConfig::default().features);
        // an ensemble's list of format-1 members
        let list = format!("[{meta},{}]", v);
        let ms = metas_from_json(&list).expect("format-1 members");
        assert_eq!(ms[0].config, TrainConfig::default());
        assert_eq!(ms[1].config.experimental, want);
        // another format: an error saying how to rebuild the model
        let other = meta.replace("ggflow-phases/1", "ggflow-phases/9");
        let e = meta_from_json(&other).expect_err("unknown format");
        assert!(e.contains("ggflow-phases/9") && e.contains("rebuild"), "{e}");
    }

    #[test]
    fn format_1_files_load_and_predict_as_before() {
        let train_set = vec![synthetic(20, 20.0)];
        let test = synthetic(21, 10.0);
        let mut cfg = tiny(Task::FourClass);
        cfg.epochs = 1;
        cfg.experimental = Experimental {
            rest_relative: true,
            rest_quantile: 0.3,
            hand_invariant: true,
            lateral_axis: 2,
            conv_kernel: 3,
            lstm_layers: 2,
            scale_augment: 0.1,
            input_noise: 0.05,
            test_tempo: 0.2,
        };
        let model = train(&train_set, &cfg).expect("train");
        let (dir, path) = saved_in_temp(&model, "format1", "m");
        let old = dir.join("old.safetensors");
        rewrite_model(&path, &old, &[], &[], to_format_1);
        let o = PhaseModel::load(&old).expect("format-1 file loads");
        assert_eq!(o.config(), model.config());
        assert_eq!(o.prediction_tempos().len(), 3);
        assert_eq!(o.predict_proba(&test.seq).expect("p"), model.predict_proba(&test.seq).expect("p"));
        assert_eq!(o.predict(&test.seq).expect("p"), model.predict(&test.seq).expect("p"));
        // saved again, it is written in the current format
        let again = dir.join("again.safetensors");
        o.save(&again).expect("save");
        let bytes = std::fs::read(&again).expect("read");
        let (_, md) = safetensors::SafeTensors::read_metadata(&bytes).expect("metadata");
        let meta: Value = serde_json::from_str(&md.metadata().as_ref().expect("metadata")[META_KEY]).expect("json");
        assert_eq!(meta["format"], FORMAT);
        assert_eq!(meta["config"]["experimental"]["lstm_layers"], 2);
        assert!(meta["config"].get("lstm_layers").is_none());
        // another format is a model-file error saying how to rebuild the model
        let other = dir.join("other.safetensors");
        rewrite_model(&path, &other, &[], &[], |m| m["format"] = "ggflow-phases/9".into());
        match PhaseModel::load(&other) {
            Err(PhasesError::ModelFile { msg, .. }) => assert!(msg.contains("rebuild"), "{msg}"),
            r => panic!("expected a model-file error, got {r:?}"),
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn old_files_without_tta_and_hand_fields_load_as_before() {
        // configuration JSON of files written before the fields existed (format 1, without them)
        let mut v: Value = serde_json::from_str(&format!(
            r#"{{"format":"ggflow-phases/1","config":{V1_DEFAULT_CONFIG},"joint_names":["l","r"],"feature_dim":12}}"#
        ))
        .expect("json");
        let o = v["config"].as_object_mut().expect("object");
        o.remove("test_tempo");
        let f = o.get_mut("features").and_then(|f| f.as_object_mut()).expect("features");
        f.remove("hand_invariant");
        f.remove("lateral_axis");
        let c = meta_from_json(&v.to_string()).expect("config").config;
        assert_eq!(c.experimental.test_tempo, 0.0);
        assert!(!c.experimental.hand_invariant);
        assert_eq!(c.experimental.lateral_axis, 0);
        // a model file without them loads and predicts as the file it was made from
        let train_set = vec![synthetic(18, 20.0)];
        let test = synthetic(19, 10.0);
        let mut cfg = tiny(Task::Stroke);
        cfg.epochs = 1;
        let model = train(&train_set, &cfg).expect("train");
        let (dir, path) = saved_in_temp(&model, "oldtta", "m");
        let old = dir.join("old.safetensors");
        rewrite_model(&path, &old, &[], &[], |m| {
            to_format_1(m);
            let c = m["config"].as_object_mut().expect("config");
            c.remove("test_tempo");
            let f = c.get_mut("features").and_then(|f| f.as_object_mut()).expect("features");
            f.remove("hand_invariant");
            f.remove("lateral_axis");
        });
        let o = PhaseModel::load(&old).expect("old file loads");
        assert_eq!(o.config(), model.config());
        assert_eq!(o.prediction_tempos(), vec![1.0]);
        assert_eq!(o.predict_proba(&test.seq).expect("p"), model.predict_proba(&test.seq).expect("p"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
