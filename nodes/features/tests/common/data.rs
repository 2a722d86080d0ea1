//! What the data tests share: the shared data's WAVs, reading them, reading reference CSVs.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

/// Every WAV under `speech/` and `paired/` of the shared data folder `dir`, sorted.
pub fn wavs(dir: &Path) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> =
        ["speech", "paired"].iter().flat_map(|sub| ggflow_test_support::wav_files(&dir.join(sub))).collect();
    out.sort();
    out
}

/// A WAV file as mono f32 (channels averaged) at its own rate, by the project's reader.
pub fn read_mono(path: &Path) -> Result<(Vec<f32>, u32), ggflow_audio::AudioError> {
    let rate = ggflow_audio::WavReader::open(path)?.info().sample_rate;
    let (x, _, _) = ggflow_audio::decode_file_mono(path, rate)?;
    Ok((x, rate))
}

/// A CSV's header and rows (unparsable cells are NaN).
pub fn read_csv(path: &Path) -> Option<(Vec<String>, Vec<Vec<f64>>)> {
    let text = std::fs::read_to_string(path).ok()?;
    let mut lines = text.lines();
    let header: Vec<String> = lines.next()?.split(',').map(String::from).collect();
    let rows = lines.map(|l| l.split(',').map(|v| v.parse().unwrap_or(f64::NAN)).collect()).collect();
    Some((header, rows))
}
