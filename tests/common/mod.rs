//! What the integration tests share: the workspace root and the shared data folder.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The shared data folder (`GGFLOW_DATA`, default `../shared/data`), or `None` with the reason
/// printed when it is absent.
pub fn data_dir() -> Option<PathBuf> {
    let dir = std::env::var_os("GGFLOW_DATA").map(PathBuf::from).unwrap_or_else(|| root().join("../shared/data"));
    if dir.join("speech").is_dir() {
        Some(dir)
    } else {
        eprintln!("skipped: no shared data at {} (set GGFLOW_DATA)", dir.display());
        None
    }
}
