//! Gesture-parameter predictors (thesis §6.3): for every gesture slot, the five expressive
//! parameters per hand (six numbers: size has two), normalised 0–1, from the speech in the slot.
//!
//! Both predictors share [`window::SlotWindows`], which pairs each slot with the feature frames
//! of its speech segment and releases it once the input has passed the segment's end.

pub mod nodes;
pub mod prosody;
pub mod window;

pub use ggflow_motion::params::PARAM_NAMES;
