//! Joint rotations as unit quaternions, and their conversion to and from BVH Euler channels.
//!
//! BVH lists a joint's rotation channels in the order they compose: channels `Z X Y` mean
//! `R = Rz(z) · Rx(x) · Ry(y)` (angles in degrees), as [`crate::bvh`]'s forward kinematics
//! reads them. Blending poses in Euler angles takes detours and flips at ±180°, so synthesis
//! interpolates quaternions and converts back to the joint's own channel order.

/// A rotation as a unit quaternion `w + xi + yj + zk`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quat {
    pub w: f64,
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

pub type Mat3 = [[f64; 3]; 3];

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

    /// Composes Euler angles in listed order: `axes[0]` outermost (`R = R0 · R1 · R2`).
    pub fn from_euler(axes: &[usize], degrees: &[f64]) -> Quat {
        axes.iter().zip(degrees).fold(Quat::IDENTITY, |q, (&a, &d)| q * Quat::about_axis(a, d))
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

    pub fn to_matrix(self) -> Mat3 {
        let Quat { w, x, y, z } = self;
        [
            [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
            [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
            [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)],
        ]
    }

    /// Rotates a vector.
    pub fn rotate(self, v: [f64; 3]) -> [f64; 3] {
        let m = self.to_matrix();
        [
            m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
            m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
            m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
        ]
    }

    /// Euler angles (degrees) for three distinct axes in listed order, so that
    /// `from_euler(axes, &to_euler(axes))` is this rotation. Near gimbal lock the middle angle
    /// is ±90° and the outer angle takes the whole remaining turn.
    pub fn to_euler(self, axes: [usize; 3]) -> [f64; 3] {
        let m = self.to_matrix();
        let [a, b, c] = axes;
        // +1 for cyclic orders (XYZ, YZX, ZXY), −1 for the others.
        let s = if (b + 3 - a) % 3 == 1 { 1.0 } else { -1.0 };
        let sin_mid = (s * m[a][c]).clamp(-1.0, 1.0);
        let mid = sin_mid.asin();
        let (outer, inner) = if sin_mid.abs() < 1.0 - 1e-10 {
            ((-s * m[b][c]).atan2(m[c][c]), (-s * m[a][b]).atan2(m[a][a]))
        } else {
            // Gimbal lock: only outer ± inner is defined; put it all on the outer angle.
            ((s * m[c][b]).atan2(m[b][b]), 0.0)
        };
        [outer.to_degrees(), mid.to_degrees(), inner.to_degrees()]
    }
}

/// Of two equivalent Euler triples, the one closer to `previous` (avoids 360° jumps between
/// frames, which would read as a spin in players that interpolate channels).
pub fn unwrap_degrees(angles: &mut [f64], previous: &[f64]) {
    for (a, p) in angles.iter_mut().zip(previous) {
        while *a - *p > 180.0 {
            *a -= 360.0;
        }
        while *a - *p < -180.0 {
            *a += 360.0;
        }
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

    const ORDERS: [[usize; 3]; 6] = [[0, 1, 2], [0, 2, 1], [1, 0, 2], [1, 2, 0], [2, 0, 1], [2, 1, 0]];

    fn close(a: Quat, b: Quat) -> bool {
        a.angle_to(b) < 1e-6
    }

    #[test]
    fn euler_round_trips_in_every_order() {
        let mut seed = 7u64;
        let mut next = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 340.0 - 170.0
        };
        for order in ORDERS {
            for _ in 0..200 {
                let angles = [next(), next() * 0.5, next()];
                let q = Quat::from_euler(&order, &angles);
                let back = q.to_euler(order);
                assert!(close(q, Quat::from_euler(&order, &back)), "{order:?} {angles:?} -> {back:?}");
            }
            // Gimbal lock still reproduces the rotation.
            let q = Quat::from_euler(&order, &[30.0, 90.0, 20.0]);
            assert!(close(q, Quat::from_euler(&order, &q.to_euler(order))), "{order:?} at lock");
        }
    }

    #[test]
    fn matrix_matches_axis_rotations() {
        // Rz(90°) takes x to y.
        let v = Quat::about_axis(2, 90.0).rotate([1.0, 0.0, 0.0]);
        assert!((v[0]).abs() < 1e-12 && (v[1] - 1.0).abs() < 1e-12);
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
        let mut a = [179.0, -170.0];
        unwrap_degrees(&mut a, &[-179.0, 175.0]);
        assert_eq!(a, [-181.0, 190.0]);
    }
}
