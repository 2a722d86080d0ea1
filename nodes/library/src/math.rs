//! Small vector / rotation helpers in the conventions of `ggflow_motion::bvh`.
//!
//! Matrices are row-major `[[f64; 3]; 3]` acting on column vectors, exactly as the motion
//! crate's FK: a joint whose channels are `Zrotation Xrotation Yrotation` with values
//! `(z, x, y)` has the local rotation `Rz(z) · Rx(x) · Ry(y)`, its world rotation is
//! `parent_world · local`, and a child's world position is
//! `parent_pos + parent_world · child_offset`.

pub type Vec3 = [f64; 3];
pub type Mat3 = [[f64; 3]; 3];

pub const IDENTITY: Mat3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
pub const UP: Vec3 = [0.0, 1.0, 0.0];

#[inline]
pub fn add(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
#[inline]
pub fn sub(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
#[inline]
pub fn scale(a: Vec3, s: f64) -> Vec3 {
    [a[0] * s, a[1] * s, a[2] * s]
}
#[inline]
pub fn dot(a: Vec3, b: Vec3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
#[inline]
pub fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}
#[inline]
pub fn norm(a: Vec3) -> f64 {
    dot(a, a).sqrt()
}
/// `a / |a|`, or `None` for a (near) zero vector.
#[inline]
pub fn normalize(a: Vec3) -> Option<Vec3> {
    let n = norm(a);
    (n > 1e-12).then(|| scale(a, 1.0 / n))
}
#[inline]
pub fn lerp(a: Vec3, b: Vec3, t: f64) -> Vec3 {
    add(a, scale(sub(b, a), t))
}
/// Component of `v` perpendicular to the unit vector `n`.
#[inline]
pub fn perp(v: Vec3, n: Vec3) -> Vec3 {
    sub(v, scale(n, dot(v, n)))
}
/// Mirror across the body's sagittal plane (x → −x).
#[inline]
pub fn mirror_x(a: Vec3) -> Vec3 {
    [-a[0], a[1], a[2]]
}

#[inline]
pub fn mat_mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut r = [[0.0; 3]; 3];
    for (i, row) in r.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    r
}
#[inline]
pub fn transpose(a: &Mat3) -> Mat3 {
    [[a[0][0], a[1][0], a[2][0]], [a[0][1], a[1][1], a[2][1]], [a[0][2], a[1][2], a[2][2]]]
}
#[inline]
pub fn mat_vec(a: &Mat3, v: Vec3) -> Vec3 {
    [dot(a[0], v), dot(a[1], v), dot(a[2], v)]
}
/// The matrix with columns `a`, `b`, `c`.
#[inline]
pub fn from_cols(a: Vec3, b: Vec3, c: Vec3) -> Mat3 {
    [[a[0], b[0], c[0]], [a[1], b[1], c[1]], [a[2], b[2], c[2]]]
}

/// Rotation by `deg` degrees about axis 0 (x), 1 (y) or 2 (z); the same matrices as the
/// motion crate's FK.
pub fn axis_rot(axis: usize, deg: f64) -> Mat3 {
    let (s, c) = deg.to_radians().sin_cos();
    match axis {
        0 => [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]],
        1 => [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]],
        _ => [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]],
    }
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

/// `v` shifted by a multiple of 360 to lie within 180 of `prev`, so that rotation channels
/// stay continuous over a take (interpolating consumers see no ±360 jumps).
#[inline]
pub fn unwrap_deg(v: f64, prev: f64) -> f64 {
    v + 360.0 * ((prev - v) / 360.0).round()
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

    #[test]
    fn unwrap_is_nearest() {
        assert!((unwrap_deg(-179.0, 179.0) - 181.0).abs() < 1e-12);
        assert!((unwrap_deg(10.0, 700.0) - 730.0).abs() < 1e-12);
        assert!((unwrap_deg(5.0, 0.0) - 5.0).abs() < 1e-12);
    }
}
