//! The output skeleton and its poses.
//!
//! A pose holds every joint's rotation as a quaternion (for joints with three rotation
//! channels) and the raw channel values (for everything else: positions, and joints with fewer
//! rotation channels, which are blended linearly). The root keeps the rest pose's position and
//! orientation in every frame: strokes come from takes where the speaker stood and faced
//! elsewhere, and splicing their root motion would make the body jump.

use ggflow_core::NodeError;
use ggflow_motion::db::Database;
use ggflow_motion::math::{unwrap_deg, Quat};
use ggflow_motion::skeleton::SkeletonMap;
use ggflow_motion::Bvh;

use crate::accents::AccentLayer;
use crate::idle::{IdleLayer, IdleSource};

/// A joint whose rotation is three channels.
#[derive(Debug, Clone, Copy)]
struct Rotation {
    axes: [usize; 3],
    channels: [usize; 3],
}

/// One pose of the rig.
#[derive(Debug, Clone, PartialEq)]
pub struct Pose {
    pub values: Vec<f64>,
    pub rotations: Vec<Quat>,
}

/// The output skeleton.
#[derive(Debug, Clone)]
pub struct Rig {
    pub hierarchy: String,
    pub skeleton: Bvh,
    rotations: Vec<Option<Rotation>>,
    /// Channels of the root joint (always taken from the rest pose).
    root_channels: std::ops::Range<usize>,
    pub rest: Pose,
    /// Fastest rotation of each joint in the source strokes (degrees per second; 0 for joints
    /// that never turn or have no rotation).
    pub limits: Vec<f64>,
    /// Body-frame wrist positions (m; left xyz, right xyz) in the rest pose.
    pub rest_wrists: [f64; 6],
    /// The idle motion under rest and holds (none until [`Rig::with_idle`]).
    pub idle: IdleLayer,
    /// The secondary beats on weaker pitch accents (none until [`Rig::with_accents`]).
    pub accents: AccentLayer,
    /// The skeleton map of the takes, and metres per file unit.
    map_name: String,
    metres_per_unit: f64,
}

/// Smoothstep easing: zero velocity at both ends, peak rate 1.5 / duration.
pub fn ease(t: f64) -> f64 {
    let t = t.clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// Peak rate of [`ease`] relative to a linear blend.
pub const EASE_PEAK: f64 = 1.5;

impl Rig {
    /// The rig of the strokes on `hierarchy` in `db`: rest pose from the first take on that
    /// skeleton that has one, speed limits from every stroke on it.
    pub fn new(db: &Database, hierarchy: &str) -> Result<Rig, NodeError> {
        let takes: Vec<usize> = (0..db.takes().len()).filter(|&t| db.takes()[t].hierarchy == hierarchy).collect();
        let Some(&first) = takes.first() else {
            return Err(NodeError::input("the gesture database has no take on the requested skeleton"));
        };
        let take = &db.takes()[first];
        let text = format!("{hierarchy}MOTION\nFrames: 0\nFrame Time: {}\n", 1.0 / take.fps);
        let skeleton = Bvh::parse(&text, &take.name).map_err(NodeError::other)?;
        if take.num_channels != skeleton.num_channels {
            return Err(NodeError::input(format!(
                "take `{}`: {} channels stored for a skeleton with {}",
                take.name, take.num_channels, skeleton.num_channels
            )));
        }
        let rotations = skeleton
            .joints
            .iter()
            .map(|j| {
                let rot = j.rotation_channels();
                (rot.len() == 3 && rot[0].0 != rot[1].0 && rot[1].0 != rot[2].0 && rot[0].0 != rot[2].0).then(|| {
                    Rotation { axes: [rot[0].0, rot[1].0, rot[2].0], channels: [rot[0].1, rot[1].1, rot[2].1] }
                })
            })
            .collect();
        let root_channels =
            skeleton.joints.first().map_or(0..0, |j| j.first_channel..j.first_channel + j.channels.len());
        let rest_values: Vec<f64> = takes
            .iter()
            .map(|&t| &db.takes()[t].rest_pose)
            .find(|r| r.len() == skeleton.num_channels)
            .map(|r| r.iter().map(|&v| v as f64).collect())
            .or_else(|| {
                // No rest pose recorded: the first frame of the first stroke.
                db.take_strokes(first)
                    .next()
                    .map(|id| db.strokes()[id].channels.iter().take(skeleton.num_channels).map(|&v| v as f64).collect())
            })
            .ok_or_else(|| NodeError::input(format!("take `{}` has neither a rest pose nor strokes", take.name)))?;
        let mut rig = Rig {
            hierarchy: hierarchy.to_string(),
            skeleton,
            rotations,
            root_channels,
            rest: Pose { values: Vec::new(), rotations: Vec::new() },
            limits: Vec::new(),
            rest_wrists: [f64::NAN; 6],
            idle: IdleLayer::none(0),
            accents: AccentLayer::default(),
            map_name: take.skeleton.clone(),
            metres_per_unit: take.units.to_metres(),
        };
        rig.rest = rig.pose_of(&rest_values, None);
        rig.rest_wrists = rig.body_wrists(&rig.rest, &take.skeleton, take.units.to_metres());
        rig.limits = rig.source_limits(db, &takes);
        rig.idle = IdleLayer::none(rig.skeleton.joints.len());
        Ok(rig)
    }

    /// The rig with the idle layer from `source` at `scale` times its amplitudes (0 = none, the
    /// thesis system's still rest and holds); `db` is the rig's own database.
    pub fn with_idle(mut self, db: &Database, source: IdleSource, scale: f64) -> Result<Rig, NodeError> {
        self.idle = IdleLayer::for_rig(&self, db, source, scale)?;
        Ok(self)
    }

    /// The rig with secondary beats at `scale` times their amplitudes (0 = none), their axes
    /// read off the strokes of `db` (the rig's own database).
    pub fn with_accents(mut self, db: &Database, scale: f64) -> Rig {
        self.accents = AccentLayer::new(&self, db, scale);
        self
    }

    /// The built-in skeleton map of the rig's takes, when there is one.
    pub fn skeleton_map(&self) -> Option<SkeletonMap> {
        SkeletonMap::builtin_named(&self.map_name)
    }

    /// Whether joint `j` has a three-channel rotation (what the idle layer and accents turn).
    pub fn turns(&self, j: usize) -> bool {
        self.rotations.get(j).is_some_and(Option::is_some)
    }

    /// Joint `j`'s rotation in one frame of channel values (`None` for a joint without three
    /// rotation channels).
    pub fn joint_rotation(&self, frame: &[f32], j: usize) -> Option<Quat> {
        let r = self.rotations.get(j)?.as_ref()?;
        let v = |c: usize| frame.get(c).copied().map(f64::from);
        Some(Quat::from_euler(&r.axes, &[v(r.channels[0])?, v(r.channels[1])?, v(r.channels[2])?]))
    }

    /// Metres per unit of the skeleton's offsets and positions.
    pub fn metres_per_unit(&self) -> f64 {
        self.metres_per_unit
    }

    /// Body-frame wrist positions (m; left xyz, right xyz) of `pose`.
    pub fn wrists_of(&self, pose: &Pose) -> [f64; 6] {
        self.body_wrists(pose, &self.map_name, self.metres_per_unit)
    }

    pub fn num_channels(&self) -> usize {
        self.skeleton.num_channels
    }

    /// The pose of one frame of channel values; with `rest`, the root is the rest pose's.
    pub fn pose_of<T: Copy + Into<f64>>(&self, frame: &[T], rest: Option<&Pose>) -> Pose {
        let mut out = Pose { values: Vec::new(), rotations: Vec::new() };
        self.pose_into(frame, rest, &mut out);
        out
    }

    /// [`Rig::pose_of`] into `out`, reusing its memory.
    pub fn pose_into<T: Copy + Into<f64>>(&self, frame: &[T], rest: Option<&Pose>, out: &mut Pose) {
        out.values.clear();
        out.values.extend(frame.iter().map(|&v| v.into()));
        out.values.resize(self.skeleton.num_channels, 0.0);
        if let Some(rest) = rest {
            for c in self.root_channels.clone() {
                out.values[c] = rest.values[c];
            }
        }
        out.rotations.clear();
        for (j, r) in self.rotations.iter().enumerate() {
            let v = &out.values;
            out.rotations.push(match (r, rest) {
                (Some(_), Some(rest)) if j == 0 => rest.rotations[0],
                (Some(r), _) => Quat::from_euler(&r.axes, &[v[r.channels[0]], v[r.channels[1]], v[r.channels[2]]]),
                (None, _) => Quat::IDENTITY,
            });
        }
    }

    /// `out` = the pose `t` of the way from `a` to `b` (slerp per joint, linear for the rest).
    pub fn blend_into(&self, a: &Pose, b: &Pose, t: f64, out: &mut Pose) {
        out.values.clear();
        out.values.extend(a.values.iter().zip(&b.values).map(|(x, y)| x + t * (y - x)));
        out.rotations.clear();
        out.rotations.extend(a.rotations.iter().zip(&b.rotations).map(|(p, q)| p.slerp(*q, t)));
    }

    /// Channel values of `pose`; Euler angles are unwrapped towards `previous` (the last frame
    /// written) so no channel jumps by 360°.
    pub fn write_channels(&self, pose: &Pose, previous: Option<&[f64]>, out: &mut Vec<f64>) {
        out.clear();
        out.extend_from_slice(&pose.values);
        for (j, r) in self.rotations.iter().enumerate() {
            let Some(r) = r else { continue };
            let angles = pose.rotations[j].to_euler(r.axes);
            for (&c, a) in r.channels.iter().zip(angles) {
                out[c] = match previous {
                    Some(prev) => unwrap_deg(a, prev[c]),
                    None => a,
                };
            }
        }
    }

    /// The shortest time a smoothstep blend from `a` to `b` may take so that no joint turns
    /// faster than it ever does in the source strokes, the idle layer's motion and a stroke's
    /// carried velocity on top included.
    pub fn required_time(&self, a: &Pose, b: &Pose) -> f64 {
        let mut need = 0.0f64;
        for (j, limit) in self.limits.iter().enumerate() {
            let carried = if self.idle.carry_s > 0.0 { crate::plan::CARRY_LIMIT * limit } else { 0.0 };
            let limit = &(limit - self.idle.peak.get(j).copied().unwrap_or(0.0) - carried);
            if self.rotations[j].is_none() {
                continue;
            }
            let angle = a.rotations[j].angle_to(b.rotations[j]);
            if angle < 1e-3 {
                continue;
            }
            need = need.max(if *limit > 0.0 { EASE_PEAK * angle / limit } else { f64::INFINITY });
        }
        need
    }

    /// Per joint: the fastest rotation in the source takes (recorded per take at build time);
    /// for databases built before takes recorded it, the fastest between consecutive frames
    /// of any stored stroke.
    fn source_limits(&self, db: &Database, takes: &[usize]) -> Vec<f64> {
        let nj = self.skeleton.joints.len();
        let nc = self.skeleton.num_channels;
        let mut limits = vec![0.0f64; nj];
        for &t in takes {
            for (l, &v) in limits.iter_mut().zip(&db.takes()[t].joint_speed_limits) {
                *l = l.max(v as f64);
            }
        }
        if takes.iter().all(|&t| db.takes()[t].joint_speed_limits.len() == nj) {
            // Whole-take limits bound the strokes' own speeds already.
            return limits;
        }
        let mut previous = vec![Quat::IDENTITY; nj];
        for &t in takes {
            let fps = db.takes()[t].fps;
            for id in db.take_strokes(t) {
                let channels = &db.strokes()[id].channels;
                for (f, frame) in channels.chunks_exact(nc.max(1)).enumerate() {
                    for (j, r) in self.rotations.iter().enumerate() {
                        let Some(r) = r else { continue };
                        let q = Quat::from_euler(
                            &r.axes,
                            &[frame[r.channels[0]] as f64, frame[r.channels[1]] as f64, frame[r.channels[2]] as f64],
                        );
                        if f > 0 {
                            limits[j] = limits[j].max(previous[j].angle_to(q) * fps);
                        }
                        previous[j] = q;
                    }
                }
            }
        }
        limits
    }

    /// Wrist positions (m) of `pose` in the body frame (root at the origin, unrotated).
    pub fn body_wrists(&self, pose: &Pose, map_name: &str, metres_per_unit: f64) -> [f64; 6] {
        let Some(map) = SkeletonMap::builtin_named(map_name) else { return [f64::NAN; 6] };
        let resolved = map.resolve(&self.skeleton);
        let mut bvh = self.skeleton.clone();
        let mut values = Vec::new();
        let mut zeroed = pose.clone();
        for c in self.root_channels.clone() {
            zeroed.values[c] = 0.0;
        }
        if let Some(root) = zeroed.rotations.first_mut() {
            *root = Quat::IDENTITY;
        }
        self.write_channels(&zeroed, None, &mut values);
        bvh.motion = values;
        bvh.num_frames = 1;
        let positions = bvh.forward_kinematics();
        let mut out = [f64::NAN; 6];
        for (k, wrist) in [resolved.left.wrist, resolved.right.wrist].into_iter().enumerate() {
            if let Some(w) = wrist {
                let p = positions.get(0, w);
                for a in 0..3 {
                    out[3 * k + a] = p[a] * metres_per_unit;
                }
            }
        }
        out
    }
}
