//! Checking a graph against the registry before anything runs: kinds, parameters, ports, types,
//! connections, cycles, arguments; and the graph's end-to-end latency.

use std::collections::{BTreeMap, HashMap, HashSet};

use crate::graph::{arg_value_from_text, substitute, Diagnostic, GraphFile, Overflow};
use crate::registry::{Configured, Registry};
use crate::ron_spanned::{Pos, Spanned, Value};
use crate::time::Micros;

/// A node of a checked graph.
#[derive(Debug, Clone)]
pub struct ResolvedNode {
    pub id: String,
    pub kind: String,
    pub configured: Configured,
    /// For each input port, the edge feeding it.
    pub inputs: Vec<Option<usize>>,
    /// For each output port, the edges leaving it.
    pub outputs: Vec<Vec<usize>>,
    /// Graph arguments this node's parameters use.
    pub args_used: Vec<String>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ResolvedEdge {
    pub from_node: usize,
    pub from_port: usize,
    pub to_node: usize,
    pub to_port: usize,
    pub overflow: Overflow,
    pub capacity: usize,
}

/// A graph that passed validation: ready for an executor.
#[derive(Debug, Clone)]
pub struct ResolvedGraph {
    pub file: String,
    pub nodes: Vec<ResolvedNode>,
    pub edges: Vec<ResolvedEdge>,
    /// Node indices such that every edge goes forward.
    pub order: Vec<usize>,
    /// End-to-end algorithmic latency: the largest sum of node latencies along any path.
    pub latency: Micros,
    /// The argument values the run used.
    pub args: BTreeMap<String, String>,
}

impl ResolvedGraph {
    /// Nodes whose parameters use argument `name` (e.g. the source reading `$input`).
    pub fn nodes_using(&self, name: &str) -> impl Iterator<Item = &ResolvedNode> {
        let name = name.to_string();
        self.nodes.iter().filter(move |n| n.args_used.contains(&name))
    }
}

/// How argument values reach validation.
#[derive(Debug, Clone, Default)]
pub struct ArgValues {
    /// Values given on the command line (`-i`, `-o`, `--arg k=v`).
    pub given: BTreeMap<String, String>,
    /// Check only: required arguments without a value are accepted (as empty strings).
    pub allow_missing: bool,
}

/// Validates `graph` and reports **every** problem found. The stages run in order, each adding
/// its problems to one list: the arguments, the nodes (kinds and parameters), the edges (ports,
/// types, one edge per input, required inputs), the order (no cycle) and, on a valid graph, the
/// end-to-end latency.
pub fn resolve(graph: &GraphFile, registry: &Registry, args: &ArgValues) -> Result<ResolvedGraph, Vec<Diagnostic>> {
    let mut errors = Vec::new();
    let values = argument_values(graph, args, &mut errors);
    let mut nodes = configure_nodes(graph, registry, &values, &mut errors);
    let index = node_index(graph);
    let edges = connect_edges(graph, &index, &mut nodes, &mut errors);
    let order = topological_order(graph, &index, &mut errors);
    // A graph without a sink computes everything and keeps nothing: surely a mistake.
    if errors.is_empty() && nodes.iter().flatten().all(|n| !n.configured.ports.outputs.is_empty()) {
        errors.push(Diagnostic::new(
            &graph.file,
            Pos { line: 1, column: 1 },
            None,
            "the graph has no sink (a node without outputs, such as csv_sink or bvh_sink): it would keep nothing",
        ));
    }
    if !errors.is_empty() {
        errors.sort_by_key(|d| (d.line, d.column));
        return Err(errors);
    }
    let nodes: Vec<ResolvedNode> = nodes.into_iter().flatten().collect();
    let latency = end_to_end_latency(&nodes, &edges, &order);
    let args = values.iter().map(|(k, v)| (k.clone(), argument_text(&v.value))).collect();
    Ok(ResolvedGraph { file: graph.file.clone(), nodes, edges, order, latency, args })
}

/// Stage 1: every declared argument's value (given, default, or missing), and an error for each
/// given argument the graph does not declare and each required one not given.
fn argument_values(graph: &GraphFile, args: &ArgValues, errors: &mut Vec<Diagnostic>) -> BTreeMap<String, Spanned> {
    let file = graph.file.as_str();
    let top = Pos { line: 1, column: 1 };
    for name in args.given.keys() {
        if graph.arg(name).is_none() {
            let declared: Vec<&str> = graph.args.iter().map(|a| a.name.as_str()).collect();
            let hint = if declared.is_empty() {
                "it declares none".to_string()
            } else {
                format!("it declares {}", declared.join(", "))
            };
            errors.push(Diagnostic::new(
                file,
                top,
                None,
                format!("argument `{name}` is not declared by this graph ({hint})"),
            ));
        }
    }
    let mut values = BTreeMap::new();
    for decl in &graph.args {
        let value = match (args.given.get(&decl.name), &decl.default) {
            (Some(text), _) => Spanned { pos: decl.pos, value: arg_value_from_text(text) },
            (None, Some(default)) => default.clone(),
            (None, None) if args.allow_missing => Spanned { pos: decl.pos, value: Value::Str(String::new()) },
            (None, None) => {
                let flag = match decl.name.as_str() {
                    "input" => "-i".to_string(),
                    "output" => "-o".to_string(),
                    other => format!("--arg {other}=VALUE"),
                };
                errors.push(Diagnostic::new(
                    file,
                    decl.pos,
                    None,
                    format!("argument `{}` is required: give {flag}", decl.name),
                ));
                Spanned { pos: decl.pos, value: Value::Str(String::new()) }
            }
        };
        values.insert(decl.name.clone(), value);
    }
    values
}

/// An argument's value as the run reports it.
fn argument_text(value: &Value) -> String {
    match value {
        Value::Str(s) => s.clone(),
        Value::Int(i) => i.to_string(),
        Value::Float(f) => f.to_string(),
        Value::Bool(b) => b.to_string(),
        other => format!("{other:?}"),
    }
}

/// Stage 2: each node's kind looked up and its parameters (arguments substituted) configured by
/// its factory. `None` where that failed, so that later stages skip the node but still see it.
fn configure_nodes(
    graph: &GraphFile,
    registry: &Registry,
    values: &BTreeMap<String, Spanned>,
    errors: &mut Vec<Diagnostic>,
) -> Vec<Option<ResolvedNode>> {
    let file = graph.file.as_str();
    let mut nodes = Vec::with_capacity(graph.nodes.len());
    for decl in &graph.nodes {
        let Some(factory) = registry.get(&decl.kind) else {
            let hint = registry.suggest(&decl.kind).map(|s| format!(" (did you mean `{s}`?)")).unwrap_or_default();
            errors.push(Diagnostic::new(
                file,
                decl.kind_pos,
                Some(&decl.id),
                format!("unknown node kind `{}`{hint}", decl.kind),
            ));
            nodes.push(None);
            continue;
        };
        let mut params = decl.params.clone().unwrap_or(Spanned { pos: decl.pos, value: Value::Unit });
        let mut used = Vec::new();
        let mut unknown = Vec::new();
        substitute(&mut params, &|name| values.get(name).cloned(), &mut used, &mut unknown);
        for (name, pos) in unknown {
            errors.push(Diagnostic::new(
                file,
                pos,
                Some(&decl.id),
                format!("`${name}` refers to an argument the graph does not declare"),
            ));
        }
        if !matches!(params.value, Value::Unit | Value::Struct { .. } | Value::Map(_)) {
            errors.push(Diagnostic::new(
                file,
                params.pos,
                Some(&decl.id),
                format!("`params` must be a struct `(name: value, ..)`, found {}", params.kind()),
            ));
            nodes.push(None);
            continue;
        }
        match factory.configure(&params.to_json()) {
            Ok(configured) => {
                let inputs = vec![None; configured.ports.inputs.len()];
                let outputs = vec![Vec::new(); configured.ports.outputs.len()];
                used.sort();
                used.dedup();
                nodes.push(Some(ResolvedNode {
                    id: decl.id.clone(),
                    kind: decl.kind.clone(),
                    configured,
                    inputs,
                    outputs,
                    args_used: used,
                }));
            }
            Err(problems) => {
                for problem in problems {
                    let first = problem.param.split(['.', '[']).next().unwrap_or("");
                    let message = shorten_quoted(&problem.message);
                    let (pos, message) = match field_pos(&params, first) {
                        Some(pos) => (pos, format!("parameter `{}`: {message}", problem.param)),
                        None if problem.param.is_empty() => (params.pos, format!("parameters: {message}")),
                        None => (params.pos, format!("parameter `{}`: {message}", problem.param)),
                    };
                    errors.push(Diagnostic::new(file, pos, Some(&decl.id), message));
                }
                nodes.push(None);
            }
        }
    }
    nodes
}

/// Node ids to their index in `graph.nodes` (ids are unique once parsed).
fn node_index(graph: &GraphFile) -> HashMap<&str, usize> {
    graph.nodes.iter().enumerate().map(|(i, n)| (n.id.as_str(), i)).collect()
}

/// Stage 3: each edge checked (its nodes, ports and element types; one edge per input) and
/// recorded on both nodes; then every required input must have an edge.
fn connect_edges(
    graph: &GraphFile,
    index: &HashMap<&str, usize>,
    nodes: &mut [Option<ResolvedNode>],
    errors: &mut Vec<Diagnostic>,
) -> Vec<ResolvedEdge> {
    let file = graph.file.as_str();
    let index_of = |id: &str| index.get(id).copied();
    let mut edges = Vec::new();
    // Inputs some edge tried to feed (so a mistyped edge is not also "not connected").
    let mut attempted: HashSet<(usize, &str)> = HashSet::new();
    for edge in &graph.edges {
        let (Some(from_node), Some(to_node)) = (index_of(&edge.from.node), index_of(&edge.to.node)) else {
            for end in [&edge.from, &edge.to] {
                if index_of(&end.node).is_none() {
                    errors.push(Diagnostic::new(
                        file,
                        edge.pos,
                        None,
                        format!("edge `{} -> {}`: no node `{}`", edge.from, edge.to, end.node),
                    ));
                }
            }
            continue;
        };
        attempted.insert((to_node, edge.to.port.as_str()));
        let (Some(from), Some(to)) = (nodes[from_node].as_ref(), nodes[to_node].as_ref()) else { continue };
        let from_port = from.configured.ports.output_index(&edge.from.port);
        let to_port = to.configured.ports.input_index(&edge.to.port);
        if from_port.is_none() {
            let names: Vec<&str> = from.configured.ports.outputs.iter().map(|p| p.name).collect();
            errors.push(Diagnostic::new(
                file,
                edge.pos,
                Some(&from.id),
                format!("unknown output port `{}` (outputs: {})", edge.from.port, list_or_none(&names)),
            ));
        }
        if to_port.is_none() {
            let names: Vec<&str> = to.configured.ports.inputs.iter().map(|p| p.name).collect();
            errors.push(Diagnostic::new(
                file,
                edge.pos,
                Some(&to.id),
                format!("unknown input port `{}` (inputs: {})", edge.to.port, list_or_none(&names)),
            ));
        }
        let (Some(from_port), Some(to_port)) = (from_port, to_port) else { continue };
        let out_spec = &from.configured.ports.outputs[from_port];
        let in_spec = &to.configured.ports.inputs[to_port];
        if out_spec.element != in_spec.element {
            errors.push(Diagnostic::new(
                file,
                edge.pos,
                Some(&to.id),
                format!(
                    "type mismatch on `{} -> {}`: `{}` carries {}, `{}` takes {}",
                    edge.from, edge.to, edge.from, out_spec.element, edge.to, in_spec.element
                ),
            ));
            continue;
        }
        if to.inputs[to_port].is_some() {
            errors.push(Diagnostic::new(
                file,
                edge.pos,
                Some(&to.id),
                format!("input `{}` is already connected; an input takes one edge", edge.to),
            ));
            continue;
        }
        let index = edges.len();
        edges.push(ResolvedEdge {
            from_node,
            from_port,
            to_node,
            to_port,
            overflow: edge.overflow,
            capacity: edge.capacity,
        });
        if let Some(n) = nodes[to_node].as_mut() {
            n.inputs[to_port] = Some(index);
        }
        if let Some(n) = nodes[from_node].as_mut() {
            n.outputs[from_port].push(index);
        }
    }
    for (index, (decl, node)) in graph.nodes.iter().zip(nodes.iter()).enumerate() {
        let Some(node) = node else { continue };
        for (port, edge) in node.configured.ports.inputs.iter().zip(&node.inputs) {
            let tried = attempted.contains(&(index, port.name));
            if edge.is_none() && !port.optional && !tried {
                errors.push(Diagnostic::new(
                    file,
                    decl.pos,
                    Some(&node.id),
                    format!("required input `{}` ({}) is not connected", port.name, port.element),
                ));
            }
        }
    }
    edges
}

/// Stage 4: the node indices in an order where every edge goes forward (Kahn's algorithm), over
/// every edge between declared nodes, well-typed or not: a cycle is a cycle either way.
fn topological_order(graph: &GraphFile, index: &HashMap<&str, usize>, errors: &mut Vec<Diagnostic>) -> Vec<usize> {
    let index_of = |id: &str| index.get(id).copied();
    let n = graph.nodes.len();
    let mut successors = vec![Vec::new(); n];
    let mut indegree = vec![0usize; n];
    for e in &graph.edges {
        if let (Some(from), Some(to)) = (index_of(&e.from.node), index_of(&e.to.node)) {
            successors[from].push(to);
            indegree[to] += 1;
        }
    }
    let mut ready: Vec<usize> = (0..n).filter(|&i| indegree[i] == 0).rev().collect();
    let mut order = Vec::with_capacity(n);
    while let Some(i) = ready.pop() {
        order.push(i);
        for &to in &successors[i] {
            indegree[to] -= 1;
            if indegree[to] == 0 {
                ready.push(to);
            }
        }
    }
    if order.len() < n {
        // Whatever is left is on or behind a cycle.
        let stuck: Vec<&str> = (0..n).filter(|&i| indegree[i] > 0).map(|i| graph.nodes[i].id.as_str()).collect();
        let first = (0..n).find(|&i| indegree[i] > 0).unwrap_or(0);
        let edge_pos = graph
            .edges
            .iter()
            .find(|e| e.to.node == graph.nodes[first].id)
            .map(|e| e.pos)
            .unwrap_or(graph.nodes[first].pos);
        errors.push(Diagnostic::new(
            graph.file.as_str(),
            edge_pos,
            Some(&graph.nodes[first].id),
            format!("the graph has a cycle through {}", stuck.join(" -> ")),
        ));
    }
    order
}

/// Stage 5, on a valid graph: the largest sum of declared node latencies along any path.
fn end_to_end_latency(nodes: &[ResolvedNode], edges: &[ResolvedEdge], order: &[usize]) -> Micros {
    let mut finish_time = vec![0 as Micros; nodes.len()];
    for &i in order {
        // A node's inputs are its own edges: no scan of the whole graph per node.
        let start = nodes[i].inputs.iter().flatten().map(|&e| finish_time[edges[e].from_node]).max().unwrap_or(0);
        finish_time[i] = start.saturating_add(nodes[i].configured.latency);
    }
    finish_time.iter().copied().max().unwrap_or(0)
}

/// `message` with every quoted string longer than 60 characters cut to its first 40 (a value
/// given on the command line is echoed by the parameter's error, and may be megabytes long).
fn shorten_quoted(message: &str) -> String {
    const LONG: usize = 60;
    const KEEP: usize = 40;
    let mut out = String::with_capacity(message.len().min(512));
    let mut rest = message;
    while let Some(open) = rest.find('"') {
        out.push_str(&rest[..=open]);
        let after = &rest[open + 1..];
        let Some(close) = after.find('"') else {
            rest = after;
            break;
        };
        let quoted = &after[..close];
        let chars = quoted.chars().count();
        if chars > LONG {
            let cut = quoted.char_indices().nth(KEEP).map_or(quoted.len(), |(i, _)| i);
            out.push_str(&quoted[..cut]);
            out.push_str(&format!("…\" ({chars} characters)"));
        } else {
            out.push_str(quoted);
            out.push('"');
        }
        rest = &after[close + 1..];
    }
    out.push_str(rest);
    out
}

fn field_pos(params: &Spanned, name: &str) -> Option<Pos> {
    match &params.value {
        Value::Struct { fields, .. } => fields.iter().find(|(n, _, _)| n == name).map(|(_, _, v)| v.pos),
        Value::Map(entries) => entries.iter().find(|(k, _)| k.as_str() == Some(name)).map(|(_, v)| v.pos),
        _ => None,
    }
}

fn list_or_none(names: &[&str]) -> String {
    if names.is_empty() {
        "none".to_string()
    } else {
        names.join(", ")
    }
}

#[cfg(test)]
mod tests {
    use super::shorten_quoted;

    #[test]
    fn long_quoted_values_are_cut_in_messages() {
        assert_eq!(
            shorten_quoted("invalid type: string \"abc\", expected f64"),
            "invalid type: string \"abc\", expected f64"
        );
        let long = format!("invalid type: string \"{}\", expected f64", "x".repeat(120_000));
        let short = shorten_quoted(&long);
        assert_eq!(short, format!("invalid type: string \"{}…\" (120000 characters), expected f64", "x".repeat(40)));
        assert_eq!(shorten_quoted("no quotes"), "no quotes");
        assert_eq!(shorten_quoted("one \" unbalanced"), "one \" unbalanced");
    }
}
