//! Motion: BVH, skeletons, forward kinematics, stroke segmentation, gesture parameters, gesture database.
//!
//! A pure library (no engine dependency). The pipeline, per take:
//! [`Bvh::read`] → [`skeleton::detect`] → [`skeleton::RolePositions::from_bvh`] (FK, metres)
//! → [`segment::segment`] → [`params::hand_params`] → [`db::strokes_from_take`] →
//! [`db::Database::add`].

pub mod augment;
pub mod bvh;
pub mod db;
pub mod error;
pub mod math;
pub mod nodes;
pub mod params;
pub mod rotation;
pub mod segment;
pub mod skeleton;

pub use bvh::{Bvh, Channel, Joint, Positions};
pub use error::{MotionError, Result};
