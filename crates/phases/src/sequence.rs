//! Joint trajectories ([`Sequence`]) and per-frame phase labels ([`LabelledSequence`]).

use crate::error::{PhasesError, Result};
use crate::phase::Phase;
use ggflow_motion::skeleton::{ArmTracks, RolePositions};
use ggflow_motion::Bvh;
use std::path::Path;

/// Positions of a set of joints over time. Positions should be body-relative (e.g. minus the
/// hips or spine); units are free (the model normalises its features).
#[derive(Debug, Clone, PartialEq)]
pub struct Sequence {
    pub name: String,
    /// Frame times in seconds, strictly increasing (need not be uniform).
    pub times: Vec<f64>,
    pub joint_names: Vec<String>,
    /// Frame-major: `positions[frame * num_joints + joint]`.
    pub positions: Vec<[f32; 3]>,
}

impl Sequence {
    /// A uniformly sampled sequence (frame `i` at `i / fps`).
    pub fn uniform(name: &str, fps: f64, joint_names: Vec<String>, positions: Vec<[f32; 3]>) -> Result<Sequence> {
        if !(fps > 0.0 && fps.is_finite()) {
            return Err(PhasesError::Invalid(format!("{name}: fps {fps} is not positive")));
        }
        let nj = joint_names.len().max(1);
        let n = positions.len() / nj;
        let s = Sequence { name: name.into(), times: (0..n).map(|i| i as f64 / fps).collect(), joint_names, positions };
        s.validate()?;
        Ok(s)
    }

    pub fn num_frames(&self) -> usize {
        self.times.len()
    }
    pub fn num_joints(&self) -> usize {
        self.joint_names.len()
    }
    pub fn duration(&self) -> f64 {
        match (self.times.first(), self.times.last()) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        }
    }
    pub fn get(&self, frame: usize, joint: usize) -> [f32; 3] {
        self.positions[frame * self.num_joints() + joint]
    }

    /// Checks shapes, finiteness and increasing times.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(PhasesError::Invalid(format!("sequence {}: {m}", self.name)));
        if self.joint_names.is_empty() {
            return bad("no joints".into());
        }
        if self.positions.len() != self.times.len() * self.num_joints() {
            return bad(format!(
                "{} positions for {} frames × {} joints",
                self.positions.len(),
                self.times.len(),
                self.num_joints()
            ));
        }
        if self.times.iter().any(|t| !t.is_finite()) || self.times.windows(2).any(|w| w[1] <= w[0]) {
            return bad("frame times are not strictly increasing".into());
        }
        if self.positions.iter().any(|p| p.iter().any(|v| !v.is_finite())) {
            return bad("non-finite position".into());
        }
        Ok(())
    }

    /// Linear resampling onto a uniform grid at `fps`, from the first frame's time through the
    /// last. Returns the new sequence (times start at the original first time).
    pub fn resample(&self, fps: f64) -> Sequence {
        let nj = self.num_joints();
        // tolerate inconsistent public fields: use the frames both vectors cover
        let n = self.num_frames().min(self.positions.len() / nj.max(1));
        if n == 0 || nj == 0 || !(fps > 0.0 && fps.is_finite()) {
            return Sequence { times: vec![], positions: vec![], ..self.clone() };
        }
        let t0 = self.times[0];
        let m = (((self.times[n - 1] - t0) * fps + 1e-9).floor().max(0.0) as usize) + 1;
        let mut times = Vec::with_capacity(m);
        let mut pos = Vec::with_capacity(m * nj);
        let mut k = 0usize;
        for i in 0..m {
            let t = t0 + i as f64 / fps;
            while k + 1 < n && self.times[k + 1] <= t {
                k += 1;
            }
            let (a, b) = if k + 1 < n { (k, k + 1) } else { (k, k) };
            let w = if b > a {
                ((t - self.times[a]) / (self.times[b] - self.times[a])).clamp(0.0, 1.0) as f32
            } else {
                0.0
            };
            for j in 0..nj {
                let pa = self.get(a, j);
                let pb = self.get(b, j);
                pos.push([pa[0] + w * (pb[0] - pa[0]), pa[1] + w * (pb[1] - pa[1]), pa[2] + w * (pb[2] - pa[2])]);
            }
            times.push(t);
        }
        Sequence { name: self.name.clone(), times, joint_names: self.joint_names.clone(), positions: pos }
    }

    /// Index of the frame nearest to time `t` (frames sorted by time).
    pub fn nearest_frame(&self, t: f64) -> usize {
        let n = self.times.len();
        if n == 0 {
            return 0;
        }
        let i = self.times.partition_point(|&x| x < t);
        if i == 0 {
            0
        } else if i >= n {
            n - 1
        } else if (self.times[i] - t) < (t - self.times[i - 1]) {
            i
        } else {
            i - 1
        }
    }

    /// The thesis' 16 arm joints (both sides: shoulder, elbow, wrist, thumb, index, middle,
    /// ring, pinky tips) from role positions, relative to the hips where known. Roles the
    /// skeleton lacks are left out (see `joint_names`); wrists are required.
    pub fn from_role_positions(rp: &RolePositions, name: &str) -> Result<Sequence> {
        let n = rp.num_frames;
        let mut names: Vec<String> = Vec::new();
        let mut tracks: Vec<&Vec<[f64; 3]>> = Vec::new();
        for (side, arm) in [("left", &rp.left), ("right", &rp.right)] {
            let ArmTracks { shoulder, elbow, wrist, thumb_tip, fingertips, .. } = arm;
            if wrist.is_none() {
                return Err(PhasesError::Invalid(format!("{name}: no {side} wrist in the skeleton")));
            }
            for (role, t) in [("shoulder", shoulder), ("elbow", elbow), ("wrist", wrist), ("thumb_tip", thumb_tip)] {
                if let Some(t) = t {
                    names.push(format!("{side}_{role}"));
                    tracks.push(t);
                }
            }
            if let Some(f) = fingertips {
                for (role, t) in ["index_tip", "middle_tip", "ring_tip", "pinky_tip"].iter().zip(f.iter()) {
                    names.push(format!("{side}_{role}"));
                    tracks.push(t);
                }
            }
        }
        let mut positions = Vec::with_capacity(n * tracks.len());
        for f in 0..n {
            let o = rp.hips.as_ref().and_then(|h| h.get(f)).copied().unwrap_or([0.0; 3]);
            for t in &tracks {
                let p = t.get(f).copied().unwrap_or(o);
                positions.push([(p[0] - o[0]) as f32, (p[1] - o[1]) as f32, (p[2] - o[2]) as f32]);
            }
        }
        Sequence::uniform(name, rp.fps, names, positions)
    }

    /// Reads a BVH, detects its skeleton among ggflow-motion's built-in maps, and takes the arm
    /// joints via [`Sequence::from_role_positions`] (metres, hips-relative).
    pub fn from_bvh(path: impl AsRef<Path>) -> Result<Sequence> {
        Sequence::from_bvh_with_maps(path, &ggflow_motion::skeleton::SkeletonMap::builtin())
    }

    /// [`Sequence::from_bvh`] with the skeleton detected among `maps` (e.g. one map of the
    /// user's own, [`ggflow_motion::skeleton::SkeletonMap::load`]).
    pub fn from_bvh_with_maps(
        path: impl AsRef<Path>,
        maps: &[ggflow_motion::skeleton::SkeletonMap],
    ) -> Result<Sequence> {
        let path = path.as_ref();
        let bvh = Bvh::read(path)?;
        let (map, skel) = ggflow_motion::skeleton::detect(&bvh, maps)?;
        let (rp, _) = RolePositions::from_bvh(&bvh, &skel, map.units)?;
        let name = path.file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_default();
        Sequence::from_role_positions(&rp, &name)
    }
}

/// A sequence with one phase label per frame.
#[derive(Debug, Clone, PartialEq)]
pub struct LabelledSequence {
    pub seq: Sequence,
    pub labels: Vec<Phase>,
}

impl LabelledSequence {
    pub fn new(seq: Sequence, labels: Vec<Phase>) -> Result<LabelledSequence> {
        seq.validate()?;
        if labels.len() != seq.num_frames() {
            return Err(PhasesError::Invalid(format!(
                "sequence {}: {} labels for {} frames",
                seq.name,
                labels.len(),
                seq.num_frames()
            )));
        }
        Ok(LabelledSequence { seq, labels })
    }

    /// Resampled to `fps` (positions linearly, labels nearest in time).
    pub fn resample(&self, fps: f64) -> LabelledSequence {
        let seq = self.seq.resample(fps);
        let labels = seq
            .times
            .iter()
            .map(|&t| self.labels.get(self.seq.nearest_frame(t)).copied().unwrap_or(Phase::None))
            .collect();
        LabelledSequence { seq, labels }
    }

    /// Concatenation in time of several sequences with the same joints (gaps of one frame).
    pub fn concat(parts: &[LabelledSequence], name: &str) -> Result<LabelledSequence> {
        let Some(first) = parts.first() else {
            return Err(PhasesError::Invalid("concat of no sequences".into()));
        };
        let mut out = Sequence {
            name: name.into(),
            times: vec![],
            joint_names: first.seq.joint_names.clone(),
            positions: vec![],
        };
        let mut labels = Vec::new();
        let mut offset = 0.0;
        for p in parts {
            if p.seq.joint_names != out.joint_names {
                return Err(PhasesError::Invalid(format!("concat: {} has other joints", p.seq.name)));
            }
            let t0 = p.seq.times.first().copied().unwrap_or(0.0);
            out.times.extend(p.seq.times.iter().map(|t| t - t0 + offset));
            out.positions.extend_from_slice(&p.seq.positions);
            labels.extend_from_slice(&p.labels);
            offset = out.times.last().copied().unwrap_or(0.0) + 1.0 / 30.0;
        }
        LabelledSequence::new(out, labels)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resample_linear() {
        let s = Sequence {
            name: "s".into(),
            times: vec![0.0, 0.1, 0.3],
            joint_names: vec!["j".into()],
            positions: vec![[0.0; 3], [1.0, 0.0, 0.0], [3.0, 0.0, 0.0]],
        };
        let r = s.resample(20.0);
        assert_eq!(r.num_frames(), 7);
        for (i, p) in r.positions.iter().enumerate() {
            assert!((p[0] - i as f32 * 0.5).abs() < 1e-5, "{i}: {p:?}");
        }
        assert!(Sequence { times: vec![0.0, 0.0, 0.1], ..s.clone() }.validate().is_err());
        assert!(LabelledSequence::new(s, vec![Phase::None]).is_err());
    }
}
