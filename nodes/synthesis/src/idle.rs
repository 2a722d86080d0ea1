//! The idle layer: the small motion a standing speaker never stops making, under the rest pose and
//! the holds, so the body never freezes between gestures. Procedural: each joint the skeleton map
//! names turns by a few slow sinusoids of incommensurate frequencies about its own axes:
//!
//! | joints | what | amplitudes | frequencies |
//! |---|---|---|---|
//! | spine | breathing (bend), sway (lean, twist) | 0.6–0.8° | 0.07–0.25 Hz (15 breaths a minute) |
//! | neck, head | small nods, turns and tilts | 0.7–1.8° | 0.13–0.37 Hz |
//! | clavicles | small shrugs | 0.8–1° | 0.17–0.23 Hz |
//! | shoulders, elbows | the resting hands' drift | 2.2–4.5° | 0.15–0.41 Hz |
//! | root | weight shift: sideways and forwards, a slight turn | ≤ 1.2 cm, ≤ 0.8° | 0.05–0.11 Hz |
//!
//! The right side runs at other frequencies and phases than the left, so the two never mirror.
//! Strokes play as they were captured: the layer's weight is 0 during a stroke and rises to 1 over
//! `ramp_s` away from one (smoothstep), so preparations, retractions and holds carry it. Every
//! joint's idle motion, ramp included, stays below a share of the fastest the source strokes turn
//! it (a tenth for the arms, three tenths for the trunk, clavicles and head; amplitudes are cut to
//! fit), and the planner leaves that much headroom in its blends: no seam turns a joint faster
//! than the source motion.

use ggflow_motion::math::Quat;
use ggflow_motion::skeleton::{Axis, SkeletonMap};
use ggflow_motion::Bvh;

use crate::rig::Pose;

/// One sinusoid: degrees about one of the joint's axes (0 = x, 1 = y, 2 = z).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Wave {
    axis: usize,
    amplitude: f64,
    hz: f64,
    phase: f64,
}

impl Wave {
    fn at(&self, t: f64) -> f64 {
        self.amplitude * (2.0 * std::f64::consts::PI * self.hz * t + self.phase).sin()
    }
}

/// The idle motion of a rig.
#[derive(Debug, Clone, PartialEq)]
pub struct IdleLayer {
    /// Per joint, its waves (empty: the joint is left alone).
    joints: Vec<Vec<Wave>>,
    /// Root translation: (position channel, waves in file units).
    root_position: Vec<(usize, Vec<Wave>)>,
    /// Root turn about the up axis (waves in degrees), when the root has a rotation.
    root_turn: Vec<Wave>,
    up: usize,
    /// Per joint: the fastest the layer turns it (ramp included), degrees per second.
    pub peak: Vec<f64>,
    /// Seconds over which the layer fades in after a stroke and out before one.
    pub ramp_s: f64,
}

/// Of a joint's source speed limit, the share the layer may use (ramp included): a tenth for the
/// arms, whose strokes set the pace of every blend, three tenths for the torso, clavicles, neck
/// and head, which the source strokes turn slowly and blends seldom wait for.
const ARM_HEADROOM: f64 = 0.1;
const BODY_HEADROOM: f64 = 0.3;

fn waves(list: &[(usize, f64, f64)], side: usize) -> Vec<Wave> {
    list.iter()
        .enumerate()
        .map(|(k, &(axis, amplitude, hz))| Wave {
            axis,
            amplitude,
            // The right side 13 % faster and shifted, so the arms never move as mirror images.
            hz: hz * if side == 1 { 1.13 } else { 1.0 },
            phase: 0.7 * k as f64 + 2.1 * side as f64,
        })
        .collect()
}

impl IdleLayer {
    /// No idle motion.
    pub fn none(joints: usize) -> IdleLayer {
        IdleLayer {
            joints: vec![Vec::new(); joints],
            root_position: Vec::new(),
            root_turn: Vec::new(),
            up: 1,
            peak: vec![0.0; joints],
            ramp_s: 0.4,
        }
    }

    /// The layer of `skeleton` (whose joints `map` names), `scale` times the amplitudes above
    /// (0 = none), within `limits` (degrees per second per joint); `metres_per_unit` converts the
    /// root sway to the file's units.
    pub fn new(
        skeleton: &Bvh,
        map: Option<&SkeletonMap>,
        limits: &[f64],
        metres_per_unit: f64,
        scale: f64,
    ) -> IdleLayer {
        let n = skeleton.joints.len();
        let mut layer = IdleLayer::none(n);
        let Some(map) = map.filter(|_| scale > 0.0) else { return layer };
        let r = map.resolve(skeleton);
        let spine = [(0, 0.6, 0.25), (2, 0.8, 0.11), (1, 0.8, 0.07)];
        let neck = [(0, 1.0, 0.17), (1, 1.5, 0.13), (2, 0.7, 0.23)];
        let head = [(0, 1.2, 0.29), (1, 1.8, 0.19), (2, 0.8, 0.37)];
        let clavicle = [(2, 1.0, 0.23), (1, 0.8, 0.17)];
        let shoulder = [(0, 3.0, 0.21), (1, 2.2, 0.33), (2, 3.0, 0.15)];
        let elbow = [(0, 4.5, 0.27), (1, 3.0, 0.41)];
        let mut headroom = vec![0.0; n];
        let mut set = |joint: Option<usize>, list: &[(usize, f64, f64)], side: usize, share: f64| {
            if let Some(j) = joint.filter(|&j| j > 0 && j < n) {
                layer.joints[j] = waves(list, side);
                headroom[j] = share;
            }
        };
        set(r.spine, &spine, 0, BODY_HEADROOM);
        set(r.neck, &neck, 0, BODY_HEADROOM);
        set(r.head, &head, 0, BODY_HEADROOM);
        let trunk = [r.spine, r.neck, r.head, r.hips];
        for (side, s) in [&r.left, &r.right].into_iter().enumerate() {
            // The clavicle: the shoulder's parent, unless that is the trunk itself.
            let parent = s.shoulder.and_then(|j| skeleton.joints[j].parent).filter(|p| !trunk.contains(&Some(*p)));
            set(parent, &clavicle, side, BODY_HEADROOM);
            set(s.shoulder, &shoulder, side, ARM_HEADROOM);
            set(s.elbow, &elbow, side, ARM_HEADROOM);
        }
        layer.up = match map.up {
            Axis::X => 0,
            Axis::Y => 1,
            Axis::Z => 2,
        };
        // Weight shift of the root, in the plane the floor spans.
        if let Some(root) = skeleton.joints.first() {
            let cm = 0.01 / metres_per_unit.max(1e-9);
            let horizontal: Vec<usize> = (0..3).filter(|&a| a != layer.up).collect();
            for (i, ch) in root.channels.iter().enumerate() {
                if ch.is_rotation() {
                    continue;
                }
                if let Some(k) = horizontal.iter().position(|&h| h == ch.axis()) {
                    let (amplitude, hz) = if k == 0 { (1.2 * cm, 0.09) } else { (0.6 * cm, 0.05) };
                    layer.root_position.push((root.first_channel + i, waves(&[(0, amplitude, hz)], k)));
                }
            }
            layer.root_turn = waves(&[(layer.up, 0.8, 0.11)], 0);
        }
        // Each joint within a tenth of its limit, ramp included.
        for (j, w) in layer.joints.iter_mut().enumerate() {
            if w.is_empty() {
                continue;
            }
            let bound = |w: &[Wave]| {
                let amplitude: f64 = w.iter().map(|v| v.amplitude).sum();
                w.iter().map(|v| v.amplitude * 2.0 * std::f64::consts::PI * v.hz).sum::<f64>()
                    + crate::rig::EASE_PEAK / layer.ramp_s * amplitude
            };
            let allowed = headroom[j] * limits.get(j).copied().unwrap_or(0.0);
            let wanted = scale * bound(w);
            let fit = if wanted > allowed { allowed / wanted.max(1e-12) } else { 1.0 };
            for v in w.iter_mut() {
                v.amplitude *= scale * fit;
            }
            layer.peak[j] = bound(w);
        }
        for (_, w) in &mut layer.root_position {
            w.iter_mut().for_each(|v| v.amplitude *= scale);
        }
        layer.root_turn.iter_mut().for_each(|v| v.amplitude *= scale);
        layer
    }

    pub fn is_none(&self) -> bool {
        self.joints.iter().all(Vec::is_empty) && self.root_position.is_empty() && self.root_turn.is_empty()
    }

    /// Adds the layer at time `t` (s) to `pose`: the joints with `weight` (0–1), the root sway
    /// always (it is not part of any stroke: strokes keep the rest placement).
    pub fn apply(&self, t: f64, weight: f64, pose: &mut Pose) {
        if weight > 0.0 {
            for (j, w) in self.joints.iter().enumerate() {
                if w.is_empty() {
                    continue;
                }
                let Some(q) = pose.rotations.get_mut(j) else { continue };
                for v in w {
                    *q = *q * Quat::about_axis(v.axis, weight * v.at(t));
                }
            }
        }
        for (channel, w) in &self.root_position {
            if let Some(value) = pose.values.get_mut(*channel) {
                *value += w.iter().map(|v| v.at(t)).sum::<f64>();
            }
        }
        if let Some(root) = pose.rotations.first_mut() {
            for v in &self.root_turn {
                *root = Quat::about_axis(v.axis, v.at(t)) * *root;
            }
        }
    }
}
