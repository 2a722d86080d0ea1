//! Gesture phases ([`Phase`]): the per-frame label type shared by the label readers
//! (`labels`), the labelled sequences (`sequence`) and the classifier's tasks (`config`).

use serde::{Deserialize, Serialize};

/// Gesture phases (thesis §5.2.1). The hold sub-types (pre-hold, independent hold, rest hold) are
/// pooled into `Hold`; UCI "Rest" is `None` (no gesture, arms retracted).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    None,
    Preparation,
    Stroke,
    Hold,
    PartialRetract,
    Retract,
}

impl Phase {
    pub const ALL: [Phase; 6] =
        [Phase::None, Phase::Preparation, Phase::Stroke, Phase::Hold, Phase::PartialRetract, Phase::Retract];

    /// Canonical lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Phase::None => "none",
            Phase::Preparation => "preparation",
            Phase::Stroke => "stroke",
            Phase::Hold => "hold",
            Phase::PartialRetract => "partial_retract",
            Phase::Retract => "retract",
        }
    }

    /// Parses a phase label, case-insensitively, with the usual aliases: UCI
    /// (Rest/Preparation/Stroke/Hold/Retraction, one-letter D/P/S/H/R, "Preparação"),
    /// thesis/ANVIL names (pre-hold, independent hold, rest hold, partial retract, none).
    pub fn parse(label: &str) -> Option<Phase> {
        let l: String = label
            .trim()
            .chars()
            .filter(|c| !matches!(c, ' ' | '-' | '_' | '.'))
            .flat_map(|c| c.to_lowercase())
            .collect();
        Some(match l.as_str() {
            "none" | "rest" | "d" | "descanso" | "norest" | "nogesture" | "other" | "neutral" => Phase::None,
            "preparation" | "prep" | "p" | "preparação" | "preparacao" => Phase::Preparation,
            "stroke" | "s" => Phase::Stroke,
            "hold" | "h" | "prehold" | "poststrokehold" | "prestrokehold" | "independenthold" | "resthold" => {
                Phase::Hold
            }
            "partialretract" | "partialretraction" => Phase::PartialRetract,
            "retract" | "retraction" | "r" => Phase::Retract,
            _ => return Option::None,
        })
    }
}

impl std::fmt::Display for Phase {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn phase_aliases() {
        assert_eq!(Phase::parse("Rest"), Some(Phase::None));
        assert_eq!(Phase::parse("Retraction"), Some(Phase::Retract));
        assert_eq!(Phase::parse("Preparação"), Some(Phase::Preparation));
        assert_eq!(Phase::parse("pre-hold"), Some(Phase::Hold));
        assert_eq!(Phase::parse("Partial Retract"), Some(Phase::PartialRetract));
        assert_eq!(Phase::parse("S"), Some(Phase::Stroke));
        assert_eq!(Phase::parse("wave"), None);
        for p in Phase::ALL {
            assert_eq!(Phase::parse(p.name()), Some(p));
        }
    }
}
