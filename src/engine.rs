//! The study engine: one per study, used by the server and by the experiment runner alike.
//! It holds the spec, the history and the model cache, and answers suggest / observe /
//! recommend / predict / acquisition / model as pure functions of those.

use serde::{Deserialize, Serialize};

use crate::space::{SpecError, StudySpec};

/// One row of the history Hⁿ, in the user's units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Observation {
    pub theta: Vec<f64>,
    pub tau: u64,
    pub y: f64,
    /// Posted within-environment variance, `None` if not posted.
    pub y_var: Option<f64>,
    /// The tag of the trial it answers, `None` for imports.
    pub tag: Option<String>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TrialState {
    /// A live lease.
    Pending,
    Complete,
    /// Abandoned, failed or expired without a result.
    Dead,
}

/// Every trial of the study, in issue order, as the server knows it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trial {
    pub theta: Vec<f64>,
    pub tau: u64,
    pub tag: Option<String>,
    pub state: TrialState,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Phase {
    Initial,
    Model,
}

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

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BestObserved {
    pub theta: Vec<f64>,
    pub tau: u64,
    pub y: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Recommendation {
    pub theta: Vec<f64>,
    pub tau: u64,
    pub mean: f64,
    pub std: Option<f64>,
    pub n: usize,
    pub best_gain_per_cost: Option<f64>,
    pub best_observed: Option<BestObserved>,
}

/// Exactly `GET /studies/{name}/model` (DESIGN §3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelSnapshot {
    pub prior_mean: f64,
    pub signal_variance: f64,
    pub length_scales: Vec<f64>,
    pub tau_covariance: [[f64; 2]; 2],
    pub tau_scale: f64,
    pub noise_variance: f64,
    pub jitter: f64,
    pub n: usize,
}

/// The hyperparameters of one MAP fit and the number of observations it was made at.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fit {
    pub n: usize,
    pub signal_variance: f64,
    pub length_scales: Vec<f64>,
    /// L = [[l00, 0], [l10, l11]] before normalisation at τ_max.
    pub tau_cholesky: [f64; 3],
    pub noise_variance: f64,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EngineError {
    #[error("the model has no observation yet")]
    NotReady,
    #[error(transparent)]
    Invalid(#[from] SpecError),
}

#[derive(Debug, Clone)]
pub struct Engine {
    spec: StudySpec,
}

impl Engine {
    pub fn new(spec: StudySpec) -> Engine {
        Engine { spec }
    }

    pub fn spec(&self) -> &StudySpec {
        &self.spec
    }

    pub fn n(&self) -> usize {
        unimplemented!()
    }

    pub fn observe(&mut self, _obs: Observation) -> Result<(), EngineError> {
        unimplemented!()
    }

    pub fn restore_fit(&mut self, _fit: Fit) {
        unimplemented!()
    }

    pub fn take_new_fits(&mut self) -> Vec<Fit> {
        unimplemented!()
    }

    pub fn suggest(
        &mut self,
        _count: usize,
        _trials: &[Trial],
    ) -> Result<Vec<Suggestion>, EngineError> {
        unimplemented!()
    }

    pub fn recommend(&mut self) -> Result<Recommendation, EngineError> {
        unimplemented!()
    }

    /// Posterior mean and variance of f (no noise, no fantasies).
    pub fn predict(
        &mut self,
        _points: &[(Vec<f64>, u64)],
    ) -> Result<(Vec<f64>, Vec<f64>), EngineError> {
        unimplemented!()
    }

    /// GiS and GiS per cost of each point; with a discretization, exactly that Θ′.
    pub fn acquisition(
        &mut self,
        _points: &[(Vec<f64>, u64)],
        _discretization: Option<&[Vec<f64>]>,
    ) -> Result<(Vec<f64>, Vec<f64>), EngineError> {
        unimplemented!()
    }

    pub fn model(&mut self) -> Result<ModelSnapshot, EngineError> {
        unimplemented!()
    }
}
