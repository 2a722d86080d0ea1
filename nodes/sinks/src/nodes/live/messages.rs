//! The JSON messages of `live_sink` (documented in `docs/live.md`).
//!
//! The skeleton, gesture and end messages are rare and go through serde; a pose message is
//! formatted by hand into a reused buffer (30 or more a second, per stream).

use std::fmt::Write as _;
use std::sync::Arc;

use ggflow_core::{Micros, NodeError};
use ggflow_motion::{Bvh, Channel};
use serde::Serialize;
use serde_json::Value;

/// One joint as the pose messages address it: a ROOT or JOINT of the hierarchy (End Sites are
/// listed apart, they have no channels).
#[derive(Debug, Clone)]
struct JointPlan {
    /// Index of each rotation channel in a frame, in the joint's channel order.
    rotations: Vec<usize>,
    /// Per axis: the position channel's index in a frame, or `None` (the OFFSET holds then).
    position: [Option<usize>; 3],
    offset: [f64; 3],
}

impl JointPlan {
    fn has_position(&self) -> bool {
        self.position.iter().any(Option::is_some)
    }
}

/// The channel layout of a motion stream, read once from its HIERARCHY text.
#[derive(Debug, Clone)]
pub(crate) struct Layout {
    pub(crate) num_channels: usize,
    joints: Vec<JointPlan>,
    /// The joints (other than the first root) whose position channels a pose reports.
    positioned: Vec<usize>,
    /// The skeleton message.
    pub(crate) message: String,
}

#[derive(Serialize)]
struct SkeletonMessage<'a> {
    #[serde(rename = "type")]
    kind: &'static str,
    fps: f64,
    joints: Vec<JointMessage<'a>>,
    end_sites: Vec<EndSiteMessage>,
    hierarchy: &'a str,
}

#[derive(Serialize)]
struct JointMessage<'a> {
    name: &'a str,
    parent: Option<usize>,
    offset: [f64; 3],
    channels: Vec<&'static str>,
}

#[derive(Serialize)]
struct EndSiteMessage {
    parent: usize,
    offset: [f64; 3],
}

impl Layout {
    /// Parses `skeleton` (BVH HIERARCHY text, as [`ggflow_core::MotionFrame`] carries it) with
    /// the motion crate's parser, the one every BVH in the project goes through.
    pub(crate) fn new(skeleton: &Arc<str>, fps: f64) -> Result<Layout, NodeError> {
        if !(fps.is_finite() && fps > 0.0) {
            return Err(NodeError::input(format!("live_sink: the motion stream's frame rate {fps} is not positive")));
        }
        // The parser reads whole files: an empty MOTION section completes the hierarchy.
        let sep = if skeleton.ends_with('\n') { "" } else { "\n" };
        let text = format!("{skeleton}{sep}MOTION\nFrames: 0\nFrame Time: {}\n", 1.0 / fps);
        let bvh = Bvh::parse(&text, "the motion stream's skeleton")
            .map_err(|e| NodeError::input(format!("live_sink: the motion skeleton is not BVH HIERARCHY text: {e}")))?;
        // BVH indices (End Sites included) → indices in `joints` (End Sites left out).
        let mut index = vec![None; bvh.joints.len()];
        let mut next = 0usize;
        for (i, j) in bvh.joints.iter().enumerate() {
            if !j.end_site {
                index[i] = Some(next);
                next += 1;
            }
        }
        // The nearest ancestor that is a joint (a JOINT inside an End Site is malformed but
        // parses; hang it on the End Site's joint).
        let ancestor = |mut p: Option<usize>| {
            while let Some(i) = p {
                if let Some(k) = index[i] {
                    return Some(k);
                }
                p = bvh.joints[i].parent;
            }
            None
        };
        let mut joints = Vec::new();
        let mut joint_messages = Vec::new();
        let mut end_sites = Vec::new();
        for j in &bvh.joints {
            if j.end_site {
                if let Some(parent) = ancestor(j.parent) {
                    end_sites.push(EndSiteMessage { parent, offset: j.offset });
                }
                continue;
            }
            let mut plan = JointPlan { rotations: Vec::new(), position: [None; 3], offset: j.offset };
            for (k, c) in j.channels.iter().enumerate() {
                let at = j.first_channel + k;
                if c.is_rotation() {
                    plan.rotations.push(at);
                } else {
                    plan.position[c.axis()] = Some(at);
                }
            }
            joints.push(plan);
            joint_messages.push(JointMessage {
                name: &j.name,
                parent: ancestor(j.parent),
                offset: j.offset,
                channels: j.channels.iter().map(|c: &Channel| c.name()).collect(),
            });
        }
        if joints.is_empty() {
            return Err(NodeError::input("live_sink: the motion skeleton has no joint"));
        }
        let positioned = (1..joints.len()).filter(|&i| joints[i].has_position()).collect();
        let message = serde_json::to_string(&SkeletonMessage {
            kind: "skeleton",
            fps,
            joints: joint_messages,
            end_sites,
            hierarchy: skeleton,
        })
        .map_err(NodeError::other)?;
        Ok(Layout { num_channels: bvh.num_channels, joints, positioned, message })
    }

    /// Formats the pose message of one frame into `out` (cleared first). `channels` has
    /// `num_channels` values (the caller checks).
    pub(crate) fn pose(&self, out: &mut String, num: &mut ryu::Buffer, time: Micros, index: u64, channels: &[f64]) {
        let value = |i: usize| channels.get(i).copied().unwrap_or(f64::NAN);
        let vec3 = |out: &mut String, num: &mut ryu::Buffer, plan: &JointPlan| {
            out.push('[');
            for axis in 0..3 {
                if axis > 0 {
                    out.push(',');
                }
                push_number(out, num, plan.position[axis].map_or(plan.offset[axis], value));
            }
            out.push(']');
        };
        out.clear();
        out.push_str("{\"type\":\"pose\",\"t\":");
        push_number(out, num, time as f64 / 1e6);
        let _ = write!(out, ",\"frame\":{index},\"root\":");
        vec3(out, num, &self.joints[0]);
        out.push_str(",\"rotations\":[");
        for (k, j) in self.joints.iter().enumerate() {
            if k > 0 {
                out.push(',');
            }
            out.push('[');
            for (r, &at) in j.rotations.iter().enumerate() {
                if r > 0 {
                    out.push(',');
                }
                push_number(out, num, value(at));
            }
            out.push(']');
        }
        out.push(']');
        if !self.positioned.is_empty() {
            out.push_str(",\"positions\":{");
            for (k, &j) in self.positioned.iter().enumerate() {
                if k > 0 {
                    out.push(',');
                }
                let _ = write!(out, "\"{j}\":");
                vec3(out, num, &self.joints[j]);
            }
            out.push('}');
        }
        out.push('}');
    }
}

/// A number as the BVH recording has it (6 decimals; shortest form, no `-0`); JSON has no
/// NaN or infinity: `null`.
fn push_number(out: &mut String, num: &mut ryu::Buffer, v: f64) {
    if !v.is_finite() {
        out.push_str("null");
        return;
    }
    let rounded = (v * 1e6).round() / 1e6;
    if rounded == 0.0 {
        out.push('0');
        return;
    }
    let text = num.format_finite(rounded);
    out.push_str(text.strip_suffix(".0").unwrap_or(text));
}

/// `{"type":"gesture", ...}`: the timeline's event object with the type first.
pub(crate) fn gesture(event: &Value) -> Result<String, NodeError> {
    let body = serde_json::to_string(event).map_err(NodeError::other)?;
    Ok(match body.strip_prefix('{') {
        Some(rest) if rest != "}" => format!("{{\"type\":\"gesture\",{rest}"),
        _ => "{\"type\":\"gesture\"}".to_string(),
    })
}

#[derive(Serialize)]
struct EndMessage {
    #[serde(rename = "type")]
    kind: &'static str,
    frames: u64,
    gestures: u64,
    dropped_poses: u64,
    dropped_poses_here: u64,
    interrupted: Option<bool>,
}

/// The last message. `interrupted` is whether Ctrl-C ended the run (`None`, `null`, where the
/// executor cannot be stopped).
pub(crate) fn end(
    frames: u64,
    gestures: u64,
    dropped_poses: u64,
    dropped_poses_here: u64,
    interrupted: Option<bool>,
) -> String {
    let m = EndMessage { kind: "end", frames, gestures, dropped_poses, dropped_poses_here, interrupted };
    // Plain integers and a null: serialising cannot fail.
    serde_json::to_string(&m).unwrap_or_else(|_| String::from("{\"type\":\"end\"}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    const SKELETON: &str = "HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 90 0\n\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n\tJOINT Spine\n\t{\n\t\tOFFSET 0 10 0\n\t\tCHANNELS 3 Zrotation Xrotation Yrotation\n\t\tEnd Site\n\t\t{\n\t\t\tOFFSET 0 5 0\n\t\t}\n\t}\n\tJOINT Arm\n\t{\n\t\tOFFSET 5 0 0\n\t\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n\t}\n}\n";

    #[test]
    fn end_sites_are_listed_apart_and_positions_only_where_channels_are() {
        let layout = Layout::new(&Arc::from(SKELETON), 30.0).unwrap();
        let v: Value = serde_json::from_str(&layout.message).unwrap();
        assert_eq!(v["joints"].as_array().unwrap().len(), 3);
        assert_eq!(v["joints"][2]["parent"], 0);
        assert_eq!(v["end_sites"][0]["parent"], 1);
        let channels: Vec<f64> = (0..15).map(|i| i as f64 * 1.5 - 0.0000004).collect();
        let mut out = String::new();
        layout.pose(&mut out, &mut ryu::Buffer::new(), 1_233_333, 37, &channels);
        assert_eq!(
            out,
            r#"{"type":"pose","t":1.233333,"frame":37,"root":[0,1.5,3],"rotations":[[4.5,6,7.5],[9,10.5,12],[18,19.5,21]],"positions":{"2":[13.5,15,16.5]}}"#
        );
    }

    #[test]
    fn a_gesture_message_is_the_timeline_event_with_its_type_first() {
        let m = gesture(&serde_json::json!({"b": 1, "a": [2]})).unwrap();
        assert_eq!(m, r#"{"type":"gesture","a":[2],"b":1}"#);
    }
}
