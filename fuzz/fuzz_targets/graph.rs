//! The RON graph loader and validator (crates/core: ron_spanned, graph, validate) as
//! `ggflow validate` runs them: parse the text, then resolve it against the registry of every
//! node kind that ships (`ggflow::registry()`, the CLI's own).
#![no_main]

use std::sync::OnceLock;

use ggflow_core::{resolve, ArgValues, GraphFile, Registry};
use ggflow_fuzz::{shown, text};
use libfuzzer_sys::fuzz_target;

fn registry() -> &'static Registry {
    static REGISTRY: OnceLock<Registry> = OnceLock::new();
    REGISTRY.get_or_init(ggflow::registry)
}

fuzz_target!(|data: &[u8]| {
    let Some(text) = text(data) else { return };
    let graph = match GraphFile::parse("fuzz.ron", text) {
        Ok(g) => g,
        Err(errors) => {
            errors.into_iter().for_each(|e| {
                shown(e);
            });
            return;
        }
    };
    // `ggflow validate` with no arguments given: required ones are accepted as empty.
    let checked = ArgValues { given: Default::default(), allow_missing: true };
    if let Err(errors) = resolve(&graph, registry(), &checked) {
        errors.into_iter().for_each(|e| {
            shown(e);
        });
    }
    // `ggflow run` with `-i`/`-o` given and nothing missing allowed.
    let mut given = std::collections::BTreeMap::new();
    for a in &graph.args {
        if a.name == "input" || a.name == "output" {
            given.insert(a.name.clone(), format!("x.{}", a.name));
        }
    }
    let _ = resolve(&graph, registry(), &ArgValues { given, allow_missing: false });
});
