//! The ggflow standard skeleton, its channel layout, the arm IK and the pose → channels
//! conversion.
//!
//! Geometry (centimetres, Y up, the character faces +Z, so its left is +X). The zero pose
//! is a T-pose: arms along ±X with the palms down and the thumbs forward. The hips never
//! move; spine, chest, neck, head and clavicles turn by a few degrees ([`BodyPose`]). Arm
//! poses are designed in the frame of the neutral torso (where the shoulder, `*Arm`, sits at
//! [`shoulder`]) and carried along by the chest and clavicle: `write_frame` solves the IK in
//! world space with the moved shoulder, so the measured swivel stays the requested one.

use crate::math::*;
use ggflow_motion::bvh::{Bvh, Channel, Joint};
use ggflow_motion::math::*;
use ggflow_motion::params::Side;

/// Frames per second of every generated take.
pub const FPS: f64 = 30.0;
/// Height of the hips joint above the floor (cm).
pub const HIPS_HEIGHT: f64 = 95.0;
/// Upper arm (shoulder → elbow) length (cm).
pub const UPPER_ARM: f64 = 28.0;
/// Forearm (elbow → wrist) length (cm).
pub const FOREARM: f64 = 26.0;

const SPINE: Vec3 = [0.0, 10.0, 0.0];
const CHEST: Vec3 = [0.0, 15.0, 0.0];
const NECK: Vec3 = [0.0, 24.0, 0.0];
const HEAD: Vec3 = [0.0, 10.0, 0.0];
const HEAD_TOP: Vec3 = [0.0, 18.0, 0.0];
/// Chest → clavicle root, left side (right: mirrored).
const CLAVICLE: Vec3 = [3.0, 20.0, 0.0];
/// Clavicle → shoulder joint, left side.
const CLAVICLE_LEN: Vec3 = [15.5, 0.0, 0.0];

/// Fingers of the left hand in the hand's T-pose frame (palm −Y, thumb side +Z):
/// (name, wrist → finger base, finger base → tip). A straight hand measures
/// ≈ 18 cm mean fingertip distance (index 18.3, middle 19.3, ring 18.3, pinky 16.1), a
/// 50th-percentile adult hand length of ≈ 19 cm.
const FINGERS: [(&str, Vec3, Vec3); 5] = [
    ("Thumb1", [2.2, -1.2, 2.6], [3.3, -0.6, 4.0]),
    ("Index1", [9.5, 0.0, 2.5], [8.6, 0.0, 0.0]),
    ("Middle1", [9.98, 0.0, 0.6], [9.3, 0.0, 0.0]),
    ("Ring1", [9.5, 0.0, -1.3], [8.7, 0.0, 0.0]),
    ("Pinky1", [8.8, 0.0, -3.0], [7.0, 0.0, 0.0]),
];
/// Sideways splay (degrees, toward +Z for the left hand) of index..pinky at full spread.
const SPLAY: [f64; 4] = [-12.0, -3.0, 6.0, 14.0];

const ROT: [Channel; 3] = [Channel::Zrotation, Channel::Xrotation, Channel::Yrotation];

/// Channel offsets (index of the Z channel of a `Zrotation Xrotation Yrotation` triple) of
/// one side's joints.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SideChannels {
    /// The clavicle (`*Shoulder`).
    pub clavicle: usize,
    pub upper: usize,
    pub fore: usize,
    pub hand: usize,
    /// Thumb, index, middle, ring, pinky.
    pub fingers: [usize; 5],
}

/// The standard skeleton's hierarchy plus where each driven channel lives (the synthesis's
/// `Rig` is the output skeleton of any take; this is only the generator's).
#[derive(Debug, Clone)]
pub(crate) struct ChannelLayout {
    pub joints: Vec<Joint>,
    pub num_channels: usize,
    pub left: SideChannels,
    pub right: SideChannels,
    /// Spine, chest, neck, head.
    pub torso: [usize; 4],
}

struct Builder {
    joints: Vec<Joint>,
    channels: usize,
}

impl Builder {
    fn joint(&mut self, name: &str, parent: Option<usize>, offset: Vec3, channels: &[Channel]) -> usize {
        self.joints.push(Joint {
            name: name.to_string(),
            parent,
            offset,
            channels: channels.to_vec(),
            first_channel: self.channels,
            end_site: false,
        });
        self.channels += channels.len();
        self.joints.len() - 1
    }
    /// End Sites are named `<parent>_End`, as the BVH reader names them.
    fn end(&mut self, parent: usize, offset: Vec3) {
        let name = format!("{}_End", self.joints[parent].name);
        self.joints.push(Joint {
            name,
            parent: Some(parent),
            offset,
            channels: Vec::new(),
            first_channel: self.channels,
            end_site: true,
        });
    }
}

impl ChannelLayout {
    pub fn new() -> ChannelLayout {
        let mut b = Builder { joints: Vec::new(), channels: 0 };
        let hips = b.joint(
            "Hips",
            None,
            [0.0, HIPS_HEIGHT, 0.0],
            &[
                Channel::Xposition,
                Channel::Yposition,
                Channel::Zposition,
                Channel::Zrotation,
                Channel::Xrotation,
                Channel::Yrotation,
            ],
        );
        let spine = b.joint("Spine", Some(hips), SPINE, &ROT);
        let chest = b.joint("Chest", Some(spine), CHEST, &ROT);
        let neck = b.joint("Neck", Some(chest), NECK, &ROT);
        let head = b.joint("Head", Some(neck), HEAD, &ROT);
        b.end(head, HEAD_TOP);
        let mut side = |name: &str, sign: f64| {
            let m = |v: Vec3| [sign * v[0], v[1], v[2]];
            let clav = b.joint(&format!("{name}Shoulder"), Some(chest), m(CLAVICLE), &ROT);
            let upper = b.joint(&format!("{name}Arm"), Some(clav), m(CLAVICLE_LEN), &ROT);
            let fore = b.joint(&format!("{name}ForeArm"), Some(upper), m([UPPER_ARM, 0.0, 0.0]), &ROT);
            let hand = b.joint(&format!("{name}Hand"), Some(fore), m([FOREARM, 0.0, 0.0]), &ROT);
            let mut fingers = [0; 5];
            for (k, (f, base, tip)) in FINGERS.iter().enumerate() {
                let j = b.joint(&format!("{name}Hand{f}"), Some(hand), m(*base), &ROT);
                b.end(j, m(*tip));
                fingers[k] = b.joints[j].first_channel;
            }
            let ch = |j: usize| b.joints[j].first_channel;
            SideChannels { clavicle: ch(clav), upper: ch(upper), fore: ch(fore), hand: ch(hand), fingers }
        };
        let left = side("Left", 1.0);
        let right = side("Right", -1.0);
        let torso = [spine, chest, neck, head].map(|j| b.joints[j].first_channel);
        ChannelLayout { num_channels: b.channels, joints: b.joints, left, right, torso }
    }

    pub fn bvh(&self, source: &str, motion: Vec<f64>) -> Bvh {
        let num_frames = motion.len().checked_div(self.num_channels).unwrap_or(0);
        Bvh {
            source: source.to_string(),
            joints: self.joints.clone(),
            frame_time: 1.0 / FPS,
            num_frames,
            num_channels: self.num_channels,
            motion,
        }
    }
}

/// +1 for the left side, −1 for the right: the sign of the side's X coordinates.
#[inline]
pub fn side_sign(side: Side) -> f64 {
    match side {
        Side::Left => 1.0,
        Side::Right => -1.0,
    }
}

/// World position of a side's shoulder joint (`*Arm`) with the torso in its neutral pose, cm.
/// Arm poses ([`ArmPose::wrist`]) are given in this neutral torso's frame.
pub fn shoulder(side: Side) -> Vec3 {
    let s = side_sign(side);
    let p = add(add(add([0.0, HIPS_HEIGHT, 0.0], SPINE), CHEST), [s * CLAVICLE[0], CLAVICLE[1], CLAVICLE[2]]);
    add(p, [s * CLAVICLE_LEN[0], CLAVICLE_LEN[1], CLAVICLE_LEN[2]])
}

/// Torso joint rotations of one frame: channel values `[z, x, y]` (degrees) of each joint,
/// local to its parent. With the character facing +Z: `x` > 0 bends forward (a nod for the
/// head), `y` > 0 turns to the character's left, `z` > 0 bends to its right; for the left
/// clavicle `z` > 0 raises the shoulder and `y` > 0 draws it back (right clavicle: mirrored,
/// `z` < 0 raises, `y` < 0 draws back).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodyPose {
    pub spine: [f64; 3],
    pub chest: [f64; 3],
    pub neck: [f64; 3],
    pub head: [f64; 3],
    /// Left, right clavicle (`*Shoulder`).
    pub clavicle: [[f64; 3]; 2],
}

/// Where a [`BodyPose`] puts the arms' roots.
#[derive(Debug, Clone, Copy)]
pub struct Torso {
    /// World rotation of the chest.
    pub chest: Mat3,
    /// World shoulder (`*Arm`) positions, left and right (cm).
    pub shoulders: [Vec3; 2],
    /// World rotation of each upper arm's parent (the clavicle).
    pub arm_parent: [Mat3; 2],
}

/// Forward kinematics of the torso chain (hips fixed at [`HIPS_HEIGHT`], unrotated).
pub fn torso(body: &BodyPose) -> Torso {
    let spine_rot = zxy_matrix(body.spine);
    let chest = mat_mul(&spine_rot, &zxy_matrix(body.chest));
    let chest_pos = add(add([0.0, HIPS_HEIGHT, 0.0], SPINE), mat_vec(&spine_rot, CHEST));
    let mut shoulders = [[0.0; 3]; 2];
    let mut arm_parent = [IDENTITY; 2];
    for (k, side) in [Side::Left, Side::Right].into_iter().enumerate() {
        let s = side_sign(side);
        let root = add(chest_pos, mat_vec(&chest, [s * CLAVICLE[0], CLAVICLE[1], CLAVICLE[2]]));
        arm_parent[k] = mat_mul(&chest, &zxy_matrix(body.clavicle[k]));
        shoulders[k] = add(root, mat_vec(&arm_parent[k], [s * CLAVICLE_LEN[0], CLAVICLE_LEN[1], CLAVICLE_LEN[2]]));
    }
    Torso { chest, shoulders, arm_parent }
}

impl Torso {
    /// World position of a point given in the neutral torso's frame relative to `side`'s
    /// shoulder: it rides on the moved shoulder and turns with the chest.
    pub fn carry(&self, side: Side, p: Vec3) -> Vec3 {
        let k = if side == Side::Left { 0 } else { 1 };
        add(self.shoulders[k], mat_vec(&self.chest, sub(p, shoulder(side))))
    }
}

/// Everything that drives one arm in one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmPose {
    /// Wrist target, world cm.
    pub wrist: Vec3,
    /// Elbow swivel about the shoulder–wrist axis (degrees, + = elbow outwards), measured
    /// as `ggflow_motion::params` measures arm swivel (for the right arm the parameter is
    /// the negative of this).
    pub swivel: f64,
    /// Finger curl (degrees; 0 straight, ~130 a fist, negative slightly hyperextended).
    pub curl: f64,
    /// Finger splay 0..1.
    pub spread: f64,
    /// Forearm pronation (degrees; 0 palm facing the body's midline, 90 palm down).
    pub pronation: f64,
}

impl ArmPose {
    pub fn lerp(&self, o: &ArmPose, t: f64) -> ArmPose {
        let l = |a: f64, b: f64| a + (b - a) * t;
        ArmPose {
            wrist: lerp(self.wrist, o.wrist, t),
            swivel: l(self.swivel, o.swivel),
            curl: l(self.curl, o.curl),
            spread: l(self.spread, o.spread),
            pronation: l(self.pronation, o.pronation),
        }
    }
}

/// The rest pose of one arm: hanging by the side, almost straight (thesis §7.3.4: "hands hanging
/// by the sides with extended arms"), the hand a little in front of the shoulder line so
/// that the elbow's natural backward bend is the `swivel = 34°` solution, fingers relaxed.
pub fn rest_arm(side: Side) -> ArmPose {
    let s = side_sign(side);
    let dir = normalize([s * 0.06, -1.0, 0.09]).expect("constant non-zero direction");
    ArmPose {
        wrist: add(shoulder(side), scale(dir, 0.985 * (UPPER_ARM + FOREARM))),
        swivel: 34.0,
        curl: 25.0,
        spread: 0.0,
        pronation: 0.0,
    }
}

/// Result of [`solve_arm`]: the upper arm's world rotation (its local rotation under the
/// neutral torso), the forearm's rotation relative to it, and the elbow and wrist positions
/// the FK will produce.
#[derive(Debug, Clone, Copy)]
pub struct ArmSolution {
    pub upper: Mat3,
    /// Forearm rotation relative to the upper arm: a pure elbow flexion.
    pub fore: Mat3,
    pub elbow: Vec3,
    pub wrist: Vec3,
}

/// Analytic two-bone IK: shoulder fixed, wrist at `target` (clamped into the reachable
/// shell), elbow on the circle of possible elbows at angle `swivel_deg` from the "down"
/// direction, positive outwards.
///
/// The circle's frame is the one `ggflow_motion::params::swivel_frame` measures against:
/// `u` = component of −up perpendicular to the shoulder→wrist axis `n` (swivel 0: elbow in
/// the vertical plane, below the axis) and `v` = the vertical plane's normal `n × up`,
/// oriented away from the body. So the measured swivel equals `swivel_deg` whenever the
/// measurement is well-conditioned.
///
/// The bone twist is fixed by making the elbow a hinge: the T-pose hinge axis `b0 × Z`
/// (the forearm bends forward from a T-pose) is mapped onto the arm plane's normal, so the
/// forearm's local rotation is a single-axis flexion and the palm keeps facing the body's
/// midline at zero pronation, as a relaxed arm does.
pub fn solve_arm(side: Side, target: Vec3, swivel_deg: f64) -> ArmSolution {
    solve_arm_at(side, shoulder(side), target, swivel_deg)
}

/// [`solve_arm`] with the shoulder at `sh` (world cm; the torso moved). Everything is
/// solved in world space, so the swivel is measured against the true vertical.
pub fn solve_arm_at(side: Side, sh: Vec3, target: Vec3, swivel_deg: f64) -> ArmSolution {
    let (l1, l2) = (UPPER_ARM, FOREARM);
    let s = side_sign(side);
    let to = sub(target, sh);
    let n = normalize(to).unwrap_or([0.0, -1.0, 0.0]);
    // Keep a sliver of elbow bend so the arm plane (and hence the bone twist) is defined.
    let d = norm(to).clamp((l1 - l2).abs() + 0.5, 0.9995 * (l1 + l2));
    let a = (l1 * l1 - l2 * l2 + d * d) / (2.0 * d);
    let r = (l1 * l1 - a * a).max(0.0).sqrt();
    // A wrist straight below/above the shoulder has no vertical plane; fall back to
    // "backwards", where a hanging arm's elbow points.
    let u = normalize(perp(scale(UP, -1.0), n))
        .or_else(|| normalize(perp([0.0, 0.0, -1.0], n)))
        .expect("n is not parallel to both −Y and −Z");
    let mut v = normalize(cross(n, UP)).unwrap_or_else(|| cross(u, n));
    if v[0] * s < 0.0 {
        v = scale(v, -1.0);
    }
    let (sp, cp) = swivel_deg.to_radians().sin_cos();
    let w = add(scale(u, cp), scale(v, sp));
    let elbow = add(sh, add(scale(n, a), scale(w, r)));
    let wrist = add(sh, scale(n, d));
    let nu = scale(sub(elbow, sh), 1.0 / l1);
    let nf = scale(sub(wrist, elbow), 1.0 / l2);
    // nu × nf = (r d / l1 l2) (w × n): the hinge, with positive rotation bending the elbow.
    let h = normalize(cross(w, n)).expect("w ⟂ n, both unit");
    let b0 = [s, 0.0, 0.0];
    let h0 = [0.0, -s, 0.0]; // b0 × Z
    let rest_frame = from_cols(b0, h0, cross(b0, h0));
    let upper = mat_mul(&from_cols(nu, h, cross(nu, h)), &transpose(&rest_frame));
    let fore_world = mat_mul(&from_cols(nf, h, cross(nf, h)), &transpose(&rest_frame));
    let fore = mat_mul(&transpose(&upper), &fore_world);
    ArmSolution { upper, fore, elbow, wrist }
}

/// Write one arm's channels for `pose` (wrist in the neutral torso's frame) into a frame
/// row, the arm carried by `torso`.
pub(crate) fn write_arm(row: &mut [f64], ch: &SideChannels, side: Side, pose: &ArmPose, torso: &Torso) {
    let s = side_sign(side);
    let k = if side == Side::Left { 0 } else { 1 };
    let sol = solve_arm_at(side, torso.shoulders[k], torso.carry(side, pose.wrist), pose.swivel);
    let upper = mat_mul(&transpose(&torso.arm_parent[k]), &sol.upper);
    row[ch.upper..ch.upper + 3].copy_from_slice(&zxy_euler(&upper));
    row[ch.fore..ch.fore + 3].copy_from_slice(&zxy_euler(&sol.fore));
    // Pronation is a rotation about the forearm's long axis (local X for both sides, see
    // `solve_arm`: positive turns the palm from medial to down).
    row[ch.hand..ch.hand + 3].copy_from_slice(&[0.0, pose.pronation, 0.0]);
    // Fingers curl toward the palm (−Y) about local Z; the thumb folds in about local X.
    let t = ch.fingers[0];
    row[t..t + 3].copy_from_slice(&[-s * 0.3 * pose.curl, 0.5 * pose.curl, 0.0]);
    for (k, &c) in ch.fingers[1..].iter().enumerate() {
        row[c..c + 3].copy_from_slice(&[-s * pose.curl, 0.0, s * SPLAY[k] * pose.spread]);
    }
}

/// One frame's channel values: hips fixed, torso in `body`, both arms posed.
pub(crate) fn write_frame(rig: &ChannelLayout, row: &mut [f64], body: &BodyPose, left: &ArmPose, right: &ArmPose) {
    row.fill(0.0);
    row[0..3].copy_from_slice(&[0.0, HIPS_HEIGHT, 0.0]);
    for (&c, v) in rig.torso.iter().zip([body.spine, body.chest, body.neck, body.head]) {
        row[c..c + 3].copy_from_slice(&v);
    }
    row[rig.left.clavicle..rig.left.clavicle + 3].copy_from_slice(&body.clavicle[0]);
    row[rig.right.clavicle..rig.right.clavicle + 3].copy_from_slice(&body.clavicle[1]);
    let t = torso(body);
    write_arm(row, &rig.left, Side::Left, left, &t);
    write_arm(row, &rig.right, Side::Right, right, &t);
}

#[cfg(test)]
mod tests {
    use super::*;
    use ggflow_motion::params::swivel_frame;

    fn joint(rig: &ChannelLayout, name: &str) -> usize {
        rig.joints.iter().position(|j| j.name == name).unwrap_or_else(|| panic!("no joint {name}"))
    }

    /// FK (the motion crate's, on the written channels) puts the wrist on the IK target and
    /// the elbow where the solver placed it, and the measured swivel is the requested one.
    #[test]
    fn fk_of_ik_hits_targets() {
        let rig = ChannelLayout::new();
        let mut row = vec![0.0; rig.num_channels];
        let mut checked = 0;
        for side in [Side::Left, Side::Right] {
            let s = side_sign(side);
            let sh = shoulder(side);
            for x in [-10.0, 0.0, 10.0, 20.0, 35.0] {
                for y in [-45.0, -25.0, -5.0, 10.0] {
                    for z in [14.0, 25.0, 40.0] {
                        let target = add(sh, [s * x, y, z]);
                        let d = norm(sub(target, sh));
                        if !(REACHABLE.0..=REACHABLE.1).contains(&d) {
                            continue;
                        }
                        for swivel in [-10.0, 0.0, 20.0, 45.0, 70.0] {
                            let pose = ArmPose { wrist: target, swivel, curl: 40.0, spread: 0.5, pronation: 30.0 };
                            let rest = rest_arm(Side::Left);
                            let (l, r) = if side == Side::Left { (pose, rest_arm(Side::Right)) } else { (rest, pose) };
                            write_frame(&rig, &mut row, &BodyPose::default(), &l, &r);
                            let b = rig.bvh("ik", row.clone());
                            let pos = b.forward_kinematics();
                            let name = if side == Side::Left { "Left" } else { "Right" };
                            let w = pos.get(0, joint(&rig, &format!("{name}Hand")));
                            let e = pos.get(0, joint(&rig, &format!("{name}ForeArm")));
                            let a = pos.get(0, joint(&rig, &format!("{name}Arm")));
                            assert!(norm(sub(w, target)) < 0.1, "{side:?} target {target:?}: wrist {w:?}");
                            assert!(norm(sub(a, sh)) < 1e-9, "shoulder {a:?} vs {sh:?}");
                            let sol = solve_arm(side, target, swivel);
                            assert!(norm(sub(e, sol.elbow)) < 1e-6, "elbow {e:?} vs {:?}", sol.elbow);
                            let out = [s, 0.0, 0.0];
                            let m =
                                swivel_frame(a, e, w, UP, out, side, 15.0).expect("well-conditioned: wrist in front");
                            assert!((m - s * swivel).abs() < 1e-6, "{side:?} swivel {swivel}: measured {m}");
                            checked += 1;
                        }
                    }
                }
            }
        }
        assert!(checked > 200, "{checked}");
    }

    const REACHABLE: (f64, f64) = (5.0, 0.999 * (UPPER_ARM + FOREARM));

    /// With the torso turned, leaning and the clavicles raised, FK puts the shoulders where
    /// [`torso`] says, the wrists on the carried targets, and the measured swivel is still the
    /// requested one (solved against the true vertical); the elbow stays a hinge.
    #[test]
    fn fk_of_ik_with_moving_torso() {
        let rig = ChannelLayout::new();
        let mut row = vec![0.0; rig.num_channels];
        let body = BodyPose {
            spine: [1.5, 2.0, -3.0],
            chest: [-1.0, 3.5, 4.0],
            neck: [0.5, 1.0, -2.0],
            head: [1.0, 3.0, -3.0],
            clavicle: [[6.0, 0.0, -3.0], [-4.0, 0.0, 2.0]],
        };
        let t = torso(&body);
        for side in [Side::Left, Side::Right] {
            let s = side_sign(side);
            let k = if side == Side::Left { 0 } else { 1 };
            for (target, swivel) in
                [([s * 25.0, 110.0, 30.0], 20.0), ([s * 10.0, 130.0, 40.0], 45.0), ([s * 35.0, 100.0, 20.0], 5.0)]
            {
                let pose = ArmPose { wrist: target, swivel, curl: 40.0, spread: 0.5, pronation: 30.0 };
                let (l, r) =
                    if side == Side::Left { (pose, rest_arm(Side::Right)) } else { (rest_arm(Side::Left), pose) };
                write_frame(&rig, &mut row, &body, &l, &r);
                let b = rig.bvh("ik", row.clone());
                let pos = b.forward_kinematics();
                let name = if side == Side::Left { "Left" } else { "Right" };
                let (a, e, w) = (
                    pos.get(0, joint(&rig, &format!("{name}Arm"))),
                    pos.get(0, joint(&rig, &format!("{name}ForeArm"))),
                    pos.get(0, joint(&rig, &format!("{name}Hand"))),
                );
                assert!(norm(sub(a, t.shoulders[k])) < 1e-9, "shoulder {a:?} vs {:?}", t.shoulders[k]);
                assert!(norm(sub(w, t.carry(side, target))) < 0.1, "wrist {w:?} vs {:?}", t.carry(side, target));
                let m = swivel_frame(a, e, w, UP, [s, 0.0, 0.0], side, 15.0).expect("well-conditioned");
                assert!((m - s * swivel).abs() < 1e-6, "{side:?} swivel {swivel}: measured {m}");
                let c = rig.joints[joint(&rig, &format!("{name}ForeArm"))].first_channel;
                assert!(row[c].abs() < 1e-6 && row[c + 1].abs() < 1e-6, "forearm twists: {:?}", &row[c..c + 3]);
            }
        }
    }

    /// The elbow is a hinge: the forearm's local rotation is about one axis only (local Y),
    /// so the channels never twist the forearm.
    #[test]
    fn elbow_is_a_hinge() {
        for side in [Side::Left, Side::Right] {
            for swivel in [0.0, 30.0, 60.0] {
                let sol = solve_arm(side, add(shoulder(side), [0.0, -20.0, 30.0]), swivel);
                let e = zxy_euler(&sol.fore);
                assert!(e[0].abs() < 1e-6 && e[1].abs() < 1e-6, "{side:?}: {e:?}");
                assert!(e[2].abs() > 10.0, "bent elbow: {e:?}");
            }
        }
    }

    #[test]
    fn unreachable_targets_are_clamped_not_broken() {
        let far = add(shoulder(Side::Left), [0.0, 0.0, 200.0]);
        let sol = solve_arm(Side::Left, far, 20.0);
        let d = norm(sub(sol.wrist, shoulder(Side::Left)));
        assert!(d < UPPER_ARM + FOREARM && d > 0.99 * (UPPER_ARM + FOREARM));
        assert!(sol.upper.iter().flatten().all(|v| v.is_finite()));
    }
}
