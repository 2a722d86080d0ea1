//! `ggflow nodes`.

use std::process::ExitCode;

use ggflow_core::NodeFactory;

use crate::error::CliError;
use crate::NodesArgs;

fn describe(factory: &dyn NodeFactory, json: bool) -> Result<String, CliError> {
    let d = factory.descriptor();
    let configured = factory
        .configure(&serde_json::Value::Null)
        .map_err(|problems| CliError::Defaults { kind: d.kind.to_string(), problems })?;
    let ports = |list: &[ggflow_core::PortSpec]| {
        list.iter()
            .map(|p| serde_json::json!({"name": p.name, "type": p.element.name(), "rate": p.rate.to_string(), "doc": p.doc, "optional": p.optional}))
            .collect::<Vec<_>>()
    };
    if json {
        let value = serde_json::json!({
            "kind": d.kind, "family": d.family, "doc": d.doc,
            "inputs": ports(&configured.ports.inputs), "outputs": ports(&configured.ports.outputs),
            "params": d.params,
            "latency_ms": (configured.latency != ggflow_core::END).then(|| configured.latency as f64 / 1000.0),
            "output_extension": d.output_extension, "input_extensions": d.input_extensions,
        });
        return Ok(value.to_string());
    }
    let mut s = format!("{} ({})\n  {}\n", d.kind, d.family, d.doc);
    for (title, list) in [("inputs", &configured.ports.inputs), ("outputs", &configured.ports.outputs)] {
        if list.is_empty() {
            continue;
        }
        s.push_str(&format!("  {title}:\n"));
        for p in list.iter() {
            let opt = if p.optional { ", optional" } else { "" };
            s.push_str(&format!("    {:<12} {} @ {}{opt} — {}\n", p.name, p.element, p.rate, p.doc));
        }
    }
    if !d.params.is_empty() {
        s.push_str("  params:\n");
        for p in &d.params {
            let range = match (p.minimum, p.maximum) {
                (Some(a), Some(b)) => format!(" [{a}, {b}]"),
                (Some(a), None) => format!(" [≥ {a}]"),
                (None, Some(b)) => format!(" [≤ {b}]"),
                _ => String::new(),
            };
            s.push_str(&format!("    {:<12} {}{range} = {} — {}\n", p.name, p.ty, p.default, p.doc));
        }
    }
    s.push_str(&format!("  latency: {} (default parameters)\n", crate::validate::latency_text(configured.latency)));
    Ok(s)
}

pub fn nodes(args: NodesArgs) -> ExitCode {
    let registry = ggflow::registry();
    let selected: Vec<&dyn NodeFactory> = match &args.kind {
        Some(kind) => match registry.get(kind) {
            Some(f) => vec![f],
            None => {
                let hint = registry.suggest(kind).map(|s| format!(" (did you mean `{s}`?)")).unwrap_or_default();
                eprintln!("error: unknown node kind `{kind}`{hint}");
                return ExitCode::from(2);
            }
        },
        None => registry.kinds().collect(),
    };
    let mut out = Vec::new();
    for f in selected {
        match describe(f, args.json) {
            Ok(s) => out.push(s),
            Err(e) => {
                eprintln!("error: {e}");
                return ExitCode::FAILURE;
            }
        }
    }
    if args.json {
        println!("[{}]", out.join(","));
    } else {
        println!("{}", out.join("\n"));
    }
    ExitCode::SUCCESS
}
