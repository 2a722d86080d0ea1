//! The label readers (crates/phases/src/labels.rs): interval CSV, ELAN XML, UCI raw CSV; each
//! input goes to all three, then through what `ggflow segment --labels` does with intervals.
#![no_main]

use ggflow_fuzz::{shown, text};
use ggflow_phases::labels::{intervals_to_frames, intervals_to_phases, parse_elan, parse_interval_csv, parse_uci_raw};
use libfuzzer_sys::fuzz_target;

fn use_intervals(intervals: &[ggflow_phases::Interval]) {
    if let Err(e) = intervals_to_phases(intervals, "fuzz") {
        shown(e);
    }
    let _ = intervals_to_frames(intervals, 30.0, 300, "rest");
}

fuzz_target!(|data: &[u8]| {
    let Some(text) = text(data) else { return };
    match parse_interval_csv(text, "fuzz.csv") {
        Ok(iv) => use_intervals(&iv),
        Err(e) => {
            shown(e);
        }
    }
    match parse_elan(text, "fuzz.eaf") {
        Ok(doc) => doc.tiers.iter().for_each(|t| use_intervals(&t.intervals)),
        Err(e) => {
            shown(e);
        }
    }
    if let Err(e) = parse_uci_raw(text, "fuzz_raw.csv", "fuzz") {
        shown(e);
    }
});
