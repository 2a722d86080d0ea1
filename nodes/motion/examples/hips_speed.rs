//! Diagnostic: hips and wrist speeds of a take.
use ggflow_motion::segment::smoothed_speed;
use ggflow_motion::skeleton::{detect, RolePositions, SkeletonMap};
use ggflow_motion::Bvh;
fn main() {
    for path in std::env::args().skip(1) {
        let Ok(b) = Bvh::read(&path) else { continue };
        let maps = SkeletonMap::builtin();
        let Ok((_, r)) = detect(&b, &maps) else { continue };
        let Ok((rp, _)) = RolePositions::from_bvh(&b, &r, None) else { continue };
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
        let h = rp.hips.as_ref().map(|t| smoothed_speed(t, rp.fps, 0.1)).unwrap_or_default();
        let l = rp.left.wrist.as_ref().map(|t| smoothed_speed(t, rp.fps, 0.1)).unwrap_or_default();
        let rr = rp.right.wrist.as_ref().map(|t| smoothed_speed(t, rp.fps, 0.1)).unwrap_or_default();
        let hp = rp.hips.as_ref().map(|t| (t[0], t[t.len() - 1])).unwrap_or_default();
        println!(
            "{path}: mean speed hips {:.3} wristL {:.3} wristR {:.3} m/s; hips start {:?} end {:?}",
            mean(&h),
            mean(&l),
            mean(&rr),
            hp.0,
            hp.1
        );
    }
}
