//! Gesture timing from speech (thesis §7.4): pitch-peak picking with `scipy.signal.find_peaks`
//! semantics ([`find_peaks`]) and gesture slots placed on the peaks ([`slots`]); with a bounded
//! lookahead (live), peaks are decided one by one as their window is known ([`streaming_peaks`]).

pub mod find_peaks;
pub mod nodes;
pub mod slots;
pub mod streaming_peaks;

pub use find_peaks::{find_peaks, try_find_peaks, Peak, PeakError, PeakOptions};
pub use slots::{
    calibrate_prominence, calibrate_prominence_with, slots_from_peaks, CalibrationError, Slot, SlotError, SlotOptions,
};
