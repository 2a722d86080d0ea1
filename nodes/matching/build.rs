//! Generates the embedded default gesture library once, at build time, so a run loads it
//! (a few milliseconds) instead of synthesising and analysing 19 minutes of motion each time.

use std::path::PathBuf;

fn main() {
    let out = PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    let db = ggflow_library::default_database().expect("the default gesture library builds");
    let bytes = db.to_bytes().expect("the default gesture library serialises");
    std::fs::write(out.join("default-library.safetensors"), bytes).expect("OUT_DIR is writable");
}
