//! Graph files: named arguments, nodes and edges, read from RON with every position kept.
//!
//! ```ron
//! Graph(
//!     args: { "input": (), "output": "features.csv" },   // `()` = required, else the default
//!     nodes: [
//!         Node(id: "wav", kind: "wav_source", params: (path: "$input")),
//!         Node(id: "frames", kind: "framer", params: (window_ms: 25.0, step_ms: 10.0)),
//!         Node(id: "rms", kind: "rms_energy"),
//!         Node(id: "csv", kind: "csv_sink", params: (path: "$output")),
//!     ],
//!     edges: [
//!         "wav.audio -> frames.audio",
//!         "frames.frames -> rms.frames",
//!         Edge(from: "rms.features", to: "csv.features", overflow: DropOldest, capacity: 16),
//!     ],
//! )
//! ```
//! A parameter string that is exactly `"$name"` is replaced by the argument's value (numbers and
//! booleans keep their type); `"${name}"` inside a longer string is replaced as text.

use std::collections::{HashMap, HashSet};
use std::fmt;
use std::path::Path;

use crate::ron_spanned::{self, Pos, Spanned, Value};

/// A problem found in a graph file, with its place.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Diagnostic {
    pub file: String,
    pub line: usize,
    pub column: usize,
    /// The node the problem concerns, when there is one.
    pub node: Option<String>,
    pub message: String,
}

impl Diagnostic {
    pub fn new(file: &str, pos: Pos, node: Option<&str>, message: impl Into<String>) -> Self {
        Diagnostic {
            file: file.to_string(),
            line: pos.line,
            column: pos.column,
            node: node.map(str::to_string),
            message: message.into(),
        }
    }
}

impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}:{}: ", self.file, self.line, self.column)?;
        if let Some(node) = &self.node {
            write!(f, "node `{node}`: ")?;
        }
        f.write_str(&self.message)
    }
}

/// What a full edge does when its queue is full (live executor; the batch executor never drops).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub enum Overflow {
    /// The producer waits (back-pressure). Nothing is lost.
    #[default]
    Block,
    /// The oldest queued batch is dropped and counted.
    DropOldest,
}

/// The default queue length of an edge, in batches.
pub const DEFAULT_CAPACITY: usize = 64;

#[derive(Debug, Clone, PartialEq)]
pub struct ArgDecl {
    pub name: String,
    /// `None` for a required argument.
    pub default: Option<Spanned>,
    pub pos: Pos,
}

#[derive(Debug, Clone, PartialEq)]
pub struct NodeDecl {
    pub id: String,
    pub kind: String,
    pub kind_pos: Pos,
    pub params: Option<Spanned>,
    pub pos: Pos,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Endpoint {
    pub node: String,
    pub port: String,
}

impl fmt::Display for Endpoint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}.{}", self.node, self.port)
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct EdgeDecl {
    pub from: Endpoint,
    pub to: Endpoint,
    pub overflow: Overflow,
    pub capacity: usize,
    pub pos: Pos,
}

/// A parsed graph file (not yet checked against the registry).
#[derive(Debug, Clone, PartialEq)]
pub struct GraphFile {
    /// The file name used in diagnostics.
    pub file: String,
    pub args: Vec<ArgDecl>,
    pub nodes: Vec<NodeDecl>,
    pub edges: Vec<EdgeDecl>,
}

impl GraphFile {
    pub fn load(path: &Path) -> Result<GraphFile, Vec<Diagnostic>> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| vec![Diagnostic::new(&file, Pos { line: 1, column: 1 }, None, format!("cannot read: {e}"))])?;
        GraphFile::parse(&file, &text)
    }

    /// Parses graph text; `file` names it in diagnostics. Reports every structural problem found.
    pub fn parse(file: &str, text: &str) -> Result<GraphFile, Vec<Diagnostic>> {
        let root = ron_spanned::parse(text)
            .map_err(|e| vec![Diagnostic::new(file, e.pos, None, format!("syntax error: {}", e.message))])?;
        let mut errors = Vec::new();
        let mut graph = GraphFile { file: file.to_string(), args: Vec::new(), nodes: Vec::new(), edges: Vec::new() };
        let err = |errors: &mut Vec<Diagnostic>, pos: Pos, node: Option<&str>, msg: String| {
            errors.push(Diagnostic::new(file, pos, node, msg))
        };
        let Value::Struct { fields, .. } = &root.value else {
            return Err(vec![Diagnostic::new(
                file,
                root.pos,
                None,
                format!("a graph is a struct `Graph(args: .., nodes: [..], edges: [..])`, found {}", root.kind()),
            )]);
        };
        for (name, pos, _) in fields {
            if !matches!(name.as_str(), "args" | "nodes" | "edges" | "name" | "doc") {
                err(
                    &mut errors,
                    *pos,
                    None,
                    format!("unknown field `{name}`: a graph has `args`, `nodes` and `edges`"),
                );
            }
        }
        if let Some(args) = root.field("args") {
            graph.args = parse_args(file, args, &mut errors);
        }
        match root.field("nodes") {
            Some(Spanned { value: Value::List(nodes), .. }) => {
                let mut first_at: HashMap<String, Pos> = HashMap::with_capacity(nodes.len());
                for node in nodes {
                    if let Some(decl) = parse_node(file, node, &mut errors) {
                        if let Some(first) = first_at.get(&decl.id) {
                            err(
                                &mut errors,
                                decl.pos,
                                Some(&decl.id),
                                format!("duplicate node id (first declared at {first})"),
                            );
                        } else {
                            first_at.insert(decl.id.clone(), decl.pos);
                            graph.nodes.push(decl);
                        }
                    }
                }
            }
            Some(other) => err(&mut errors, other.pos, None, format!("`nodes` must be a list, found {}", other.kind())),
            None => err(&mut errors, root.pos, None, "the graph has no `nodes`".into()),
        }
        match root.field("edges") {
            Some(Spanned { value: Value::List(edges), .. }) => {
                for edge in edges {
                    if let Some(decl) = parse_edge(file, edge, &mut errors) {
                        graph.edges.push(decl);
                    }
                }
            }
            Some(other) => err(&mut errors, other.pos, None, format!("`edges` must be a list, found {}", other.kind())),
            None => {}
        }
        if errors.is_empty() {
            Ok(graph)
        } else {
            Err(errors)
        }
    }

    pub fn arg(&self, name: &str) -> Option<&ArgDecl> {
        self.args.iter().find(|a| a.name == name)
    }
}

fn parse_args(file: &str, args: &Spanned, errors: &mut Vec<Diagnostic>) -> Vec<ArgDecl> {
    let mut out: Vec<ArgDecl> = Vec::new();
    let entries: Vec<(String, Pos, &Spanned)> = match &args.value {
        Value::Map(entries) => entries
            .iter()
            .filter_map(|(k, v)| match &k.value {
                Value::Str(s) | Value::Ident(s) => Some((s.clone(), k.pos, v)),
                _ => {
                    errors.push(Diagnostic::new(file, k.pos, None, "argument names must be strings"));
                    None
                }
            })
            .collect(),
        Value::Struct { fields, .. } => fields.iter().map(|(k, p, v)| (k.clone(), *p, v)).collect(),
        _ => {
            errors.push(Diagnostic::new(file, args.pos, None, format!("`args` must be a map, found {}", args.kind())));
            return out;
        }
    };
    let mut seen = HashSet::with_capacity(entries.len());
    for (name, pos, value) in entries {
        if !seen.insert(name.clone()) {
            errors.push(Diagnostic::new(file, pos, None, format!("argument `{name}` declared twice")));
            continue;
        }
        let default = match &value.value {
            Value::Unit => None,
            Value::Ident(i) if i == "None" => None,
            Value::Some(inner) => Some((**inner).clone()),
            _ => Some(value.clone()),
        };
        out.push(ArgDecl { name, default, pos });
    }
    out
}

fn parse_node(file: &str, node: &Spanned, errors: &mut Vec<Diagnostic>) -> Option<NodeDecl> {
    let Value::Struct { fields, .. } = &node.value else {
        errors.push(Diagnostic::new(
            file,
            node.pos,
            None,
            format!("a node is `Node(id: \"..\", kind: \"..\", params: (..))`, found {}", node.kind()),
        ));
        return None;
    };
    let id = node.field("id").and_then(Spanned::as_str);
    for (name, pos, _) in fields {
        if !matches!(name.as_str(), "id" | "kind" | "params") {
            errors.push(Diagnostic::new(
                file,
                *pos,
                id,
                format!("unknown field `{name}`: a node has `id`, `kind` and `params`"),
            ));
        }
    }
    let Some(id) = id else {
        errors.push(Diagnostic::new(file, node.pos, None, "node without a string `id`"));
        return None;
    };
    if id.is_empty() || id.contains(['.', ' ']) {
        errors.push(Diagnostic::new(file, node.pos, Some(id), "a node id must be non-empty, without dots or spaces"));
        return None;
    }
    let Some(kind) = node.field("kind") else {
        errors.push(Diagnostic::new(file, node.pos, Some(id), "node without a `kind`"));
        return None;
    };
    let Some(kind_name) = kind.as_str() else {
        errors.push(Diagnostic::new(
            file,
            kind.pos,
            Some(id),
            format!("`kind` must be a string, found {}", kind.kind()),
        ));
        return None;
    };
    Some(NodeDecl {
        id: id.to_string(),
        kind: kind_name.to_string(),
        kind_pos: kind.pos,
        params: node.field("params").cloned(),
        pos: node.pos,
    })
}

fn parse_endpoint(text: &str) -> Option<Endpoint> {
    let (node, port) = text.trim().split_once('.')?;
    if node.is_empty() || port.is_empty() || port.contains('.') {
        return None;
    }
    Some(Endpoint { node: node.to_string(), port: port.to_string() })
}

fn parse_edge(file: &str, edge: &Spanned, errors: &mut Vec<Diagnostic>) -> Option<EdgeDecl> {
    let bad_endpoint = |errors: &mut Vec<Diagnostic>, pos: Pos, text: &str| {
        errors.push(Diagnostic::new(file, pos, None, format!("`{text}` is not an endpoint: write `node.port`")))
    };
    match &edge.value {
        Value::Str(text) => {
            let Some((from, to)) = text.split_once("->") else {
                errors.push(Diagnostic::new(
                    file,
                    edge.pos,
                    None,
                    format!("edge `{text}` must look like `\"a.out -> b.in\"`"),
                ));
                return None;
            };
            let (Some(from_ep), Some(to_ep)) = (parse_endpoint(from), parse_endpoint(to)) else {
                let bad = if parse_endpoint(from).is_none() { from } else { to };
                bad_endpoint(errors, edge.pos, bad.trim());
                return None;
            };
            Some(EdgeDecl {
                from: from_ep,
                to: to_ep,
                overflow: Overflow::Block,
                capacity: DEFAULT_CAPACITY,
                pos: edge.pos,
            })
        }
        Value::Struct { fields, .. } => {
            let mut from = None;
            let mut to = None;
            let mut overflow = Overflow::Block;
            let mut capacity = DEFAULT_CAPACITY;
            for (name, pos, value) in fields {
                match (name.as_str(), &value.value) {
                    ("from", Value::Str(s)) => from = parse_endpoint(s).or_else(|| { bad_endpoint(errors, value.pos, s); None }),
                    ("to", Value::Str(s)) => to = parse_endpoint(s).or_else(|| { bad_endpoint(errors, value.pos, s); None }),
                    ("overflow", Value::Ident(p)) if p == "Block" => overflow = Overflow::Block,
                    ("overflow", Value::Ident(p)) if p == "DropOldest" => overflow = Overflow::DropOldest,
                    ("overflow", _) => errors.push(Diagnostic::new(file, value.pos, None, "`overflow` is `Block` or `DropOldest`")),
                    ("capacity", Value::Int(n)) if *n >= 1 && *n <= 1_000_000 => capacity = *n as usize,
                    ("capacity", _) => errors.push(Diagnostic::new(file, value.pos, None, "`capacity` is an integer between 1 and 1000000")),
                    _ => errors.push(Diagnostic::new(file, *pos, None, format!("unknown or ill-typed edge field `{name}`: an edge has `from`, `to` (strings), `overflow`, `capacity`"))),
                }
            }
            match (from, to) {
                (Some(from), Some(to)) => Some(EdgeDecl { from, to, overflow, capacity, pos: edge.pos }),
                _ => {
                    errors.push(Diagnostic::new(file, edge.pos, None, "an edge needs `from` and `to`"));
                    None
                }
            }
        }
        _ => {
            errors.push(Diagnostic::new(
                file,
                edge.pos,
                None,
                format!("an edge is `\"a.out -> b.in\"` or `Edge(from: .., to: ..)`, found {}", edge.kind()),
            ));
            None
        }
    }
}

/// Substitutes graph arguments into a parameter value. Returns the names of arguments used.
pub(crate) fn substitute(
    value: &mut Spanned,
    lookup: &dyn Fn(&str) -> Option<Spanned>,
    used: &mut Vec<String>,
    unknown: &mut Vec<(String, Pos)>,
) {
    match &mut value.value {
        Value::Str(s) => {
            if let Some(name) = s.strip_prefix('$').filter(|n| is_arg_name(n)) {
                let name = name.to_string();
                match lookup(&name) {
                    Some(replacement) => {
                        used.push(name);
                        value.value = replacement.value;
                    }
                    None => unknown.push((name, value.pos)),
                }
                return;
            }
            let mut out = String::new();
            let mut rest = s.as_str();
            while let Some(start) = rest.find("${") {
                out.push_str(&rest[..start]);
                let after = &rest[start + 2..];
                let Some(end) = after.find('}') else {
                    out.push_str(&rest[start..]);
                    rest = "";
                    break;
                };
                let name = &after[..end];
                match lookup(name) {
                    Some(Spanned { value: Value::Str(text), .. }) => out.push_str(&text),
                    Some(Spanned { value: Value::Int(i), .. }) => out.push_str(&i.to_string()),
                    Some(Spanned { value: Value::Float(f), .. }) => out.push_str(&f.to_string()),
                    Some(Spanned { value: Value::Bool(b), .. }) => out.push_str(&b.to_string()),
                    Some(_) => out.push_str(name),
                    None => unknown.push((name.to_string(), value.pos)),
                }
                used.push(name.to_string());
                rest = &after[end + 1..];
            }
            out.push_str(rest);
            *s = out;
        }
        Value::Some(inner) => substitute(inner, lookup, used, unknown),
        Value::List(items) | Value::Tuple { items, .. } => {
            for item in items {
                substitute(item, lookup, used, unknown);
            }
        }
        Value::Map(entries) => {
            for (_, v) in entries {
                substitute(v, lookup, used, unknown);
            }
        }
        Value::Struct { fields, .. } => {
            for (_, _, v) in fields {
                substitute(v, lookup, used, unknown);
            }
        }
        _ => {}
    }
}

fn is_arg_name(name: &str) -> bool {
    !name.is_empty() && name.chars().all(|c| c.is_alphanumeric() || c == '_' || c == '-')
}

/// Turns a command-line argument value into a RON value: numbers and booleans keep their type.
pub fn arg_value_from_text(text: &str) -> Value {
    if let Ok(i) = text.parse::<i64>() {
        return Value::Int(i);
    }
    if let Ok(f) = text.parse::<f64>() {
        if text.chars().any(|c| c.is_ascii_digit()) {
            return Value::Float(f);
        }
    }
    match text {
        "true" => Value::Bool(true),
        "false" => Value::Bool(false),
        _ => Value::Str(text.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::GraphFile;

    /// A graph with `args` arguments (one of them twice when `repeat`) and `nodes` nodes
    /// (one id twice when `repeat`).
    fn big(args: usize, nodes: usize, repeat: bool) -> String {
        let mut text = String::from("Graph(args: {");
        for i in 0..args {
            text.push_str(&format!("\"a{i}\": {i}, "));
        }
        if repeat {
            text.push_str("\"a7\": 0, ");
        }
        text.push_str("}, nodes: [");
        for i in 0..nodes {
            text.push_str(&format!("Node(id: \"n{i}\", kind: \"k\"),\n"));
        }
        if repeat {
            text.push_str("Node(id: \"n3\", kind: \"k\"),\n");
        }
        text.push_str("], edges: [])");
        text
    }

    #[test]
    fn large_graphs_parse_and_duplicates_are_still_found() {
        let g = GraphFile::parse("big.ron", &big(50_000, 20_000, false)).unwrap();
        assert_eq!((g.args.len(), g.nodes.len()), (50_000, 20_000));
        let errors = GraphFile::parse("big.ron", &big(50_000, 20_000, true)).unwrap_err();
        let messages: Vec<String> = errors.iter().map(ToString::to_string).collect();
        assert_eq!(messages.len(), 2, "{messages:?}");
        assert!(messages[0].contains("argument `a7` declared twice"), "{messages:?}");
        assert!(messages[1].contains("node `n3`: duplicate node id (first declared at 4:1)"), "{messages:?}");
    }
}
