//! The model-free strategies: hyperband's successive halving and random search, each a pure
//! function of the tagged trials (and, for hyperband, of their scores), so restarts and dead
//! trials need no state of their own.

use super::{Engine, Phase, Suggestion, Trial};
use crate::acquisition::hyperband::{HbTrial, Hyperband};
use crate::acquisition::random::RandomSearch;

impl Engine {
    /// Hyperband's schedule, a pure function of the tagged trials and their scores.
    pub(super) fn suggest_hyperband(&self, count: usize, trials: &[Trial]) -> Vec<Suggestion> {
        let sp = &self.spec.space;
        let sign = self.spec.goal.sign();
        let scores: Vec<Option<f64>> = trials
            .iter()
            .map(|t| {
                let tag = t.tag.as_deref()?;
                self.obs
                    .iter()
                    .find(|o| o.tag.as_deref() == Some(tag) && o.tau == t.tau)
                    .map(|o| sign * o.y)
            })
            .collect();
        let hb_trials: Vec<HbTrial> = trials
            .iter()
            .zip(&scores)
            .filter_map(|(t, &score)| {
                Some(HbTrial {
                    tag: t.tag.as_deref()?,
                    theta: &t.theta,
                    score,
                    finished: !t.state.is_to_come(),
                })
            })
            .collect();
        let hb = Hyperband::new(&sp.lows(), &sp.highs(), sp.budgets().len(), self.spec.seed);
        hb.next(&hb_trials, count)
            .into_iter()
            .map(|s| Suggestion {
                theta: s.theta,
                tau: sp.budgets()[s.budget_index],
                phase: Phase::Model,
                acquisition: None,
                tag: Some(s.tag),
            })
            .collect()
    }

    /// Random search: the next points of its own space-filling sequence, at τ_max.
    pub(super) fn suggest_random(&self, count: usize, trials: &[Trial]) -> Vec<Suggestion> {
        let sp = &self.spec.space;
        let rs = RandomSearch::new(
            &sp.lows(),
            &sp.highs(),
            self.spec.initial_design,
            self.spec.seed,
        );
        rs.next(trials.iter().filter_map(|t| t.tag.as_deref()), count)
            .into_iter()
            .map(|(theta, tag)| Suggestion {
                theta,
                tau: sp.tau_max(),
                phase: Phase::Model,
                acquisition: None,
                tag: Some(tag),
            })
            .collect()
    }
}
