//! Helpers of the default library on top of [`ggflow_motion::math`] (vectors, matrices,
//! `axis_rot`, `unwrap_deg`), in its conventions: the standard skeleton is Y-up, and its
//! joints have `Zrotation Xrotation Yrotation` channels, the local rotation
//! `Rz(z) · Rx(x) · Ry(y)` for values `(z, x, y)`.

use ggflow_motion::math::{axis_rot, mat_mul, Mat3, Vec3};

pub const UP: Vec3 = [0.0, 1.0, 0.0];

/// Mirror across the body's sagittal plane (x → −x).
#[inline]
pub fn mirror_x(a: Vec3) -> Vec3 {
    [-a[0], a[1], a[2]]
}

/// `Rz(z) · Rx(x) · Ry(y)` for channel values `[z, x, y]` (degrees).
pub fn zxy_matrix(zxy: [f64; 3]) -> Mat3 {
    mat_mul(&mat_mul(&axis_rot(2, zxy[0]), &axis_rot(0, zxy[1])), &axis_rot(1, zxy[2]))
}

/// Channel values `[z, x, y]` (degrees) with `Rz(z) · Rx(x) · Ry(y) = m` for a rotation `m`.
///
/// Expanding the product gives `m[2][1] = sin x`, `(m[0][1], m[1][1]) = cos x · (−sin z, cos z)`
/// and `(m[2][0], m[2][2]) = cos x · (−sin y, cos y)`. `x` is taken in −90..90, so the result
/// is unique away from the gimbal (`|x| = 90`, where only `z + y` or `z − y` is defined and
/// `y` is set to 0).
pub fn zxy_euler(m: &Mat3) -> [f64; 3] {
    let sx = m[2][1].clamp(-1.0, 1.0);
    let x = sx.asin();
    let cx = x.cos();
    if cx > 1e-9 {
        let z = (-m[0][1]).atan2(m[1][1]);
        let y = (-m[2][0]).atan2(m[2][2]);
        [z.to_degrees(), x.to_degrees(), y.to_degrees()]
    } else {
        // Rz(z) Rx(±90): first column is (cos z, sin z, 0).
        let z = m[1][0].atan2(m[0][0]);
        [z.to_degrees(), x.to_degrees(), 0.0]
    }
}

/// Minimum-jerk time law `10τ³ − 15τ⁴ + 6τ⁵` (τ clamped to 0..1): zero velocity and
/// acceleration at both ends, bell-shaped speed with its peak 1.875 × the mean at τ = ½.
#[inline]
pub fn min_jerk(tau: f64) -> f64 {
    let t = tau.clamp(0.0, 1.0);
    t * t * t * (10.0 + t * (-15.0 + 6.0 * t))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: &Mat3, b: &Mat3) -> bool {
        (0..3).all(|i| (0..3).all(|j| (a[i][j] - b[i][j]).abs() < 1e-9))
    }

    #[test]
    fn euler_round_trip() {
        for z in [-170.0, -90.0, -30.0, 0.0, 45.0, 120.0, 179.0] {
            for x in [-89.0, -45.0, 0.0, 10.0, 60.0, 89.5] {
                for y in [-160.0, -20.0, 0.0, 75.0, 180.0] {
                    let m = zxy_matrix([z, x, y]);
                    let e = zxy_euler(&m);
                    assert!(close(&zxy_matrix(e), &m), "{z} {x} {y} -> {e:?}");
                }
            }
        }
        // gimbal
        for x in [90.0, -90.0] {
            let m = zxy_matrix([30.0, x, 20.0]);
            assert!(close(&zxy_matrix(zxy_euler(&m)), &m));
        }
    }

    #[test]
    fn min_jerk_profile() {
        assert_eq!(min_jerk(0.0), 0.0);
        assert!((min_jerk(1.0) - 1.0).abs() < 1e-15);
        assert!((min_jerk(0.5) - 0.5).abs() < 1e-15);
        let h = 1e-6;
        let peak = (min_jerk(0.5 + h) - min_jerk(0.5 - h)) / (2.0 * h);
        assert!((peak - 1.875).abs() < 1e-6);
    }
}
