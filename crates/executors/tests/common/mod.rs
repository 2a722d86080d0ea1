//! What the executor tests share: a test graph resolved with its input and output.

use std::collections::BTreeMap;
use std::path::Path;

use ggflow_core::{resolve, ArgValues, GraphFile, Registry, ResolvedGraph};

/// `graph` resolved against `registry` with the arguments `input` and `output`.
pub fn resolved(graph: &GraphFile, registry: &Registry, input: &Path, output: &Path) -> ResolvedGraph {
    let given: BTreeMap<String, String> =
        [("input".to_string(), input.display().to_string()), ("output".to_string(), output.display().to_string())]
            .into();
    resolve(graph, registry, &ArgValues { given, allow_missing: false }).unwrap_or_else(|e| panic!("resolve: {e:?}"))
}
