//! A lease's end, or its extension: a heartbeat extends a live lease by its length, a
//! worker may abandon or fail a trial it holds (or one still queued), and nothing changes
//! the lease of a trial that is finished or whose lease has passed.
//!
//! [`change`] says what to write; the store executes it inside its transaction.

use std::fmt;

use crate::error_code::ErrorCode;

use super::TrialStatus;

/// How a lease ends, or is extended.
#[derive(Debug, Clone, PartialEq)]
pub enum LeaseChange {
    Heartbeat,
    Abandon,
    Fail(Option<String>),
}

/// What to write for an accepted change.
#[derive(Debug, Clone, PartialEq)]
pub enum LeaseWrite {
    /// The lease now ends at `expires_at` (ms).
    Extend { expires_at: i64 },
    /// The trial is abandoned and holds no lease.
    Abandon,
    /// The trial failed, for `reason`.
    Fail { reason: Option<String> },
}

/// The trial has no live lease to change (409).
#[derive(Debug, Clone, PartialEq)]
pub struct NoLiveLease {
    pub trial: i64,
    pub status: TrialStatus,
}

impl NoLiveLease {
    pub fn code(&self) -> ErrorCode {
        ErrorCode::TrialFinished
    }
}

impl fmt::Display for NoLiveLease {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "trial {} is {}: it has no live lease to change",
            self.trial,
            self.status.as_str()
        )
    }
}

/// The lease of a trial.
#[derive(Debug, Clone, Copy)]
pub struct Lease {
    pub trial: i64,
    /// The trial's state at `now` (a passed lease reads as expired).
    pub status: TrialStatus,
    pub lease_seconds: i64,
}

/// Decides `change` to `lease` at time `now` (ms).
pub fn change(lease: Lease, change: LeaseChange, now: i64) -> Result<LeaseWrite, NoLiveLease> {
    let live = match change {
        // Only a running trial has a lease to extend; a queued one has none yet.
        LeaseChange::Heartbeat => lease.status == TrialStatus::Pending,
        _ => matches!(lease.status, TrialStatus::Pending | TrialStatus::Queued),
    };
    if !live {
        return Err(NoLiveLease {
            trial: lease.trial,
            status: lease.status,
        });
    }
    Ok(match change {
        LeaseChange::Heartbeat => LeaseWrite::Extend {
            expires_at: now + lease.lease_seconds * 1000,
        },
        LeaseChange::Abandon => LeaseWrite::Abandon,
        LeaseChange::Fail(reason) => LeaseWrite::Fail { reason },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lease(status: TrialStatus) -> Lease {
        Lease {
            trial: 3,
            status,
            lease_seconds: 60,
        }
    }

    #[test]
    fn a_heartbeat_extends_a_live_lease_by_its_length_from_now() {
        assert_eq!(
            change(lease(TrialStatus::Pending), LeaseChange::Heartbeat, 5_000),
            Ok(LeaseWrite::Extend { expires_at: 65_000 })
        );
    }

    #[test]
    fn a_heartbeat_needs_a_running_trial() {
        for status in [
            TrialStatus::Queued,
            TrialStatus::Expired,
            TrialStatus::Complete,
            TrialStatus::Abandoned,
            TrialStatus::Failed,
        ] {
            let refused = change(lease(status), LeaseChange::Heartbeat, 0).unwrap_err();
            assert_eq!(refused.code(), ErrorCode::TrialFinished);
            assert_eq!(
                refused.to_string(),
                format!(
                    "trial 3 is {}: it has no live lease to change",
                    status.as_str()
                )
            );
        }
    }

    #[test]
    fn a_running_or_queued_trial_can_be_abandoned_or_failed() {
        for status in [TrialStatus::Pending, TrialStatus::Queued] {
            assert_eq!(
                change(lease(status), LeaseChange::Abandon, 0),
                Ok(LeaseWrite::Abandon)
            );
            assert_eq!(
                change(lease(status), LeaseChange::Fail(Some("oom".into())), 0),
                Ok(LeaseWrite::Fail {
                    reason: Some("oom".into())
                })
            );
        }
    }

    #[test]
    fn a_finished_or_expired_trial_cannot_be_abandoned_or_failed() {
        for status in [
            TrialStatus::Expired,
            TrialStatus::Complete,
            TrialStatus::Abandoned,
            TrialStatus::Failed,
        ] {
            for c in [LeaseChange::Abandon, LeaseChange::Fail(None)] {
                assert_eq!(
                    change(lease(status), c, 0),
                    Err(NoLiveLease { trial: 3, status })
                );
            }
        }
    }
}
