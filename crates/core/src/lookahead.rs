//! Bounded lookahead: how far past a time `t` of its input a node may look before it decides
//! what concerns `t`.
//!
//! Offline, the gesture nodes decide at the end of their input ([`Lookahead::Unbounded`]): the
//! thesis system sees the whole utterance. Live, one graph argument (`lookahead_ms`) bounds the
//! whole gesture path, and [`GestureBudget`] shares it out between the stages, so that every
//! node's declared latency is a real bound and the stages' latencies add up to the lookahead.

use std::fmt;

use schemars::gen::SchemaGenerator;
use schemars::schema::{InstanceType, Schema, SchemaObject, SingleOrVec};
use schemars::JsonSchema;
use serde::de::{self, Deserializer, Visitor};
use serde::{Deserialize, Serialize, Serializer};

use crate::time::{ms, Micros};

/// How far ahead of a decision a node may read: `"unbounded"` (offline, the default) or a
/// number of milliseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Lookahead {
    /// Decide at the end of the input, having seen all of it.
    #[default]
    Unbounded,
    /// Decide with at most this much input past the time decided about.
    Bounded(Micros),
}

impl Lookahead {
    pub fn from_ms(value: f64) -> Self {
        Lookahead::Bounded(ms(value))
    }

    /// The bound in microseconds, `None` when unbounded.
    pub fn micros(self) -> Option<Micros> {
        match self {
            Lookahead::Unbounded => None,
            Lookahead::Bounded(us) => Some(us),
        }
    }

    pub fn is_bounded(self) -> bool {
        matches!(self, Lookahead::Bounded(_))
    }

    /// The budget of the gesture path for this lookahead (`None` when unbounded).
    pub fn budget(self) -> Option<GestureBudget> {
        self.micros().map(GestureBudget::split)
    }
}

impl fmt::Display for Lookahead {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Lookahead::Unbounded => f.write_str("unbounded"),
            Lookahead::Bounded(us) => write!(f, "{} ms", *us as f64 / 1000.0),
        }
    }
}

impl Serialize for Lookahead {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        match self {
            Lookahead::Unbounded => serializer.serialize_str("unbounded"),
            Lookahead::Bounded(us) => serializer.serialize_f64(*us as f64 / 1000.0),
        }
    }
}

impl<'de> Deserialize<'de> for Lookahead {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct LookaheadVisitor;
        impl Visitor<'_> for LookaheadVisitor {
            type Value = Lookahead;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a lookahead in milliseconds (a number ≥ 0) or \"unbounded\"")
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<Lookahead, E> {
                match v.trim() {
                    "unbounded" | "" => Ok(Lookahead::Unbounded),
                    other => match other.parse::<f64>() {
                        Ok(x) => self.visit_f64(x),
                        Err(_) => {
                            Err(E::custom(format!("`{other}` is not a lookahead: give milliseconds or \"unbounded\"")))
                        }
                    },
                }
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Lookahead, E> {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(E::custom(format!("lookahead must be ≥ 0 ms, got {v}")));
                }
                if v > 60_000.0 {
                    return Err(E::custom(format!("lookahead {v} ms is above a minute: use \"unbounded\"")));
                }
                Ok(Lookahead::from_ms(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Lookahead, E> {
                self.visit_f64(v as f64)
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Lookahead, E> {
                self.visit_f64(v as f64)
            }
            fn visit_unit<E: de::Error>(self) -> Result<Lookahead, E> {
                Ok(Lookahead::Unbounded)
            }
            fn visit_none<E: de::Error>(self) -> Result<Lookahead, E> {
                Ok(Lookahead::Unbounded)
            }
        }
        deserializer.deserialize_any(LookaheadVisitor)
    }
}

impl JsonSchema for Lookahead {
    fn schema_name() -> String {
        "Lookahead".to_string()
    }

    fn json_schema(_: &mut SchemaGenerator) -> Schema {
        Schema::Object(SchemaObject {
            instance_type: Some(SingleOrVec::Vec(vec![InstanceType::Number, InstanceType::String])),
            metadata: Some(Box::new(schemars::schema::Metadata {
                description: Some("milliseconds, or \"unbounded\"".to_string()),
                ..Default::default()
            })),
            ..Default::default()
        })
    }
}

/// How one lookahead `L` is shared out along the gesture path (speech → pitch → peaks → slots →
/// parameters → matching → synthesis). Each stage declares its share as its latency, so the
/// path's latency is exactly `L`:
///
/// | stage | share | what it buys |
/// |---|---|---|
/// | pitch | 12 % of `L`, 40–120 ms | half an analysis window and the Viterbi's decision lag |
/// | peaks | 20 % of `L` | the prominence window's right half (`wlen`) |
/// | slots | 15 % of `L` | how long a slot waits for a nearer next peak |
/// | reach | the rest | how long before its peak a gesture may begin (preparation + the stroke's first 55 %) |
///
/// A slot is stamped when it is decided (its peak plus the slots' share), so the prosody
/// predictor answers it at once from the speech heard by then, and the matcher only considers
/// strokes that fit into `reach`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GestureBudget {
    pub total: Micros,
    pub pitch: Micros,
    pub peaks: Micros,
    pub slots: Micros,
    pub reach: Micros,
}

impl GestureBudget {
    /// The shortest preparation a live gesture is given: it is revealed no later than this
    /// before it starts (a stroke loses its beginning rather than jump into place).
    pub const MIN_PREPARATION: Micros = 200_000;

    /// The smallest lookahead the split is defined for.
    pub const MIN_TOTAL: Micros = 150_000;

    pub fn split(total: Micros) -> Self {
        let total = total.max(Self::MIN_TOTAL);
        let pitch = (total * 12 / 100).clamp(40_000, 120_000);
        let peaks = total / 5;
        let slots = total * 15 / 100;
        let reach = total - pitch - peaks - slots;
        GestureBudget { total, pitch, peaks, slots, reach }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Deserialize, Serialize)]
    struct P {
        l: Lookahead,
    }

    #[test]
    fn reads_numbers_and_unbounded() {
        let p: P = serde_json::from_str(r#"{"l": 500}"#).unwrap();
        assert_eq!(p.l, Lookahead::Bounded(500_000));
        let p: P = serde_json::from_str(r#"{"l": 250.5}"#).unwrap();
        assert_eq!(p.l, Lookahead::Bounded(250_500));
        let p: P = serde_json::from_str(r#"{"l": "unbounded"}"#).unwrap();
        assert_eq!(p.l, Lookahead::Unbounded);
        let p: P = serde_json::from_str(r#"{"l": "1000"}"#).unwrap();
        assert_eq!(p.l, Lookahead::Bounded(1_000_000));
        assert!(serde_json::from_str::<P>(r#"{"l": -3}"#).is_err());
        let e = serde_json::from_str::<P>(r#"{"l": "soon"}"#).err().unwrap().to_string();
        assert!(e.contains("soon"), "{e}");
        assert_eq!(serde_json::to_string(&P { l: Lookahead::Bounded(500_000) }).unwrap(), r#"{"l":500.0}"#);
    }

    #[test]
    fn the_shares_add_up_to_the_lookahead() {
        for total in [150_000, 250_000, 500_000, 1_000_000, 5_000_000] {
            let b = GestureBudget::split(total);
            assert_eq!(b.pitch + b.peaks + b.slots + b.reach, total);
            assert!(b.reach > 0);
        }
        let b = GestureBudget::split(500_000);
        assert_eq!((b.pitch, b.peaks, b.slots, b.reach), (60_000, 100_000, 75_000, 265_000));
    }
}
