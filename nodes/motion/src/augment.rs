//! Data augmentation of a take before stroke extraction: left/right mirroring, time warp,
//! spatial scaling. Off by default; what was applied is recorded in the database's take
//! metadata ([`crate::db::Take::augmentation`]).
//!
//! * **Mirror** reflects the take across the body's sagittal plane, assumed to be the file's
//!   `x = 0` plane with X lateral (true of every skeleton map shipped: ZeroEGGS, GENEA,
//!   Mixamo, mocapbank, CMU, Trinity, BEAT face +Z with arms along X in the rest pose). Joints
//!   are paired by name (`Left`↔`Right`, `left`↔`right`, `_l_`↔`_r_`, `l_`/`r_` and `L`/`R`
//!   prefixes); each joint takes its partner's channels with `Xposition`, `Yrotation` and
//!   `Zrotation` negated (S·R·S with S = diag(−1,1,1)), and its partner's OFFSET with x
//!   negated, so the FK of the mirrored take is exactly the reflected FK with the sides
//!   swapped.
//! * **Time warp** multiplies the frame time by `time_warp` (> 1 = slower); no resampling, so
//!   it is lossless. Speeds scale by `1/time_warp`.
//! * **Scale** multiplies every OFFSET and position channel by `scale` (a bigger or smaller
//!   performer); lengths scale by `scale`, angles are unchanged.

use crate::bvh::{Bvh, Channel};
use crate::error::{MotionError, Result};
use serde::{Deserialize, Serialize};

/// Augmentation settings (all off by default).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Augmentation {
    pub mirror: bool,
    pub time_warp: f64,
    pub scale: f64,
}

impl Default for Augmentation {
    fn default() -> Self {
        Augmentation { mirror: false, time_warp: 1.0, scale: 1.0 }
    }
}

impl Augmentation {
    pub fn is_identity(&self) -> bool {
        !self.mirror && self.time_warp == 1.0 && self.scale == 1.0
    }
}

/// Name of the mirror partner of `name`, if it names a side.
pub fn mirror_name(name: &str) -> Option<String> {
    let pairs = [("Left", "Right"), ("left", "right"), ("LEFT", "RIGHT"), ("_l_", "_r_"), ("_L_", "_R_")];
    for (a, b) in pairs {
        if name.contains(a) {
            return Some(name.replacen(a, b, 1));
        }
        if name.contains(b) {
            return Some(name.replacen(b, a, 1));
        }
    }
    // namespace-aware prefixes: "l_", "r_", "L" + uppercase ("LThumb", "LHipJoint")
    let (ns, base) = match name.rfind(':') {
        Some(i) => (&name[..=i], &name[i + 1..]),
        None => ("", name),
    };
    let mut ch = base.chars();
    let (c0, c1) = (ch.next()?, ch.next()?);
    let swap = |c: char| match c {
        'l' => Some('r'),
        'r' => Some('l'),
        'L' => Some('R'),
        'R' => Some('L'),
        _ => None,
    };
    if (c1 == '_' || (c0.is_ascii_uppercase() && c1.is_ascii_uppercase())) && swap(c0).is_some() {
        let s = swap(c0)?;
        return Some(format!("{ns}{s}{}", &base[1..]));
    }
    None
}

/// Apply `aug` to a take.
pub fn apply(bvh: &Bvh, aug: &Augmentation) -> Result<Bvh> {
    if !(aug.time_warp > 0.0 && aug.time_warp.is_finite() && aug.scale > 0.0 && aug.scale.is_finite()) {
        return Err(MotionError::Invalid {
            file: bvh.source.clone(),
            msg: "time_warp and scale must be positive".into(),
        });
    }
    let mut out = bvh.clone();
    out.frame_time *= aug.time_warp;
    if aug.scale != 1.0 {
        for j in &mut out.joints {
            for v in &mut j.offset {
                *v *= aug.scale;
            }
        }
        for (ji, j) in bvh.joints.iter().enumerate() {
            let _ = ji;
            for (k, c) in j.channels.iter().enumerate() {
                if !c.is_rotation() {
                    let idx = j.first_channel + k;
                    for f in 0..out.num_frames {
                        out.motion[f * out.num_channels + idx] *= aug.scale;
                    }
                }
            }
        }
    }
    if aug.mirror {
        let src = out.clone();
        let partner: Vec<usize> = src
            .joints
            .iter()
            .enumerate()
            .map(|(i, j)| mirror_name(&j.name).and_then(|n| src.joint_index(&n)).unwrap_or(i))
            .collect();
        for (i, j) in out.joints.iter_mut().enumerate() {
            let m = &src.joints[partner[i]];
            j.offset = [-m.offset[0], m.offset[1], m.offset[2]];
        }
        for f in 0..src.num_frames {
            let row = src.frame(f);
            let base = f * src.num_channels;
            for (i, j) in src.joints.iter().enumerate() {
                let m = &src.joints[partner[i]];
                for (k, c) in j.channels.iter().enumerate() {
                    let v = m.channels.iter().position(|x| x == c).map(|mk| row[m.first_channel + mk]).unwrap_or(0.0);
                    let v = match c {
                        Channel::Xposition | Channel::Yrotation | Channel::Zrotation => -v,
                        _ => v,
                    };
                    out.motion[base + j.first_channel + k] = v;
                }
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names() {
        assert_eq!(mirror_name("LeftHand").as_deref(), Some("RightHand"));
        assert_eq!(mirror_name("mixamorig:RightArm").as_deref(), Some("mixamorig:LeftArm"));
        assert_eq!(mirror_name("b_l_wrist").as_deref(), Some("b_r_wrist"));
        assert_eq!(mirror_name("LThumb").as_deref(), Some("RThumb"));
        assert_eq!(mirror_name("Hips"), None);
        assert_eq!(mirror_name("Head"), None);
    }

    #[test]
    fn mirror_reflects_fk() {
        let t = "HIERARCHY\nROOT Hips\n{\nOFFSET 0 1 0\nCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\nJOINT LeftArm\n{\nOFFSET 0.2 0 0\nCHANNELS 3 Zrotation Xrotation Yrotation\nEnd Site\n{\nOFFSET 0.3 0 0.01\n}\n}\nJOINT RightArm\n{\nOFFSET -0.2 0 0\nCHANNELS 3 Zrotation Xrotation Yrotation\nEnd Site\n{\nOFFSET -0.3 0 0.01\n}\n}\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n0.1 1 0.2 10 20 30 40 -15 25 -5 35 12\n";
        let b = Bvh::parse(t, "m").expect("parse");
        let m = apply(&b, &Augmentation { mirror: true, ..Default::default() }).expect("mirror");
        let (p, q) = (b.forward_kinematics(), m.forward_kinematics());
        // joint order: Hips, LeftArm, LeftArm_End, RightArm, RightArm_End
        let pairs = [(0, 0), (1, 3), (2, 4), (3, 1), (4, 2)];
        for (a, c) in pairs {
            let x = p.get(0, a);
            let y = q.get(0, c);
            assert!(
                (x[0] + y[0]).abs() < 1e-9 && (x[1] - y[1]).abs() < 1e-9 && (x[2] - y[2]).abs() < 1e-9,
                "{a}: {x:?} vs {y:?}"
            );
        }
        let s = apply(&b, &Augmentation { scale: 2.0, time_warp: 1.5, ..Default::default() }).expect("scale");
        let r = s.forward_kinematics();
        let x = p.get(0, 2);
        let y = r.get(0, 2);
        assert!((2.0 * x[1] - y[1]).abs() < 1e-9);
        assert!((s.frame_time - 0.15).abs() < 1e-12);
    }
}
