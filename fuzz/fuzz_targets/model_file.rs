//! The model-file reader (crates/model-file) and the readers built on it: the gesture database
//! (nodes/motion/src/db.rs, `Database::from_bytes`, what `Database::load` runs on a file's
//! bytes), the phase model and ensemble, the parameter model.
//!
//! Every file carries an FNV-1a checksum, which a mutated input almost never matches; so each
//! input is also read a second time with its checksum made right (the harness rewrites the
//! file with `ModelFile::to_bytes`), to reach the format readers behind the check.
#![no_main]

use ggflow_fuzz::shown;
use ggflow_model_file::ModelFile;
use libfuzzer_sys::fuzz_target;
use safetensors::SafeTensors;

fn readers(bytes: &[u8]) {
    if let Err(e) = ModelFile::from_bytes(bytes, "fuzz.safetensors", "ggflow-gesture-db", 3, Some("rebuild it")) {
        shown(e);
    }
    match ggflow_motion::db::Database::from_bytes(bytes, "fuzz.safetensors") {
        Ok(db) => {
            let _ = db.info();
        }
        Err(e) => {
            shown(e);
        }
    }
    if let Err(e) = ggflow_phases::PhaseEnsemble::from_bytes(bytes, "fuzz.safetensors") {
        shown(e);
    }
    if let Err(e) = ggflow_param_model::ParamModel::from_bytes(bytes, "fuzz.safetensors") {
        shown(e);
    }
}

/// The same file with a valid checksum, when it is a safetensors file with a format and version.
fn with_checksum(data: &[u8]) -> Option<Vec<u8>> {
    let (_, header) = SafeTensors::read_metadata(data).ok()?;
    let meta = header.metadata().clone().unwrap_or_default();
    let version = meta.get("version")?.parse().ok()?;
    let mut file = ModelFile::new(meta.get("format")?, version);
    // the indexed layout (a checksum per tensor, freed space as `free/N` tensors) stays indexed
    let indexed = meta.contains_key("checksums");
    if indexed {
        file.indexed();
    }
    for (k, v) in &meta {
        if !matches!(k.as_str(), "format" | "version" | "checksum" | "checksums") {
            file.set_metadata(k, v.clone());
        }
    }
    let plain = ModelFile::from_legacy_bytes(data, "fuzz.safetensors", "any").ok()?;
    for name in plain.tensor_names().filter(|n| !(indexed && n.starts_with("free/"))) {
        let t = plain.tensor_data(name)?;
        file.add_tensor(name, t.dtype, t.shape.clone(), t.bytes.clone());
    }
    file.to_bytes().ok()
}

fuzz_target!(|data: &[u8]| {
    readers(data);
    if let Some(fixed) = with_checksum(data) {
        readers(&fixed);
    }
});
