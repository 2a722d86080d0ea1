//! Label readers: UCI gesture-phase raw CSV, ELAN `.eaf` tiers, plain interval CSV
//! (`start,end,label`, seconds); interval ↔ per-frame label conversion.

use crate::error::{io_err, parse_err, PhasesError, Result};
use crate::sequence::{LabelledSequence, Sequence};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::Path;

/// Gesture phases (SPEC §8). The hold sub-types (pre-hold, independent hold, rest hold) are
/// pooled into `Hold`; UCI "Rest" is `None` (no gesture, arms retracted).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    None,
    Preparation,
    Stroke,
    Hold,
    PartialRetract,
    Retract,
}

impl Phase {
    pub const ALL: [Phase; 6] =
        [Phase::None, Phase::Preparation, Phase::Stroke, Phase::Hold, Phase::PartialRetract, Phase::Retract];

    /// Canonical lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Phase::None => "none",
            Phase::Preparation => "preparation",
            Phase::Stroke => "stroke",
            Phase::Hold => "hold",
            Phase::PartialRetract => "partial_retract",
            Phase::Retract => "retract",
        }
    }

    /// Parses a phase label, case-insensitively, with the usual aliases: UCI
    /// (Rest/Preparation/Stroke/Hold/Retraction, one-letter D/P/S/H/R, "Preparação"),
    /// thesis/ANVIL names (pre-hold, independent hold, rest hold, partial retract, none).
    pub fn parse(label: &str) -> Option<Phase> {
        let l: String = label
            .trim()
            .chars()
            .filter(|c| !matches!(c, ' ' | '-' | '_' | '.'))
            .flat_map(|c| c.to_lowercase())
            .collect();
        Some(match l.as_str() {
            "none" | "rest" | "d" | "descanso" | "norest" | "nogesture" | "other" | "neutral" => Phase::None,
            "preparation" | "prep" | "p" | "preparação" | "preparacao" => Phase::Preparation,
            "stroke" | "s" => Phase::Stroke,
            "hold" | "h" | "prehold" | "poststrokehold" | "prestrokehold" | "independenthold" | "resthold" => {
                Phase::Hold
            }
            "partialretract" | "partialretraction" => Phase::PartialRetract,
            "retract" | "retraction" | "r" => Phase::Retract,
            _ => return Option::None,
        })
    }
}

impl std::fmt::Display for Phase {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A labelled time interval `[start, end)`, seconds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Interval {
    pub start: f64,
    pub end: f64,
    pub label: String,
}

fn read_text(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).map_err(|e| io_err(path, e))?;
    // tolerate Latin-1 (the UCI files hold one "Preparação" in a non-UTF-8 encoding in places)
    Ok(match String::from_utf8(bytes) {
        Ok(s) => s,
        Err(e) => e.into_bytes().iter().map(|&b| b as char).collect(),
    })
}

fn strip_bom(s: &str) -> &str {
    s.strip_prefix('\u{feff}').unwrap_or(s)
}

// ------------------------------------------------------------------ interval CSV

/// Reads a plain interval CSV: `start,end,label` per line, seconds. A first line whose start is
/// not a number is a header; empty lines and lines starting with `#` are skipped. Also reads
/// ELAN's tab/comma "export as CSV" files with the same three leading columns.
pub fn read_interval_csv(path: impl AsRef<Path>) -> Result<Vec<Interval>> {
    let path = path.as_ref();
    parse_interval_csv(&read_text(path)?, &path.display().to_string())
}

/// [`read_interval_csv`] on text; `source` names the input in errors.
pub fn parse_interval_csv(text: &str, source: &str) -> Result<Vec<Interval>> {
    let mut out = Vec::new();
    let mut seen_data = false;
    for (i, raw) in strip_bom(text).lines().enumerate() {
        let line_no = i + 1;
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let sep = if line.contains('\t') { '\t' } else { ',' };
        let cols: Vec<&str> = line.split(sep).map(|c| c.trim().trim_matches('"')).collect();
        let start = cols.first().and_then(|c| c.parse::<f64>().ok());
        if start.is_none() && !seen_data && out.is_empty() {
            // header
            seen_data = true;
            continue;
        }
        seen_data = true;
        if cols.len() < 3 {
            return Err(parse_err(
                source,
                line_no,
                format!("expected `start,end,label`, found {} column(s)", cols.len()),
            ));
        }
        let num = |c: &str, what: &str| -> Result<f64> {
            match c.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(parse_err(source, line_no, format!("{what} {c:?} is not a number of seconds"))),
            }
        };
        let start = num(cols[0], "start")?;
        let end = num(cols[1], "end")?;
        if end < start {
            return Err(parse_err(source, line_no, format!("end {end} is before start {start}")));
        }
        out.push(Interval { start, end, label: cols[2..].join(&sep.to_string()) });
    }
    Ok(out)
}

/// Writes intervals as `start,end,label` CSV with a header (round-trips with
/// [`parse_interval_csv`]). Labels holding commas or quotes are not escaped; keep them plain.
pub fn write_interval_csv(intervals: &[Interval]) -> String {
    let mut s = String::from("start,end,label\n");
    for iv in intervals {
        s.push_str(&format!("{},{},{}\n", iv.start, iv.end, iv.label));
    }
    s
}

/// Reads interval labels by file extension: `.eaf` → the ELAN tier `tier` (or, when `None`,
/// the only tier with annotations; several → error listing them); anything else → interval
/// CSV ([`read_interval_csv`]).
pub fn read_intervals(path: impl AsRef<Path>, tier: Option<&str>) -> Result<Vec<Interval>> {
    let path = path.as_ref();
    let is_eaf = path.extension().map(|e| e.eq_ignore_ascii_case("eaf")).unwrap_or(false);
    if !is_eaf {
        return read_interval_csv(path);
    }
    let doc = read_elan(path)?;
    let file = path.display().to_string();
    match tier {
        Some(t) => doc.tier(t).map(|t| t.intervals.clone()).ok_or_else(|| {
            let ids: Vec<&str> = doc.tiers.iter().map(|t| t.id.as_str()).collect();
            PhasesError::Invalid(format!("{file}: no tier {t:?} (tiers: {ids:?})"))
        }),
        None => {
            let full: Vec<&Tier> = doc.tiers.iter().filter(|t| !t.intervals.is_empty()).collect();
            match full.as_slice() {
                [one] => Ok(one.intervals.clone()),
                _ => {
                    let ids: Vec<&str> = full.iter().map(|t| t.id.as_str()).collect();
                    Err(PhasesError::Invalid(format!("{file}: name the tier to use (tiers with annotations: {ids:?})")))
                }
            }
        }
    }
}

// ------------------------------------------------------------------ frames

/// Per-frame labels at `fps` for `num_frames` frames: frame `i` (time `i / fps`) gets the label
/// of the first interval with `start <= t < end`, else `default`.
pub fn intervals_to_frames(intervals: &[Interval], fps: f64, num_frames: usize, default: &str) -> Vec<String> {
    let mut out: Vec<Option<&str>> = vec![None; num_frames];
    if fps > 0.0 && fps.is_finite() {
        for iv in intervals {
            let first = (iv.start * fps - 1e-9).ceil().max(0.0);
            let last = (iv.end * fps - 1e-9).ceil().max(0.0); // exclusive
            let (a, b) = (first.min(num_frames as f64) as usize, last.min(num_frames as f64) as usize);
            for slot in out.iter_mut().take(b).skip(a) {
                if slot.is_none() {
                    *slot = Some(iv.label.as_str());
                }
            }
        }
    }
    out.into_iter().map(|l| l.unwrap_or(default).to_string()).collect()
}

/// Run-length intervals of per-frame labels at `fps` (frame `i` covers `[i/fps, (i+1)/fps)`).
pub fn frames_to_intervals<S: AsRef<str>>(labels: &[S], fps: f64) -> Vec<Interval> {
    let mut out: Vec<Interval> = Vec::new();
    let mut i = 0;
    while i < labels.len() {
        let mut j = i + 1;
        while j < labels.len() && labels[j].as_ref() == labels[i].as_ref() {
            j += 1;
        }
        out.push(Interval { start: i as f64 / fps, end: j as f64 / fps, label: labels[i].as_ref().to_string() });
        i = j;
    }
    out
}

/// Parses interval labels into phases; unknown labels are an error naming `source` and the
/// interval's (1-based) index.
pub fn intervals_to_phases(intervals: &[Interval], source: &str) -> Result<Vec<(f64, f64, Phase)>> {
    intervals
        .iter()
        .enumerate()
        .map(|(i, iv)| {
            Phase::parse(&iv.label).map(|p| (iv.start, iv.end, p)).ok_or_else(|| PhasesError::UnknownIntervalPhase {
                file: source.into(),
                index: i + 1,
                label: iv.label.clone(),
            })
        })
        .collect()
}

/// Per-frame phases for the frames of `seq` (label at each frame's time), `None` outside all
/// intervals. Unknown labels are an error.
pub fn label_sequence(seq: Sequence, intervals: &[Interval], source: &str) -> Result<LabelledSequence> {
    let ph = intervals_to_phases(intervals, source)?;
    let labels = seq
        .times
        .iter()
        .map(|&t| ph.iter().find(|(s, e, _)| *s <= t && t < *e).map(|x| x.2).unwrap_or(Phase::None))
        .collect();
    LabelledSequence::new(seq, labels)
}

// ------------------------------------------------------------------ ELAN

/// One ELAN tier: its id and its time-aligned annotations (seconds).
#[derive(Debug, Clone, PartialEq)]
pub struct Tier {
    pub id: String,
    pub intervals: Vec<Interval>,
}

/// The tiers of an ELAN document.
#[derive(Debug, Clone, PartialEq)]
pub struct ElanDoc {
    pub source: String,
    pub tiers: Vec<Tier>,
}

impl ElanDoc {
    pub fn tier(&self, id: &str) -> Option<&Tier> {
        self.tiers.iter().find(|t| t.id == id)
    }
}

/// Reads an ELAN `.eaf` file (EAF 2.x/3.x): TIME_ORDER time slots (unaligned slots are
/// interpolated between aligned neighbours), ALIGNABLE_ANNOTATION and REF_ANNOTATION (which
/// takes its referenced annotation's times) of every tier.
pub fn read_elan(path: impl AsRef<Path>) -> Result<ElanDoc> {
    let path = path.as_ref();
    parse_elan(&read_text(path)?, &path.display().to_string())
}

struct Tag<'a> {
    name: &'a str,
    attrs: Vec<(&'a str, String)>,
    closing: bool,
    self_closing: bool,
    line: usize,
}

enum Node<'a> {
    Tag(Tag<'a>),
    Text(String),
}

fn decode_entities(s: &str, source: &str, line: usize) -> Result<String> {
    if !s.contains('&') {
        return Ok(s.to_string());
    }
    let mut out = String::with_capacity(s.len());
    let mut rest = s;
    while let Some(p) = rest.find('&') {
        out.push_str(&rest[..p]);
        let after = &rest[p + 1..];
        let Some(semi) = after.find(';') else {
            return Err(parse_err(source, line, "unterminated character entity"));
        };
        let ent = &after[..semi];
        let c = match ent {
            "amp" => '&',
            "lt" => '<',
            "gt" => '>',
            "quot" => '"',
            "apos" => '\'',
            _ => {
                let code = if let Some(h) = ent.strip_prefix("#x").or_else(|| ent.strip_prefix("#X")) {
                    u32::from_str_radix(h, 16).ok()
                } else if let Some(d) = ent.strip_prefix('#') {
                    d.parse::<u32>().ok()
                } else {
                    None
                };
                match code.and_then(char::from_u32) {
                    Some(c) => c,
                    None => return Err(parse_err(source, line, format!("unknown character entity &{ent};"))),
                }
            }
        };
        out.push(c);
        rest = &after[semi + 1..];
    }
    out.push_str(rest);
    Ok(out)
}

/// A minimal XML tokenizer (tags with attributes, text, comments, PIs, CDATA, DOCTYPE).
fn tokenize<'a>(text: &'a str, source: &str) -> Result<Vec<Node<'a>>> {
    let mut nodes = Vec::new();
    let mut pos = 0usize;
    let mut line = 1usize;
    let bytes = text.as_bytes();
    while pos < text.len() {
        if bytes[pos] != b'<' {
            let end = text[pos..].find('<').map(|e| pos + e).unwrap_or(text.len());
            let raw = &text[pos..end];
            let t = raw.trim();
            if !t.is_empty() {
                nodes.push(Node::Text(decode_entities(t, source, line)?));
            }
            line += raw.matches('\n').count();
            pos = end;
            continue;
        }
        let rest = &text[pos..];
        let skip = |close: &str| -> Result<usize> {
            rest.find(close)
                .map(|e| e + close.len())
                .ok_or_else(|| parse_err(source, line, format!("missing `{close}`")))
        };
        if rest.starts_with("<!--") {
            let n = skip("-->")?;
            line += rest[..n].matches('\n').count();
            pos += n;
            continue;
        }
        if rest.starts_with("<![CDATA[") {
            let n = skip("]]>")?;
            let t = &rest[9..n - 3];
            if !t.trim().is_empty() {
                nodes.push(Node::Text(t.trim().to_string()));
            }
            line += rest[..n].matches('\n').count();
            pos += n;
            continue;
        }
        if rest.starts_with("<?") || rest.starts_with("<!") {
            let n = skip(">")?;
            line += rest[..n].matches('\n').count();
            pos += n;
            continue;
        }
        // element tag: find the closing '>' outside quotes
        let mut q: Option<u8> = None;
        let mut end = None;
        for (k, &b) in rest.as_bytes().iter().enumerate().skip(1) {
            match q {
                Some(c) if b == c => q = None,
                Some(_) => {}
                None if b == b'"' || b == b'\'' => q = Some(b),
                None if b == b'>' => {
                    end = Some(k);
                    break;
                }
                None => {}
            }
        }
        let Some(end) = end else {
            return Err(parse_err(source, line, "unterminated tag"));
        };
        let tag_line = line;
        let inner = &rest[1..end];
        line += inner.matches('\n').count();
        pos += end + 1;
        let (closing, inner) = match inner.strip_prefix('/') {
            Some(s) => (true, s),
            None => (false, inner),
        };
        let (self_closing, inner) = match inner.trim_end().strip_suffix('/') {
            Some(s) => (true, s),
            None => (false, inner),
        };
        let inner = inner.trim();
        let name_end = inner.find(|c: char| c.is_whitespace()).unwrap_or(inner.len());
        let name = &inner[..name_end];
        if name.is_empty() {
            return Err(parse_err(source, tag_line, "empty tag name"));
        }
        let mut attrs = Vec::new();
        let mut a = inner[name_end..].trim_start();
        while !a.is_empty() {
            let Some(eq) = a.find('=') else {
                return Err(parse_err(source, tag_line, format!("attribute without value in <{name}>")));
            };
            let key = a[..eq].trim();
            let v = a[eq + 1..].trim_start();
            let Some(qc) = v.chars().next().filter(|c| *c == '"' || *c == '\'') else {
                return Err(parse_err(source, tag_line, format!("unquoted attribute {key} in <{name}>")));
            };
            let Some(close) = v[1..].find(qc) else {
                return Err(parse_err(source, tag_line, format!("unterminated attribute {key} in <{name}>")));
            };
            attrs.push((key, decode_entities(&v[1..1 + close], source, tag_line)?));
            a = v[close + 2..].trim_start();
        }
        nodes.push(Node::Tag(Tag { name, attrs, closing, self_closing, line: tag_line }));
    }
    Ok(nodes)
}

fn attr<'t>(t: &'t Tag, key: &str) -> Option<&'t str> {
    t.attrs.iter().find(|(k, _)| *k == key).map(|(_, v)| v.as_str())
}

/// [`read_elan`] on text; `source` names the input in errors.
pub fn parse_elan(text: &str, source: &str) -> Result<ElanDoc> {
    let nodes = tokenize(strip_bom(text), source)?;
    let need = |t: &Tag, key: &str| -> Result<String> {
        attr(t, key).map(str::to_string).ok_or_else(|| parse_err(source, t.line, format!("<{}> without {key}", t.name)))
    };
    let mut unit_scale = 0.001; // milliseconds
    let mut slot_order: Vec<(String, Option<f64>, usize)> = Vec::new();
    // per tier: (annotation id, kind, value), in file order
    enum Ann {
        Align { ts1: String, ts2: String, line: usize },
        Ref { target: String, line: usize },
    }
    type Anns = Vec<(String, Ann, String)>;
    let mut tiers: Vec<(String, Anns)> = Vec::new();
    let mut current: Option<(String, Ann)> = None;
    let mut in_value = false;
    let mut value = String::new();
    let mut saw_root = false;
    for node in &nodes {
        match node {
            Node::Tag(t) if !t.closing => match t.name {
                "ANNOTATION_DOCUMENT" => saw_root = true,
                "HEADER" => {
                    if let Some(u) = attr(t, "TIME_UNITS") {
                        unit_scale = match u {
                            "milliseconds" => 0.001,
                            "seconds" => 1.0,
                            other => {
                                return Err(parse_err(source, t.line, format!("unsupported TIME_UNITS {other:?}")))
                            }
                        };
                    }
                }
                "TIME_SLOT" => {
                    let id = need(t, "TIME_SLOT_ID")?;
                    let v = match attr(t, "TIME_VALUE") {
                        Some(v) => Some(v.trim().parse::<f64>().map_err(|_| {
                            parse_err(source, t.line, format!("TIME_VALUE {v:?} of {id} is not a number"))
                        })?),
                        None => None,
                    };
                    slot_order.push((id, v, t.line));
                }
                "TIER" => tiers.push((need(t, "TIER_ID")?, Vec::new())),
                "ALIGNABLE_ANNOTATION" => {
                    current = Some((
                        need(t, "ANNOTATION_ID")?,
                        Ann::Align { ts1: need(t, "TIME_SLOT_REF1")?, ts2: need(t, "TIME_SLOT_REF2")?, line: t.line },
                    ));
                    value.clear();
                    if t.self_closing {
                        if let (Some((_, anns)), Some((id, a))) = (tiers.last_mut(), current.take()) {
                            anns.push((id, a, String::new()));
                        }
                    }
                }
                "REF_ANNOTATION" => {
                    current = Some((
                        need(t, "ANNOTATION_ID")?,
                        Ann::Ref { target: need(t, "ANNOTATION_REF")?, line: t.line },
                    ));
                    value.clear();
                    if t.self_closing {
                        if let (Some((_, anns)), Some((id, a))) = (tiers.last_mut(), current.take()) {
                            anns.push((id, a, String::new()));
                        }
                    }
                }
                "ANNOTATION_VALUE" => in_value = !t.self_closing,
                _ => {}
            },
            Node::Tag(t) => match t.name {
                "ANNOTATION_VALUE" => in_value = false,
                "ALIGNABLE_ANNOTATION" | "REF_ANNOTATION" => {
                    let Some((id, a)) = current.take() else {
                        return Err(parse_err(source, t.line, format!("</{}> without its start tag", t.name)));
                    };
                    let Some((_, anns)) = tiers.last_mut() else {
                        return Err(parse_err(source, t.line, "annotation outside a TIER"));
                    };
                    anns.push((id, a, std::mem::take(&mut value)));
                }
                _ => {}
            },
            Node::Text(s) => {
                if in_value {
                    value.push_str(s);
                }
            }
        }
    }
    if !saw_root {
        return Err(parse_err(source, 1, "not an ELAN file (no ANNOTATION_DOCUMENT)"));
    }
    // resolve unaligned slots by interpolation in TIME_ORDER order
    let aligned: Vec<(usize, f64)> =
        slot_order.iter().enumerate().filter_map(|(i, (_, v, _))| v.map(|v| (i, v))).collect();
    let mut slots: HashMap<&str, f64> = HashMap::new();
    for (i, (id, v, line)) in slot_order.iter().enumerate() {
        let t = match v {
            Some(v) => *v,
            None => {
                let prev = aligned.iter().rev().find(|(k, _)| *k < i);
                let next = aligned.iter().find(|(k, _)| *k > i);
                match (prev, next) {
                    (Some(&(a, va)), Some(&(b, vb))) => va + (vb - va) * (i - a) as f64 / (b - a) as f64,
                    (Some(&(_, va)), None) => va,
                    (None, Some(&(_, vb))) => vb,
                    (None, None) => {
                        return Err(parse_err(
                            source,
                            *line,
                            format!("time slot {id} has no TIME_VALUE and no aligned neighbour"),
                        ))
                    }
                }
            }
        };
        slots.insert(id.as_str(), t * unit_scale);
    }
    // alignable annotations first, then references (possibly chained)
    let mut times: HashMap<String, (f64, f64)> = HashMap::new();
    for (_, anns) in &tiers {
        for (id, a, _) in anns {
            if let Ann::Align { ts1, ts2, line } = a {
                let get = |s: &String| {
                    slots
                        .get(s.as_str())
                        .copied()
                        .ok_or_else(|| parse_err(source, *line, format!("unknown time slot {s:?}")))
                };
                times.insert(id.clone(), (get(ts1)?, get(ts2)?));
            }
        }
    }
    for _ in 0..8 {
        for (_, anns) in &tiers {
            for (id, a, _) in anns {
                if let Ann::Ref { target, .. } = a {
                    if let Some(&tt) = times.get(target) {
                        times.entry(id.clone()).or_insert(tt);
                    }
                }
            }
        }
    }
    let mut out = Vec::new();
    for (tid, anns) in tiers {
        let mut ivs = Vec::with_capacity(anns.len());
        for (id, a, v) in anns {
            let line = match a {
                Ann::Align { line, .. } | Ann::Ref { line, .. } => line,
            };
            let Some(&(s, e)) = times.get(&id) else {
                return Err(parse_err(source, line, format!("annotation {id} refers to an unknown annotation")));
            };
            let (s, e) = if e < s { (e, s) } else { (s, e) };
            ivs.push(Interval { start: s, end: e, label: v });
        }
        ivs.sort_by(|a, b| a.start.total_cmp(&b.start));
        out.push(Tier { id: tid, intervals: ivs });
    }
    Ok(ElanDoc { source: source.to_string(), tiers: out })
}

// ------------------------------------------------------------------ UCI

/// Joint names of a UCI sequence, in order.
pub const UCI_JOINTS: [&str; 4] = ["left_hand", "right_hand", "left_wrist", "right_wrist"];

/// Reads a UCI gesture-phase raw CSV (`lhx..rwz,timestamp,phase`, Kinect ~30 Hz, timestamps
/// in ms). Hand and wrist positions are made body-relative as Madeo et al. do: minus the spine
/// position, divided by the take's median head–spine distance. Timestamps are decoded with
/// [`uci_timestamp_seconds`]; frames with a time not after the previous one are dropped.
/// Times start at 0.
pub fn read_uci_raw(path: impl AsRef<Path>) -> Result<LabelledSequence> {
    let path = path.as_ref();
    let name = path.file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_default();
    parse_uci_raw(&read_text(path)?, &path.display().to_string(), &name)
}

/// UCI timestamps are clock readings written as digits `[H]MMSSmmm` (minutes, seconds,
/// milliseconds): 5759980 → 5800012 is 57:59.980 → 58:00.012, 32 ms, not 40 s.
pub fn uci_timestamp_seconds(ts: u64) -> f64 {
    let ms = ts % 100_000;
    let minutes = (ts / 100_000) % 100;
    let hours = ts / 10_000_000;
    hours as f64 * 3600.0 + minutes as f64 * 60.0 + ms as f64 / 1000.0
}

/// [`read_uci_raw`] on text; `source` names the input in errors, `name` the sequence.
pub fn parse_uci_raw(text: &str, source: &str, name: &str) -> Result<LabelledSequence> {
    let mut lines = strip_bom(text).lines().enumerate();
    let header: Vec<String> = loop {
        match lines.next() {
            Some((_, l)) if l.trim().is_empty() => continue,
            Some((_, l)) => break l.split(',').map(|c| c.trim().to_ascii_lowercase()).collect(),
            None => return Err(parse_err(source, 1, "empty file")),
        }
    };
    let col = |n: &str| -> Result<usize> {
        header.iter().position(|h| h == n).ok_or_else(|| parse_err(source, 1, format!("header lacks column {n:?}")))
    };
    let groups = ["lh", "rh", "lw", "rw", "h", "s"];
    let mut idx = Vec::new();
    for g in groups {
        for ax in ["x", "y", "z"] {
            idx.push(col(&format!("{g}{ax}"))?);
        }
    }
    let ts_col = col("timestamp")?;
    let ph_col = col("phase")?;
    let mut raw: Vec<[f64; 18]> = Vec::new();
    let mut times = Vec::new();
    let mut labels = Vec::new();
    for (i, l) in lines {
        let line_no = i + 1;
        if l.trim().is_empty() {
            continue;
        }
        let cols: Vec<&str> = l.split(',').map(str::trim).collect();
        if cols.len() < header.len() {
            return Err(parse_err(source, line_no, format!("{} columns, the header has {}", cols.len(), header.len())));
        }
        let mut v = [0f64; 18];
        for (k, &c) in idx.iter().enumerate() {
            v[k] = cols[c].parse::<f64>().ok().filter(|x| x.is_finite()).ok_or_else(|| {
                parse_err(source, line_no, format!("column {} value {:?} is not a number", header[c], cols[c]))
            })?;
        }
        let t = cols[ts_col].parse::<u64>().ok().map(uci_timestamp_seconds).ok_or_else(|| {
            parse_err(source, line_no, format!("timestamp {:?} is not a non-negative integer", cols[ts_col]))
        })?;
        let label = Phase::parse(cols[ph_col]).ok_or_else(|| PhasesError::UnknownPhase {
            file: source.into(),
            line: line_no,
            label: cols[ph_col].to_string(),
        })?;
        if let Some(&last) = times.last() {
            if t <= last {
                continue;
            }
        }
        raw.push(v);
        times.push(t);
        labels.push(label);
    }
    if raw.len() < 2 {
        return Err(PhasesError::Invalid(format!("{source}: fewer than 2 frames")));
    }
    let mut dists: Vec<f64> = raw
        .iter()
        .map(|v| ((v[12] - v[15]).powi(2) + (v[13] - v[16]).powi(2) + (v[14] - v[17]).powi(2)).sqrt())
        .collect();
    dists.sort_by(|a, b| a.total_cmp(b));
    let scale = dists[dists.len() / 2];
    let scale = if scale > 1e-9 { scale } else { 1.0 };
    let t0 = times[0];
    let mut positions = Vec::with_capacity(raw.len() * 4);
    for v in &raw {
        for j in 0..4 {
            positions.push([
                ((v[3 * j] - v[15]) / scale) as f32,
                ((v[3 * j + 1] - v[16]) / scale) as f32,
                ((v[3 * j + 2] - v[17]) / scale) as f32,
            ]);
        }
    }
    let seq = Sequence {
        name: name.to_string(),
        times: times.iter().map(|t| t - t0).collect(),
        joint_names: UCI_JOINTS.iter().map(|s| s.to_string()).collect(),
        positions,
    };
    LabelledSequence::new(seq, labels)
}
