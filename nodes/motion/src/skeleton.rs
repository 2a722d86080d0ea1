//! Skeleton maps: joint names → roles, detection, units.
//!
//! A skeleton map is a RON file (`nodes/motion/skeletons/*.ron`, embedded with
//! `include_str!`; users load their own with [`SkeletonMap::load`]). Each role lists
//! candidate joint names, tried in order; End Sites are named `<parent>_End` (see
//! [`crate::bvh`]). Names are compared after [`normalize_name`] (namespace such as
//! `mixamorig:` stripped, lower case, `_ - . space` removed).
//!
//! A role with no candidate present in the file is *missing*: it is reported in
//! [`ResolvedSkeleton::missing`] and every parameter that needs it is `None`; nothing is
//! guessed (no fingers → hand opening unavailable).
//!
//! Detection ([`detect`]): score = weighted mean, over the categories a map declares, of the
//! fraction found: core roles (hips, spine, neck, head, shoulders, elbows, wrists, hand
//! bases) weight 0.6, signature joints 0.3, finger roles 0.1; ties broken by the absolute
//! number of names found. Signature joints are names characteristic of a skeleton that no
//! role needs (e.g. `HeadEnd`, `body_world`).

use crate::bvh::{Bvh, Positions};
use crate::error::{MotionError, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Length unit of a file. Parameters are always computed in metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Units {
    Metres,
    Centimetres,
    Millimetres,
    Inches,
    /// Metres per file unit.
    Scale(f64),
}

impl Units {
    /// Metres per file unit.
    pub fn to_metres(self) -> f64 {
        match self {
            Units::Metres => 1.0,
            Units::Centimetres => 0.01,
            Units::Millimetres => 0.001,
            Units::Inches => 0.0254,
            Units::Scale(s) => s,
        }
    }
    /// Detect from the skeleton's height (extent along `up` in frame 0): 0.3–3 → m,
    /// 30–300 → cm, 300–3000 → mm. Inches cannot be told from cm by height: declare them.
    pub fn detect(pos: &Positions, up: Axis, file: &str) -> Result<Units> {
        if pos.num_frames == 0 {
            return Err(MotionError::Invalid {
                file: file.to_string(),
                msg: "the take has no frames (MOTION says Frames: 0)".into(),
            });
        }
        let h = skeleton_height(pos, up);
        if (0.3..=3.0).contains(&h) {
            Ok(Units::Metres)
        } else if (30.0..=300.0).contains(&h) {
            Ok(Units::Centimetres)
        } else if (300.0..=3000.0).contains(&h) {
            Ok(Units::Millimetres)
        } else {
            Err(MotionError::UnknownUnits { file: file.to_string(), height: h })
        }
    }
}

/// Height (max − min along `up`) of all joints in frame 0 (0 when there are no frames).
pub fn skeleton_height(pos: &Positions, up: Axis) -> f64 {
    if pos.num_frames == 0 {
        return 0.0;
    }
    let a = up.index();
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for j in 0..pos.num_joints {
        let v = pos.get(0, j)[a];
        lo = lo.min(v);
        hi = hi.max(v);
    }
    hi - lo
}

/// A coordinate axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum Axis {
    X,
    #[default]
    Y,
    Z,
}

impl Axis {
    pub fn index(self) -> usize {
        match self {
            Axis::X => 0,
            Axis::Y => 1,
            Axis::Z => 2,
        }
    }
    pub fn unit(self) -> [f64; 3] {
        let mut u = [0.0; 3];
        u[self.index()] = 1.0;
        u
    }
}

/// Candidate joint names for the roles of one side.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SideMap {
    /// The shoulder joint proper (start of the upper arm), not the clavicle.
    pub shoulder: Vec<String>,
    /// Elbow (start of the forearm).
    pub elbow: Vec<String>,
    /// Wrist.
    pub wrist: Vec<String>,
    /// Hand base (the point fingertip distances are measured from).
    pub hand_base: Vec<String>,
    pub thumb_tip: Vec<String>,
    pub index_tip: Vec<String>,
    pub middle_tip: Vec<String>,
    pub ring_tip: Vec<String>,
    pub pinky_tip: Vec<String>,
}

/// A skeleton map (one RON file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SkeletonMap {
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// Declared units; `None` = detect from the skeleton height.
    #[serde(default)]
    pub units: Option<Units>,
    #[serde(default)]
    pub up: Axis,
    #[serde(default)]
    pub hips: Vec<String>,
    #[serde(default)]
    pub spine: Vec<String>,
    #[serde(default)]
    pub neck: Vec<String>,
    #[serde(default)]
    pub head: Vec<String>,
    #[serde(default)]
    pub left: SideMap,
    #[serde(default)]
    pub right: SideMap,
    /// Characteristic joint names used only for detection.
    #[serde(default)]
    pub signature: Vec<String>,
}

/// The embedded maps: (file name, RON text).
pub const BUILTIN_RON: &[(&str, &str)] = &[
    ("zeggs.ron", include_str!("../skeletons/zeggs.ron")),
    ("genea2023.ron", include_str!("../skeletons/genea2023.ron")),
    ("mixamo.ron", include_str!("../skeletons/mixamo.ron")),
    ("mocapbank.ron", include_str!("../skeletons/mocapbank.ron")),
    ("cmu.ron", include_str!("../skeletons/cmu.ron")),
    ("trinity.ron", include_str!("../skeletons/trinity.ron")),
    ("beat.ron", include_str!("../skeletons/beat.ron")),
    ("ggflow.ron", include_str!("../skeletons/ggflow.ron")),
];

impl SkeletonMap {
    /// Parse RON text; `file` names it in errors.
    pub fn from_ron(text: &str, file: &str) -> Result<SkeletonMap> {
        ron::from_str(text).map_err(|e| MotionError::SkeletonMap { file: file.to_string(), msg: e.to_string() })
    }
    /// Load a user map from a path.
    pub fn load(path: impl AsRef<Path>) -> Result<SkeletonMap> {
        let p = path.as_ref();
        let name = p.display().to_string();
        let text = std::fs::read_to_string(p).map_err(|e| MotionError::io(&name, e))?;
        SkeletonMap::from_ron(&text, &name)
    }
    /// All embedded maps.
    pub fn builtin() -> Vec<SkeletonMap> {
        BUILTIN_RON.iter().filter_map(|(f, t)| SkeletonMap::from_ron(t, f).ok()).collect()
    }
    /// The maps to detect among: a user's map file (tried first, so that a corpus may mix it
    /// with the built-in skeletons), then the embedded ones.
    pub fn builtin_and(user: Option<&Path>) -> Result<Vec<SkeletonMap>> {
        let mut maps = SkeletonMap::builtin();
        if let Some(p) = user {
            maps.insert(0, SkeletonMap::load(p)?);
        }
        Ok(maps)
    }
    /// An embedded map by name (`zeggs`, `genea2023`, `mixamo`, `mocapbank`, `cmu`, `trinity`, `beat`,
    /// `ggflow`).
    pub fn builtin_named(name: &str) -> Option<SkeletonMap> {
        SkeletonMap::builtin().into_iter().find(|m| m.name == name)
    }
    /// Serialize as RON.
    pub fn to_ron(&self) -> String {
        ron::ser::to_string_pretty(self, ron::ser::PrettyConfig::default()).unwrap_or_default()
    }

    /// Resolve roles to joint indices of `bvh`.
    pub fn resolve(&self, bvh: &Bvh) -> ResolvedSkeleton {
        let names: Vec<String> = bvh.joints.iter().map(|j| normalize_name(&j.name)).collect();
        let find = |cands: &Vec<String>| -> Option<usize> {
            cands.iter().find_map(|c| {
                let n = normalize_name(c);
                names.iter().position(|x| *x == n)
            })
        };
        let mut missing = Vec::new();
        // [core, fingers]: declared, found
        let mut declared = [0usize; 2];
        let mut found = [0usize; 2];
        let mut get = |role: &str, c: &Vec<String>, cat: usize| -> Option<usize> {
            if !c.is_empty() {
                declared[cat] += 1;
            }
            let r = find(c);
            if r.is_some() {
                found[cat] += 1;
            } else {
                missing.push(role.to_string());
            }
            r
        };
        let hips = get("hips", &self.hips, 0);
        let spine = get("spine", &self.spine, 0);
        let neck = get("neck", &self.neck, 0);
        let head = get("head", &self.head, 0);
        let mut side = |s: &str, m: &SideMap| ResolvedSide {
            shoulder: get(&format!("{s}.shoulder"), &m.shoulder, 0),
            elbow: get(&format!("{s}.elbow"), &m.elbow, 0),
            wrist: get(&format!("{s}.wrist"), &m.wrist, 0),
            hand_base: get(&format!("{s}.hand_base"), &m.hand_base, 0),
            thumb_tip: get(&format!("{s}.thumb_tip"), &m.thumb_tip, 1),
            fingertips: [
                get(&format!("{s}.index_tip"), &m.index_tip, 1),
                get(&format!("{s}.middle_tip"), &m.middle_tip, 1),
                get(&format!("{s}.ring_tip"), &m.ring_tip, 1),
                get(&format!("{s}.pinky_tip"), &m.pinky_tip, 1),
            ],
        };
        let left = side("left", &self.left);
        let right = side("right", &self.right);
        let sig_found = self.signature.iter().filter(|s| names.contains(&normalize_name(s))).count();
        // weighted over the declared categories: core roles 0.6, signature 0.3, fingers 0.1
        let cats = [(0.6, found[0], declared[0]), (0.3, sig_found, self.signature.len()), (0.1, found[1], declared[1])];
        let (mut num, mut den) = (0.0, 0.0);
        for (w, f, d) in cats {
            if d > 0 {
                num += w * f as f64 / d as f64;
                den += w;
            }
        }
        let matched = found[0] + found[1] + sig_found;
        let score = if den > 0.0 { num / den } else { 0.0 };
        ResolvedSkeleton {
            map: self.name.clone(),
            up: self.up,
            hips,
            spine,
            neck,
            head,
            left,
            right,
            missing,
            score,
            matched,
        }
    }
}

/// Normalise a joint name for matching: strip a namespace (`ns:` prefix, also `ns|`),
/// lower-case, drop `_`, `-`, `.` and spaces.
pub fn normalize_name(n: &str) -> String {
    let base = n.rsplit([':', '|']).next().unwrap_or(n);
    base.chars().filter(|c| !matches!(c, '_' | '-' | '.' | ' ')).flat_map(|c| c.to_lowercase()).collect()
}

/// Joint indices of one side's roles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ResolvedSide {
    pub shoulder: Option<usize>,
    pub elbow: Option<usize>,
    pub wrist: Option<usize>,
    pub hand_base: Option<usize>,
    pub thumb_tip: Option<usize>,
    /// Index, middle, ring, pinky tips.
    pub fingertips: [Option<usize>; 4],
}

/// A skeleton map resolved against one file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResolvedSkeleton {
    pub map: String,
    pub up: Axis,
    pub hips: Option<usize>,
    pub spine: Option<usize>,
    pub neck: Option<usize>,
    pub head: Option<usize>,
    pub left: ResolvedSide,
    pub right: ResolvedSide,
    /// Roles (`hips`, `left.index_tip`, …) not found in the file.
    pub missing: Vec<String>,
    /// Detection score 0..1.
    pub score: f64,
    /// Roles plus signature joints found.
    pub matched: usize,
}

/// Minimum detection score accepted by [`detect`].
pub const MIN_DETECT_SCORE: f64 = 0.5;

/// Detect which of `maps` a file uses (highest score, ties by matched count).
/// Errors with [`MotionError::UnknownSkeleton`] when the best score is below
/// [`MIN_DETECT_SCORE`].
pub fn detect<'m>(bvh: &Bvh, maps: &'m [SkeletonMap]) -> Result<(&'m SkeletonMap, ResolvedSkeleton)> {
    let mut best: Option<(&SkeletonMap, ResolvedSkeleton)> = None;
    for m in maps {
        let r = m.resolve(bvh);
        let better = match &best {
            None => true,
            Some((_, b)) => r.score > b.score + 1e-12 || ((r.score - b.score).abs() <= 1e-12 && r.matched > b.matched),
        };
        if better {
            best = Some((m, r));
        }
    }
    match best {
        Some((m, r)) if r.score >= MIN_DETECT_SCORE => Ok((m, r)),
        Some((m, r)) => {
            Err(MotionError::UnknownSkeleton { file: bvh.source.clone(), best: m.name.clone(), score: r.score })
        }
        None => Err(MotionError::UnknownSkeleton { file: bvh.source.clone(), best: "(no maps)".into(), score: 0.0 }),
    }
}

/// Trajectories of one arm's roles, metres; `None` where the role is missing.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ArmTracks {
    pub shoulder: Option<Vec<[f64; 3]>>,
    pub elbow: Option<Vec<[f64; 3]>>,
    pub wrist: Option<Vec<[f64; 3]>>,
    pub hand_base: Option<Vec<[f64; 3]>>,
    pub thumb_tip: Option<Vec<[f64; 3]>>,
    /// Index, middle, ring, pinky tips; `None` unless all four are present.
    pub fingertips: Option<[Vec<[f64; 3]>; 4]>,
}

/// Role trajectories of a take in metres, file axes.
#[derive(Debug, Clone, PartialEq)]
pub struct RolePositions {
    pub fps: f64,
    pub num_frames: usize,
    /// Unit vector pointing up.
    pub up: [f64; 3],
    pub hips: Option<Vec<[f64; 3]>>,
    pub spine: Option<Vec<[f64; 3]>>,
    pub neck: Option<Vec<[f64; 3]>>,
    pub head: Option<Vec<[f64; 3]>>,
    pub left: ArmTracks,
    pub right: ArmTracks,
}

impl RolePositions {
    /// FK + unit conversion. `units`: `None` = the map's declared units, else detected.
    pub fn from_bvh(bvh: &Bvh, skel: &ResolvedSkeleton, units: Option<Units>) -> Result<(RolePositions, Units)> {
        let pos = bvh.forward_kinematics();
        let units = match units {
            Some(u) => u,
            None => Units::detect(&pos, skel.up, &bvh.source)?,
        };
        Ok((RolePositions::from_positions(&pos, bvh.fps(), skel, units), units))
    }

    /// From already computed FK positions.
    pub fn from_positions(pos: &Positions, fps: f64, skel: &ResolvedSkeleton, units: Units) -> RolePositions {
        let s = units.to_metres();
        let track = |j: Option<usize>| -> Option<Vec<[f64; 3]>> {
            j.map(|j| {
                (0..pos.num_frames)
                    .map(|f| {
                        let p = pos.get(f, j);
                        [p[0] * s, p[1] * s, p[2] * s]
                    })
                    .collect()
            })
        };
        let arm = |r: &ResolvedSide| ArmTracks {
            shoulder: track(r.shoulder),
            elbow: track(r.elbow),
            wrist: track(r.wrist),
            hand_base: track(r.hand_base),
            thumb_tip: track(r.thumb_tip),
            fingertips: match r.fingertips {
                [Some(a), Some(b), Some(c), Some(d)] => {
                    match (track(Some(a)), track(Some(b)), track(Some(c)), track(Some(d))) {
                        (Some(a), Some(b), Some(c), Some(d)) => Some([a, b, c, d]),
                        _ => None,
                    }
                }
                _ => None,
            },
        };
        RolePositions {
            fps,
            num_frames: pos.num_frames,
            up: skel.up.unit(),
            hips: track(skel.hips),
            spine: track(skel.spine),
            neck: track(skel.neck),
            head: track(skel.head),
            left: arm(&skel.left),
            right: arm(&skel.right),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_maps_parse() {
        for (f, t) in BUILTIN_RON {
            let m = SkeletonMap::from_ron(t, f).unwrap_or_else(|e| panic!("{e}"));
            let back = SkeletonMap::from_ron(&m.to_ron(), f).expect("reparse");
            assert_eq!(m, back);
        }
        assert_eq!(SkeletonMap::builtin().len(), BUILTIN_RON.len());
    }

    #[test]
    fn a_users_map_comes_first() {
        assert_eq!(SkeletonMap::builtin_and(None).expect("builtin").len(), BUILTIN_RON.len());
        let dir = std::env::temp_dir().join(format!("ggflow-skeleton-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let path = dir.join("mine.ron");
        let mine =
            BUILTIN_RON[0].1.replacen(&format!("name: \"{}\"", SkeletonMap::builtin()[0].name), "name: \"mine\"", 1);
        std::fs::write(&path, mine).expect("write");
        let maps = SkeletonMap::builtin_and(Some(&path)).expect("maps");
        assert_eq!((maps.len(), maps[0].name.as_str()), (BUILTIN_RON.len() + 1, "mine"));
        let missing = dir.join("missing.ron");
        let e = SkeletonMap::builtin_and(Some(&missing)).expect_err("missing file");
        assert!(e.to_string().contains("missing.ron"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn normalize() {
        assert_eq!(normalize_name("mixamorig:LeftHand"), "lefthand");
        assert_eq!(normalize_name("b_l_index3_End"), "blindex3end");
    }

    fn fake(names: &[&str]) -> Bvh {
        let mut s = String::from("HIERARCHY\nROOT root\n{\nOFFSET 0 0 0\nCHANNELS 3 Xrotation Yrotation Zrotation\n");
        for n in names {
            s.push_str(&format!("JOINT {n}\n{{\nOFFSET 0 1 0\nCHANNELS 3 Xrotation Yrotation Zrotation\n}}\n"));
        }
        s.push_str("}\nMOTION\nFrames: 0\nFrame Time: 0.1\n");
        Bvh::parse(&s, "fake").expect("fake")
    }

    /// A file holding exactly a map's first candidates and signature names is detected as
    /// that map (the maps are mutually distinguishable).
    #[test]
    fn each_map_detects_itself() {
        let maps = SkeletonMap::builtin();
        for m in &maps {
            let mut names: Vec<String> = Vec::new();
            let mut push = |c: &Vec<String>| {
                if let Some(n) = c.first() {
                    if !n.ends_with("_End") && !names.contains(n) {
                        names.push(n.clone());
                    }
                }
            };
            for c in [&m.hips, &m.spine, &m.neck, &m.head] {
                push(c);
            }
            for sd in [&m.left, &m.right] {
                for c in [
                    &sd.shoulder,
                    &sd.elbow,
                    &sd.wrist,
                    &sd.hand_base,
                    &sd.thumb_tip,
                    &sd.index_tip,
                    &sd.middle_tip,
                    &sd.ring_tip,
                    &sd.pinky_tip,
                ] {
                    push(c);
                }
            }
            for n in &m.signature {
                if !n.ends_with("_End") && !names.contains(n) {
                    names.push(n.clone());
                }
            }
            // End Site names: give those joints an End Site via a joint named without `_End`
            let mut ends: Vec<String> = Vec::new();
            for sd in [&m.left, &m.right] {
                for c in [&sd.thumb_tip, &sd.index_tip, &sd.middle_tip, &sd.ring_tip, &sd.pinky_tip] {
                    if let Some(n) = c.first().and_then(|n| n.strip_suffix("_End")) {
                        ends.push(n.to_string());
                    }
                }
            }
            for n in &m.signature {
                if let Some(b) = n.strip_suffix("_End") {
                    ends.push(b.to_string());
                }
            }
            let mut s =
                String::from("HIERARCHY\nROOT root\n{\nOFFSET 0 0 0\nCHANNELS 3 Xrotation Yrotation Zrotation\n");
            for n in names.iter().filter(|n| n.as_str() != "root") {
                s.push_str(&format!("JOINT {n}\n{{\nOFFSET 0 1 0\nCHANNELS 3 Xrotation Yrotation Zrotation\n}}\n"));
            }
            for n in ends.iter().filter(|n| !names.contains(n)) {
                s.push_str(&format!("JOINT {n}\n{{\nOFFSET 0 1 0\nCHANNELS 3 Xrotation Yrotation Zrotation\nEnd Site\n{{\nOFFSET 0 1 0\n}}\n}}\n"));
            }
            s.push_str("}\nMOTION\nFrames: 0\nFrame Time: 0.1\n");
            let b = Bvh::parse(&s, &m.name).expect("fake");
            let (d, r) = detect(&b, &maps).expect("detect");
            assert_eq!(d.name, m.name, "score {}", r.score);
        }
    }

    #[test]
    fn detects_and_reports_missing() {
        let maps = SkeletonMap::builtin();
        let b = fake(&[
            "Hips",
            "Chest",
            "Chest2",
            "LeftCollar",
            "LeftShoulder",
            "LeftElbow",
            "LeftWrist",
            "RightCollar",
            "RightShoulder",
            "RightElbow",
            "RightWrist",
            "Neck",
            "Head",
        ]);
        let (m, r) = detect(&b, &maps).expect("detect");
        assert_eq!(m.name, "mocapbank");
        assert!(r.missing.iter().any(|x| x == "left.index_tip") || m.left.index_tip.is_empty());
        assert!(r.left.fingertips.iter().all(|x| x.is_none()));
        let b = fake(&["foo", "bar"]);
        assert!(matches!(detect(&b, &maps), Err(MotionError::UnknownSkeleton { .. })));
    }
}
