//! Which results a trial accepts: at most one per budget, none above the trial's own, a
//! repeat of a stored result answered as the first post was, and a different value at a
//! stored budget refused. The trial's state does not matter: a late result (expired,
//! abandoned) is still a measurement. A result at the trial's budget completes it.
//!
//! [`decide`] says what to write; the store reads the trial and its results and writes
//! what it is told, inside one transaction.

use std::fmt;

use crate::error_code::ErrorCode;

use super::TrialStatus;

/// One result posted for a trial.
#[derive(Debug, Clone, PartialEq)]
pub struct ResultIn {
    /// `None`: the trial's own budget.
    pub tau: Option<u64>,
    pub y: f64,
    pub y_var: Option<f64>,
}

/// A value measured at budget `tau`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    pub tau: u64,
    pub y: f64,
    pub y_var: Option<f64>,
}

/// A result the trial already has: its observation id and the study's count it was stored at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Recorded {
    pub id: i64,
    pub seq: i64,
    pub measurement: Measurement,
}

/// The trial as the rules need it.
#[derive(Debug, Clone, Copy)]
pub struct ObservedTrial<'a> {
    pub id: i64,
    pub status: TrialStatus,
    /// The trial's budget τ.
    pub tau: u64,
    pub recorded: &'a [Recorded],
}

/// What becomes of one posted result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Outcome {
    /// The same result is stored already: nothing to write, answer the stored one.
    Known { id: i64, seq: i64 },
    /// A new observation to store.
    New(Measurement),
}

/// What to write for a post, one outcome per posted result in order.
#[derive(Debug, Clone, PartialEq)]
pub struct ObservePlan {
    pub outcomes: Vec<Outcome>,
    /// The trial is to be marked complete (it reached its budget and was not complete).
    pub completes: bool,
}

impl ObservePlan {
    /// The study's count the answer carries, given the counts the new observations were
    /// stored at (in order): the last new one's, or for a pure repeat the count of its first
    /// post, so a repeat answers the same.
    pub fn answer_count(&self, new_seqs: &[i64]) -> i64 {
        new_seqs.last().copied().unwrap_or_else(|| {
            self.outcomes
                .iter()
                .filter_map(|o| match o {
                    Outcome::Known { seq, .. } => Some(*seq),
                    Outcome::New(_) => None,
                })
                .max()
                .unwrap_or(0)
        })
    }
}

/// Why a post is refused as a whole.
#[derive(Debug, Clone, PartialEq)]
pub enum Refusal {
    /// Two results of one post at the same budget (422).
    DuplicateTau { tau: u64 },
    /// A result above the trial's budget (422).
    AboveBudget { tau: u64, budget: u64 },
    /// A different value at a budget the trial already has a result for (409).
    Conflicting { trial: i64, stored: Measurement },
}

impl Refusal {
    pub fn code(&self) -> ErrorCode {
        match self {
            Refusal::DuplicateTau { .. } => ErrorCode::DuplicateTau,
            Refusal::AboveBudget { .. } => ErrorCode::TauAboveTrial,
            Refusal::Conflicting { .. } => ErrorCode::ConflictingResult,
        }
    }

    /// A conflict with what is stored, rather than a post that is wrong in itself.
    pub fn is_conflict(&self) -> bool {
        matches!(self, Refusal::Conflicting { .. })
    }
}

impl fmt::Display for Refusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Refusal::DuplicateTau { tau } => write!(f, "two results for tau = {tau}"),
            Refusal::AboveBudget { tau, budget } => write!(
                f,
                "a result for tau = {tau} is above the trial's budget {budget}"
            ),
            Refusal::Conflicting { trial, stored } => {
                write!(
                    f,
                    "trial {trial} already has y = {}{} at tau = {}",
                    stored.y,
                    stored
                        .y_var
                        .map_or(String::new(), |v| format!(", y_var = {v}")),
                    stored.tau
                )
            }
        }
    }
}

/// Decides a post of `results` for `trial`. Refusals are checked in the order the results
/// were posted, after duplicates within the post.
pub fn decide(trial: ObservedTrial<'_>, results: &[ResultIn]) -> Result<ObservePlan, Refusal> {
    let posted: Vec<Measurement> = results
        .iter()
        .map(|r| Measurement {
            tau: r.tau.unwrap_or(trial.tau),
            y: r.y,
            y_var: r.y_var,
        })
        .collect();
    for (i, m) in posted.iter().enumerate() {
        if posted[..i].iter().any(|earlier| earlier.tau == m.tau) {
            return Err(Refusal::DuplicateTau { tau: m.tau });
        }
    }
    let mut outcomes = Vec::with_capacity(posted.len());
    for m in &posted {
        if m.tau > trial.tau {
            return Err(Refusal::AboveBudget {
                tau: m.tau,
                budget: trial.tau,
            });
        }
        let stored = trial.recorded.iter().find(|r| r.measurement.tau == m.tau);
        outcomes.push(match stored {
            None => Outcome::New(*m),
            Some(r) if r.measurement == *m => Outcome::Known {
                id: r.id,
                seq: r.seq,
            },
            Some(r) => {
                return Err(Refusal::Conflicting {
                    trial: trial.id,
                    stored: r.measurement,
                })
            }
        });
    }
    let reaches_budget = posted.iter().any(|m| m.tau == trial.tau);
    Ok(ObservePlan {
        outcomes,
        completes: reaches_budget && trial.status != TrialStatus::Complete,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(tau: Option<u64>, y: f64) -> ResultIn {
        ResultIn {
            tau,
            y,
            y_var: None,
        }
    }

    fn recorded(id: i64, seq: i64, tau: u64, y: f64, y_var: Option<f64>) -> Recorded {
        Recorded {
            id,
            seq,
            measurement: Measurement { tau, y, y_var },
        }
    }

    fn trial(status: TrialStatus, recorded: &[Recorded]) -> ObservedTrial<'_> {
        ObservedTrial {
            id: 7,
            status,
            tau: 30,
            recorded,
        }
    }

    #[test]
    fn a_result_without_a_budget_is_at_the_trials_budget_and_completes_it() {
        let plan = decide(trial(TrialStatus::Pending, &[]), &[at(None, 1.5)]).unwrap();
        assert_eq!(
            plan.outcomes,
            [Outcome::New(Measurement {
                tau: 30,
                y: 1.5,
                y_var: None
            })]
        );
        assert!(plan.completes);
    }

    #[test]
    fn a_result_below_the_budget_is_new_and_leaves_the_trial_running() {
        let plan = decide(trial(TrialStatus::Pending, &[]), &[at(Some(10), 2.0)]).unwrap();
        assert!(matches!(plan.outcomes[..], [Outcome::New(m)] if m.tau == 10));
        assert!(!plan.completes);
    }

    #[test]
    fn a_budget_above_the_trials_is_refused() {
        let refusal = decide(trial(TrialStatus::Pending, &[]), &[at(Some(31), 2.0)]).unwrap_err();
        assert_eq!(
            refusal,
            Refusal::AboveBudget {
                tau: 31,
                budget: 30
            }
        );
        assert_eq!(refusal.code(), ErrorCode::TauAboveTrial);
        assert!(!refusal.is_conflict());
        assert_eq!(
            refusal.to_string(),
            "a result for tau = 31 is above the trial's budget 30"
        );
    }

    #[test]
    fn two_results_at_one_budget_in_a_post_are_refused_before_anything_else() {
        // The explicit 30 and the implicit one are the same budget; the 99 above it would
        // be refused too, but the duplicate is the post's own mistake and named first.
        let refusal = decide(
            trial(TrialStatus::Pending, &[]),
            &[at(Some(99), 1.0), at(Some(30), 1.0), at(None, 1.0)],
        )
        .unwrap_err();
        assert_eq!(refusal, Refusal::DuplicateTau { tau: 30 });
        assert_eq!(refusal.code(), ErrorCode::DuplicateTau);
        assert_eq!(refusal.to_string(), "two results for tau = 30");
    }

    #[test]
    fn an_identical_repeat_writes_nothing_and_answers_the_first_count() {
        let stored = [
            recorded(100, 4, 10, 2.0, None),
            recorded(101, 6, 30, 1.0, Some(0.1)),
        ];
        let repeat = [
            at(Some(10), 2.0),
            ResultIn {
                tau: None,
                y: 1.0,
                y_var: Some(0.1),
            },
        ];
        let plan = decide(trial(TrialStatus::Complete, &stored), &repeat).unwrap();
        assert_eq!(
            plan.outcomes,
            [
                Outcome::Known { id: 100, seq: 4 },
                Outcome::Known { id: 101, seq: 6 }
            ]
        );
        // Already complete: nothing to mark.
        assert!(!plan.completes);
        assert_eq!(plan.answer_count(&[]), 6);
    }

    #[test]
    fn a_post_with_new_results_answers_the_last_new_count() {
        let stored = [recorded(100, 4, 10, 2.0, None)];
        let plan = decide(
            trial(TrialStatus::Pending, &stored),
            &[at(Some(10), 2.0), at(None, 1.0)],
        )
        .unwrap();
        assert_eq!(plan.outcomes[0], Outcome::Known { id: 100, seq: 4 });
        assert!(matches!(plan.outcomes[1], Outcome::New(m) if m.tau == 30));
        assert!(plan.completes);
        assert_eq!(plan.answer_count(&[9]), 9);
    }

    #[test]
    fn a_different_value_at_a_stored_budget_is_a_conflict() {
        let stored = [recorded(100, 4, 10, 2.0, Some(0.5))];
        for changed in [
            at(Some(10), 2.5),
            // The same y with another (here: no) variance is a different result too.
            at(Some(10), 2.0),
        ] {
            let refusal = decide(trial(TrialStatus::Pending, &stored), &[changed]).unwrap_err();
            assert_eq!(refusal.code(), ErrorCode::ConflictingResult);
            assert!(refusal.is_conflict());
            assert_eq!(
                refusal.to_string(),
                "trial 7 already has y = 2, y_var = 0.5 at tau = 10"
            );
        }
        let no_var = [recorded(100, 4, 10, 2.0, None)];
        let refusal =
            decide(trial(TrialStatus::Pending, &no_var), &[at(Some(10), 3.0)]).unwrap_err();
        assert_eq!(refusal.to_string(), "trial 7 already has y = 2 at tau = 10");
    }

    #[test]
    fn refusals_follow_the_order_of_the_post() {
        let stored = [recorded(100, 4, 10, 2.0, None)];
        let conflict_first = [at(Some(10), 3.0), at(Some(50), 1.0)];
        assert!(
            decide(trial(TrialStatus::Pending, &stored), &conflict_first)
                .unwrap_err()
                .is_conflict()
        );
        let above_first = [at(Some(50), 1.0), at(Some(10), 3.0)];
        assert_eq!(
            decide(trial(TrialStatus::Pending, &stored), &above_first)
                .unwrap_err()
                .code(),
            ErrorCode::TauAboveTrial
        );
    }

    #[test]
    fn late_results_count_whatever_became_of_the_lease() {
        for status in [
            TrialStatus::Expired,
            TrialStatus::Abandoned,
            TrialStatus::Failed,
            TrialStatus::Queued,
        ] {
            let plan = decide(trial(status, &[]), &[at(None, 1.0)]).unwrap();
            assert!(matches!(plan.outcomes[..], [Outcome::New(_)]), "{status:?}");
            assert!(plan.completes, "{status:?}");
        }
    }

    #[test]
    fn a_new_lower_budget_for_a_complete_trial_is_stored_without_completing_it_again() {
        let stored = [recorded(101, 6, 30, 1.0, None)];
        let plan = decide(trial(TrialStatus::Complete, &stored), &[at(Some(10), 2.0)]).unwrap();
        assert!(matches!(plan.outcomes[..], [Outcome::New(m)] if m.tau == 10));
        assert!(!plan.completes);
    }
}
