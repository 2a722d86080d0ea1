//! Speech features: framing, spectra, pitch, MFCC, mel, GeMAPS.

pub mod dsp;
pub mod nodes;
