//! What the data tests share: where the shared data is, its WAVs, reading reference CSVs.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

/// `GGFLOW_DATA`, default `../shared/data` beside the workspace.
pub fn data_dir() -> PathBuf {
    std::env::var_os("GGFLOW_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"))
}

/// Every WAV under `speech/` and `paired/`, sorted.
pub fn wavs(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for sub in ["speech", "paired"] {
        let mut stack = vec![dir.join(sub)];
        while let Some(d) = stack.pop() {
            let Ok(rd) = std::fs::read_dir(&d) else { continue };
            for e in rd.flatten() {
                let p = e.path();
                if p.is_dir() {
                    stack.push(p);
                } else if p.extension().is_some_and(|x| x == "wav") {
                    out.push(p);
                }
            }
        }
    }
    out.sort();
    out
}

/// A CSV's header and rows (unparsable cells are NaN).
pub fn read_csv(path: &Path) -> Option<(Vec<String>, Vec<Vec<f64>>)> {
    let text = std::fs::read_to_string(path).ok()?;
    let mut lines = text.lines();
    let header: Vec<String> = lines.next()?.split(',').map(String::from).collect();
    let rows = lines.map(|l| l.split(',').map(|v| v.parse().unwrap_or(f64::NAN)).collect()).collect();
    Some((header, rows))
}
