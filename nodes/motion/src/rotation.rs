//! Joint rotations to and from BVH Euler channels.
//!
//! BVH lists a joint's rotation channels in the order they compose: channels `Z X Y` mean
//! `R = Rz(z) · Rx(x) · Ry(y)` (angles in degrees), as [`crate::bvh`]'s forward kinematics
//! reads them. Blending poses in Euler angles takes detours and flips at ±180°, so synthesis
//! interpolates quaternions ([`crate::math::Quat`]) and converts back to the joint's own
//! channel order; [`crate::math::unwrap_deg`] then keeps each channel continuous.

use crate::math::Quat;

impl Quat {
    /// Composes Euler angles in listed order: `axes[0]` outermost (`R = R0 · R1 · R2`).
    pub fn from_euler(axes: &[usize], degrees: &[f64]) -> Quat {
        axes.iter().zip(degrees).fold(Quat::IDENTITY, |q, (&a, &d)| q * Quat::about_axis(a, d))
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
}
