//! Transition synthesis (thesis §7.3.1, Fig. 7.4): the chosen strokes are placed at their
//! slots and joined into one continuous motion.
//!
//! * [`rig`]: the output skeleton, its rest pose, poses as joint quaternions, and how fast each
//!   joint ever turns in the source mocap (the speed limit every synthetic segment respects).
//! * [`plan`]: the timeline: rest, preparation, stroke, post-stroke hold, direct transition,
//!   pre-stroke hold, retraction — and trimming where strokes crowd each other.
//! * [`idle`]: the small motion under rest and holds (breathing, sway, the hands' drift).
//! * [`accents`]: secondary beats of the arms on the weaker pitch accents, inside holds and rest.
//! * [`nodes::transition_synth`]: the node that renders the plan as BVH frames.

pub mod accents;
pub mod idle;
pub mod nodes;
pub mod plan;
pub mod rig;
