//! The one place a [`Strategy`] becomes behaviour: how it suggests, whether it starts with the
//! initial design, which observations its GP holds, how it recommends. Everything else in the
//! engine asks the [`Behaviour`], never the strategy's name.

use super::{initial_design, Engine, EngineError, Phase, Suggestion, Trial};
use crate::seed::{engine_stream, Purpose};
use crate::space::{RecommendFrom, Strategy, StudySpec};

/// The acquisition criterion a model-based strategy maximises.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Acquisition {
    /// BESD: GiS per cost over every budget.
    GainPerCost,
    Ei,
    Lcb,
}

/// Where suggestions come from once the initial design is done.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Suggests {
    /// Maximising a criterion on the GP, with fantasies for pending trials.
    Criterion(Acquisition),
    /// Hyperband's schedule (its first rungs are space-filling designs already).
    Hyperband,
    /// Random search's own space-filling sequence at τ_max.
    Random,
}

/// What θ* is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Recommends {
    /// The argmax of the posterior mean at τ_max.
    ModelArgmax,
    /// The best observed θ, with the model's belief there once it has one.
    BestObservedOnModel,
    /// The best observed θ and the mean of its replicates: no model.
    BestObservedMean,
    /// The argmax of the posterior mean at τ_max over the θs run to at least half of it.
    ModelArgmaxLongRuns,
}

/// Where a cost-aware initial design runs its points.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum DesignBudgets {
    /// A ladder over the budgets: the model learns across them.
    Ladder,
    /// τ_max alone: nothing else is used.
    TauMax,
}

/// A strategy's behaviour, decided once from its name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Behaviour {
    pub suggests: Suggests,
    /// Starts with the space-filling initial design, at these budgets when cost-aware.
    pub initial_design: Option<DesignBudgets>,
    /// The GP is on θ alone and holds only the observations at τ_max.
    pub single_fidelity: bool,
    pub recommends: Recommends,
    /// Recommendations carry the best gain per cost (the value of one more experiment).
    pub reports_gain: bool,
}

impl Behaviour {
    pub(crate) fn of(spec: &StudySpec) -> Behaviour {
        let model = |a, single, recommends, reports_gain| Behaviour {
            suggests: Suggests::Criterion(a),
            initial_design: Some(if single {
                DesignBudgets::TauMax
            } else {
                DesignBudgets::Ladder
            }),
            single_fidelity: single,
            recommends,
            reports_gain,
        };
        match spec.strategy {
            Strategy::Besd => model(
                Acquisition::GainPerCost,
                false,
                match spec.recommend_from {
                    RecommendFrom::Space => Recommends::ModelArgmax,
                    RecommendFrom::LongRuns => Recommends::ModelArgmaxLongRuns,
                },
                true,
            ),
            Strategy::Ei => model(
                Acquisition::Ei,
                true,
                Recommends::BestObservedOnModel,
                false,
            ),
            Strategy::Lcb => model(
                Acquisition::Lcb,
                true,
                Recommends::BestObservedOnModel,
                false,
            ),
            Strategy::Hyperband => Behaviour {
                suggests: Suggests::Hyperband,
                initial_design: None,
                single_fidelity: false,
                recommends: Recommends::BestObservedMean,
                reports_gain: false,
            },
            Strategy::Random => Behaviour {
                suggests: Suggests::Random,
                initial_design: Some(DesignBudgets::TauMax),
                single_fidelity: false,
                recommends: Recommends::BestObservedMean,
                reports_gain: false,
            },
        }
    }
}

impl Engine {
    /// Suggestions after the initial design.
    pub(super) fn suggest_by(
        &mut self,
        suggests: Suggests,
        count: usize,
        trials: &[Trial],
    ) -> Result<Vec<Suggestion>, EngineError> {
        match suggests {
            Suggests::Criterion(a) => self.suggest_model(a, count, trials),
            Suggests::Hyperband => Ok(self.suggest_hyperband(count, trials)),
            Suggests::Random => Ok(self.suggest_random(count, trials)),
        }
    }

    /// Model-based suggestions, one at a time, each entering the model as a fantasy (with the
    /// pending trials) before the next is chosen.
    fn suggest_model(
        &mut self,
        acquisition: Acquisition,
        count: usize,
        trials: &[Trial],
    ) -> Result<Vec<Suggestion>, EngineError> {
        let model = match self.model_now() {
            Ok(m) => m,
            // ei / lcb before any observation at τ_max: keep filling space.
            Err(EngineError::NotReady) => {
                let next = initial_design::next_init_index(trials);
                let budgets = self
                    .behaviour()
                    .initial_design
                    .unwrap_or(DesignBudgets::TauMax);
                return Ok((next..next + count)
                    .map(|k| self.initial_trial(k, budgets, Phase::Model))
                    .collect());
            }
            Err(e) => return Err(e),
        };
        let mut post = self.with_pending(&model, trials);
        let mut rng = engine_stream(
            Purpose::Suggest,
            &[self.spec.seed, self.obs.len() as u64, trials.len() as u64],
        );
        let mut out = Vec::with_capacity(count);
        for _ in 0..count {
            let (theta, tau, value) = self.best_by(acquisition, &post, &model, &mut rng);
            self.add_fantasy(&mut post, &model, &theta, tau);
            out.push(Suggestion {
                theta,
                tau,
                phase: Phase::Model,
                acquisition: Some(value),
                tag: None,
            });
        }
        Ok(out)
    }
}
