//! A node family adds an element type of its own without editing the core: ports of that type
//! type-check at validation, and its elements pass through the node host like any other.

use ggflow_core::{
    resolve, ArgValues, BuildContext, CustomPayload, ElementType, Emitter, GraphFile, Item, Micros, Node, NodeError,
    NodeHost, NodeKind, Payload, PortSpec, Ports, Rate, Registry, END,
};

/// The family's own type: a syllable with its stress.
#[derive(Debug, Clone, PartialEq)]
struct Syllable {
    stress: f32,
}

const SYLLABLES: ElementType = ElementType::Custom("syllables");

#[derive(Default, Clone, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
struct NoParams {}

/// A test node kind without parameters or latency: its ports and how it is built.
macro_rules! kind {
    ($ty:ident, $kind:literal, inputs: [$($i:expr),*], outputs: [$($o:expr),*], $build:expr) => {
        impl NodeKind for $ty {
            type Params = NoParams;
            const KIND: &'static str = $kind;
            const DOC: &'static str = "test";
            fn ports(_: &NoParams) -> Ports {
                Ports { inputs: vec![$($i),*], outputs: vec![$($o),*] }
            }
            fn latency(_: &NoParams) -> Micros {
                0
            }
            fn build(_: NoParams, _: &BuildContext) -> Result<Self, NodeError> {
                Ok($build)
            }
        }
    };
}

fn port(name: &'static str, element: ElementType) -> PortSpec {
    PortSpec::new(name, element, Rate::Irregular, "")
}

/// Turns feature frames into syllables (stress = the first column).
struct Syllabify;

kind!(Syllabify, "syllabify", inputs: [port("features", ElementType::Features)], outputs: [port("syllables", SYLLABLES)], Syllabify);

impl Node for Syllabify {
    fn on_item(&mut self, _: usize, item: Item, out: &mut Emitter) -> Result<(), NodeError> {
        let Payload::Features(f) = item.payload else { return Ok(()) };
        out.emit(0, item.time, CustomPayload::new(SYLLABLES, Syllable { stress: f.values[0] }));
        Ok(())
    }
}

/// Takes syllables (and counts them).
struct CountSyllables;

kind!(CountSyllables, "count_syllables", inputs: [port("syllables", SYLLABLES)], outputs: [], CountSyllables);

impl Node for CountSyllables {
    fn on_item(&mut self, _: usize, _: Item, _: &mut Emitter) -> Result<(), NodeError> {
        Ok(())
    }
}

/// Takes features: connecting syllables to it is a type error.
struct FeatureSink;

kind!(FeatureSink, "feature_sink", inputs: [port("features", ElementType::Features)], outputs: [], FeatureSink);

impl Node for FeatureSink {
    fn on_item(&mut self, _: usize, _: Item, _: &mut Emitter) -> Result<(), NodeError> {
        Ok(())
    }
}

/// Emits one feature frame (a source, so the graphs have something at the start).
struct OneFrame {
    done: bool,
}

kind!(OneFrame, "one_frame", inputs: [], outputs: [port("features", ElementType::Features)], OneFrame { done: false });

impl Node for OneFrame {
    fn on_item(&mut self, _: usize, _: Item, _: &mut Emitter) -> Result<(), NodeError> {
        Ok(())
    }
    fn produce(&mut self, out: &mut Emitter) -> Result<ggflow_core::Produced, NodeError> {
        if !self.done {
            out.emit(0, 0, frame(1.0));
            self.done = true;
        }
        Ok(ggflow_core::Produced::Done)
    }
}

fn frame(v: f32) -> ggflow_core::FeatureFrame {
    ggflow_core::FeatureFrame { columns: std::sync::Arc::from(vec!["stress".to_string()]), values: vec![v] }
}

fn registry() -> Registry {
    let mut r = Registry::new();
    r.add::<OneFrame>("test");
    r.add::<Syllabify>("test");
    r.add::<CountSyllables>("test");
    r.add::<FeatureSink>("test");
    r
}

fn graph(sink: &str) -> String {
    format!(
        r#"Graph(
    nodes: [
        Node(id: "src", kind: "one_frame"),
        Node(id: "syl", kind: "syllabify"),
        Node(id: "out", kind: "{sink}"),
    ],
    edges: ["src.features -> syl.features", "syl.syllables -> out.{port}"],
)"#,
        port = if sink == "count_syllables" { "syllables" } else { "features" }
    )
}

#[test]
fn a_family_type_type_checks_at_validation() {
    let r = registry();
    let ok = GraphFile::parse("ok.ron", &graph("count_syllables")).expect("parses");
    resolve(&ok, &r, &ArgValues::default()).expect("syllables -> syllables validates");
    let bad = GraphFile::parse("bad.ron", &graph("feature_sink")).expect("parses");
    let errors = resolve(&bad, &r, &ArgValues::default()).expect_err("syllables -> features is refused");
    let text: Vec<String> = errors.iter().map(ToString::to_string).collect();
    assert!(
        text.iter()
            .any(|e| e.contains("type mismatch") && e.contains("carries syllables") && e.contains("takes features")),
        "{text:?}"
    );
}

#[test]
fn family_elements_pass_through_the_host_and_keep_their_value() {
    let r = registry();
    let configured = r.get("syllabify").expect("registered").configure(&serde_json::Value::Null).expect("configures");
    let mut host = NodeHost::new(configured.build(&BuildContext::default()).expect("builds"), &configured);
    host.push(0, [Item::new(10, frame(0.75)), Item::new(20, frame(0.25))], END).expect("push");
    host.close(0);
    let mut out = vec![Vec::new()];
    host.step(&mut out).expect("step");
    let stresses: Vec<(Micros, f32)> = out[0]
        .iter()
        .map(|item| {
            let Payload::Custom(c) = &item.payload else { panic!("not a custom element: {item:?}") };
            assert_eq!(c.element_type(), SYLLABLES);
            (item.time, c.get::<Syllable>().expect("a Syllable").stress)
        })
        .collect();
    assert_eq!(stresses, vec![(10, 0.75), (20, 0.25)]);
    // Equality compares the values, so outputs can be compared like any other stream.
    let again = CustomPayload::new(SYLLABLES, Syllable { stress: 0.75 });
    assert_eq!(out[0][0].payload, Payload::Custom(again));
    assert_ne!(out[0][1].payload, out[0][0].payload);
}
