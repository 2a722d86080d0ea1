//! eGeMAPSv02 / GeMAPSv01b spectral low-level descriptors (openSMILE 2.6 semantics) and
//! whole-file feature tables (`mfcc`, `mel`, `f0`, `spectral`) written as CSV.
//!
//! Spectral LLDs are computed from one 20 ms Hamming frame per 10 ms step (frame `k` starts at
//! `k * 10 ms`; `frameTime` = frame start), FFT zero-padded to the next power of two, no
//! pre-emphasis, then smoothed with openSMILE's 3-frame moving average (`_sma3`; the edge
//! frames average the 2 frames available). Definitions found to match openSMILE's CSVs:
//! - `Loudness`: Σ over 26 Bark bands (20–8000 Hz, triangular on the Bark scale, power
//!   spectrum) of `(band · PLP equal-loudness weight)^0.33` (r ≥ 0.998; absolute scale differs).
//! - `mfcc1..4`: HTK mel filterbank (26 bands, 20–8000 Hz, power), ln, DCT-II, lifter 22
//!   (r ≥ 0.998, MAE ≈ 0.2).
//! - `hammarbergIndex`: 10·log10(max power 0–2 kHz / max power 2–5 kHz) (exact).
//! - `alphaRatio`: 10·log10(Σ power 1–5 kHz / Σ power 0–1000 Hz) — openSMILE's sign, and
//!   its low band effectively starts at the DC bin (r ≥ 0.999).
//! - `slope0-500`, `slope500-1500`: least-squares slope of the power spectrum in dB against Hz,
//!   DC bin excluded (an approximation: r 0.58–0.97, see the crate report).
//! - `spectralFlux`: L2 distance of consecutive magnitude spectra (r ≥ 0.99; scale differs).

use crate::dsp::loudness::Loudness;
use crate::dsp::mel::{FreqScale, TriangularFilterbank};
use crate::dsp::mfcc::Mfcc;
use crate::dsp::praat_pitch::{PraatPitch, PraatPitchConfig};
use crate::dsp::spectral::{alpha_ratio, band_bins, hammarberg_index, opensmile_band_slope, SpectralFlux};
use crate::dsp::spectrum::{next_pow2, Spectrum};
use crate::dsp::voice::{voice_lld_at, VOICE_COLUMNS};
use crate::dsp::window::{window_f32, WindowKind};
use std::io::Write;

/// Lower edge of alphaRatio's low band: openSMILE's CSVs match a band starting at the DC bin
/// (r ≥ 0.999), not at the documented 50 Hz (r 0.94–0.98 on near-silent frames).
const ALPHA_LO: f64 = 0.0;

/// Column names of the eGeMAPS spectral LLDs produced by [`SpectralFrontEnd`], in order.
pub const EGEMAPS_SPECTRAL_COLUMNS: [&str; 10] = [
    "Loudness_sma3",
    "alphaRatio_sma3",
    "hammarbergIndex_sma3",
    "slope0-500_sma3",
    "slope500-1500_sma3",
    "spectralFlux_sma3",
    "mfcc1_sma3",
    "mfcc2_sma3",
    "mfcc3_sma3",
    "mfcc4_sma3",
];

/// Number of log-mel bands of the `mel` set (thesis ch. 4).
pub const N_LOG_MEL: usize = 27;
/// Number of MFCCs of the `mfcc` set (thesis ch. 5): c0..c25 from 26 mel bands.
pub const N_MFCC: usize = 26;

/// Errors of the feature computations.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FeatureError {
    #[error("invalid sample rate {0}")]
    SampleRate(f64),
    #[error("unknown feature set {0:?} (known: mfcc, mel, f0, spectral, egemaps, gemaps)")]
    UnknownSet(String),
    #[error("the voice LLDs (egemaps, gemaps sets) need a sample rate of 8-192 kHz that is a multiple of 100 Hz, got {0} Hz")]
    VoiceRate(f64),
    #[error("pitch: {0}")]
    Pitch(String),
}

/// One frame of spectral descriptors (unsmoothed).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SpectralFrame {
    /// eGeMAPS spectral LLDs in the order of [`EGEMAPS_SPECTRAL_COLUMNS`] (before `_sma3`).
    pub egemaps: [f32; 10],
    /// 26 MFCCs c0..c25 (HTK mel, lifter 22).
    pub mfcc: [f32; N_MFCC],
    /// 27 natural-log mel band energies (HTK mel, 20–8000 Hz, power).
    pub log_mel: [f32; N_LOG_MEL],
}

/// Streaming spectral front end: feed one 20 ms frame (raw samples, `frame_len()` long) per
/// 10 ms step with [`process`](Self::process); state (flux) is kept between calls, buffers are
/// reused, nothing is allocated per frame.
#[derive(Debug)]
pub struct SpectralFrontEnd {
    sample_rate: f64,
    frame_len: usize,
    hop: usize,
    bin_hz: f64,
    win: Vec<f32>,
    windowed: Vec<f32>,
    spec: Spectrum,
    mag: Vec<f32>,
    pow: Vec<f32>,
    db: Vec<f32>,
    loud: Loudness,
    mel26: TriangularFilterbank,
    mel27: TriangularFilterbank,
    mfcc4: Mfcc,
    mfcc26: Mfcc,
    flux: SpectralFlux,
    bands26: Vec<f32>,
    bands27: Vec<f32>,
    /// Bins whose dB level the slopes read (`db` is only filled below this).
    db_bins: usize,
    /// Only the eGeMAPS LLDs are wanted: skip the 26 MFCCs and 27 log-mel bands.
    lld_only: bool,
}

impl SpectralFrontEnd {
    /// A front end for `sample_rate` Hz (any rate; 20 ms frames, 10 ms hop).
    pub fn new(sample_rate: f64) -> Result<Self, FeatureError> {
        if !sample_rate.is_finite() || sample_rate < 1000.0 {
            return Err(FeatureError::SampleRate(sample_rate));
        }
        let frame_len = (0.020 * sample_rate).round() as usize;
        let hop = (0.010 * sample_rate).round() as usize;
        let nfft = next_pow2(frame_len);
        let spec = Spectrum::new(nfft);
        let nb = spec.n_bins();
        let mel26 = TriangularFilterbank::new(26, nfft, sample_rate, 20.0, 8000.0, FreqScale::Mel);
        let mel27 = TriangularFilterbank::new(N_LOG_MEL, nfft, sample_rate, 20.0, 8000.0, FreqScale::Mel);
        let bin_hz = sample_rate / nfft as f64;
        let db_bins = band_bins(bin_hz, 500.0, bin_hz, nb).1.max(band_bins(500.0, 1500.0, bin_hz, nb).1) + 1;
        Ok(Self {
            sample_rate,
            frame_len,
            hop,
            bin_hz: sample_rate / nfft as f64,
            win: window_f32(WindowKind::Hamming, frame_len),
            windowed: vec![0.0; frame_len],
            spec,
            mag: vec![0.0; nb],
            pow: vec![0.0; nb],
            db: vec![0.0; nb],
            loud: Loudness::egemaps(nfft, sample_rate),
            mel26,
            mel27,
            mfcc4: Mfcc::new(26, 1, 4, 22.0, 1e-8),
            mfcc26: Mfcc::new(26, 0, N_MFCC - 1, 22.0, 1e-8),
            flux: SpectralFlux::new(nb, false),
            bands26: vec![0.0; 26],
            bands27: vec![0.0; N_LOG_MEL],
            db_bins: db_bins.min(nb),
            lld_only: false,
        })
    }

    /// Samples per frame (20 ms).
    pub fn frame_len(&self) -> usize {
        self.frame_len
    }

    /// Samples per step (10 ms).
    pub fn hop(&self) -> usize {
        self.hop
    }

    /// Sample rate.
    pub fn sample_rate(&self) -> f64 {
        self.sample_rate
    }

    /// With `on`, [`process`](Self::process) fills only `SpectralFrame::egemaps` (the MFCC
    /// and log-mel fields keep their previous values): the LLD nodes need nothing else.
    pub(crate) fn set_lld_only(&mut self, on: bool) {
        self.lld_only = on;
    }

    /// Forgets the previous frame (spectral flux restarts at 0).
    pub fn reset(&mut self) {
        self.flux.reset();
    }

    /// Processes one frame of raw samples (shorter frames are zero-padded) into `out`.
    pub fn process(&mut self, frame: &[f32], out: &mut SpectralFrame) {
        // Zipped slices (no per-sample bounds test) so the window product vectorises.
        let n = frame.len().min(self.windowed.len());
        for ((d, &x), &w) in self.windowed[..n].iter_mut().zip(&frame[..n]).zip(&self.win) {
            *d = x * w;
        }
        self.windowed[n..].fill(0.0);
        self.spec.magnitude(&self.windowed, &mut self.mag);
        for (p, &m) in self.pow.iter_mut().zip(&self.mag) {
            *p = m * m;
        }
        // The dB spectrum only feeds the 0–1500 Hz slopes: no log above that.
        for (d, &p) in self.db[..self.db_bins].iter_mut().zip(&self.pow) {
            // openSMILE's log spectrum: 10·log10 of the power, floored at (1e-7)² = -140 dB.
            *d = if p <= 1e-14 { -140.0 } else { 10.0 * p.log10() };
        }
        let bh = self.bin_hz;
        let e = &mut out.egemaps;
        e[0] = self.loud.compute(&self.pow);
        e[1] = -alpha_ratio(&self.pow, bh, (ALPHA_LO, 1000.0), (1000.0, 5000.0));
        e[2] = hammarberg_index(&self.pow, bh, (0.0, 2000.0), (2000.0, 5000.0));
        e[3] = opensmile_band_slope(&self.db, bh, 0.0, 500.0);
        e[4] = opensmile_band_slope(&self.db, bh, 500.0, 1500.0);
        e[5] = self.flux.compute(&self.mag).sqrt();
        self.mel26.apply(&self.pow, &mut self.bands26);
        let mut c4 = [0.0f32; 4];
        self.mfcc4.compute(&self.bands26, &mut c4);
        e[6..10].copy_from_slice(&c4);
        if self.lld_only {
            return;
        }
        self.mfcc26.compute(&self.bands26, &mut out.mfcc);
        self.mel27.apply(&self.pow, &mut self.bands27);
        for (o, &b) in out.log_mel.iter_mut().zip(&self.bands27) {
            *o = b.max(1e-10).ln();
        }
    }
}

/// openSMILE's `_sma3`: 3-frame centred moving average; edge frames average what exists.
pub fn sma3(x: &[f32]) -> Vec<f32> {
    let n = x.len();
    (0..n)
        .map(|i| {
            let lo = i.saturating_sub(1);
            let hi = (i + 1).min(n - 1);
            x[lo..=hi].iter().sum::<f32>() / (hi - lo + 1) as f32
        })
        .collect()
}

/// A feature set of [`compute_features`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FeatureSet {
    /// 26 MFCCs `mfcc0..mfcc25` (20 ms Hamming, HTK mel 26 bands, lifter 22; not smoothed).
    Mfcc,
    /// 27 log-mel bands `logMel0..logMel26` (20 ms Hamming, 20–8000 Hz, natural log).
    Mel,
    /// Praat autocorrelation F0 (`to_pitch_ac` defaults, 75–600 Hz), 0 = unvoiced.
    F0,
    /// The eGeMAPS spectral LLDs ([`EGEMAPS_SPECTRAL_COLUMNS`]).
    Spectral,
    /// All 25 eGeMAPSv02 LLDs in openSMILE's column order: the spectral ones plus the voice
    /// ones of [`crate::dsp::voice::voice_lld`] (at the input rate, as openSMILE).
    Egemaps,
    /// The 18 GeMAPSv01b LLDs in openSMILE's column order.
    Gemaps,
}

/// GeMAPSv01b's columns (a subset of eGeMAPSv02's), in openSMILE's order.
pub const GEMAPS_COLUMNS: [&str; 18] = [
    "Loudness_sma3",
    "alphaRatio_sma3",
    "hammarbergIndex_sma3",
    "slope0-500_sma3",
    "slope500-1500_sma3",
    "F0semitoneFrom27.5Hz_sma3nz",
    "jitterLocal_sma3nz",
    "shimmerLocaldB_sma3nz",
    "HNRdBACF_sma3nz",
    "logRelF0-H1-H2_sma3nz",
    "logRelF0-H1-A3_sma3nz",
    "F1frequency_sma3nz",
    "F1bandwidth_sma3nz",
    "F1amplitudeLogRelF0_sma3nz",
    "F2frequency_sma3nz",
    "F2amplitudeLogRelF0_sma3nz",
    "F3frequency_sma3nz",
    "F3amplitudeLogRelF0_sma3nz",
];

impl std::str::FromStr for FeatureSet {
    type Err = FeatureError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "mfcc" => Ok(Self::Mfcc),
            "mel" | "logmel" => Ok(Self::Mel),
            "f0" | "pitch" | "praat" => Ok(Self::F0),
            "spectral" | "egemaps-spectral" => Ok(Self::Spectral),
            "egemaps" | "egemapsv02" => Ok(Self::Egemaps),
            "gemaps" | "gemapsv01b" => Ok(Self::Gemaps),
            _ => Err(FeatureError::UnknownSet(s.to_string())),
        }
    }
}

/// A table of features: one row per frame, `time_column` first.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FeatureTable {
    /// Name of the time column (`frameTime` = frame start, or `time` = frame centre for an
    /// F0-only table, as Praat writes it).
    pub time_column: String,
    /// Feature column names.
    pub columns: Vec<String>,
    /// Row times in seconds.
    pub times: Vec<f64>,
    /// Row-major values, `times.len() × columns.len()`.
    pub values: Vec<f32>,
}

impl FeatureTable {
    /// Column `name` as a vector, if present.
    pub fn column(&self, name: &str) -> Option<Vec<f32>> {
        let c = self.columns.iter().position(|n| n == name)?;
        let w = self.columns.len();
        Some(self.values.chunks(w).map(|r| r[c]).collect())
    }

    /// Writes the table as CSV (header, then `%.6g`-like values).
    pub fn write_csv<W: Write>(&self, mut w: W) -> std::io::Result<()> {
        write!(w, "{}", self.time_column)?;
        for c in &self.columns {
            write!(w, ",{c}")?;
        }
        writeln!(w)?;
        let nc = self.columns.len();
        for (i, t) in self.times.iter().enumerate() {
            write!(w, "{}", fmt_g(*t))?;
            for v in &self.values[i * nc..(i + 1) * nc] {
                write!(w, ",{}", fmt_g(*v as f64))?;
            }
            writeln!(w)?;
        }
        Ok(())
    }
}

fn fmt_g(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return if v.is_finite() { "0".into() } else { format!("{v}") };
    }
    let s = format!("{:.6}", v);
    let s = if v.abs() >= 1e-4 { s } else { format!("{v:.6e}") };
    if s.contains('.') && !s.contains('e') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// Computes the requested feature sets for a whole signal (`samples` in [-1, 1] at
/// `sample_rate`). Rows are 10 ms frames starting at 0 (`frameTime` = frame start) for as
/// many complete 20 ms frames as fit. The F0 column (`F0_praat`) takes Praat's frame whose
/// centre is nearest the row's 20 ms frame centre. An F0-only request returns Praat's own
/// frame grid with columns `time` (frame centre) and `f0_hz`, like `praat_f0.py`.
pub fn compute_features(samples: &[f32], sample_rate: f64, sets: &[FeatureSet]) -> Result<FeatureTable, FeatureError> {
    let want = |s: FeatureSet| sets.contains(&s);
    let pitch = if want(FeatureSet::F0) {
        let mut p = PraatPitch::new(sample_rate, PraatPitchConfig::default())
            .map_err(|e| FeatureError::Pitch(e.to_string()))?;
        Some(p.compute(samples))
    } else {
        None
    };
    if let (Some(tr), true) = (&pitch, sets.iter().all(|&s| s == FeatureSet::F0)) {
        return Ok(FeatureTable {
            time_column: "time".into(),
            columns: vec!["f0_hz".into()],
            times: tr.times.clone(),
            values: tr.f0.iter().map(|&v| v as f32).collect(),
        });
    }
    let mut fe = SpectralFrontEnd::new(sample_rate)?;
    let (fl, hop) = (fe.frame_len(), fe.hop());
    let n = crate::dsp::window::frame_count(samples.len(), fl, hop);
    let mut columns: Vec<String> = Vec::new();
    let full: Option<Vec<&str>> = if want(FeatureSet::Egemaps) {
        Some(EGEMAPS_SPECTRAL_COLUMNS.iter().chain(VOICE_COLUMNS.iter()).copied().collect())
    } else if want(FeatureSet::Gemaps) {
        Some(GEMAPS_COLUMNS.to_vec())
    } else {
        None
    };
    let voice = if full.is_some() {
        Some(voice_lld_at(samples, sample_rate).ok_or(FeatureError::VoiceRate(sample_rate))?)
    } else {
        None
    };
    let n_full = full.as_ref().map_or(0, |f| f.len());
    if let Some(f) = &full {
        columns.extend(f.iter().map(|s| s.to_string()));
    }
    let spectral = want(FeatureSet::Spectral) && full.is_none();
    if spectral {
        columns.extend(EGEMAPS_SPECTRAL_COLUMNS.iter().map(|s| s.to_string()));
    }
    if want(FeatureSet::Mfcc) {
        columns.extend((0..N_MFCC).map(|i| format!("mfcc{i}")));
    }
    if want(FeatureSet::Mel) {
        columns.extend((0..N_LOG_MEL).map(|i| format!("logMel{i}")));
    }
    if pitch.is_some() {
        columns.push("F0_praat".into());
    }
    let nc = columns.len();
    let mut values = vec![0.0f32; n * nc];
    let mut eg: Vec<[f32; 10]> = Vec::with_capacity(n);
    let mut fr = SpectralFrame::default();
    for t in 0..n {
        let mut c = 0;
        let s = t * hop;
        fe.process(&samples[s..(s + fl).min(samples.len())], &mut fr);
        let row = &mut values[t * nc..(t + 1) * nc];
        eg.push(fr.egemaps);
        c += n_full;
        if spectral {
            c += 10;
        }
        if want(FeatureSet::Mfcc) {
            row[c..c + N_MFCC].copy_from_slice(&fr.mfcc);
            c += N_MFCC;
        }
        if want(FeatureSet::Mel) {
            row[c..c + N_LOG_MEL].copy_from_slice(&fr.log_mel);
            c += N_LOG_MEL;
        }
        if let Some(tr) = &pitch {
            let centre = (t * hop) as f64 / sample_rate + 0.5 * fl as f64 / sample_rate;
            row[c] = nearest(&tr.times, &tr.f0, centre) as f32;
        }
    }
    // Smoothed spectral columns and the voice columns, by name.
    let smoothed: Vec<Vec<f32>> = (0..10).map(|j| sma3(&eg.iter().map(|r| r[j]).collect::<Vec<_>>())).collect();
    for (ci, name) in columns.iter().enumerate() {
        if let Some(j) = EGEMAPS_SPECTRAL_COLUMNS.iter().position(|c| c == name) {
            for t in 0..n {
                values[t * nc + ci] = smoothed[j][t];
            }
        } else if let Some(v) = &voice {
            if let Some((_, col)) = v.columns().into_iter().find(|(c, _)| c == name) {
                for t in 0..n {
                    values[t * nc + ci] = col.get(t).copied().unwrap_or(0.0);
                }
            }
        }
    }
    let times = (0..n).map(|t| (t * hop) as f64 / sample_rate).collect();
    Ok(FeatureTable { time_column: "frameTime".into(), columns, times, values })
}

fn nearest(times: &[f64], vals: &[f64], t: f64) -> f64 {
    if times.is_empty() {
        return 0.0;
    }
    let i = times.partition_point(|&x| x < t);
    let cand = [i.saturating_sub(1), i.min(times.len() - 1)];
    let best = cand.into_iter().min_by(|&a, &b| (times[a] - t).abs().total_cmp(&(times[b] - t).abs())).unwrap_or(0);
    if (times[best] - t).abs() <= 0.0051 {
        vals[best]
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_shapes_and_csv() {
        let sr = 16000.0;
        let x: Vec<f32> = (0..16000).map(|i| (i as f32 * 0.07).sin() * 0.3).collect();
        let t = compute_features(&x, sr, &[FeatureSet::Spectral, FeatureSet::Mfcc, FeatureSet::Mel, FeatureSet::F0])
            .unwrap();
        assert_eq!(t.columns.len(), 10 + 26 + 27 + 1);
        assert_eq!(t.times.len(), 99);
        assert_eq!(t.values.len(), 99 * t.columns.len());
        assert!(t.values.iter().all(|v| v.is_finite()));
        let mut buf = Vec::new();
        t.write_csv(&mut buf).unwrap();
        let s = String::from_utf8(buf).unwrap();
        assert!(s.starts_with("frameTime,Loudness_sma3,alphaRatio_sma3"));
        assert_eq!(s.lines().count(), 100);
        let f0 = compute_features(&x, sr, &[FeatureSet::F0]).unwrap();
        assert_eq!(f0.time_column, "time");
        // 0.07 rad/sample = 178 Hz
        let v: Vec<f32> = f0.values.iter().copied().filter(|&v| v > 0.0).collect();
        assert!(!v.is_empty() && v.iter().all(|&f| (f - 178.25).abs() < 2.0), "{:?}", &v[..v.len().min(5)]);
    }

    #[test]
    fn full_sets_have_opensmile_columns() {
        let x: Vec<f32> = (0..16000).map(|i| (i as f32 * 0.07).sin() * 0.3).collect();
        let e = compute_features(&x, 16000.0, &[FeatureSet::Egemaps]).unwrap();
        assert_eq!(e.columns.len(), 25);
        assert_eq!(e.columns[10], "F0semitoneFrom27.5Hz_sma3nz");
        let g = compute_features(&x, 16000.0, &[FeatureSet::Gemaps]).unwrap();
        assert_eq!(g.columns, GEMAPS_COLUMNS.iter().map(|s| s.to_string()).collect::<Vec<_>>());
        assert!(g.values.iter().all(|v| v.is_finite()));
        assert!(compute_features(&x, 4000.0, &[FeatureSet::Gemaps]).is_err());
        let native = compute_features(&vec![0.1f32; 48000], 48000.0, &[FeatureSet::Gemaps]).unwrap();
        assert_eq!(native.columns.len(), g.columns.len());
    }

    #[test]
    fn sma3_edges() {
        assert_eq!(sma3(&[1.0, 2.0, 3.0, 4.0]), vec![1.5, 2.0, 3.0, 3.5]);
        assert!(sma3(&[]).is_empty());
    }

    #[test]
    fn rejects_bad_rate() {
        assert!(SpectralFrontEnd::new(0.0).is_err());
        assert!("nope".parse::<FeatureSet>().is_err());
    }
}
