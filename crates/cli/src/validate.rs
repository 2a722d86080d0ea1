//! `ggflow validate`.

use std::process::ExitCode;

use ggflow_core::{resolve, ArgValues, Diagnostic, GraphFile, ResolvedGraph};

use crate::ValidateArgs;

/// Parses and checks a graph; the errors are every problem found.
pub fn check(path: &std::path::Path, args: ArgValues) -> Result<ResolvedGraph, Vec<Diagnostic>> {
    let registry = ggflow::registry();
    let graph = GraphFile::load(path)?;
    resolve(&graph, &registry, &args)
}

pub fn validate(args: ValidateArgs) -> ExitCode {
    let given = match args.values.values() {
        Ok(v) => v,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let result = check(&args.graph, ArgValues { given, allow_missing: true });
    if args.json {
        let (ok, errors, latency) = match &result {
            Ok(g) if g.latency == ggflow_core::END => (true, Vec::new(), None),
            Ok(g) => (true, Vec::new(), Some(g.latency as f64 / 1000.0)),
            Err(e) => (false, e.clone(), None),
        };
        // `latency_ms` is null when a node needs its whole input (an offline graph).
        let offline = result.as_ref().is_ok_and(|g| g.latency == ggflow_core::END);
        let json = serde_json::json!({ "ok": ok, "errors": errors, "latency_ms": latency, "offline": offline });
        println!("{json}");
    } else {
        match &result {
            Ok(g) => println!(
                "ok: {} ({} nodes, {} edges); end-to-end latency {}",
                g.file,
                g.nodes.len(),
                g.edges.len(),
                latency_text(g.latency)
            ),
            Err(errors) => {
                for e in errors {
                    eprintln!("error: {e}");
                }
                eprintln!(
                    "{}: {} error{}",
                    args.graph.display(),
                    errors.len(),
                    if errors.len() == 1 { "" } else { "s" }
                );
            }
        }
    }
    if result.is_ok() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(2)
    }
}

/// A latency for people: milliseconds, or "whole input" for offline graphs.
pub fn latency_text(latency: ggflow_core::Micros) -> String {
    if latency == ggflow_core::END {
        "unbounded: a node waits for the end of its input (offline)".to_string()
    } else {
        format!("{:.1} ms", latency as f64 / 1000.0)
    }
}
