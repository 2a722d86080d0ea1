//! Signal-processing algorithms behind the feature nodes (no engine dependency).
pub mod praat_pitch;
pub mod spectrum;
pub mod window;
pub mod formants;
pub mod harmonics;
pub mod shs_pitch;
pub mod voice;
pub mod loudness;
pub mod mel;
pub mod mfcc;
pub mod spectral;
pub mod gemaps;
