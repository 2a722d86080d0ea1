//! Signal-processing algorithms behind the feature nodes (no engine dependency).
pub mod formants;
pub mod gemaps;
pub mod harmonics;
pub mod loudness;
pub mod mel;
pub mod mfcc;
pub mod praat_pitch;
pub mod shs_pitch;
pub mod spectral;
pub mod spectrum;
pub mod voice;
pub mod window;
