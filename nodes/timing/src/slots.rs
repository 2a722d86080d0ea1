//! Gesture slots from peak times (SPEC §3).
