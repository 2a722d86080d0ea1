//! Training examples: one per database stroke, the LLD frames over the stroke ±context and
//! the stroke's twelve normalised parameter values.

use crate::error::{ModelError, Result};
use ggflow_features::dsp::gemaps::{compute_features, FeatureSet};
use ggflow_motion::db::Database;
use ggflow_motion::params::{Side, PARAM_NAMES};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Frame step of the low-level descriptors (openSMILE's 10 ms).
pub const FRAME_S: f64 = 0.01;

/// Number of model outputs: six parameters ([`PARAM_NAMES`]) for the left hand, then six
/// for the right hand.
pub const OUTPUTS: usize = 12;

/// Name of output slot `k` (`left.velocity` … `right.hand_opening`).
pub fn slot_name(k: usize) -> String {
    let hand = if k < 6 { "left" } else { "right" };
    format!("{hand}.{}", PARAM_NAMES[k % 6])
}

/// The side and parameter index of output slot `k` (< [`OUTPUTS`]).
pub fn slot_side(k: usize) -> (Side, usize) {
    (if k < 6 { Side::Left } else { Side::Right }, k % 6)
}

/// Which openSMILE LLD set [`training_set_from_db`] computes from the WAVs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum LldSet {
    /// GeMAPSv01b, 18 columns (`ggflow features IN.wav --set gemaps`).
    #[default]
    Gemaps,
    /// eGeMAPSv02, 25 columns (a superset of GeMAPS).
    Egemaps,
}

/// How stroke windows are cut.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct WindowOptions {
    pub set: LldSet,
    /// Speech context before and after the stroke (thesis: 1 s).
    pub context_s: f64,
    /// Longest window; longer ones keep their first `max_window_s` (thesis: 5.5 s, the
    /// longest stroke plus context in its data, so the crop never triggered there).
    pub max_window_s: f64,
    /// Largest accepted difference between a WAV's duration and its take's motion duration:
    /// a larger one almost always means the wrong WAV was paired with the take.
    pub max_duration_mismatch_s: f64,
}

impl Default for WindowOptions {
    fn default() -> Self {
        WindowOptions { set: LldSet::Gemaps, context_s: 1.0, max_window_s: 5.5, max_duration_mismatch_s: 0.5 }
    }
}

impl WindowOptions {
    /// The longest window in frames.
    pub fn max_frames(&self) -> usize {
        (self.max_window_s / FRAME_S).round().max(1.0) as usize
    }
    fn validate(&self) -> Result<()> {
        let ok = |v: f64| v.is_finite() && v >= 0.0;
        let valid = ok(self.context_s)
            && ok(self.max_duration_mismatch_s)
            && self.max_window_s.is_finite()
            && self.max_window_s >= FRAME_S;
        if !valid {
            return Err(ModelError::Invalid(format!(
                "window options: context_s {}, max_window_s {}, max_duration_mismatch_s {} must be finite and non-negative (max_window_s ≥ 10 ms)",
                self.context_s, self.max_window_s, self.max_duration_mismatch_s
            )));
        }
        Ok(())
    }
}

/// One stroke: its feature window and targets.
#[derive(Debug, Clone, PartialEq)]
pub struct Example {
    /// Raw LLD values, row-major `frames × TrainingSet::columns.len()`, 10 ms apart, from
    /// stroke start − context to stroke end + context (clipped to the audio).
    pub frames: Vec<f32>,
    /// The twelve parameters ([`slot_name`] order), normalised 0–1 by the database ranges;
    /// NaN where the stroke has no value.
    pub targets: [f32; OUTPUTS],
    /// Stroke duration (s), for the length-only baseline.
    pub duration_s: f64,
    /// Take index (in the database the set was built from): the unit of a take-level split.
    pub take: usize,
}

impl Example {
    /// Number of frames given the column count.
    pub fn num_frames(&self, columns: usize) -> usize {
        self.frames.len() / columns.max(1)
    }
}

/// Examples sharing one column layout.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainingSet {
    /// LLD column names (openSMILE names), the layout of every example's frames.
    pub columns: Vec<String>,
    /// Longest window in frames (5.5 s = 550); longer examples are cropped to it.
    pub max_frames: usize,
    /// Normalisation range (min, max) per output slot, in the parameter's units; stored in
    /// the model so predictions can be turned back into units.
    pub ranges: [Option<(f64, f64)>; OUTPUTS],
    pub examples: Vec<Example>,
}

impl TrainingSet {
    pub fn new(columns: Vec<String>, max_frames: usize, ranges: [Option<(f64, f64)>; OUTPUTS]) -> TrainingSet {
        TrainingSet { columns, max_frames, ranges, examples: Vec::new() }
    }
    pub fn len(&self) -> usize {
        self.examples.len()
    }
    pub fn is_empty(&self) -> bool {
        self.examples.is_empty()
    }

    /// Adds an example after checking it against the layout.
    pub fn push(&mut self, ex: Example) -> Result<()> {
        self.check(self.examples.len(), &ex)?;
        self.examples.push(ex);
        Ok(())
    }

    fn check(&self, i: usize, ex: &Example) -> Result<()> {
        let nc = self.columns.len();
        if nc == 0 {
            return Err(ModelError::Invalid("training set has no feature columns".into()));
        }
        if ex.frames.is_empty() || ex.frames.len().checked_rem(nc) != Some(0) {
            return Err(ModelError::Invalid(format!(
                "example {i} (take {}): {} values are not a positive multiple of {nc} columns",
                ex.take,
                ex.frames.len()
            )));
        }
        if let Some(j) = ex.frames.iter().position(|v| !v.is_finite()) {
            return Err(ModelError::Invalid(format!(
                "example {i} (take {}): non-finite value in frame {}, column {}",
                ex.take,
                j / nc,
                self.columns[j % nc]
            )));
        }
        if let Some(k) = ex.targets.iter().position(|t| !t.is_nan() && !(0.0..=1.0).contains(t)) {
            return Err(ModelError::Invalid(format!(
                "example {i} (take {}): target {} = {} is outside 0..1 (NaN marks a missing value)",
                ex.take,
                slot_name(k),
                ex.targets[k]
            )));
        }
        if !(ex.duration_s.is_finite() && ex.duration_s > 0.0) {
            return Err(ModelError::Invalid(format!(
                "example {i} (take {}): stroke duration {} s",
                ex.take, ex.duration_s
            )));
        }
        Ok(())
    }

    /// Checks every example (for sets assembled by hand through the public fields).
    pub fn validate(&self) -> Result<()> {
        if self.max_frames == 0 {
            return Err(ModelError::Invalid("training set max_frames is 0".into()));
        }
        for (i, ex) in self.examples.iter().enumerate() {
            self.check(i, ex)?;
        }
        Ok(())
    }
}

/// Builds the training set of `db`'s strokes whose takes are paired with a WAV in `wavs`
/// (`(take index in db, path)`). Each WAV is decoded at 16 kHz and its LLDs computed
/// in-process ([`compute_features`], the computation behind `ggflow features IN.wav --set
/// gemaps`); each stroke's window is cut by [`Database::stroke_time`] (take fps) and its
/// targets normalised by [`Database::normalize`].
pub fn training_set_from_db(db: &Database, wavs: &[(usize, PathBuf)], opts: &WindowOptions) -> Result<TrainingSet> {
    opts.validate()?;
    let max_frames = opts.max_frames();
    let mut ranges = [None; OUTPUTS];
    for (k, r) in ranges.iter_mut().enumerate() {
        let (side, p) = slot_side(k);
        *r = db.range(side, p);
    }
    let set = match opts.set {
        LldSet::Gemaps => FeatureSet::Gemaps,
        LldSet::Egemaps => FeatureSet::Egemaps,
    };
    let mut out: Option<TrainingSet> = None;
    for (take, path) in wavs {
        let take = *take;
        let file = path.display().to_string();
        let info = db.takes().get(take).ok_or_else(|| ModelError::Take {
            take,
            name: file.clone(),
            msg: format!("no such take: the database has {} takes", db.takes().len()),
        })?;
        let terr = |msg: String| ModelError::Take { take, name: info.name.clone(), msg };
        let (samples, _, _) =
            ggflow_audio::decode_file_mono(path, 16000).map_err(|source| ModelError::Audio { take, source })?;
        let audio_s = samples.len() as f64 / 16000.0;
        if (audio_s - info.duration_s).abs() > opts.max_duration_mismatch_s {
            return Err(terr(format!(
                "{file} lasts {audio_s:.3} s but the motion lasts {:.3} s (more than {} s apart: is this the take's WAV?)",
                info.duration_s, opts.max_duration_mismatch_s
            )));
        }
        let table = compute_features(&samples, 16000.0, &[set]).map_err(|e| ModelError::Features {
            take,
            file: file.clone(),
            msg: e.to_string(),
        })?;
        let nc = table.columns.len();
        let rows = table.times.len();
        let ts = out.get_or_insert_with(|| TrainingSet::new(table.columns.clone(), max_frames, ranges));
        if ts.columns != table.columns {
            return Err(terr(format!(
                "{file}: columns {:?} differ from the first WAV's {:?}",
                table.columns, ts.columns
            )));
        }
        for sid in db.take_strokes(take) {
            let (start, dur) = db.stroke_time(sid).ok_or_else(|| terr(format!("stroke {sid} has no timing")))?;
            let a = ((start - opts.context_s) / FRAME_S).round().max(0.0) as usize;
            let b = (((start + dur + opts.context_s) / FRAME_S).round().max(0.0) as usize).min(rows);
            if a >= b {
                return Err(terr(format!(
                    "stroke {sid} at {start:.3}–{:.3} s lies outside the {rows} feature frames of {file}",
                    start + dur
                )));
            }
            let b = b.min(a + max_frames);
            let stroke = &db.strokes()[sid];
            let mut targets = [f32::NAN; OUTPUTS];
            for (k, t) in targets.iter_mut().enumerate() {
                let (side, p) = slot_side(k);
                if let Some(v) = stroke.hand(side).to_array()[p].and_then(|v| db.normalize(side, p, v)) {
                    *t = v as f32;
                }
            }
            ts.push(Example { frames: table.values[a * nc..b * nc].to_vec(), targets, duration_s: dur, take })
                .map_err(|e| terr(format!("stroke {sid}: {e}")))?;
        }
    }
    out.ok_or_else(|| ModelError::Invalid("training_set_from_db: no WAVs given".into()))
}
