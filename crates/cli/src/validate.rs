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
            Ok(g) => (true, Vec::new(), Some(g.latency as f64 / 1000.0)),
            Err(e) => (false, e.clone(), None),
        };
        let json = serde_json::json!({ "ok": ok, "errors": errors, "latency_ms": latency });
        println!("{json}");
    } else {
        match &result {
            Ok(g) => println!(
                "ok: {} ({} nodes, {} edges); end-to-end latency {:.1} ms",
                g.file,
                g.nodes.len(),
                g.edges.len(),
                g.latency as f64 / 1000.0
            ),
            Err(errors) => {
                for e in errors {
                    eprintln!("error: {e}");
                }
                eprintln!("{}: {} error{}", args.graph.display(), errors.len(), if errors.len() == 1 { "" } else { "s" });
            }
        }
    }
    if result.is_ok() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(2)
    }
}
