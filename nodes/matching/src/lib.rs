//! Database matching (thesis §7.2): for every gesture slot, the stroke of a gesture
//! database whose parameters best match the predicted ones, among strokes of similar duration,
//! chosen from the best ten for a realistic transition from the previous gesture.
//!
//! * [`database`] opens a database (a file, or the embedded default library) once per process.
//! * [`catalog`] is what matching needs of a database: the allowed strokes, their durations
//!   and their start and end wrist positions in the body's frame.
//! * [`rank`] computes the weighted rank sums: [`rank::RankIndex`] walks outward from the
//!   query in pre-sorted columns; [`rank::rank_by_sorting`] is the straightforward version it is
//!   checked and benchmarked against.

pub mod catalog;
pub mod database;
pub mod nodes;
pub mod rank;

use std::sync::{Arc, LazyLock};

/// The parameter names every matched element carries (shared, not copied per element).
pub(crate) static PARAM_NAMES_ARC: LazyLock<Arc<[String]>> =
    LazyLock::new(|| ggflow_motion::params::PARAM_NAMES.iter().map(|s| s.to_string()).collect());
