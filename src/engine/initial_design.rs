//! The initial design: space-filling trials until enough results are in. Its θ points are one
//! Latin hypercube; while results are awaited, further hypercubes of that size follow. Which
//! budgets a point runs at is a list of units (point, budget), handed out in order.
//! Trials are numbered by their tag, so the sequence survives restarts and dead trials.

use super::strategies::DesignBudgets;
use super::{Engine, Phase, Suggestion, Trial, TrialState};
use crate::design::SpaceFilling;
use crate::space::{InitialDesign, StudySpec};

const INIT_TAG: &str = "init:";

impl Engine {
    /// The initial design lasts until enough trials have results (imports count).
    pub(super) fn in_initial_phase(&self, trials: &[Trial], budgets: DesignBudgets) -> bool {
        let wanted = units(&self.spec, budgets).len();
        let complete = trials
            .iter()
            .filter(|t| t.state == TrialState::Complete)
            .count();
        let imported = self.obs.iter().filter(|o| o.tag.is_none()).count();
        complete + imported < wanted || self.obs.is_empty()
    }

    /// Unit k of the design; past the last unit, the same units over the next hypercube.
    pub(super) fn initial_trial(
        &self,
        k: usize,
        budgets: DesignBudgets,
        phase: Phase,
    ) -> Suggestion {
        let units = units(&self.spec, budgets);
        let (point, level) = units[k % units.len()];
        let point = point + self.spec.initial_points() * (k / units.len());
        Suggestion {
            theta: design_point(&self.spec, point),
            tau: self.spec.space.budgets()[level],
            phase,
            acquisition: None,
            tag: Some(format!("{INIT_TAG}{k}")),
        }
    }
}

/// The design's units (θ point, budget index) in the order they are handed out.
/// - A checkpointed study runs each point once, to τ_max (the run reports every budget).
/// - An explicit number of points runs each at every budget, the paper's design.
/// - A cost-aware design for a model that learns across budgets is a ladder, handed out budget
///   by budget: every point at τ₁, then at each higher budget τⱼ the first ⌊m·c₁/cⱼ⌋ of them,
///   so no budget costs more than τ₁'s m runs and a budget too dear for one run is left to the
///   model (docs/acquisition.md); for a strategy that uses τ_max alone, every point runs at
///   τ_max only.
fn units(spec: &StudySpec, budgets: DesignBudgets) -> Vec<(usize, usize)> {
    let m = spec.initial_points();
    let costs = spec.space.costs();
    let top = costs.len() - 1;
    if spec.checkpoints {
        return (0..m).map(|p| (p, top)).collect();
    }
    let at_every = |p| (0..=top).map(move |j| (p, j));
    match (spec.initial_design, budgets) {
        (InitialDesign::Points(_), _) => (0..m).flat_map(at_every).collect(),
        (InitialDesign::Rule(_), DesignBudgets::TauMax) => (0..m).map(|p| (p, top)).collect(),
        (InitialDesign::Rule(_), DesignBudgets::Ladder) => {
            let on_level = |j: usize| {
                // Plus a relative hair, so that a whole share stays whole in floating point
                // (3 · 0.3 / 0.9 is 0.9999999999999999).
                let share = (m as f64 * costs[0] / costs[j] * (1.0 + 1e-12)).floor();
                share.min(m as f64) as usize
            };
            (0..=top)
                .flat_map(|j| (0..on_level(j)).map(move |p| (p, j)))
                .collect()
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
    sp.decode(&SpaceFilling::new(&lo, &hi, spec.initial_points(), spec.seed).point(k))
}
