//! The one trial-state type. The store keeps a trial's lifecycle state and its lease's end;
//! `Expired` is not stored but read: a pending trial whose lease has passed.

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// A trial's state as the outside sees it; `expired` is a pending trial past its lease.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "lowercase")]
#[schema(as = StateName)]
pub enum TrialStatus {
    /// Enqueued with POST /trials, not handed out yet.
    Queued,
    /// Handed out, lease live.
    Pending,
    Complete,
    Abandoned,
    Failed,
    /// Handed out, lease passed without a result at its budget.
    Expired,
}

impl TrialStatus {
    pub const ALL: [TrialStatus; 6] = [
        TrialStatus::Queued,
        TrialStatus::Pending,
        TrialStatus::Complete,
        TrialStatus::Abandoned,
        TrialStatus::Failed,
        TrialStatus::Expired,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            TrialStatus::Queued => "queued",
            TrialStatus::Pending => "pending",
            TrialStatus::Complete => "complete",
            TrialStatus::Abandoned => "abandoned",
            TrialStatus::Failed => "failed",
            TrialStatus::Expired => "expired",
        }
    }

    /// The state of a stored trial at time `now` (ms): its stored state, except that a
    /// pending one whose lease ended at or before `now` has expired. `None` for a state
    /// that is not one (a corrupt row).
    pub fn at(stored: &str, lease_expires_at: Option<i64>, now: i64) -> Option<TrialStatus> {
        Some(match stored {
            "pending" if lease_expires_at.is_some_and(|t| t <= now) => TrialStatus::Expired,
            "expired" => return None,
            other => *TrialStatus::ALL.iter().find(|s| s.as_str() == other)?,
        })
    }

    /// The engine's view: a trial still to come (queued, or running under a live lease),
    /// which the model counts as a fantasy; the others are finished, completed or dead.
    pub fn is_to_come(self) -> bool {
        matches!(self, TrialStatus::Queued | TrialStatus::Pending)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pending_trial_expires_when_its_lease_ends() {
        assert_eq!(
            TrialStatus::at("pending", Some(1000), 999),
            Some(TrialStatus::Pending)
        );
        assert_eq!(
            TrialStatus::at("pending", Some(1000), 1000),
            Some(TrialStatus::Expired)
        );
        // Only a pending trial's lease counts.
        assert_eq!(
            TrialStatus::at("complete", Some(1000), 5000),
            Some(TrialStatus::Complete)
        );
        assert_eq!(
            TrialStatus::at("queued", None, 5000),
            Some(TrialStatus::Queued)
        );
        // Expiry is read, never stored.
        assert_eq!(TrialStatus::at("expired", None, 0), None);
        assert_eq!(TrialStatus::at("running", None, 0), None);
    }

    #[test]
    fn the_engine_waits_for_queued_and_live_trials_only() {
        let to_come: Vec<_> = TrialStatus::ALL
            .into_iter()
            .filter(|s| s.is_to_come())
            .collect();
        assert_eq!(to_come, [TrialStatus::Queued, TrialStatus::Pending]);
    }
}
