//! Upper-body motion: the torso, neck, head and clavicles moving with the arms and the
//! strokes' effort, over a slow idle sway and breathing.
//!
//! Three layers, all in degrees of the joints' `[z, x, y]` channels ([`BodyPose`]):
//!
//! * **Arm-driven posture.** From each wrist's displacement `d` from its rest position (cm,
//!   neutral-torso frame): reaching forward leans the trunk forward (0.08°/cm per hand;
//!   raising the hands leans it back by 0.01°/cm) and turns it
//!   away from the reaching hand (0.14°/cm of the difference between the hands), reaching
//!   across the body turns it towards the other side (0.1°/cm), raising one hand bends the
//!   trunk slightly to the other side (0.06°/cm); the clavicle rises with its hand
//!   (0.1°/cm above the rest height, the scapulohumeral rhythm) and comes forward with it
//!   (0.08°/cm). Two-handed mirrored strokes cancel the turns and side bends.
//! * **Effort.** Every stroke adds a bump `e · sin²(π τ)` over its frames, `e` its effort
//!   (0–1, from its peak speed and size): chest and spine lean into the stroke (up to
//!   6° in all), the head nods (up to 5°), the active side's clavicle lifts (up to 5°).
//! * **Idle.** Breathing (period 3.6–4.4 s: spine and chest extension ±0.55°, clavicles
//!   0–0.3°) and a slow sway of spine, chest and head (sums of sines at 0.05–0.3 Hz, within
//!   about a degree), running through the whole take, rest included, with per-family phases.
//!
//! The arm-driven layer follows the hands two frames (≈ 67 ms) late, the effort bumps one
//! frame; the head counter-turns half of the trunk's turn and lean (gaze stabilisation). The
//! hips never move.
//!
//! The synthesis (`nodes/synthesis`) paces every blend so that no joint turns faster than
//! it ever does in the library, and holds one frame of a take as the rest pose. So the
//! torso's motion is kept *fast relative to its range*, like the arms' (the arm-driven
//! layer is not low-pass filtered, the idle sway stays within about a degree): otherwise
//! the slow torso would pace the blends instead of the arms. (With the smaller strokes and half
//! the torso coupling of the library before 2026-12-25, a rest → stroke-start blend needed
//! 0.07–0.11 s on average for the torso joints, clavicles included, against 0.09–0.15 s for the
//! arm joints; not measured again since.)

use crate::rig::{rest_arm, ArmPose, BodyPose, FPS};
use ggflow_motion::math::*;
use ggflow_motion::params::Side;

/// A stroke as the body sees it.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Effort {
    /// First frame and number of frame steps of the stroke.
    pub start: usize,
    pub frames: usize,
    /// 0..1.
    pub effort: f64,
    /// Whether the left / right hand performs it.
    pub active: [bool; 2],
}

/// How many frames the body lags behind the hands (≈ 67 ms): it follows them.
const FOLLOW: usize = 2;

/// The gesture-driven channels of one frame (deg).
#[derive(Clone, Copy, Default)]
struct Drive {
    /// Trunk turn (+ left), forward lean, side bend (+ right).
    yaw: f64,
    lean: f64,
    bend: f64,
    /// Head nod (+ down).
    nod: f64,
    /// Clavicle raise and protraction (forward), left and right.
    raise: [f64; 2],
    forward: [f64; 2],
}

/// Deterministic phases etc. for the idle layer.
pub(crate) struct Idle {
    breath_period: f64,
    phases: [f64; 12],
}

impl Idle {
    pub fn new(rng: &mut crate::random::Rng) -> Idle {
        Idle {
            breath_period: rng.range(3.6, 4.4),
            phases: std::array::from_fn(|_| rng.range(0.0, std::f64::consts::TAU)),
        }
    }
}

/// The body pose of every frame of a take whose arms follow `left` and `right`.
pub(crate) fn animate(left: &[ArmPose], right: &[ArmPose], strokes: &[Effort], idle: &Idle) -> Vec<BodyPose> {
    let n = left.len().min(right.len());
    let rest = [rest_arm(Side::Left), rest_arm(Side::Right)];
    let mut drive: Vec<Drive> = (0..n)
        .map(|f| {
            // The body follows the hands FOLLOW frames late.
            let g = f.saturating_sub(FOLLOW);
            let d = [sub(left[g].wrist, rest[0].wrist), sub(right[g].wrist, rest[1].wrist)];
            // Per-side displacements with x measured outwards.
            let out = [d[0][0], -d[1][0]];
            let mut v = Drive {
                yaw: -0.14 * (d[0][2] - d[1][2]) + 0.1 * (out[0] - out[1]),
                lean: 0.08 * (d[0][2] + d[1][2]) - 0.01 * (d[0][1] + d[1][1]),
                bend: 0.06 * (d[0][1] - d[1][1]),
                ..Drive::default()
            };
            for (k, dk) in d.iter().enumerate() {
                v.raise[k] = 0.1 * dk[1].max(0.0);
                v.forward[k] = 0.08 * dk[2].max(0.0);
            }
            v
        })
        .collect();
    for s in strokes {
        for k in 0..=s.frames {
            let f = s.start + k + FOLLOW / 2;
            if f >= n {
                break;
            }
            let b = s.effort * (std::f64::consts::PI * k as f64 / s.frames.max(1) as f64).sin().powi(2);
            let v = &mut drive[f];
            v.lean += 6.0 * b;
            v.nod += 5.0 * b;
            for side in 0..2 {
                if s.active[side] {
                    v.raise[side] += 5.0 * b;
                }
            }
        }
    }
    let tau = std::f64::consts::TAU;
    (0..n)
        .map(|f| {
            let t = f as f64 / FPS;
            let v = &drive[f];
            let ph = &idle.phases;
            let wave = |hz: f64, p: f64| (tau * hz * t + p).sin();
            let breath = (tau * t / idle.breath_period + ph[0]).sin();
            // Idle sway (deg): small, so that the one frame the synthesis keeps as the rest
            // pose is never far from any other frame's torso (the sway is slow, and a blend
            // must not be paced by it).
            let sway_yaw = 0.4 * wave(0.061, ph[1]) + 0.15 * wave(0.17, ph[2]);
            let sway_bend = 0.3 * wave(0.083, ph[3]) + 0.12 * wave(0.21, ph[4]);
            let sway_lean = 0.25 * wave(0.047, ph[5]) + 0.1 * wave(0.19, ph[6]);
            let head_nod = 0.5 * wave(0.11, ph[7]) + 0.25 * wave(0.29, ph[8]);
            let head_yaw = 0.8 * wave(0.05, ph[9]) + 0.35 * wave(0.23, ph[10]);
            let head_tilt = 0.4 * wave(0.07, ph[11]);
            let yaw = v.yaw + sway_yaw;
            let lean = v.lean + sway_lean;
            let bend = v.bend + sway_bend;
            let spine = [0.5 * bend, 0.4 * lean - 0.15 * breath, 0.4 * yaw];
            let chest = [0.5 * bend, 0.6 * lean - 0.4 * breath, 0.6 * yaw];
            // The head keeps half of the trunk's turn and lean off its gaze.
            let head_total =
                [head_tilt - 0.5 * bend, v.nod + head_nod - 0.5 * lean + 0.3 * breath, head_yaw - 0.5 * yaw];
            let neck = head_total.map(|a| 0.35 * a);
            let head = head_total.map(|a| 0.65 * a);
            let lift = 0.15 * (breath + 1.0);
            let clavicle = [[v.raise[0] + lift, 0.0, -v.forward[0]], [-(v.raise[1] + lift), 0.0, v.forward[1]]];
            BodyPose { spine, chest, neck, head, clavicle }
        })
        .collect()
}
