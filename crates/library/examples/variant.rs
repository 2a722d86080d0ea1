//! Writes a variant of the embedded library (the same design drawn with other random numbers)
//! as a database file, for measuring how much of a figure is the design and how much the draw:
//!
//!     cargo run --release -p ggflow-library --example variant -- VARIANT OUT.safetensors
//!
//! Variant 0 is the embedded library itself.

use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [variant, out] = args.as_slice() else {
        eprintln!("usage: variant VARIANT OUT.safetensors");
        return ExitCode::from(2);
    };
    let Ok(variant) = variant.parse::<u64>() else {
        eprintln!("variant: VARIANT must be a whole number, got {variant:?}");
        return ExitCode::from(2);
    };
    let written = ggflow_library::variant_database(variant)
        .map_err(|e| e.to_string())
        .and_then(|db| db.to_bytes().map_err(|e| e.to_string()))
        .and_then(|bytes| {
            let tmp = format!("{out}.partial");
            std::fs::write(&tmp, bytes).and_then(|()| std::fs::rename(&tmp, out)).map_err(|e| format!("{out}: {e}"))
        });
    match written {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("variant {variant}: {e}");
            ExitCode::FAILURE
        }
    }
}
