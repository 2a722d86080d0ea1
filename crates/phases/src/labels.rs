//! Label readers: UCI gesture-phase raw CSV, ELAN `.eaf` tiers, plain interval CSV
//! (`start,end,label`, seconds); interval ↔ per-frame label conversion.

use crate::error::{io_err, parse_err, PhasesError, Result};
pub use crate::phase::Phase;
use crate::sequence::{LabelledSequence, Sequence};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::Path;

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

/// A BVH take with phase labels from an interval file (`.eaf` tier or `start,end,label` CSV,
/// see [`read_intervals`]); frames outside all intervals are `Phase::None`.
pub fn labelled_bvh(bvh: impl AsRef<Path>, labels: impl AsRef<Path>, tier: Option<&str>) -> Result<LabelledSequence> {
    let seq = Sequence::from_bvh(bvh)?;
    let ivs = read_intervals(labels.as_ref(), tier)?;
    label_sequence(seq, &ivs, &labels.as_ref().display().to_string())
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::data_dir;

    #[test]
    fn interval_csv_round_trip() {
        let ivs = vec![
            Interval { start: 0.5, end: 1.25, label: "stroke".into() },
            Interval { start: 1.25, end: 2.0, label: "hold".into() },
        ];
        let text = write_interval_csv(&ivs);
        let back = parse_interval_csv(&text, "mem.csv").expect("parse");
        assert_eq!(back, ivs);
        // headerless, comments, tabs
        let back = parse_interval_csv("# c\n0.5\t1.25\tstroke\n1.25,2,hold\n", "mem").expect("parse");
        assert_eq!(back, ivs);
        let e = parse_interval_csv("start,end,label\n1,x,stroke\n", "bad.csv").expect_err("bad");
        assert!(e.to_string().starts_with("bad.csv:2:"), "{e}");
        let e = parse_interval_csv("1,0.5,stroke\n", "bad.csv").expect_err("bad");
        assert!(e.to_string().contains("bad.csv:1:"), "{e}");
        assert!(parse_interval_csv("1,2\n", "bad.csv").is_err());
    }

    #[test]
    fn frames_round_trip() {
        let ivs = vec![
            Interval { start: 0.0, end: 0.5, label: "a".into() },
            Interval { start: 0.5, end: 0.75, label: "b".into() },
            Interval { start: 1.0, end: 1.5, label: "a".into() },
        ];
        let fr = intervals_to_frames(&ivs, 20.0, 30, "none");
        assert_eq!(fr.len(), 30);
        assert_eq!(fr[9], "a");
        assert_eq!(fr[10], "b");
        assert_eq!(fr[14], "b");
        assert_eq!(fr[15], "none");
        assert_eq!(fr[20], "a");
        assert_eq!(fr[29], "a");
        let back = frames_to_intervals(&fr, 20.0);
        let again = intervals_to_frames(&back, 20.0, 30, "none");
        assert_eq!(fr, again);
        assert_eq!(back.len(), 4);
        assert!((back[1].start - 0.5).abs() < 1e-12 && (back[1].end - 0.75).abs() < 1e-12);
    }

    const EAF: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
    <ANNOTATION_DOCUMENT FORMAT="3.0" VERSION="3.0">
      <HEADER MEDIA_FILE="" TIME_UNITS="milliseconds"/>
      <!-- a comment with <TIER> inside -->
      <TIME_ORDER>
        <TIME_SLOT TIME_SLOT_ID="ts1" TIME_VALUE="1000"/>
        <TIME_SLOT TIME_SLOT_ID="ts2"/>
        <TIME_SLOT TIME_SLOT_ID="ts3" TIME_VALUE="3000"/>
        <TIME_SLOT TIME_SLOT_ID="ts4" TIME_VALUE="3500"/>
      </TIME_ORDER>
      <TIER LINGUISTIC_TYPE_REF="lt" TIER_ID="phases">
        <ANNOTATION><ALIGNABLE_ANNOTATION ANNOTATION_ID="a1" TIME_SLOT_REF1="ts1" TIME_SLOT_REF2="ts2">
          <ANNOTATION_VALUE>Preparation</ANNOTATION_VALUE></ALIGNABLE_ANNOTATION></ANNOTATION>
        <ANNOTATION><ALIGNABLE_ANNOTATION ANNOTATION_ID="a2" TIME_SLOT_REF1="ts2" TIME_SLOT_REF2="ts3">
          <ANNOTATION_VALUE>stroke &amp; beat</ANNOTATION_VALUE></ALIGNABLE_ANNOTATION></ANNOTATION>
      </TIER>
      <TIER LINGUISTIC_TYPE_REF="sym" PARENT_REF="phases" TIER_ID="notes">
        <ANNOTATION><REF_ANNOTATION ANNOTATION_ID="a3" ANNOTATION_REF="a2"><ANNOTATION_VALUE>big</ANNOTATION_VALUE></REF_ANNOTATION></ANNOTATION>
      </TIER>
      <TIER TIER_ID="empty"/>
    </ANNOTATION_DOCUMENT>
    "#;

    #[test]
    fn elan_parse() {
        let d = parse_elan(EAF, "mem.eaf").expect("parse");
        assert_eq!(d.tiers.len(), 3);
        let p = d.tier("phases").expect("tier");
        assert_eq!(p.intervals.len(), 2);
        assert_eq!(p.intervals[0], Interval { start: 1.0, end: 2.0, label: "Preparation".into() });
        assert_eq!(p.intervals[1], Interval { start: 2.0, end: 3.0, label: "stroke & beat".into() });
        let n = d.tier("notes").expect("tier");
        assert_eq!(n.intervals, vec![Interval { start: 2.0, end: 3.0, label: "big".into() }]);
        assert!(d.tier("empty").expect("tier").intervals.is_empty());
        // errors name the file and line
        let bad = EAF.replace("TIME_SLOT_REF2=\"ts3\"", "TIME_SLOT_REF2=\"ts9\"");
        let e = parse_elan(&bad, "bad.eaf").expect_err("bad");
        assert!(e.to_string().starts_with("bad.eaf:14:"), "{e}");
        let bad = EAF.replace("TIME_VALUE=\"3000\"", "TIME_VALUE=\"3x\"");
        let e = parse_elan(&bad, "bad.eaf").expect_err("bad");
        assert!(e.to_string().starts_with("bad.eaf:8:"), "{e}");
        assert!(parse_elan("<foo/>", "x").is_err());
        assert!(parse_elan("<ANNOTATION_DOCUMENT><TIER TIER_ID=\"a\"", "x").is_err());
    }

    #[test]
    fn elan_real_file() {
        let Some(d) = data_dir() else { return };
        let p = d.join("phases/elan/Test_Video.eaf");
        if !p.is_file() {
            eprintln!("skipping: {} absent", p.display());
            return;
        }
        let doc = read_elan(&p).expect("eaf");
        let g = doc.tier("gesture_id").expect("gesture_id tier");
        // agrees with the authors' CSV export
        let csv = read_interval_csv(d.join("phases/elan/TEST_VIDEO_gestures_found_elan_gesture_id.csv")).expect("csv");
        assert_eq!(g.intervals.len(), csv.len());
        for (a, b) in g.intervals.iter().zip(&csv) {
            // the export rounds some times by up to 10 ms
            assert!((a.start - b.start).abs() < 0.011 && (a.end - b.end).abs() < 0.011, "{a:?} {b:?}");
            assert_eq!(a.label, b.label);
        }
        assert!(doc.tier("min").is_some());
        assert_eq!(read_intervals(&p, Some("gesture_id")).expect("tier").len(), csv.len());
        assert!(read_intervals(&p, None).is_err()); // two tiers with annotations
        assert!(read_intervals(&p, Some("nope")).is_err());
    }

    #[test]
    fn uci_parse_and_errors() {
        let text = "\u{feff}lhx,lhy,lhz,rhx,rhy,rhz,hx,hy,hz,sx,sy,sz,lwx,lwy,lwz,rwx,rwy,rwz,timestamp,phase\n\
            1,1,1,2,2,2,0,0,0,0,2,0,1,1,1,2,2,2,1000,Rest\n\
            1,1,1,2,2,2,0,0,0,0,2,0,1,1,1,2,2,2,1000,Rest\n\
            1,1.5,1,2,2,2,0,0,0,0,2,0,1,1,1,2,2,2,1033,Stroke\n";
        let ls = parse_uci_raw(text, "t.csv", "t").expect("parse");
        assert_eq!(ls.seq.num_frames(), 2); // duplicate timestamp dropped
        assert_eq!(ls.labels, vec![Phase::None, Phase::Stroke]);
        assert!((ls.seq.times[1] - 0.033).abs() < 1e-9);
        assert!((uci_timestamp_seconds(5800012) - uci_timestamp_seconds(5759980) - 0.032).abs() < 1e-9);
        // relative to spine (0,2,0), scaled by head–spine distance 2
        assert_eq!(ls.seq.get(0, 0), [0.5, -0.5, 0.5]);
        let bad = text.replace("1033,Stroke", "1033,Wave");
        let e = parse_uci_raw(&bad, "t.csv", "t").expect_err("bad");
        assert!(e.to_string().starts_with("t.csv:4:"), "{e}");
        let bad = text.replace("1,1.5,1", "1,x,1");
        let e = parse_uci_raw(&bad, "t.csv", "t").expect_err("bad");
        assert!(e.to_string().starts_with("t.csv:4:"), "{e}");
    }

    #[test]
    fn uci_real_files() {
        let Some(d) = data_dir() else { return };
        let dir = d.join("phases/uci/raw");
        if !dir.is_dir() {
            eprintln!("skipping: {} absent", dir.display());
            return;
        }
        for (n, frames) in [("a1", 1747), ("b1", 1073), ("b3", 1423)] {
            let ls = read_uci_raw(dir.join(format!("{n}_raw.csv"))).expect("read");
            assert!(
                ls.seq.num_frames() + 2 >= frames && ls.seq.num_frames() <= frames + 1,
                "{n}: {}",
                ls.seq.num_frames()
            );
            let fps = ls.seq.num_frames() as f64 / ls.seq.duration();
            assert!((20.0..40.0).contains(&fps), "{n}: {fps}");
            let max_dt = ls.seq.times.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max);
            assert!(max_dt < 0.5, "{n}: gap of {max_dt} s");
            assert!(ls.labels.contains(&Phase::Stroke) && ls.labels.contains(&Phase::Hold));
        }
    }

    #[test]
    fn bvh_arm_joints() {
        let Some(d) = data_dir() else { return };
        let p = d.join("motion/genea2023/sample1.bvh");
        if !p.is_file() {
            eprintln!("skipping: {} absent", p.display());
            return;
        }
        let s = Sequence::from_bvh(&p).expect("bvh");
        eprintln!("{}: {} frames, joints {:?}", s.name, s.num_frames(), s.joint_names);
        assert!(s.num_frames() > 100);
        assert!(s.joint_names.iter().any(|n| n == "left_wrist") && s.joint_names.iter().any(|n| n == "right_elbow"));
        // an untrained-shape check: labels from an interval CSV line up with the frames
        let ivs = vec![Interval { start: 1.0, end: 2.0, label: "stroke".into() }];
        let ls = label_sequence(s, &ivs, "mem.csv").expect("label");
        assert_eq!(ls.labels.iter().filter(|p| **p == Phase::Stroke).count(), 30);
    }
}
