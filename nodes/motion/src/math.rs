//! Small vectors, 3×3 matrices, quaternions and angles: the one copy that motion, the default
//! library and synthesis all use.
//!
//! Conventions of [`crate::bvh`]: matrices are row-major `[[f64; 3]; 3]` acting on column
//! vectors; a joint whose channels are `Zrotation Xrotation Yrotation` with values `(z, x, y)`
//! has the local rotation `Rz(z) · Rx(x) · Ry(y)`, its world rotation is
//! `parent_world · local`, and a child's world position is
//! `parent_pos + parent_world · child_offset`. Angles are in degrees.
//!
//! Every function fixes its floating-point operations and their order (no fused
//! multiply-add, sums left to right): generated motion is reproducible bit for bit, so these
//! must not be rewritten into "equivalent" forms.

pub type Vec3 = [f64; 3];
pub type Mat3 = [[f64; 3]; 3];

pub const IDENTITY: Mat3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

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
/// Euclidean length.
#[inline]
pub fn norm(a: Vec3) -> f64 {
    dot(a, a).sqrt()
}
/// Euclidean distance `|a − b|`.
#[inline]
pub fn dist(a: Vec3, b: Vec3) -> f64 {
    norm(sub(a, b))
}
/// `a / |a|`, or `None` for a (near) zero vector.
#[inline]
pub fn normalize(a: Vec3) -> Option<Vec3> {
    let n = norm(a);
    (n > 1e-12).then(|| scale(a, 1.0 / n))
}
/// `a + t · (b − a)`.
#[inline]
pub fn lerp(a: Vec3, b: Vec3, t: f64) -> Vec3 {
    add(a, scale(sub(b, a), t))
}
/// Component of `v` perpendicular to the unit vector `n`.
#[inline]
pub fn perp(v: Vec3, n: Vec3) -> Vec3 {
    sub(v, scale(n, dot(v, n)))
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
/// `a · v`.
#[inline]
pub fn mat_vec(a: &Mat3, v: Vec3) -> Vec3 {
    [dot(a[0], v), dot(a[1], v), dot(a[2], v)]
}
/// The matrix with columns `a`, `b`, `c`.
#[inline]
pub fn from_cols(a: Vec3, b: Vec3, c: Vec3) -> Mat3 {
    [[a[0], b[0], c[0]], [a[1], b[1], c[1]], [a[2], b[2], c[2]]]
}

/// Rotation matrix of `deg` degrees about axis 0 (x), 1 (y) or 2 (z): the matrices of the
/// BVH forward kinematics.
#[inline]
pub fn axis_rot(axis: usize, deg: f64) -> Mat3 {
    let (s, c) = deg.to_radians().sin_cos();
    match axis {
        0 => [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]],
        1 => [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]],
        _ => [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]],
    }
}

/// `v` (degrees) shifted by a multiple of 360 to lie within 180 of `prev`, so that rotation
/// channels stay continuous over a take (players that interpolate channels see no ±360° jumps,
/// which would read as a spin).
///
/// One rounding step whatever the distance: `v + 360 · round((prev − v) / 360)`. At a tie
/// (`v` exactly 180 from `prev`) `v` goes to the other side of `prev`
/// (`unwrap_deg(0.0, 180.0) == 360.0`); a zero result is `+0.0`.
#[inline]
pub fn unwrap_deg(v: f64, prev: f64) -> f64 {
    v + 360.0 * ((prev - v) / 360.0).round()
}

/// A rotation as a unit quaternion `w + xi + yj + zk`. Conversion to and from BVH Euler
/// channels: [`crate::rotation`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quat {
    pub w: f64,
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

impl Quat {
    pub const IDENTITY: Quat = Quat { w: 1.0, x: 0.0, y: 0.0, z: 0.0 };

    /// Rotation by `deg` degrees about coordinate axis `axis` (0 = x, 1 = y, 2 = z).
    pub fn about_axis(axis: usize, deg: f64) -> Quat {
        let (s, c) = (deg.to_radians() * 0.5).sin_cos();
        let mut q = Quat { w: c, x: 0.0, y: 0.0, z: 0.0 };
        match axis {
            0 => q.x = s,
            1 => q.y = s,
            _ => q.z = s,
        }
        q
    }

    pub fn conj(self) -> Quat {
        Quat { w: self.w, x: -self.x, y: -self.y, z: -self.z }
    }

    pub fn dot(self, o: Quat) -> f64 {
        self.w * o.w + self.x * o.x + self.y * o.y + self.z * o.z
    }

    pub fn normalized(self) -> Quat {
        let n = self.dot(self).sqrt();
        if n > 0.0 && n.is_finite() {
            Quat { w: self.w / n, x: self.x / n, y: self.y / n, z: self.z / n }
        } else {
            Quat::IDENTITY
        }
    }

    /// Angle (degrees, 0–180) of the rotation taking `self` to `o`.
    pub fn angle_to(self, o: Quat) -> f64 {
        // atan2 of the relative rotation's parts stays accurate for tiny angles, where
        // acos(dot) loses half the digits.
        let r = self.conj() * o;
        let v = (r.x * r.x + r.y * r.y + r.z * r.z).sqrt();
        2.0 * v.atan2(r.w.abs()).to_degrees()
    }

    /// Spherical interpolation along the shorter arc (`t` = 0 → self, 1 → o).
    pub fn slerp(self, o: Quat, t: f64) -> Quat {
        let mut d = self.dot(o);
        let o = if d < 0.0 {
            d = -d;
            Quat { w: -o.w, x: -o.x, y: -o.y, z: -o.z }
        } else {
            o
        };
        if d > 0.9995 {
            return Quat {
                w: self.w + t * (o.w - self.w),
                x: self.x + t * (o.x - self.x),
                y: self.y + t * (o.y - self.y),
                z: self.z + t * (o.z - self.z),
            }
            .normalized();
        }
        let theta = d.acos();
        let (a, b) = (((1.0 - t) * theta).sin() / theta.sin(), (t * theta).sin() / theta.sin());
        Quat { w: a * self.w + b * o.w, x: a * self.x + b * o.x, y: a * self.y + b * o.y, z: a * self.z + b * o.z }
    }

    /// The rotation matrix (row-major, acting on column vectors).
    pub fn to_matrix(self) -> Mat3 {
        let Quat { w, x, y, z } = self;
        [
            [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
            [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
            [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)],
        ]
    }

    /// Rotates a vector.
    pub fn rotate(self, v: Vec3) -> Vec3 {
        mat_vec(&self.to_matrix(), v)
    }
}

/// The Hamilton product `self · o` (rotation `o` first, then `self`).
impl std::ops::Mul for Quat {
    type Output = Quat;

    fn mul(self, o: Quat) -> Quat {
        Quat {
            w: self.w * o.w - self.x * o.x - self.y * o.y - self.z * o.z,
            x: self.w * o.x + self.x * o.w + self.y * o.z - self.z * o.y,
            y: self.w * o.y - self.x * o.z + self.y * o.w + self.z * o.x,
            z: self.w * o.z + self.x * o.y - self.y * o.x + self.z * o.w,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vectors() {
        let (a, b) = ([1.0, 2.0, 3.0], [-2.0, 0.5, 4.0]);
        assert_eq!(add(a, b), [-1.0, 2.5, 7.0]);
        assert_eq!(sub(a, b), [3.0, 1.5, -1.0]);
        assert_eq!(dot(a, b), 11.0);
        assert_eq!(dot(cross(a, b), a), 0.0);
        assert_eq!(dist([1.0, 1.0, 1.0], [4.0, 5.0, 1.0]), 5.0);
        assert_eq!(normalize([0.0, 0.0, 0.0]), None);
        assert_eq!(normalize([0.0, 3.0, 0.0]), Some([0.0, 1.0, 0.0]));
        assert_eq!(lerp(a, b, 0.5), [-0.5, 1.25, 3.5]);
        assert_eq!(perp([2.0, 3.0, 4.0], [0.0, 1.0, 0.0]), [2.0, 0.0, 4.0]);
    }

    #[test]
    fn matrices() {
        let m = mat_mul(&axis_rot(2, 30.0), &axis_rot(0, -50.0));
        assert_eq!(mat_mul(&IDENTITY, &m), m);
        assert_eq!(transpose(&transpose(&m)), m);
        assert_eq!(from_cols(m[0], m[1], m[2]), transpose(&m));
        // Rz(90°) takes x to y; Rx(90°) takes y to z; Ry(90°) takes z to x.
        let close = |a: Vec3, b: Vec3| dist(a, b) < 1e-12;
        assert!(close(mat_vec(&axis_rot(2, 90.0), [1.0, 0.0, 0.0]), [0.0, 1.0, 0.0]));
        assert!(close(mat_vec(&axis_rot(0, 90.0), [0.0, 1.0, 0.0]), [0.0, 0.0, 1.0]));
        assert!(close(mat_vec(&axis_rot(1, 90.0), [0.0, 0.0, 1.0]), [1.0, 0.0, 0.0]));
    }

    #[test]
    fn quaternion_matches_axis_rotations() {
        for axis in 0..3 {
            for deg in [-170.0, -30.0, 0.0, 45.0, 90.0, 179.0] {
                let (q, m) = (Quat::about_axis(axis, deg).to_matrix(), axis_rot(axis, deg));
                assert!((0..3).all(|i| dist(q[i], m[i]) < 1e-12), "{axis} {deg}");
            }
        }
        // Rz(90°) takes x to y.
        let v = Quat::about_axis(2, 90.0).rotate([1.0, 0.0, 0.0]);
        assert!(v[0].abs() < 1e-12 && (v[1] - 1.0).abs() < 1e-12);
        // Rx(90°) takes y to z.
        let v = Quat::about_axis(0, 90.0).rotate([0.0, 1.0, 0.0]);
        assert!((v[2] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn slerp_halfway_and_angle() {
        let a = Quat::IDENTITY;
        let b = Quat::about_axis(1, 100.0);
        assert!((a.angle_to(b) - 100.0).abs() < 1e-9);
        assert!((a.slerp(b, 0.5).angle_to(a) - 50.0).abs() < 1e-9);
        // The shorter arc even when the quaternions have opposite signs.
        let nb = Quat { w: -b.w, x: -b.x, y: -b.y, z: -b.z };
        assert!((a.slerp(nb, 0.5).angle_to(a) - 50.0).abs() < 1e-9);
    }

    #[test]
    fn unwrap_picks_the_nearest_turn() {
        assert_eq!(unwrap_deg(179.0, -179.0), -181.0);
        assert_eq!(unwrap_deg(-170.0, 175.0), 190.0);
        assert_eq!(unwrap_deg(-179.0, 179.0), 181.0);
        assert_eq!(unwrap_deg(10.0, 700.0), 730.0);
        assert_eq!(unwrap_deg(5.0, 0.0), 5.0);
        assert_eq!(unwrap_deg(0.0, 180.0), 360.0);
        assert_eq!(unwrap_deg(-0.0, 0.0).to_bits(), 0.0f64.to_bits());
    }

    /// Synthesis used to unwrap with repeated ±360 steps. On what it is given — Euler angles
    /// in −180..180 against the previous frame's unwrapped value, less than 540° and (in every
    /// measured run) never within 16° of a tie at ±180° away — that takes at most one step,
    /// the same single IEEE operation `v ± 360` as [`unwrap_deg`], so the two agree bit for bit
    /// except in the sign of a zero (`-0.0` stays `-0.0` there), which no output keeps: BVH
    /// and live messages print both as `0`.
    #[test]
    fn unwrap_agrees_with_stepwise_unwrapping() {
        fn stepwise(mut a: f64, p: f64) -> f64 {
            while a - p > 180.0 {
                a -= 360.0;
            }
            while a - p < -180.0 {
                a += 360.0;
            }
            a
        }
        let mut seed = 11u64;
        let mut next = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut checked = 0;
        for _ in 0..1_000_000 {
            let v = next() * 360.0 - 180.0;
            let p = next() * 1078.0 - 539.0 + v;
            let d = (p - v).abs();
            if (d - 180.0).abs() < 1e-6 || d > 539.0 {
                continue;
            }
            let (a, b) = (stepwise(v, p), unwrap_deg(v, p));
            assert_eq!(a.to_bits(), b.to_bits(), "v {v:e} prev {p:e}");
            checked += 1;
        }
        assert!(checked > 990_000);
        for (v, p) in [(-0.0, -0.0), (-0.0, 0.0), (0.0, -0.0), (-0.0, 3.0), (-0.0, -3.0)] {
            assert_eq!(stepwise(v, p), unwrap_deg(v, p));
        }
    }
}
