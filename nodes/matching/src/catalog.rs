//! What matching needs of a database: the strokes a run may use, their durations, their
//! normalised parameters and where each stroke's wrists start and end.
//!
//! Wrist positions are stored in world space, which differs between takes (a speaker standing
//! elsewhere, facing elsewhere). Synthesis replays every stroke on a fixed body placement, so
//! transitions are judged in the **body frame**: wrist minus root position, rotated into the
//! root joint's orientation.

use std::sync::Arc;

use ggflow_core::NodeError;
use ggflow_motion::db::{Database, Stroke, Take};
use ggflow_motion::math::Quat;
use ggflow_motion::params::Side;
use ggflow_motion::Bvh;

/// Which strokes a run may use.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Restriction {
    /// Only this speaker's strokes (empty: any).
    pub speaker: String,
    /// Only this take's strokes (empty: any).
    pub take: String,
}

/// The allowed strokes of a database, in database order.
#[derive(Debug, Clone)]
pub struct Catalog {
    pub db: Arc<Database>,
    /// Database stroke id of each allowed stroke.
    pub ids: Vec<u32>,
    /// Duration (s).
    pub durations: Vec<f64>,
    /// Parameters normalised 0–1 by the database ranges: 12 per stroke (left hand then right,
    /// in `PARAM_NAMES` order), NaN where missing.
    pub values: Vec<[f64; 12]>,
    /// Body-frame wrist positions (metres; left xyz, right xyz) at the first and last frame.
    pub start_wrists: Vec<[f64; 6]>,
    pub end_wrists: Vec<[f64; 6]>,
    /// The skeleton (BVH hierarchy text) every allowed stroke is on.
    pub hierarchy: String,
}

/// Root position (file units) and orientation of one frame of channel values.
fn root_placement(skeleton: &Bvh, frame: &[f32]) -> ([f64; 3], Quat) {
    let Some(root) = skeleton.joints.first() else { return ([0.0; 3], Quat::IDENTITY) };
    let mut position = [0.0; 3];
    let mut axes = Vec::with_capacity(3);
    let mut degrees = Vec::with_capacity(3);
    for (k, c) in root.channels.iter().enumerate() {
        let v = frame.get(root.first_channel + k).copied().unwrap_or(0.0) as f64;
        if c.is_rotation() {
            axes.push(c.axis());
            degrees.push(v);
        } else {
            position[c.axis()] = v;
        }
    }
    (position, Quat::from_euler(&axes, &degrees))
}

fn body_frame(wrists: &[f32; 6], root: ([f64; 3], Quat), metres_per_unit: f64) -> [f64; 6] {
    let (p, q) = root;
    let inv = q.conj();
    let mut out = [f64::NAN; 6];
    for hand in 0..2 {
        let w = [wrists[3 * hand] as f64, wrists[3 * hand + 1] as f64, wrists[3 * hand + 2] as f64];
        let d = [w[0] - p[0] * metres_per_unit, w[1] - p[1] * metres_per_unit, w[2] - p[2] * metres_per_unit];
        out[3 * hand..3 * hand + 3].copy_from_slice(&inv.rotate(d));
    }
    out
}

impl Catalog {
    /// The allowed strokes of `db`. Strokes must share one skeleton to be spliced together:
    /// the skeleton of the first allowed take is used and strokes on others are left out.
    pub fn new(db: Arc<Database>, restriction: &Restriction) -> Result<Catalog, NodeError> {
        let allowed_take = |i: usize| {
            let t = &db.takes()[i];
            (restriction.speaker.is_empty() || t.speaker == restriction.speaker)
                && (restriction.take.is_empty() || t.name == restriction.take)
        };
        let Some(first) = (0..db.takes().len()).find(|&i| allowed_take(i) && !db.take_strokes(i).is_empty()) else {
            return Err(NodeError::input(format!(
                "the gesture database has no strokes{}{}",
                if restriction.speaker.is_empty() {
                    String::new()
                } else {
                    format!(" by speaker `{}`", restriction.speaker)
                },
                if restriction.take.is_empty() { String::new() } else { format!(" in take `{}`", restriction.take) },
            )));
        };
        let hierarchy = db.takes()[first].hierarchy.clone();
        let mut catalog = Catalog {
            db: db.clone(),
            ids: Vec::new(),
            durations: Vec::new(),
            values: Vec::new(),
            start_wrists: Vec::new(),
            end_wrists: Vec::new(),
            hierarchy,
        };
        for (ti, take) in db.takes().iter().enumerate() {
            if !allowed_take(ti) || take.hierarchy != catalog.hierarchy {
                continue;
            }
            let text = format!("{}MOTION\nFrames: 0\nFrame Time: {}\n", take.hierarchy, 1.0 / take.fps);
            let skeleton = Bvh::parse(&text, &take.name).map_err(NodeError::other)?;
            for id in db.take_strokes(ti) {
                let s = &db.strokes()[id];
                let Some((start_wrists, end_wrists)) = stroke_endpoints(&skeleton, take, s) else { continue };
                let mut values = [f64::NAN; 12];
                for (side, offset) in [(Side::Left, 0), (Side::Right, 6)] {
                    for (k, v) in s.hand(side).to_array().iter().enumerate() {
                        if let Some(v) = v.and_then(|v| db.normalize(side, k, v)) {
                            values[offset + k] = v;
                        }
                    }
                }
                catalog.ids.push(id as u32);
                catalog.durations.push(s.frames() as f64 / take.fps);
                catalog.values.push(values);
                catalog.start_wrists.push(start_wrists);
                catalog.end_wrists.push(end_wrists);
            }
        }
        Ok(catalog)
    }

    pub fn len(&self) -> usize {
        self.ids.len()
    }

    pub fn is_empty(&self) -> bool {
        self.ids.is_empty()
    }

    /// The largest wrist distance (m) between the end of stroke `a` and the start of `b`.
    pub fn transition_distance(&self, a: usize, b: usize) -> f64 {
        wrist_distance(&self.end_wrists[a], &self.start_wrists[b])
    }
}

/// Body-frame wrist positions (m) at the first and last frame of `stroke` of `take`, whose
/// skeleton is `skeleton`; `None` for a stroke without frames.
pub fn stroke_endpoints(skeleton: &Bvh, take: &Take, stroke: &Stroke) -> Option<([f64; 6], [f64; 6])> {
    let (first, last) = (stroke.wrists.first()?, stroke.wrists.last()?);
    let nc = take.num_channels;
    let root_at = |f: usize| {
        if nc > 0 && stroke.channels.len() >= (f + 1) * nc {
            root_placement(skeleton, &stroke.channels[f * nc..(f + 1) * nc])
        } else {
            ([0.0; 3], Quat::IDENTITY)
        }
    };
    let metres = take.units.to_metres();
    Some((body_frame(first, root_at(0), metres), body_frame(last, root_at(stroke.frames().saturating_sub(1)), metres)))
}

/// The larger of the two wrists' distances (m); missing wrists count as 0.
pub fn wrist_distance(a: &[f64; 6], b: &[f64; 6]) -> f64 {
    let mut worst = 0.0f64;
    for hand in 0..2 {
        let d: f64 = (0..3).map(|k| (a[3 * hand + k] - b[3 * hand + k]).powi(2)).sum::<f64>().sqrt();
        if d.is_finite() {
            worst = worst.max(d);
        }
    }
    worst
}
