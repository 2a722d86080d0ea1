//! The registry of node kinds, and the type-erased factories that configure and build nodes.

use std::collections::BTreeMap;
use std::marker::PhantomData;
use std::sync::Arc;

use serde_json::Value as Json;

use crate::node::{BuildContext, Node, NodeError, NodeKind, Ports};
use crate::time::Micros;

/// One parameter of a node kind, as `ggflow nodes` shows it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ParamInfo {
    pub name: String,
    /// The JSON-schema type (`number`, `integer`, `string`, `boolean`, `array`, ...) or the
    /// allowed values of an enumeration (`"a" | "b"`).
    pub ty: String,
    pub default: Json,
    pub doc: String,
    pub minimum: Option<f64>,
    pub maximum: Option<f64>,
}

/// Everything static about a node kind.
#[derive(Debug, Clone, serde::Serialize)]
pub struct NodeDescriptor {
    pub kind: &'static str,
    pub family: &'static str,
    pub doc: &'static str,
    pub params: Vec<ParamInfo>,
    pub output_extension: Option<&'static str>,
    pub input_extensions: &'static [&'static str],
}

/// A problem with one parameter (or the parameter block, when `param` is empty).
#[derive(Debug, Clone, PartialEq)]
pub struct ParamProblem {
    pub param: String,
    pub message: String,
}

type BuildFn = dyn Fn(&BuildContext) -> Result<Box<dyn Node>, NodeError> + Send + Sync;

/// A node kind with its parameters checked: its ports and latency are known and it can be built
/// (once per run; a batch run builds one instance per input file).
#[derive(Clone)]
pub struct Configured {
    pub ports: Ports,
    pub latency: Micros,
    build: Arc<BuildFn>,
}

impl Configured {
    pub fn build(&self, ctx: &BuildContext) -> Result<Box<dyn Node>, NodeError> {
        (self.build)(ctx)
    }
}

impl std::fmt::Debug for Configured {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Configured").field("ports", &self.ports).field("latency", &self.latency).finish()
    }
}

/// A type-erased node kind.
pub trait NodeFactory: Send + Sync {
    fn descriptor(&self) -> &NodeDescriptor;
    /// Parses and checks parameters given as JSON (an object, or null for all defaults).
    fn configure(&self, params: &Json) -> Result<Configured, Vec<ParamProblem>>;
}

struct Factory<K: NodeKind> {
    descriptor: NodeDescriptor,
    _kind: PhantomData<fn() -> K>,
}

impl<K: NodeKind> NodeFactory for Factory<K> {
    fn descriptor(&self) -> &NodeDescriptor {
        &self.descriptor
    }

    fn configure(&self, params: &Json) -> Result<Configured, Vec<ParamProblem>> {
        let given = if params.is_null() { Json::Object(Default::default()) } else { params.clone() };
        let typed: K::Params = serde_path_to_error::deserialize(given.clone()).map_err(|e| {
            let param = e.path().to_string();
            let param = if param == "." { String::new() } else { param };
            vec![ParamProblem { param, message: e.inner().to_string() }]
        })?;
        let mut problems = range_problems(&self.descriptor.params, &given);
        problems.extend(
            K::check(&typed).into_iter().map(|(param, message)| ParamProblem { param: param.to_string(), message }),
        );
        if !problems.is_empty() {
            return Err(problems);
        }
        let ports = K::ports(&typed);
        let latency = K::latency(&typed);
        let build: Arc<BuildFn> =
            Arc::new(move |ctx| K::build(typed.clone(), ctx).map(|node| Box::new(node) as Box<dyn Node>));
        Ok(Configured { ports, latency, build })
    }
}

fn range_problems(params: &[ParamInfo], given: &Json) -> Vec<ParamProblem> {
    let mut problems = Vec::new();
    for info in params {
        let Some(value) = given.get(&info.name).and_then(Json::as_f64) else { continue };
        let below = info.minimum.is_some_and(|min| value < min);
        let above = info.maximum.is_some_and(|max| value > max);
        if below || above {
            let range = match (info.minimum, info.maximum) {
                (Some(min), Some(max)) => format!("between {min} and {max}"),
                (Some(min), None) => format!("at least {min}"),
                (None, Some(max)) => format!("at most {max}"),
                (None, None) => unreachable!("a value can only be out of a range that exists"),
            };
            problems.push(ParamProblem {
                param: info.name.clone(),
                message: format!("{value} is out of range: must be {range}"),
            });
        }
    }
    problems
}

/// Reads names, types, defaults, docs and ranges from a parameter struct's JSON schema.
fn param_infos(schema: &Json) -> Vec<ParamInfo> {
    let definitions = schema.get("definitions");
    let Some(properties) = schema.get("properties").and_then(Json::as_object) else { return Vec::new() };
    properties
        .iter()
        .map(|(name, prop)| {
            let resolved = resolve(prop, definitions);
            ParamInfo {
                name: name.clone(),
                ty: type_name(prop, definitions),
                default: prop.get("default").cloned().unwrap_or(Json::Null),
                doc: prop
                    .get("description")
                    .or_else(|| resolved.get("description"))
                    .and_then(Json::as_str)
                    .unwrap_or("")
                    .to_string(),
                minimum: prop.get("minimum").and_then(Json::as_f64),
                maximum: prop.get("maximum").and_then(Json::as_f64),
            }
        })
        .collect()
}

fn resolve<'a>(prop: &'a Json, definitions: Option<&'a Json>) -> &'a Json {
    let reference = prop
        .get("$ref")
        .or_else(|| prop.get("allOf").and_then(|a| a.get(0)).and_then(|a| a.get("$ref")))
        .and_then(Json::as_str);
    match (reference.and_then(|r| r.rsplit('/').next()), definitions) {
        (Some(name), Some(defs)) => defs.get(name).unwrap_or(prop),
        _ => prop,
    }
}

fn type_name(prop: &Json, definitions: Option<&Json>) -> String {
    let resolved = resolve(prop, definitions);
    if let Some(values) = resolved.get("enum").and_then(Json::as_array) {
        return values.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(" | ");
    }
    if let Some(variants) = resolved.get("oneOf").and_then(Json::as_array) {
        let names: Vec<String> = variants
            .iter()
            .flat_map(|v| v.get("enum").and_then(Json::as_array).cloned().unwrap_or_default())
            .map(|v| v.to_string())
            .collect();
        if !names.is_empty() {
            return names.join(" | ");
        }
    }
    match resolved.get("type") {
        Some(Json::String(t)) => t.clone(),
        Some(Json::Array(ts)) => {
            let ts: Vec<&str> = ts.iter().filter_map(Json::as_str).filter(|t| *t != "null").collect();
            format!("{} (optional)", ts.join("|"))
        }
        _ => "value".to_string(),
    }
}

/// All node kinds known to a run, by name.
#[derive(Default)]
pub struct Registry {
    factories: BTreeMap<&'static str, Box<dyn NodeFactory>>,
}

impl Registry {
    pub fn new() -> Self {
        Registry::default()
    }

    /// Registers node kind `K` under `K::KIND`, in the given family (`audio`, `features`, ...).
    /// Registering a kind twice is a programming error and panics at start-up.
    pub fn add<K: NodeKind>(&mut self, family: &'static str) -> &mut Self {
        let schema = serde_json::to_value(schemars::schema_for!(K::Params)).unwrap_or(Json::Null);
        let descriptor = NodeDescriptor {
            kind: K::KIND,
            family,
            doc: K::DOC,
            params: param_infos(&schema),
            output_extension: K::OUTPUT_EXTENSION,
            input_extensions: K::INPUT_EXTENSIONS,
        };
        let previous = self.factories.insert(K::KIND, Box::new(Factory::<K> { descriptor, _kind: PhantomData }));
        assert!(previous.is_none(), "node kind `{}` registered twice", K::KIND);
        self
    }

    pub fn get(&self, kind: &str) -> Option<&dyn NodeFactory> {
        self.factories.get(kind).map(|f| f.as_ref())
    }

    pub fn kinds(&self) -> impl Iterator<Item = &dyn NodeFactory> {
        self.factories.values().map(|f| f.as_ref())
    }

    /// The registered kind closest to a misspelt one, if any is close.
    pub fn suggest(&self, kind: &str) -> Option<&'static str> {
        self.factories
            .keys()
            .map(|k| (strsim::jaro_winkler(kind, k), *k))
            .filter(|(score, _)| *score > 0.75)
            .max_by(|a, b| a.0.total_cmp(&b.0))
            .map(|(_, k)| k)
    }
}
