//! The pieces of the `ggflow` command that tests and tools reuse.

use ggflow_core::Registry;

/// Every node kind that ships with ggflow. A new node family adds one line here.
pub fn registry() -> Registry {
    let mut registry = Registry::new();
    ggflow_audio::nodes::register(&mut registry);
    ggflow_features::nodes::register(&mut registry);
    ggflow_motion::nodes::register(&mut registry);
    ggflow_timing::nodes::register(&mut registry);
    ggflow_prediction::nodes::register(&mut registry);
    ggflow_matching::nodes::register(&mut registry);
    ggflow_synthesis::nodes::register(&mut registry);
    ggflow_sinks::nodes::register(&mut registry);
    registry
}
