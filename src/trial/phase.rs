//! Where a trial came from, as stored and as answered.

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use crate::engine::Phase;

/// `initial`: the space-filling start; `model`: chosen by the strategy; `user`: enqueued
/// with POST /trials.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum TrialPhase {
    Initial,
    Model,
    User,
}

impl TrialPhase {
    const ALL: [TrialPhase; 3] = [TrialPhase::Initial, TrialPhase::Model, TrialPhase::User];

    pub fn as_str(self) -> &'static str {
        match self {
            TrialPhase::Initial => "initial",
            TrialPhase::Model => "model",
            TrialPhase::User => "user",
        }
    }

    /// The phase a stored text names; `None` for a corrupt row.
    pub fn parse(stored: &str) -> Option<TrialPhase> {
        TrialPhase::ALL.into_iter().find(|p| p.as_str() == stored)
    }
}

impl From<Phase> for TrialPhase {
    fn from(phase: Phase) -> Self {
        match phase {
            Phase::Initial => TrialPhase::Initial,
            Phase::Model => TrialPhase::Model,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stored_text_is_the_wire_text() {
        for p in TrialPhase::ALL {
            assert_eq!(TrialPhase::parse(p.as_str()), Some(p));
            assert_eq!(
                serde_json::to_string(&p).unwrap(),
                format!("\"{}\"", p.as_str())
            );
        }
        assert_eq!(TrialPhase::parse("Model"), None);
    }
}
