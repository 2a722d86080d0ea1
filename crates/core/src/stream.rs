//! The element types that flow along edges, and the port types the validator checks.

use std::any::Any;
use std::fmt;
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::time::Micros;

/// The type of the elements on a port. Two ports can be connected only when these are equal.
///
/// The built-in types are the ones every family shares (audio, features, motion, and the
/// gesture path's peaks, slots, parameters and chosen gestures), with their payloads as enum
/// variants so that the hot path (audio blocks, feature frames) matches without a downcast. A
/// node family adds a type of its own without editing this crate: it names it
/// ([`ElementType::Custom`]) and sends [`CustomPayload`]s of it; validation checks such ports by
/// name like any other.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ElementType {
    /// Blocks of consecutive audio samples ([`AudioBlock`]).
    Audio,
    /// Analysis frames of audio samples, possibly overlapping ([`AudioFrame`]).
    AudioFrames,
    /// Per-frame feature vectors with named columns ([`FeatureFrame`]).
    Features,
    /// Pitch peaks ([`PitchPeak`]).
    PitchPeaks,
    /// Gesture slots: when a gesture should happen ([`GestureSlot`]).
    GestureSlots,
    /// Predicted gesture parameters for a slot ([`GestureParams`]).
    GestureParams,
    /// Gestures chosen from a database for a slot ([`ChosenGesture`]).
    ChosenGestures,
    /// Skeleton motion frames ([`MotionFrame`]).
    Motion,
    /// A type defined by a node family, by its name (snake_case, not one of the built-in
    /// names); its elements are [`Payload::Custom`].
    Custom(&'static str),
}

impl ElementType {
    pub fn name(self) -> &'static str {
        match self {
            ElementType::Audio => "audio",
            ElementType::AudioFrames => "audio_frames",
            ElementType::Features => "features",
            ElementType::PitchPeaks => "pitch_peaks",
            ElementType::GestureSlots => "gesture_slots",
            ElementType::GestureParams => "gesture_params",
            ElementType::ChosenGestures => "chosen_gestures",
            ElementType::Motion => "motion",
            ElementType::Custom(name) => name,
        }
    }
}

impl fmt::Display for ElementType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl Serialize for ElementType {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_str(self.name())
    }
}

/// The value of an element of a [`ElementType::Custom`] type: any `'static` type that can be
/// compared, printed and shared between threads.
pub trait CustomElement: Any + fmt::Debug + Send + Sync {
    fn as_any(&self) -> &dyn Any;
    fn eq_element(&self, other: &dyn CustomElement) -> bool;
}

impl<T: Any + fmt::Debug + PartialEq + Send + Sync> CustomElement for T {
    fn as_any(&self) -> &dyn Any {
        self
    }
    fn eq_element(&self, other: &dyn CustomElement) -> bool {
        other.as_any().downcast_ref::<T>() == Some(self)
    }
}

/// An element of a family's own type: its type name and the value (shared, so cloning an item
/// for several edges does not copy it).
#[derive(Debug, Clone)]
pub struct CustomPayload {
    element: &'static str,
    value: Arc<dyn CustomElement>,
}

impl CustomPayload {
    /// `value` as an element of `element` (which must be an [`ElementType::Custom`]; a built-in
    /// type's elements are the other [`Payload`] variants, and `take` rejects the mix-up).
    pub fn new(element: ElementType, value: impl CustomElement) -> Self {
        CustomPayload { element: element.name(), value: Arc::new(value) }
    }

    pub fn element_type(&self) -> ElementType {
        ElementType::Custom(self.element)
    }

    /// The value, if it is a `T`.
    pub fn get<T: Any>(&self) -> Option<&T> {
        self.value.as_any().downcast_ref::<T>()
    }
}

impl PartialEq for CustomPayload {
    fn eq(&self, other: &Self) -> bool {
        self.element == other.element && self.value.eq_element(&*other.value)
    }
}

/// How often elements appear on a port.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Rate {
    /// A fixed rate in elements (samples for audio) per second.
    Hz(f64),
    /// Whatever rate the input has (for audio: the source's sample rate, known at run time).
    AsInput,
    /// Events at irregular times.
    Irregular,
}

impl fmt::Display for Rate {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Rate::Hz(hz) => write!(f, "{hz} Hz"),
            Rate::AsInput => f.write_str("as input"),
            Rate::Irregular => f.write_str("irregular"),
        }
    }
}

/// One element on a stream: a timestamp and its payload.
#[derive(Debug, Clone, PartialEq)]
pub struct Item {
    /// Start time of what the element describes, in microseconds since the start of the input.
    pub time: Micros,
    pub payload: Payload,
}

impl Item {
    pub fn new(time: Micros, payload: impl Into<Payload>) -> Self {
        Item { time, payload: payload.into() }
    }
}

/// The data of an element; its variant always matches the port's [`ElementType`].
#[derive(Debug, Clone, PartialEq)]
pub enum Payload {
    Audio(AudioBlock),
    AudioFrame(AudioFrame),
    Features(FeatureFrame),
    PitchPeak(PitchPeak),
    GestureSlot(GestureSlot),
    GestureParams(GestureParams),
    ChosenGesture(ChosenGesture),
    Motion(MotionFrame),
    /// An element of a family's own type.
    Custom(CustomPayload),
}

impl Payload {
    pub fn element_type(&self) -> ElementType {
        match self {
            Payload::Audio(_) => ElementType::Audio,
            Payload::AudioFrame(_) => ElementType::AudioFrames,
            Payload::Features(_) => ElementType::Features,
            Payload::PitchPeak(_) => ElementType::PitchPeaks,
            Payload::GestureSlot(_) => ElementType::GestureSlots,
            Payload::GestureParams(_) => ElementType::GestureParams,
            Payload::ChosenGesture(_) => ElementType::ChosenGestures,
            Payload::Motion(_) => ElementType::Motion,
            Payload::Custom(c) => c.element_type(),
        }
    }
}

macro_rules! payload_from {
    ($($ty:ident => $variant:ident),* $(,)?) => {
        $(impl From<$ty> for Payload {
            fn from(value: $ty) -> Self { Payload::$variant(value) }
        })*
    };
}
payload_from!(
    AudioBlock => Audio,
    AudioFrame => AudioFrame,
    FeatureFrame => Features,
    PitchPeak => PitchPeak,
    GestureSlot => GestureSlot,
    GestureParams => GestureParams,
    ChosenGesture => ChosenGesture,
    MotionFrame => Motion,
    CustomPayload => Custom,
);

/// Consecutive mono or interleaved samples in [-1, 1].
#[derive(Debug, Clone, PartialEq)]
pub struct AudioBlock {
    pub sample_rate: u32,
    pub channels: u16,
    /// Index of the first sample frame of this block in its stream (exact, unlike the timestamp).
    pub first_sample: u64,
    /// Interleaved samples: `channels` values per sample frame.
    pub samples: Vec<f32>,
}

impl AudioBlock {
    pub fn frames(&self) -> usize {
        self.samples.len() / usize::from(self.channels.max(1))
    }
}

/// One analysis frame: `samples` starting at sample `first_sample`, with the frame's step.
#[derive(Debug, Clone, PartialEq)]
pub struct AudioFrame {
    pub sample_rate: u32,
    /// Zero-based frame number in its stream.
    pub index: u64,
    pub first_sample: u64,
    /// Mono samples; frames near the end of the input are zero-padded to the full window.
    pub samples: Vec<f32>,
}

/// One row of named feature values (the columns are shared by every frame of a stream).
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureFrame {
    pub columns: Arc<[String]>,
    pub values: Vec<f32>,
}

impl FeatureFrame {
    pub fn get(&self, column: &str) -> Option<f32> {
        self.columns.iter().position(|c| c == column).and_then(|i| self.values.get(i).copied())
    }
}

/// A peak of the pitch contour (the timestamp of its item is the peak time).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PitchPeak {
    /// Value at the peak (F0 in Hz, or whatever contour the detector ran on).
    pub value: f32,
    pub prominence: f32,
}

/// When a gesture should happen: its stroke window and the time the stroke must pass 55 %.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GestureSlot {
    /// The anchor (pitch peak) time.
    pub anchor: Micros,
    pub start: Micros,
    pub end: Micros,
}

/// Predicted expressive parameters for one slot, per hand, normalised 0–1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GestureParams {
    pub slot: GestureSlot,
    /// Parameter names, in the order of `left` and `right`.
    pub names: Arc<[String]>,
    pub left: Vec<f32>,
    pub right: Vec<f32>,
}

/// A database stroke chosen for a slot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChosenGesture {
    pub slot: GestureSlot,
    /// Index of the stroke in its database.
    pub stroke_id: u64,
    /// Name and speaker of the take the stroke comes from.
    pub take: String,
    pub speaker: String,
    /// The stroke's placement in output time.
    pub start: Micros,
    pub end: Micros,
    /// The predicted parameters that chose it (`None` for parameter-agnostic choices).
    pub predicted: Option<GestureParams>,
    /// The stroke's own parameters, normalised 0–1 by the database ranges, named as
    /// `names` (NaN where the database has no value).
    pub names: Arc<[String]>,
    pub matched_left: Vec<f32>,
    pub matched_right: Vec<f32>,
}

/// One pose of a skeleton: its BVH channel values.
#[derive(Debug, Clone, PartialEq)]
pub struct MotionFrame {
    /// The skeleton as BVH `HIERARCHY` text, which fixes the channel layout (shared by every
    /// frame of a stream).
    pub skeleton: Arc<str>,
    pub fps: f64,
    pub index: u64,
    pub channels: Vec<f64>,
}
