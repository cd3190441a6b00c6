//! The study engine: one per study, used by the service and by the experiment runner alike.
//! It holds the spec, the history and the model cache, and answers suggest / observe /
//! recommend / predict / acquisition / model as pure functions of those (and of the trials
//! passed to `suggest`).
//!
//! Where each concept lives:
//! - [`history`]: the observations, the modelled subset (all of them up to `cap`, then the newest
//!   plus a thinned older part; only those at τ_max for ei / lcb, whose GP is on θ alone) and
//!   the best observed; [`subsample`] draws the budget-stratified samples it and the fits use.
//! - [`model_cache`]: the refit schedule and the posterior in force. Below the first refit
//!   threshold (n < 5) the hyperparameters sit at their prior centres; from then on each
//!   threshold of n (5, 10, 15, 20, then every 10 %) gets one MAP fit on the observations up to
//!   it, seeded from (seed, n) and started from the fit before it too, made once, handed out
//!   by `take_new_fits` and accepted back by `restore_fit`; between thresholds observations are
//!   appended to the Cholesky factor in O(n²), lazily, on the next request that needs the
//!   model. The model is shared (`Arc`), and so is its factor: requests never copy it.
//! - [`initial_design`]: a Latin hypercube extended by further hypercubes while results are
//!   awaited (not for hyperband, whose first rungs are hypercubes).
//! - [`fantasy`]: the kriging believer, which lets the pending trials and the earlier picks of
//!   the same call repel the next pick, as an overlay on the shared factor.
//! - [`search`]: the one maximiser (screen, then L-BFGS-B from the best starts) over a
//!   [`search::Criterion`]; [`criteria`] holds BESD's gain per cost (the knowledge gradient of
//!   `acquisition::kg` per unit cost), EI and LCB.
//! - [`strategies`]: the one place a [`Strategy`](crate::space::Strategy) becomes behaviour; [`schedules`] holds the
//!   model-free ones (hyperband and random, rebuilt from the trials' tags).
//! - [`recommendation`]: θ* and the best gain per cost.
//!
//! Randomness comes from `crate::seed`, seeded from (seed, n, trials.len()) and a purpose.

mod criteria;
mod fantasy;
mod history;
mod initial_design;
mod model_cache;
mod recommendation;
mod schedules;
mod search;
mod strategies;
mod subsample;

use std::collections::BTreeMap;
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::gp::kernel::normalised_s;
use crate::space::{SpecError, StudySpec};

pub use history::{BestObserved, Observation};
#[cfg(test)]
use model_cache::last_threshold;
pub use model_cache::{Fit, ModelSnapshot, FIT_RANDOM_STARTS};
pub use recommendation::{Recommendation, RecommendationRule, RecommendedDesign};

use model_cache::Model;
use strategies::Behaviour;

/// A trial's state: the engine fantasises those still to come (`is_to_come`), counts the
/// complete ones towards the initial design, and keeps the dead ones only for their place.
pub use crate::trial::TrialStatus as TrialState;

/// Every trial of the study, in issue order, as the server knows it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trial {
    pub theta: Vec<f64>,
    pub tau: u64,
    pub tag: Option<String>,
    pub state: TrialState,
}

/// Which part of the study a suggestion comes from: the space-filling start, or the strategy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Phase {
    Initial,
    Model,
}

/// One trial to run next: where (θ, τ), why (the phase and the acquisition value), and the tag
/// that lets the engine recognise the trial when it comes back.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Suggestion {
    pub theta: Vec<f64>,
    pub tau: u64,
    pub phase: Phase,
    /// The gain per cost (besd), EI, ... of this trial; `None` in the initial design.
    pub acquisition: Option<f64>,
    /// Opaque bookkeeping the server stores with the trial and hands back.
    pub tag: Option<String>,
}

/// Why the engine refused a request.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EngineError {
    #[error("the model has no observation yet")]
    NotReady,
    #[error(transparent)]
    Invalid(#[from] SpecError),
    /// A non-finite y or a negative / non-finite y_var (→ 422).
    #[error("{0} = {1} must be finite (and y_var non-negative)")]
    BadValue(&'static str, f64),
}

/// How hard the engine searches; the defaults are chosen by measurement (BENCHMARKS.md).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Observations modelled at most; beyond it the model holds the newest plus a thinned
    /// older part (see `history`), so every new result still enters it.
    pub cap: usize,
    /// L: the space-filling points of Θ′, kept as the best by posterior mean out of 2L.
    pub theta_prime: usize,
    /// Random θs scored before refinement (for every budget).
    pub screen: usize,
    /// The best screened points refined by L-BFGS-B.
    pub starts: usize,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            cap: DEFAULT_CAP,
            theta_prime: DEFAULT_THETA_PRIME,
            screen: 500,
            starts: 4,
        }
    }
}

/// The default L of Θ′ (see BENCHMARKS.md for the measurement behind it).
pub const DEFAULT_THETA_PRIME: usize = 200;

/// Observations the model holds at most (beyond it, the newest plus a thinned older part that
/// keeps the best observed). A setting of the engine, see [`Settings`].
pub const DEFAULT_CAP: usize = 5000;

/// One study's optimiser: its spec, its history and its model, answering every question the
/// service asks (what to run next, what is best, what the model believes) as a pure function
/// of them. Cloning is cheap: the fitted model is shared.
#[derive(Debug, Clone)]
pub struct Engine {
    spec: StudySpec,
    obs: Vec<Observation>,
    /// Every fit known, by the n it was made at (made here or restored).
    fits: BTreeMap<usize, Fit>,
    /// Fits made since the last `take_new_fits`.
    new_fits: Vec<Fit>,
    settings: Settings,
    model: Option<Arc<Model>>,
    /// The best gain per cost at (n): the value of one more experiment.
    gain: Option<(usize, f64)>,
    /// The recommended design at (n): every model request after a change asks for it.
    design: Option<(usize, RecommendedDesign)>,
}

impl Engine {
    pub fn new(spec: StudySpec) -> Engine {
        Engine {
            spec,
            obs: Vec::new(),
            fits: BTreeMap::new(),
            new_fits: Vec::new(),
            settings: Settings::default(),
            model: None,
            gain: None,
            design: None,
        }
    }

    /// Replaces the search settings (cap, L, screening, starts; each at least 1).
    pub fn with_settings(mut self, settings: Settings) -> Engine {
        self.settings = Settings {
            cap: settings.cap.max(1),
            theta_prime: settings.theta_prime.max(1),
            screen: settings.screen.max(1),
            starts: settings.starts.max(1),
        };
        self.model = None;
        self.gain = None;
        self.design = None;
        self
    }

    pub fn spec(&self) -> &StudySpec {
        &self.spec
    }

    /// Observations held.
    pub fn n(&self) -> usize {
        self.obs.len()
    }

    /// Cheap: validates and appends; the model catches up on the next request that needs it.
    pub fn observe(&mut self, obs: Observation) -> Result<(), EngineError> {
        let space = &self.spec.space;
        space.check_theta(&obs.theta)?;
        space.budget_index(obs.tau)?;
        if !obs.y.is_finite() {
            return Err(EngineError::BadValue("y", obs.y));
        }
        if let Some(v) = obs.y_var {
            if !(v.is_finite() && v >= 0.0) {
                return Err(EngineError::BadValue("y_var", v));
            }
        }
        self.obs.push(obs);
        Ok(())
    }

    /// Replayed on restart, after the observations.
    pub fn restore_fit(&mut self, fit: Fit) {
        self.fits.insert(fit.n, fit);
        self.model = None;
    }

    /// Fits made since the last call: the caller persists them.
    pub fn take_new_fits(&mut self) -> Vec<Fit> {
        std::mem::take(&mut self.new_fits)
    }

    /// The next `count` trials to run, given every trial handed out so far.
    pub fn suggest(
        &mut self,
        count: usize,
        trials: &[Trial],
    ) -> Result<Vec<Suggestion>, EngineError> {
        for t in trials {
            self.spec.space.check_theta(&t.theta)?;
            self.spec.space.budget_index(t.tau)?;
        }
        let behaviour = self.behaviour();
        if let Some(budgets) = behaviour.initial_design {
            if self.in_initial_phase(trials, budgets) {
                let next = initial_design::next_init_index(trials);
                return Ok((next..next + count)
                    .map(|k| self.initial_trial(k, budgets, Phase::Initial))
                    .collect());
            }
        }
        self.suggest_by(behaviour.suggests, count, trials)
    }

    /// θ*, what the model believes of it, and (besd) the best gain per cost now.
    pub fn recommend(&mut self) -> Result<Recommendation, EngineError> {
        let design = self.recommended_design()?;
        let best_gain_per_cost = if self.behaviour().reports_gain {
            Some(self.best_gain_per_cost()?)
        } else {
            None
        };
        Ok(Recommendation {
            theta: design.theta,
            rule: design.rule,
            tau: self.spec.space.tau_max(),
            mean: design.mean,
            std: design.std,
            n: design.n,
            best_gain_per_cost,
            best_observed: self.best_observed(),
        })
    }

    /// The recommended θ* with its posterior at τ_max, without the stopping signal (which
    /// costs as much as a suggestion): cheap enough to record every time the model changes.
    pub fn recommended_design(&mut self) -> Result<RecommendedDesign, EngineError> {
        self.ready()?;
        let n = self.obs.len();
        if let Some((at, design)) = &self.design {
            if *at == n {
                return Ok(design.clone());
            }
        }
        let design = self.design_now()?;
        self.design = Some((n, design.clone()));
        Ok(design)
    }

    /// Posterior mean and variance of f (no noise, no fantasies).
    pub fn predict(
        &mut self,
        points: &[(Vec<f64>, u64)],
    ) -> Result<(Vec<f64>, Vec<f64>), EngineError> {
        self.check_points(points)?;
        let model = self.model_now()?;
        Ok(points
            .iter()
            .map(|(theta, tau)| {
                model
                    .post
                    .mean_var(&self.spec.space.encode(theta), *tau as f64)
            })
            .unzip())
    }

    /// The posterior mean of f alone, O(n) a point: for pictures over many points.
    pub fn predict_mean(&mut self, points: &[(Vec<f64>, u64)]) -> Result<Vec<f64>, EngineError> {
        self.check_points(points)?;
        let model = self.model_now()?;
        Ok(points
            .iter()
            .map(|(theta, tau)| model.post.mean(&self.spec.space.encode(theta), *tau as f64))
            .collect())
    }

    /// GiS and GiS per cost of each point; with a discretization, exactly that Θ′.
    pub fn acquisition(
        &mut self,
        points: &[(Vec<f64>, u64)],
        discretization: Option<&[Vec<f64>]>,
    ) -> Result<(Vec<f64>, Vec<f64>), EngineError> {
        self.check_points(points)?;
        if let Some(ds) = discretization {
            for t in ds {
                self.spec.space.check_theta(t)?;
            }
        }
        let model = self.model_now()?;
        self.gain_at(&model, points, discretization)
    }

    /// The hyperparameters in force and the size of the model, as `GET /model` publishes them.
    pub fn model(&mut self) -> Result<ModelSnapshot, EngineError> {
        let tau_max = self.spec.space.tau_max() as f64;
        let m = self.model_now()?;
        Ok(ModelSnapshot {
            prior_mean: m.post.prior_mean(),
            signal_variance: m.hyper.signal_variance,
            length_scales: m.hyper.length_scales.clone(),
            fidelity_kernel: m.form,
            tau_exponent: m.hyper.tau_exponent,
            shared_variance: m.hyper.shared_variance,
            tau_covariance: normalised_s(&m.hyper.tau_cholesky)[..m.form.rank()]
                .iter()
                .map(|row| row[..m.form.rank()].to_vec())
                .collect(),
            tau_scale: tau_max,
            noise_variance: m.hyper.noise_variance,
            jitter: m.post.jitter(),
            n: m.post.n(),
        })
    }

    fn behaviour(&self) -> Behaviour {
        Behaviour::of(&self.spec)
    }

    /// The box the searches work in: the model's coordinates (θ itself for linear floats).
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        self.spec.space.model_bounds()
    }

    fn check_points(&self, points: &[(Vec<f64>, u64)]) -> Result<(), EngineError> {
        for (theta, tau) in points {
            self.spec.space.check_theta(theta)?;
            self.spec.space.budget_index(*tau)?;
        }
        Ok(())
    }

    fn ready(&self) -> Result<(), EngineError> {
        if self.obs.is_empty() {
            Err(EngineError::NotReady)
        } else {
            Ok(())
        }
    }
}

#[cfg(test)]
mod invariance_tests;
#[cfg(test)]
mod mixed_tests;
#[cfg(test)]
mod tests;
