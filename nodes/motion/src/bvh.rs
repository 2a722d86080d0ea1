//! BVH reading, writing and forward kinematics.
//!
//! The reader takes what real exporters write: any channel order, 3 or 6 (or any other
//! number of) channels per joint, `End Site` blocks, tabs or spaces, CRLF line ends, a UTF-8
//! BOM, scientific notation, `{` on the `JOINT` line or on its own line, and blank lines
//! between frames. Errors name the file and the line.
//!
//! **Position channels replace the OFFSET** (Blender's and MotionBuilder's reading; the thesis
//! is silent on BVH): for a joint with `Xposition`/`Yposition`/`Zposition` channels, the
//! channel value is the joint's local translation for that axis; the OFFSET is used only for
//! axes without a position channel. (The ZeroEGGS root's Y channel is the absolute hips
//! height; the GENEA 2023 joints' translation channels repeat their OFFSET; adding both would
//! double bones.)
//!
//! `End Site` blocks become joints of their own with no channels (`end_site == true`), named
//! `<parent>_End`; they carry fingertip and head-top positions on many skeletons.

use crate::error::{MotionError, Result};
use crate::math::{add, axis_rot, dist, mat_mul, mat_vec, Mat3, IDENTITY};
use ggflow_core::{Spill, SpillError};
use std::fmt::Write as _;
use std::path::Path;

/// One BVH channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Channel {
    Xposition,
    Yposition,
    Zposition,
    Xrotation,
    Yrotation,
    Zrotation,
}

impl Channel {
    fn parse(s: &str) -> Option<Channel> {
        Some(match s.to_ascii_lowercase().as_str() {
            "xposition" => Channel::Xposition,
            "yposition" => Channel::Yposition,
            "zposition" => Channel::Zposition,
            "xrotation" => Channel::Xrotation,
            "yrotation" => Channel::Yrotation,
            "zrotation" => Channel::Zrotation,
            _ => return None,
        })
    }
    /// The name as written in BVH files.
    pub fn name(self) -> &'static str {
        match self {
            Channel::Xposition => "Xposition",
            Channel::Yposition => "Yposition",
            Channel::Zposition => "Zposition",
            Channel::Xrotation => "Xrotation",
            Channel::Yrotation => "Yrotation",
            Channel::Zrotation => "Zrotation",
        }
    }
    /// Axis index 0..3 (x, y, z).
    pub fn axis(self) -> usize {
        match self {
            Channel::Xposition | Channel::Xrotation => 0,
            Channel::Yposition | Channel::Yrotation => 1,
            Channel::Zposition | Channel::Zrotation => 2,
        }
    }
    pub fn is_rotation(self) -> bool {
        matches!(self, Channel::Xrotation | Channel::Yrotation | Channel::Zrotation)
    }
}

/// The largest BVH file read (an hour of 120 fps capture of a full body is about 1.5 GB).
pub const MAX_FILE_BYTES: u64 = 4 << 30;

/// How deep joints may nest: a human skeleton with fingers nests about 30; writing the hierarchy
/// recurses and indents per level, so an unbounded depth would overflow the stack.
pub const MAX_DEPTH: usize = 256;

/// The frame rates any motion file plausibly has (fps). One rule for every reader of motion —
/// `segment`, `db build` and `eval` — checked where the `Frame Time` is read, so the error names
/// the input file and its line.
pub const PLAUSIBLE_FPS: std::ops::RangeInclusive<f64> = 1.0..=1000.0;

/// Whether `fps` is a plausible frame rate ([`PLAUSIBLE_FPS`]).
pub fn plausible_fps(fps: f64) -> bool {
    fps.is_finite() && PLAUSIBLE_FPS.contains(&fps)
}

/// A joint (or End Site) of the hierarchy. Joints are stored in file (depth-first) order, so
/// a parent always precedes its children.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Joint {
    pub name: String,
    pub parent: Option<usize>,
    pub offset: [f64; 3],
    pub channels: Vec<Channel>,
    /// Index of this joint's first channel within a frame.
    pub first_channel: usize,
    /// True for an `End Site` (no channels).
    pub end_site: bool,
}

impl Joint {
    /// The joint's rotation channels in listed order: `(axis, index within a frame)`.
    pub fn rotation_channels(&self) -> Vec<(usize, usize)> {
        self.channels
            .iter()
            .enumerate()
            .filter(|(_, c)| c.is_rotation())
            .map(|(k, c)| (c.axis(), self.first_channel + k))
            .collect()
    }
}

/// A parsed BVH file: hierarchy plus motion (`num_frames × num_channels` values, row-major,
/// in file units; rotations in degrees).
#[derive(Debug, Clone, PartialEq)]
pub struct Bvh {
    /// Name used in error messages (usually the path).
    pub source: String,
    pub joints: Vec<Joint>,
    pub frame_time: f64,
    pub num_frames: usize,
    pub num_channels: usize,
    pub motion: Vec<f64>,
}

/// World joint positions from forward kinematics: `frame × joint` points, file units.
#[derive(Debug, Clone, PartialEq)]
pub struct Positions {
    pub num_frames: usize,
    pub num_joints: usize,
    pub data: Vec<[f64; 3]>,
}

impl Positions {
    #[inline]
    pub fn get(&self, frame: usize, joint: usize) -> [f64; 3] {
        self.data[frame * self.num_joints + joint]
    }
    /// The trajectory of one joint.
    pub fn joint_track(&self, joint: usize) -> Vec<[f64; 3]> {
        (0..self.num_frames).map(|f| self.get(f, joint)).collect()
    }
}

fn parse_num(tok: &str, file: &str, line: usize) -> Result<f64> {
    match tok.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(MotionError::NotANumber { file: file.to_string(), line, token: excerpt(tok) }),
    }
}

/// A token as an error message quotes it: at most 40 characters, so that a file of junk (a
/// megabyte of NUL bytes is one token) gives a one-line error.
fn excerpt(tok: &str) -> String {
    const MAX: usize = 40;
    match tok.char_indices().nth(MAX) {
        None => format!("{tok:?}"),
        Some((cut, _)) => format!("{:?}… ({} bytes)", &tok[..cut], tok.len()),
    }
}

fn syntax(file: &str, line: usize, msg: impl Into<String>) -> MotionError {
    MotionError::Syntax { file: file.to_string(), line, msg: msg.into() }
}

impl Bvh {
    /// Read a BVH file from disk. The file must start (after a byte-order mark and white
    /// space) with `HIERARCHY`, checked on its first bytes before the rest is read, and may be
    /// at most [`MAX_FILE_BYTES`] long: a device or a file of junk is refused at once.
    pub fn read(path: impl AsRef<Path>) -> Result<Bvh> {
        use std::io::Read;
        let path = path.as_ref();
        let name = path.display().to_string();
        let file = std::fs::File::open(path).map_err(|e| MotionError::io(&name, e))?;
        let mut reader = std::io::BufReader::new(file).take(MAX_FILE_BYTES + 1);
        let mut head = vec![0u8; 4096];
        let mut got = 0;
        while got < head.len() {
            match reader.read(&mut head[got..]).map_err(|e| MotionError::io(&name, e))? {
                0 => break,
                n => got += n,
            }
        }
        head.truncate(got);
        let start = head.strip_prefix("\u{feff}".as_bytes()).unwrap_or(&head);
        let start = &start[start.iter().position(|b| !b.is_ascii_whitespace()).unwrap_or(start.len())..];
        // (An empty file, or one cut inside the keyword, is the parser's to report.)
        let looks_like_bvh = start.starts_with(b"HIERARCHY") || b"HIERARCHY".starts_with(start);
        if !looks_like_bvh {
            return Err(MotionError::Invalid {
                file: name,
                msg: format!(
                    "not a BVH file: it does not start with HIERARCHY (it starts with {})",
                    excerpt(&String::from_utf8_lossy(&start[..start.len().min(40)]))
                ),
            });
        }
        let mut bytes = head;
        reader.read_to_end(&mut bytes).map_err(|e| MotionError::io(&name, e))?;
        if bytes.len() as u64 > MAX_FILE_BYTES {
            return Err(MotionError::Invalid {
                file: name,
                msg: format!("larger than {} GiB: not a BVH ggflow reads", MAX_FILE_BYTES >> 30),
            });
        }
        let text = String::from_utf8(bytes).map_err(|e| MotionError::Invalid {
            file: name.clone(),
            msg: format!("not UTF-8 text (byte {}): not a BVH file", e.utf8_error().valid_up_to()),
        })?;
        Bvh::parse(&text, &name)
    }

    /// Parse BVH text; `source` names the file in errors.
    pub fn parse(text: &str, source: &str) -> Result<Bvh> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        if text.trim().is_empty() {
            return Err(MotionError::Invalid { file: source.to_string(), msg: "empty file, not a BVH".into() });
        }
        let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l));
        let mut joints: Vec<Joint> = Vec::new();
        let mut stack: Vec<usize> = Vec::new();
        // Joint declared but its `{` not yet seen.
        let mut pending_open = false;
        let mut num_channels = 0usize;
        let mut seen_hierarchy = false;
        let mut last_line = 0usize;
        let mut in_motion = false;

        'lines: for (ln, raw) in lines.by_ref() {
            last_line = ln;
            let mut toks = raw.split_whitespace().peekable();
            while let Some(tok) = toks.next() {
                match tok {
                    "HIERARCHY" => seen_hierarchy = true,
                    "ROOT" | "JOINT" => {
                        if !seen_hierarchy {
                            return Err(syntax(source, ln, "expected HIERARCHY before ROOT"));
                        }
                        if pending_open {
                            return Err(syntax(source, ln, "expected `{` after joint name"));
                        }
                        let mut name_parts: Vec<&str> = Vec::new();
                        while let Some(t) = toks.peek() {
                            if *t == "{" {
                                break;
                            }
                            name_parts.push(t);
                            toks.next();
                        }
                        if name_parts.is_empty() {
                            return Err(syntax(source, ln, format!("{tok} without a name")));
                        }
                        if tok == "JOINT" && stack.is_empty() {
                            return Err(syntax(source, ln, "JOINT outside of any ROOT"));
                        }
                        let parent = if tok == "ROOT" { None } else { stack.last().copied() };
                        joints.push(Joint {
                            name: name_parts.join(" "),
                            parent,
                            offset: [0.0; 3],
                            channels: Vec::new(),
                            first_channel: num_channels,
                            end_site: false,
                        });
                        pending_open = true;
                    }
                    "End" => {
                        // "End Site"
                        if toks.peek().is_some_and(|t| t.eq_ignore_ascii_case("Site")) {
                            toks.next();
                        }
                        let Some(&parent) = stack.last() else {
                            return Err(syntax(source, ln, "End Site outside of a joint"));
                        };
                        let name = format!("{}_End", joints[parent].name);
                        joints.push(Joint {
                            name,
                            parent: Some(parent),
                            offset: [0.0; 3],
                            channels: Vec::new(),
                            first_channel: num_channels,
                            end_site: true,
                        });
                        pending_open = true;
                    }
                    "{" => {
                        if !pending_open {
                            return Err(syntax(source, ln, "unexpected `{`"));
                        }
                        pending_open = false;
                        if stack.len() >= MAX_DEPTH {
                            return Err(syntax(
                                source,
                                ln,
                                format!("joints nested more than {MAX_DEPTH} deep (a skeleton nests a few dozen)"),
                            ));
                        }
                        stack.push(joints.len() - 1);
                    }
                    "}" => {
                        if stack.pop().is_none() {
                            return Err(syntax(source, ln, "unbalanced `}`"));
                        }
                    }
                    "OFFSET" => {
                        let Some(&j) = stack.last() else {
                            return Err(syntax(source, ln, "OFFSET outside of a joint"));
                        };
                        let mut o = [0.0; 3];
                        for v in o.iter_mut() {
                            let t = toks.next().ok_or_else(|| syntax(source, ln, "OFFSET needs 3 numbers"))?;
                            *v = parse_num(t, source, ln)?;
                        }
                        joints[j].offset = o;
                    }
                    "CHANNELS" => {
                        let Some(&j) = stack.last() else {
                            return Err(syntax(source, ln, "CHANNELS outside of a joint"));
                        };
                        if joints[j].end_site {
                            return Err(syntax(source, ln, "CHANNELS inside an End Site"));
                        }
                        let t = toks.next().ok_or_else(|| syntax(source, ln, "CHANNELS needs a count"))?;
                        let n: usize = t.parse().map_err(|_| MotionError::NotANumber {
                            file: source.to_string(),
                            line: ln,
                            token: excerpt(t),
                        })?;
                        if n > 12 {
                            return Err(syntax(source, ln, format!("CHANNELS {n}: a joint has at most 6")));
                        }
                        let mut chans = Vec::with_capacity(n);
                        for _ in 0..n {
                            let t = toks.next().ok_or_else(|| {
                                syntax(source, ln, format!("CHANNELS declares {n} channels but lists fewer"))
                            })?;
                            chans.push(
                                Channel::parse(t)
                                    .ok_or_else(|| syntax(source, ln, format!("unknown channel {}", excerpt(t))))?,
                            );
                        }
                        joints[j].first_channel = num_channels;
                        num_channels += n;
                        joints[j].channels = chans;
                    }
                    "MOTION" => {
                        if !stack.is_empty() || pending_open {
                            return Err(syntax(source, ln, "MOTION before the hierarchy is closed"));
                        }
                        in_motion = true;
                        break 'lines;
                    }
                    other => {
                        return Err(syntax(source, ln, format!("unexpected token {} in HIERARCHY", excerpt(other))));
                    }
                }
            }
        }
        if !in_motion {
            return Err(syntax(source, last_line, "no MOTION section"));
        }
        if joints.is_empty() {
            return Err(syntax(source, last_line, "no ROOT joint"));
        }
        // Frames: N / Frame Time: T (either may have tabs, either order tolerated).
        let mut declared: Option<usize> = None;
        let mut frame_time: Option<f64> = None;
        while declared.is_none() || frame_time.is_none() {
            let Some((ln, raw)) = lines.next() else {
                return Err(syntax(source, last_line, "MOTION section lacks `Frames:` or `Frame Time:`"));
            };
            last_line = ln;
            let l = raw.trim();
            if l.is_empty() {
                continue;
            }
            if let Some(rest) = strip_prefix_ci(l, "Frames:") {
                let t = rest.trim();
                declared = Some(t.parse().map_err(|_| MotionError::NotANumber {
                    file: source.to_string(),
                    line: ln,
                    token: excerpt(t),
                })?);
            } else if let Some(rest) = strip_prefix_ci(l, "Frame Time:") {
                let t = rest.trim();
                let ft = parse_num(t, source, ln)?;
                if ft <= 0.0 {
                    return Err(syntax(source, ln, "Frame Time must be positive"));
                }
                if !plausible_fps(1.0 / ft) {
                    return Err(syntax(
                        source,
                        ln,
                        format!(
                            "Frame Time {} s is {:.4e} fps; motion files have {}–{} fps",
                            if t.len() <= 40 { t.to_string() } else { excerpt(t) },
                            1.0 / ft,
                            PLAUSIBLE_FPS.start(),
                            PLAUSIBLE_FPS.end()
                        ),
                    ));
                }
                frame_time = Some(ft);
            } else {
                return Err(syntax(source, ln, "expected `Frames:` and `Frame Time:` after MOTION"));
            }
        }
        let declared = declared.unwrap_or(0);
        let frame_time = frame_time.unwrap_or(1.0 / 30.0);
        // Room for what the text can hold, not for what `Frames:` claims: a number and its separator
        // take 2 bytes at least, so a short file declaring 10^8 frames reserves nothing like 2 GiB.
        let mut motion = Vec::with_capacity(declared.saturating_mul(num_channels).min(text.len() / 2 + 1));
        let mut frame = 0usize;
        for (ln, raw) in lines {
            last_line = ln;
            let mut found = 0usize;
            for tok in raw.split_whitespace() {
                if found == 0 && frame >= declared {
                    return Err(MotionError::ExtraFrames { file: source.to_string(), line: ln, declared });
                }
                found += 1;
                if found <= num_channels {
                    motion.push(parse_num(tok, source, ln)?);
                }
            }
            if found == 0 {
                continue; // blank line
            }
            if found != num_channels {
                return Err(MotionError::ChannelCount {
                    file: source.to_string(),
                    line: ln,
                    frame,
                    found,
                    expected: num_channels,
                });
            }
            frame += 1;
        }
        if frame < declared {
            return Err(MotionError::MissingFrames {
                file: source.to_string(),
                line: last_line,
                found: frame,
                declared,
            });
        }
        Ok(Bvh { source: source.to_string(), joints, frame_time, num_frames: frame, num_channels, motion })
    }

    /// Frames per second (1 / frame time).
    pub fn fps(&self) -> f64 {
        1.0 / self.frame_time
    }

    /// Duration in seconds (`num_frames × frame_time`).
    pub fn duration(&self) -> f64 {
        self.num_frames as f64 * self.frame_time
    }

    /// Index of the joint with this exact name.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// One frame's channel values.
    pub fn frame(&self, f: usize) -> &[f64] {
        &self.motion[f * self.num_channels..(f + 1) * self.num_channels]
    }

    /// A copy with only frames `start..end` (clamped) and the same hierarchy.
    pub fn slice_frames(&self, start: usize, end: usize) -> Bvh {
        let end = end.min(self.num_frames);
        let start = start.min(end);
        Bvh {
            source: self.source.clone(),
            joints: self.joints.clone(),
            frame_time: self.frame_time,
            num_frames: end - start,
            num_channels: self.num_channels,
            motion: self.motion[start * self.num_channels..end * self.num_channels].to_vec(),
        }
    }

    /// The HIERARCHY section as BVH text (ends with a newline, no MOTION part).
    pub fn hierarchy_text(&self) -> String {
        let mut out = String::from("HIERARCHY\n");
        let n = self.joints.len();
        // children lists
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); n];
        for (i, j) in self.joints.iter().enumerate() {
            if let Some(p) = j.parent {
                children[p].push(i);
            }
        }
        fn emit(b: &Bvh, children: &[Vec<usize>], i: usize, depth: usize, out: &mut String) {
            let ind = "\t".repeat(depth);
            let j = &b.joints[i];
            if j.end_site {
                let _ = writeln!(out, "{ind}End Site");
            } else if j.parent.is_none() {
                let _ = writeln!(out, "{ind}ROOT {}", j.name);
            } else {
                let _ = writeln!(out, "{ind}JOINT {}", j.name);
            }
            let _ = writeln!(out, "{ind}{{");
            let _ = write!(out, "{ind}\tOFFSET");
            for v in j.offset {
                out.push(' ');
                push_num(out, v);
            }
            out.push('\n');
            if !j.end_site {
                let _ = write!(out, "{ind}\tCHANNELS {}", j.channels.len());
                for c in &j.channels {
                    out.push(' ');
                    out.push_str(c.name());
                }
                out.push('\n');
            }
            for &c in &children[i] {
                emit(b, children, c, depth + 1, out);
            }
            let _ = writeln!(out, "{ind}}}");
        }
        for (i, j) in self.joints.iter().enumerate() {
            if j.parent.is_none() {
                emit(self, &children, i, 0, &mut out);
            }
        }
        out
    }

    /// Whole file as BVH text. Values are written with 6 decimals (trailing zeros trimmed),
    /// so a re-read agrees within 1e-6.
    pub fn to_bvh_string(&self) -> String {
        let mut out = self.hierarchy_text();
        out.reserve(self.motion.len() * 10);
        let _ = writeln!(out, "MOTION\nFrames: {}\nFrame Time: {}", self.num_frames, self.frame_time);
        for f in 0..self.num_frames {
            for (k, &v) in self.frame(f).iter().enumerate() {
                if k > 0 {
                    out.push(' ');
                }
                push_num(&mut out, v);
            }
            out.push('\n');
        }
        out
    }

    /// Write the file to disk.
    pub fn write(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        std::fs::write(path, self.to_bvh_string()).map_err(|e| MotionError::io(&path.display().to_string(), e))
    }

    /// Forward kinematics: world positions of every joint (and End Site) in every frame,
    /// in file units.
    pub fn forward_kinematics(&self) -> Positions {
        let plan = FkPlan::new(self);
        let nj = self.joints.len();
        let mut data = vec![[0.0; 3]; self.num_frames * nj];
        let mut rot = vec![IDENTITY; nj];
        for f in 0..self.num_frames {
            plan.frame(self, self.frame(f), &mut rot, &mut data[f * nj..(f + 1) * nj]);
        }
        Positions { num_frames: self.num_frames, num_joints: nj, data }
    }

    /// Bone lengths (distance joint–parent) in one frame of `pos`.
    pub fn bone_lengths(&self, pos: &Positions, frame: usize) -> Vec<f64> {
        self.joints
            .iter()
            .enumerate()
            .map(|(i, j)| match j.parent {
                Some(p) => dist(pos.get(frame, i), pos.get(frame, p)),
                None => 0.0,
            })
            .collect()
    }
}

/// A BVH file built frame by frame, for sinks that receive motion as a stream: each row is
/// formatted as it comes (6 decimals, trailing zeros trimmed, as [`Bvh::to_bvh_string`]) and
/// the file is written at the end, because the MOTION header needs the frame count first.
/// The rows past the first MiB wait in an anonymous temporary file ([`Spill`]), not in memory:
/// an hour at 30 fps is about 100 MB of text. `bvh_sink` and `live_sink` both write through
/// it, so their files are byte-identical.
#[derive(Debug, Default)]
pub struct BvhWriter {
    /// The latest MOTION rows, one line each.
    rows: String,
    /// The rows before them, once there were more than [`ROWS_IN_MEMORY`] bytes.
    spilled: Option<Spill<u8>>,
    frames: u64,
}

/// Bytes of formatted rows a [`BvhWriter`] keeps in memory before it moves them to its file.
const ROWS_IN_MEMORY: usize = 1 << 20;

impl BvhWriter {
    pub fn new() -> BvhWriter {
        BvhWriter::default()
    }

    /// Appends one frame's channel values. BVH has no spelling for NaN or infinity: callers
    /// reject non-finite values before. Fails only when the rows cannot be moved to the
    /// temporary file (a full disk).
    pub fn push_row(&mut self, channels: &[f64]) -> std::result::Result<(), SpillError> {
        for (k, &v) in channels.iter().enumerate() {
            if k > 0 {
                self.rows.push(' ');
            }
            push_num(&mut self.rows, v);
        }
        self.rows.push('\n');
        self.frames += 1;
        if self.rows.len() >= ROWS_IN_MEMORY {
            let spill = match &mut self.spilled {
                Some(spill) => spill,
                None => self.spilled.insert(Spill::new("the BVH rows recorded so far")?),
            };
            spill.extend_bytes(self.rows.as_bytes())?;
            self.rows.clear();
        }
        Ok(())
    }

    /// Frames pushed so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Writes the whole file: `hierarchy` (the HIERARCHY text, ending in a newline), the MOTION
    /// header, then the rows.
    pub fn write_to(&mut self, hierarchy: &str, fps: f64, w: &mut impl std::io::Write) -> std::io::Result<()> {
        // Nine decimals: tools derive the frame rate from this (Blender reads 30.000300 fps
        // from six).
        let header = format!("{hierarchy}MOTION\nFrames: {}\nFrame Time: {:.9}\n", self.frames, 1.0 / fps);
        w.write_all(header.as_bytes())?;
        if let Some(spill) = &mut self.spilled {
            spill.copy_to(w)?;
        }
        w.write_all(self.rows.as_bytes())
    }
}

fn strip_prefix_ci<'a>(s: &'a str, p: &str) -> Option<&'a str> {
    if s.len() >= p.len() && s.is_char_boundary(p.len()) && s[..p.len()].eq_ignore_ascii_case(p) {
        Some(&s[p.len()..])
    } else {
        None
    }
}

/// Append `v` with 6 decimals, trailing zeros trimmed.
pub(crate) fn push_num(out: &mut String, v: f64) {
    let start = out.len();
    let _ = write!(out, "{v:.6}");
    if out[start..].contains('.') {
        while out.ends_with('0') {
            out.pop();
        }
        if out.ends_with('.') {
            out.pop();
        }
    }
    if &out[start..] == "-0" {
        out.truncate(start);
        out.push('0');
    }
}

/// Precomputed channel lookup for FK; evaluating a frame allocates nothing.
struct FkPlan {
    /// Per joint: position channel index per axis.
    pos: Vec<[Option<usize>; 3]>,
    /// Per joint: (axis, channel index) in listed order, at most 3 used.
    rot: Vec<([(usize, usize); 3], usize)>,
}

impl FkPlan {
    fn new(b: &Bvh) -> FkPlan {
        let mut pos = Vec::with_capacity(b.joints.len());
        let mut rot = Vec::with_capacity(b.joints.len());
        for j in &b.joints {
            let mut p = [None; 3];
            let mut r = [(0usize, 0usize); 3];
            let mut nr = 0;
            for (k, c) in j.channels.iter().enumerate() {
                let idx = j.first_channel + k;
                if c.is_rotation() {
                    if nr < 3 {
                        r[nr] = (c.axis(), idx);
                        nr += 1;
                    }
                } else {
                    p[c.axis()] = Some(idx);
                }
            }
            pos.push(p);
            rot.push((r, nr));
        }
        FkPlan { pos, rot }
    }

    #[inline]
    fn frame(&self, b: &Bvh, vals: &[f64], rot: &mut [Mat3], out: &mut [[f64; 3]]) {
        for (i, j) in b.joints.iter().enumerate() {
            let mut t = j.offset;
            for (ta, pa) in t.iter_mut().zip(&self.pos[i]) {
                if let Some(idx) = *pa {
                    *ta = vals[idx];
                }
            }
            let (r, nr) = &self.rot[i];
            let mut local = IDENTITY;
            for &(axis, idx) in &r[..*nr] {
                local = mat_mul(&local, &axis_rot(axis, vals[idx]));
            }
            match j.parent {
                None => {
                    out[i] = t;
                    rot[i] = local;
                }
                Some(p) => {
                    out[i] = add(out[p], mat_vec(&rot[p], t));
                    rot[i] = mat_mul(&rot[p], &local);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SMALL: &str = "HIERARCHY\r\nROOT Hips\r\n{\r\n\tOFFSET 0 90 0\r\n\tCHANNELS 6 Xposition Yposition Zposition Yrotation Xrotation Zrotation\r\n\tJOINT Arm {\r\n  OFFSET 10 0 0\r\n  CHANNELS 3 Xrotation Zrotation Yrotation\r\n  End Site\r\n  {\r\n   OFFSET 0 -30 0\r\n  }\r\n }\r\n}\r\nMOTION\r\nFrames:\t3\r\nFrame Time:\t0.0333333\r\n0 90 0 0 0 0 0 0 0\r\n1.0e0 9.0E+01 0 90 0 0 0 0 90\r\n\r\n0 100 0 0 0 0 45 0 0\r\n";

    #[test]
    fn parses_crlf_tabs_scientific_end_site() {
        let b = Bvh::parse(SMALL, "small.bvh").expect("parse");
        assert_eq!(b.joints.len(), 3);
        assert_eq!(b.joints[2].name, "Arm_End");
        assert!(b.joints[2].end_site);
        assert_eq!(b.num_channels, 9);
        assert_eq!(b.num_frames, 3);
        assert_eq!(b.motion[9], 1.0);
        assert_eq!(b.motion[10], 90.0);
    }

    /// A chain of `n` joints below the root, one frame.
    fn chain(n: usize) -> String {
        let mut t = String::from("HIERARCHY\nROOT Hips\n{\nOFFSET 0 0 0\nCHANNELS 3 Zrotation Xrotation Yrotation\n");
        for i in 0..n {
            t.push_str(&format!("JOINT J{i}\n{{\nOFFSET 0 1 0\nCHANNELS 3 Zrotation Xrotation Yrotation\n"));
        }
        t.push_str(&"}\n".repeat(n + 1));
        t.push_str(&format!("MOTION\nFrames: 1\nFrame Time: 0.0333333\n{}\n", vec!["0"; 3 * (n + 1)].join(" ")));
        t
    }

    #[test]
    fn deep_hierarchies_are_refused_with_the_line() {
        let ok = Bvh::parse(&chain(MAX_DEPTH - 1), "ok.bvh").expect("256 levels parse");
        assert!(ok.hierarchy_text().lines().count() > MAX_DEPTH);
        let e = Bvh::parse(&chain(20_000), "deep.bvh").unwrap_err().to_string();
        assert!(e.contains("deep.bvh") && e.contains("nested more than 256 deep"), "{e}");
        // the line of the first `{` too deep: 5 header lines, then 4 per joint
        assert!(e.contains(&format!("{}", 5 + 4 * (MAX_DEPTH - 1) + 2)), "{e}");
    }

    #[test]
    fn junk_is_refused_on_its_first_bytes_with_a_short_message() {
        let dir = tempfile::tempdir().expect("tmp");
        let nul = dir.path().join("nul.bvh");
        std::fs::write(&nul, vec![0u8; 1 << 20]).expect("write");
        let e = Bvh::read(&nul).unwrap_err().to_string();
        assert!(e.contains("does not start with HIERARCHY"), "{e}");
        assert!(e.len() < 300, "{} bytes of message", e.len());
        // a long bad token inside a real hierarchy is quoted as an excerpt
        let long = SMALL.replace("Xrotation Zrotation Yrotation", &format!("Xrotation Zrotation {}", "Q".repeat(5000)));
        let e = Bvh::parse(&long, "long.bvh").unwrap_err().to_string();
        assert!(e.contains("(5000 bytes)") && e.len() < 300, "{e}");
        let small = dir.path().join("small.bvh");
        std::fs::write(&small, format!("\u{feff}\n  {SMALL}")).expect("write");
        assert_eq!(Bvh::read(&small).expect("a BVH with a BOM and leading blank reads").num_frames, 3);
    }

    #[test]
    fn fk_position_channels_replace_offset() {
        let b = Bvh::parse(SMALL, "small.bvh").expect("parse");
        let p = b.forward_kinematics();
        // frame 0: hips at (0,90,0) (not 180), arm at (10,90,0), end at (10,60,0)
        assert!((p.get(0, 0)[1] - 90.0).abs() < 1e-9);
        assert!(dist(p.get(0, 1), [10.0, 90.0, 0.0]) < 1e-9);
        assert!(dist(p.get(0, 2), [10.0, 60.0, 0.0]) < 1e-9);
        // frame 1: hips yaw 90 about Y: local x -> -z. Arm at (1,90,-10); arm Y-rot 90 then
        // end (0,-30,0) unaffected by Y rotation.
        assert!(dist(p.get(1, 1), [1.0, 90.0, -10.0]) < 1e-9, "{:?}", p.get(1, 1));
        assert!(dist(p.get(1, 2), [1.0, 60.0, -10.0]) < 1e-9);
        // frame 2: arm X-rot 45: (0,-30,0) -> (0,-30cos45,-30 sin45)
        let e = p.get(2, 2);
        let s = 30.0 * std::f64::consts::FRAC_1_SQRT_2;
        assert!(dist(e, [10.0, 100.0 - s, -s]) < 1e-9, "{e:?}");
        for f in 0..3 {
            let l = b.bone_lengths(&p, f);
            assert!((l[1] - 10.0).abs() < 1e-9 && (l[2] - 30.0).abs() < 1e-9);
        }
    }

    #[test]
    fn rotation_order_matters() {
        // X then Z vs Z then X on a bone along Y.
        let mk = |order: &str| {
            format!("HIERARCHY\nROOT R\n{{\nOFFSET 0 0 0\nCHANNELS 3 {order}\nEnd Site\n{{\nOFFSET 0 1 0\n}}\n}}\nMOTION\nFrames: 1\nFrame Time: 0.1\n90 90 0\n")
        };
        let a = Bvh::parse(&mk("Xrotation Zrotation Yrotation"), "a").expect("a").forward_kinematics();
        let b = Bvh::parse(&mk("Zrotation Xrotation Yrotation"), "b").expect("b").forward_kinematics();
        // Rx(90) Rz(90) (0,1,0): Rz -> (-1,0,0); Rx leaves x -> (-1,0,0)
        assert!(dist(a.get(0, 1), [-1.0, 0.0, 0.0]) < 1e-9, "{:?}", a.get(0, 1));
        // Rz(90) Rx(90) (0,1,0): Rx -> (0,0,1); Rz leaves z -> (0,0,1)
        assert!(dist(b.get(0, 1), [0.0, 0.0, 1.0]) < 1e-9, "{:?}", b.get(0, 1));
    }

    #[test]
    fn rows_past_the_first_mib_wait_on_disk_and_come_back_in_order() {
        let b = Bvh::parse(SMALL, "small.bvh").expect("parse");
        let mut writer = BvhWriter::new();
        let mut expected_rows = String::new();
        let frames = 60_000;
        for f in 0..frames {
            let row: Vec<f64> = (0..b.num_channels).map(|c| (f * 7 + c) as f64 * 0.001 - 3.0).collect();
            writer.push_row(&row).expect("spill");
            for (k, &v) in row.iter().enumerate() {
                if k > 0 {
                    expected_rows.push(' ');
                }
                push_num(&mut expected_rows, v);
            }
            expected_rows.push('\n');
        }
        assert!(expected_rows.len() > 2 * ROWS_IN_MEMORY, "the test must spill more than once");
        assert!(writer.spilled.is_some());
        let hierarchy = b.hierarchy_text();
        let mut out = Vec::new();
        writer.write_to(&hierarchy, 30.0, &mut out).expect("write");
        let expected = format!("{hierarchy}MOTION\nFrames: {frames}\nFrame Time: 0.033333333\n{expected_rows}");
        assert!(out == expected.as_bytes(), "the spilled file differs from the rows pushed");
        let back = Bvh::parse(&expected, "back.bvh").expect("reparse");
        assert_eq!(back.num_frames, frames);
    }

    #[test]
    fn round_trip() {
        let b = Bvh::parse(SMALL, "small.bvh").expect("parse");
        let s = b.to_bvh_string();
        let c = Bvh::parse(&s, "rt.bvh").expect("reparse");
        assert_eq!(b.joints, c.joints);
        assert_eq!(b.num_frames, c.num_frames);
        for (x, y) in b.motion.iter().zip(&c.motion) {
            assert!((x - y).abs() < 1e-6);
        }
        assert!((b.frame_time - c.frame_time).abs() < 1e-12);
    }

    #[test]
    fn errors_name_file_and_line() {
        let bad_count = SMALL.replace("0 100 0 0 0 0 45 0 0", "0 100 0 0 0 0 45 0");
        let e = Bvh::parse(&bad_count, "f.bvh").unwrap_err();
        assert!(matches!(e, MotionError::ChannelCount { line: 21, found: 8, expected: 9, frame: 2, .. }), "{e}");
        assert!(e.to_string().starts_with("f.bvh:21:"), "{e}");

        let nan = SMALL.replace("9.0E+01", "9.0E+0x");
        let e = Bvh::parse(&nan, "f.bvh").unwrap_err();
        assert!(matches!(e, MotionError::NotANumber { line: 19, .. }), "{e}");

        let short = SMALL.replace("Frames:\t3", "Frames: 5");
        let e = Bvh::parse(&short, "f.bvh").unwrap_err();
        assert!(matches!(e, MotionError::MissingFrames { found: 3, declared: 5, .. }), "{e}");

        let extra = SMALL.replace("Frames:\t3", "Frames: 2");
        let e = Bvh::parse(&extra, "f.bvh").unwrap_err();
        assert!(matches!(e, MotionError::ExtraFrames { line: 21, .. }), "{e}");

        let e = Bvh::parse("HIERARCHY\nROOT a\n{\nOFFSET 0 0\n}\n", "g.bvh").unwrap_err();
        assert!(e.to_string().starts_with("g.bvh:4:"), "{e}");

        for empty in ["", "\u{feff}", " \r\n\n"] {
            let e = Bvh::parse(empty, "e.bvh").unwrap_err();
            assert_eq!(e.to_string(), "e.bvh: empty file, not a BVH");
        }
    }
}
