//! The initial design: space-filling trials until enough results are in. The first
//! `initial_design` points are one Latin hypercube, later ones (while results are awaited)
//! further hypercubes of that size; without checkpoints every point runs at every budget.
//! Trials are numbered by their tag, so the sequence survives restarts and dead trials.

use super::{Engine, Phase, Suggestion, Trial, TrialState};
use crate::design::SpaceFilling;
use crate::space::StudySpec;

const INIT_TAG: &str = "init:";

impl Engine {
    /// The initial design lasts until enough trials have results (imports count).
    pub(super) fn in_initial_phase(&self, trials: &[Trial]) -> bool {
        let per_point = if self.spec.checkpoints {
            1
        } else {
            self.spec.space.budgets().len()
        };
        let wanted = self.spec.initial_design * per_point;
        let complete = trials
            .iter()
            .filter(|t| t.state == TrialState::Complete)
            .count();
        let imported = self.obs.iter().filter(|o| o.tag.is_none()).count();
        complete + imported < wanted || self.obs.is_empty()
    }

    /// Unit k of the space-filling design: with checkpoints, point k at τ_max; otherwise
    /// point k / budgets at budget k % budgets.
    pub(super) fn initial_trial(&self, k: usize, phase: Phase) -> Suggestion {
        let budgets = self.spec.space.budgets();
        let (point, tau) = if self.spec.checkpoints {
            (k, self.spec.space.tau_max())
        } else {
            (k / budgets.len(), budgets[k % budgets.len()])
        };
        Suggestion {
            theta: design_point(&self.spec, point),
            tau,
            phase,
            acquisition: None,
            tag: Some(format!("{INIT_TAG}{k}")),
        }
    }
}

fn parse_init_tag(tag: &str) -> Option<usize> {
    tag.strip_prefix(INIT_TAG)?.parse().ok()
}

/// The next unit of the space-filling design: one past the highest handed out.
pub(super) fn next_init_index(trials: &[Trial]) -> usize {
    trials
        .iter()
        .filter_map(|t| t.tag.as_deref().and_then(parse_init_tag))
        .map(|k| k + 1)
        .max()
        .unwrap_or(0)
}

/// Point `k` of the initial space-filling design.
fn design_point(spec: &StudySpec, k: usize) -> Vec<f64> {
    let sp = &spec.space;
    let (lo, hi) = sp.model_bounds();
    sp.decode(&SpaceFilling::new(&lo, &hi, spec.initial_design, spec.seed).point(k))
}
