//! Loading takes and speech into the form the measures work on.

use std::path::{Path, PathBuf};

use ggflow_audio::{decode_file_mono, ANALYSIS_RATE};
use ggflow_motion::bvh::plausible_fps;
use ggflow_motion::skeleton::{detect, RolePositions, SkeletonMap, MIN_DETECT_SCORE};
use ggflow_motion::{Bvh, MotionError};

use crate::error::EvalError;

/// Fewest frames a take may have: two velocity samples per wrist.
pub const MIN_FRAMES: usize = 3;

/// A take reduced to what the measures need: wrist (and hips) tracks in metres, file axes.
#[derive(Debug, Clone)]
pub struct Motion {
    /// Where it came from (the path, or a name given by the caller); used in errors.
    pub source: PathBuf,
    /// Name of the skeleton map that recognised it.
    pub skeleton: String,
    pub fps: f64,
    pub num_frames: usize,
    /// World wrist positions, metres, one per frame.
    pub left_wrist: Vec<[f64; 3]>,
    pub right_wrist: Vec<[f64; 3]>,
    /// World hips positions, metres; `None` when the map has no hips joint in this file.
    pub hips: Option<Vec<[f64; 3]>>,
    /// World positions (metres) of the arm joints the map finds: shoulders, elbows and wrists,
    /// left then right; the group the kinematic measures call "arms".
    pub arms: Vec<Vec<[f64; 3]>>,
    /// World positions of the spine, neck and head joints the map finds ("torso and head").
    pub torso_head: Vec<Vec<[f64; 3]>>,
}

impl Motion {
    /// Read and check a BVH file (skeleton detected among the builtin maps).
    pub fn read(path: &Path) -> Result<Motion, EvalError> {
        Motion::read_with_maps(path, &SkeletonMap::builtin())
    }

    /// [`Motion::read`] with the skeleton detected among `maps`.
    pub fn read_with_maps(path: &Path, maps: &[SkeletonMap]) -> Result<Motion, EvalError> {
        let bytes = std::fs::read(path).map_err(|source| EvalError::Io { file: path.to_path_buf(), source })?;
        let text = String::from_utf8(bytes)
            .map_err(|_| EvalError::NotBvh { file: path.to_path_buf(), reason: "binary data, not text".into() })?;
        Motion::parse_with_maps(&text, path, maps)
    }

    /// Parse BVH text; `source` names it in errors.
    pub fn parse(text: &str, source: &Path) -> Result<Motion, EvalError> {
        Motion::parse_with_maps(text, source, &SkeletonMap::builtin())
    }

    /// [`Motion::parse`] with the skeleton detected among `maps`.
    pub fn parse_with_maps(text: &str, source: &Path, maps: &[SkeletonMap]) -> Result<Motion, EvalError> {
        // Checked here so that a random text file gets "not a BVH file" rather than a
        // syntax error about its first word.
        let body = text.strip_prefix('\u{feff}').unwrap_or(text).trim_start();
        if !body.starts_with("HIERARCHY") {
            let first: String = body.lines().next().unwrap_or("").chars().take(40).collect();
            return Err(EvalError::NotBvh {
                file: source.to_path_buf(),
                reason: format!("it does not start with HIERARCHY (starts with {first:?})"),
            });
        }
        let name = source.display().to_string();
        let bvh = Bvh::parse(text, &name).map_err(|e| EvalError::Bvh { file: source.to_path_buf(), source: e })?;
        Motion::from_bvh(&bvh, source, maps)
    }

    /// From a parsed BVH, with the skeleton detected among `maps`.
    pub fn from_bvh(bvh: &Bvh, source: &Path, maps: &[SkeletonMap]) -> Result<Motion, EvalError> {
        let file = || source.to_path_buf();
        let fps = bvh.fps();
        if !plausible_fps(fps) {
            return Err(EvalError::FrameRate { file: file(), fps, frame_time: bvh.frame_time });
        }
        if bvh.num_frames < MIN_FRAMES {
            return Err(EvalError::TooShort {
                file: file(),
                found: format!("{} frames", bvh.num_frames),
                needed: format!("{MIN_FRAMES} frames"),
            });
        }
        let (map, skel) = detect(bvh, maps).map_err(|e| match e {
            MotionError::UnknownSkeleton { best, score, .. } => {
                EvalError::UnknownSkeleton { file: file(), best, score, min: MIN_DETECT_SCORE }
            }
            other => EvalError::Bvh { file: file(), source: other },
        })?;
        let (roles, _units) = RolePositions::from_bvh(bvh, &skel, map.units).map_err(|e| match e {
            MotionError::UnknownUnits { height, .. } => EvalError::Units { file: file(), height },
            other => EvalError::Bvh { file: file(), source: other },
        })?;
        let RolePositions { hips, spine, neck, head, left, right, num_frames, .. } = roles;
        let arms: Vec<Vec<[f64; 3]>> = [&left, &right]
            .into_iter()
            .flat_map(|side| [side.shoulder.clone(), side.elbow.clone(), side.wrist.clone()])
            .flatten()
            .collect();
        let torso_head: Vec<Vec<[f64; 3]>> = [spine, neck, head].into_iter().flatten().collect();
        let (left_wrist, right_wrist) = match (left.wrist, right.wrist) {
            (Some(l), Some(r)) => (l, r),
            (l, r) => {
                let mut missing = Vec::new();
                if l.is_none() {
                    missing.push("left.wrist".to_string());
                }
                if r.is_none() {
                    missing.push("right.wrist".to_string());
                }
                return Err(EvalError::MissingWrists { file: file(), map: map.name.clone(), missing });
            }
        };
        let m = Motion {
            source: file(),
            skeleton: map.name.clone(),
            fps,
            num_frames,
            left_wrist,
            right_wrist,
            hips,
            arms,
            torso_head,
        };
        m.validate()?;
        Ok(m)
    }

    /// Checks what every measure relies on, for takes built by hand as well as read: a
    /// plausible frame rate, at least [`MIN_FRAMES`] frames, one position per frame in every
    /// track, finite positions (parsed values are finite, but FK of absurd values can overflow).
    pub fn validate(&self) -> Result<(), EvalError> {
        let file = || self.source.clone();
        if !plausible_fps(self.fps) {
            return Err(EvalError::FrameRate { file: file(), fps: self.fps, frame_time: 1.0 / self.fps });
        }
        if self.num_frames < MIN_FRAMES {
            return Err(EvalError::TooShort {
                file: file(),
                found: format!("{} frames", self.num_frames),
                needed: format!("{MIN_FRAMES} frames"),
            });
        }
        let tracks = [Some(&self.left_wrist), Some(&self.right_wrist), self.hips.as_ref()];
        for t in tracks.into_iter().flatten().chain(&self.arms).chain(&self.torso_head) {
            if t.len() != self.num_frames {
                return Err(EvalError::TooShort {
                    file: file(),
                    found: format!("a track of {} positions", t.len()),
                    needed: format!("one per frame ({})", self.num_frames),
                });
            }
            if let Some(frame) = t.iter().position(|p| !p.iter().all(|v| v.is_finite())) {
                return Err(EvalError::NonFinite { file: file(), frame });
            }
        }
        Ok(())
    }

    /// Duration in seconds (`frames × frame time`, as [`Bvh::duration`]).
    pub fn duration_s(&self) -> f64 {
        self.num_frames as f64 / self.fps
    }
}

/// Mono speech at a known sample rate.
#[derive(Debug, Clone)]
pub struct Speech {
    pub source: PathBuf,
    pub samples: Vec<f32>,
    pub sample_rate: u32,
}

impl Speech {
    /// Decode a WAV file to mono at 16 kHz, the rate the synthesis graphs analyse pitch at,
    /// so that the speech beats are the ones the synthesis would place gestures on.
    pub fn read(path: &Path) -> Result<Speech, EvalError> {
        let (samples, _info, _warnings) = decode_file_mono(path, ANALYSIS_RATE)
            .map_err(|source| EvalError::Audio { file: path.to_path_buf(), source })?;
        Ok(Speech { source: path.to_path_buf(), samples, sample_rate: ANALYSIS_RATE })
    }

    /// Checks a caller-built `Speech`: a sample rate and finite samples (the decoder already
    /// rejects non-finite ones in files).
    pub fn validate(&self) -> Result<(), EvalError> {
        if self.sample_rate == 0 {
            return Err(EvalError::Pitch { file: self.source.clone(), msg: "sample rate is 0 Hz".into() });
        }
        if let Some(i) = self.samples.iter().position(|v| !v.is_finite()) {
            return Err(EvalError::Pitch { file: self.source.clone(), msg: format!("sample {i} is not finite") });
        }
        Ok(())
    }

    pub fn duration_s(&self) -> f64 {
        if self.sample_rate == 0 {
            return 0.0;
        }
        self.samples.len() as f64 / f64::from(self.sample_rate)
    }
}
