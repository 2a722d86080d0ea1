//! The BVH reader (nodes/motion/src/bvh.rs), then what every command does next with a take:
//! forward kinematics, bone lengths, writing it back.
#![no_main]

use ggflow_fuzz::{shown, text};
use ggflow_motion::Bvh;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some(text) = text(data) else { return };
    match Bvh::parse(text, "fuzz.bvh") {
        Ok(bvh) => {
            let _ = (bvh.fps(), bvh.duration());
            let pos = bvh.forward_kinematics();
            if bvh.num_frames > 0 {
                let _ = bvh.bone_lengths(&pos, 0);
            }
            let _ = bvh.to_bvh_string();
        }
        Err(e) => {
            shown(e);
        }
    }
});
