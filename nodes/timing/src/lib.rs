//! Gesture timing from speech (SPEC §3): pitch-peak picking with `scipy.signal.find_peaks`
//! semantics ([`find_peaks`]) and gesture slots placed on the peaks ([`slots`]).

pub mod find_peaks;
pub mod nodes;
pub mod slots;

pub use find_peaks::{find_peaks, try_find_peaks, Peak, PeakError, PeakOptions};
pub use slots::{
    calibrate_prominence, calibrate_prominence_with, slots_from_peaks, CalibrationError, Slot,
    SlotError, SlotOptions,
};
