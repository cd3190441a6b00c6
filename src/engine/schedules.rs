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
        // Hyperband draws and promotes configurations in the model's coordinates.
        let zs: Vec<Vec<f64>> = trials.iter().map(|t| sp.encode(&t.theta)).collect();
        let hb_trials: Vec<HbTrial> = trials
            .iter()
            .zip(&scores)
            .zip(&zs)
            .filter_map(|((t, &score), z)| {
                Some(HbTrial {
                    tag: t.tag.as_deref()?,
                    theta: z,
                    score,
                    finished: !t.state.is_to_come(),
                })
            })
            .collect();
        let (lo, hi) = sp.model_bounds();
        let hb = Hyperband::new(&lo, &hi, sp.budgets().len(), self.spec.seed);
        hb.next(&hb_trials, count)
            .into_iter()
            .map(|s| Suggestion {
                // A promoted configuration keeps its trial's θ exactly (exp ∘ ln may move
                // a log-scale value by an ulp).
                theta: zs
                    .iter()
                    .position(|z| *z == s.theta)
                    .map_or_else(|| sp.decode(&s.theta), |i| trials[i].theta.clone()),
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
        let (lo, hi) = sp.model_bounds();
        let rs = RandomSearch::new(&lo, &hi, self.spec.initial_points(), self.spec.seed);
        rs.next(trials.iter().filter_map(|t| t.tag.as_deref()), count)
            .into_iter()
            .map(|(z, tag)| Suggestion {
                theta: sp.decode(&z),
                tau: sp.tau_max(),
                phase: Phase::Model,
                acquisition: None,
                tag: Some(tag),
            })
            .collect()
    }
}
