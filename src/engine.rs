//! The study engine: one per study, used by the server and by the experiment runner alike.
//! It holds the spec, the history and the model cache, and answers suggest / observe /
//! recommend / predict / acquisition / model as pure functions of those.

use std::collections::BTreeMap;

use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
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
    /// A non-finite y or a negative / non-finite y_var (→ 422).
    #[error("{0} = {1} must be finite (and y_var non-negative)")]
    BadValue(&'static str, f64),
}

/// Observations the model holds at most (the first ones, in order); the rest are kept by the
/// store but not modelled. A setting of the engine, see [`Engine::with_cap`].
pub const DEFAULT_CAP: usize = 5000;

#[derive(Debug, Clone)]
pub struct Engine {
    spec: StudySpec,
    obs: Vec<Observation>,
    /// Every fit known, by the n it was made at (made here or restored).
    fits: BTreeMap<usize, Fit>,
    /// Fits made since the last `take_new_fits`.
    new_fits: Vec<Fit>,
    cap: usize,
}

impl Engine {
    pub fn new(spec: StudySpec) -> Engine {
        Engine {
            spec,
            obs: Vec::new(),
            fits: BTreeMap::new(),
            new_fits: Vec::new(),
            cap: DEFAULT_CAP,
        }
    }

    /// Caps the number of modelled observations (at least 1).
    pub fn with_cap(mut self, cap: usize) -> Engine {
        self.cap = cap.max(1);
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
    }

    /// Fits made since the last call: the caller persists them.
    pub fn take_new_fits(&mut self) -> Vec<Fit> {
        std::mem::take(&mut self.new_fits)
    }

    pub fn suggest(
        &mut self,
        count: usize,
        trials: &[Trial],
    ) -> Result<Vec<Suggestion>, EngineError> {
        for t in trials {
            self.spec.space.check_theta(&t.theta)?;
            self.spec.space.budget_index(t.tau)?;
        }
        let mut out = Vec::with_capacity(count);
        if self.in_initial_phase(trials) {
            let next = trials
                .iter()
                .filter_map(|t| t.tag.as_deref().and_then(parse_init_tag))
                .map(|k| k + 1)
                .max()
                .unwrap_or(0);
            for k in next..next + count {
                out.push(self.initial_trial(k, Phase::Initial));
            }
            return Ok(out);
        }
        unimplemented!()
    }

    /// The initial design lasts until enough trials have results (imports count).
    fn in_initial_phase(&self, trials: &[Trial]) -> bool {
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
    fn initial_trial(&self, k: usize, phase: Phase) -> Suggestion {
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

    pub fn recommend(&mut self) -> Result<Recommendation, EngineError> {
        self.ready()?;
        unimplemented!()
    }

    /// Posterior mean and variance of f (no noise, no fantasies).
    pub fn predict(
        &mut self,
        _points: &[(Vec<f64>, u64)],
    ) -> Result<(Vec<f64>, Vec<f64>), EngineError> {
        self.ready()?;
        unimplemented!()
    }

    /// GiS and GiS per cost of each point; with a discretization, exactly that Θ′.
    pub fn acquisition(
        &mut self,
        _points: &[(Vec<f64>, u64)],
        _discretization: Option<&[Vec<f64>]>,
    ) -> Result<(Vec<f64>, Vec<f64>), EngineError> {
        self.ready()?;
        unimplemented!()
    }

    pub fn model(&mut self) -> Result<ModelSnapshot, EngineError> {
        self.ready()?;
        unimplemented!()
    }

    fn ready(&self) -> Result<(), EngineError> {
        if self.obs.is_empty() {
            Err(EngineError::NotReady)
        } else {
            Ok(())
        }
    }
}

const INIT_TAG: &str = "init:";

fn parse_init_tag(tag: &str) -> Option<usize> {
    tag.strip_prefix(INIT_TAG)?.parse().ok()
}

/// Point `k` of the initial space-filling design.
// Interim until the extendable Latin-hypercube design of `crate::design` lands.
fn design_point(spec: &StudySpec, k: usize) -> Vec<f64> {
    let mut rng = seeded(&[spec.seed, k as u64, 0x1D]);
    spec.space
        .params()
        .iter()
        .map(|p| p.low + rng.random::<f64>() * p.width())
        .collect()
}

/// A generator seeded from a few integers (study seed, n, suggestion index, purpose).
pub(crate) fn seeded(parts: &[u64]) -> Xoshiro256PlusPlus {
    let mut h: u64 = 0x9E37_79B9_7F4A_7C15;
    for &p in parts {
        h = splitmix(h ^ p);
    }
    Xoshiro256PlusPlus::seed_from_u64(h)
}

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::space::{Goal, Param, Space, Strategy};

    pub(crate) fn spec(strategy: Strategy, checkpoints: bool) -> StudySpec {
        let params = (0..2)
            .map(|j| Param {
                name: format!("x{j}"),
                low: 0.0,
                high: 1.0 + j as f64,
            })
            .collect();
        let space = Space::new(params, vec![10, 30, 100], None).unwrap();
        StudySpec::new(space, Goal::Minimize, strategy, 4, 7, checkpoints).unwrap()
    }

    fn trial(s: &Suggestion, state: TrialState) -> Trial {
        Trial {
            theta: s.theta.clone(),
            tau: s.tau,
            tag: s.tag.clone(),
            state,
        }
    }

    #[test]
    fn not_ready_before_the_first_observation() {
        let mut e = Engine::new(spec(Strategy::Besd, false));
        assert_eq!(e.n(), 0);
        assert_eq!(e.model().unwrap_err(), EngineError::NotReady);
        assert_eq!(e.recommend().unwrap_err(), EngineError::NotReady);
        assert_eq!(
            e.predict(&[(vec![0.5, 0.5], 100)]).unwrap_err(),
            EngineError::NotReady
        );
    }

    #[test]
    fn observe_rejects_bad_input() {
        let mut e = Engine::new(spec(Strategy::Besd, false));
        let ok = Observation {
            theta: vec![0.5, 1.5],
            tau: 30,
            y: 1.0,
            y_var: Some(0.0),
            tag: None,
        };
        assert!(e.observe(ok.clone()).is_ok());
        let bad = [
            Observation {
                theta: vec![0.5],
                ..ok.clone()
            },
            Observation {
                theta: vec![0.5, 2.5],
                ..ok.clone()
            },
            Observation {
                tau: 31,
                ..ok.clone()
            },
            Observation {
                y: f64::NAN,
                ..ok.clone()
            },
            Observation {
                y_var: Some(-1.0),
                ..ok.clone()
            },
        ];
        for b in bad {
            assert!(e.observe(b).is_err());
        }
        assert_eq!(e.n(), 1);
    }

    #[test]
    fn initial_design_covers_every_budget_then_extends() {
        let mut e = Engine::new(spec(Strategy::Besd, false));
        let first = e.suggest(5, &[]).unwrap();
        assert!(first.iter().all(|s| s.phase == Phase::Initial));
        assert_eq!(
            first.iter().map(|s| s.tau).collect::<Vec<_>>(),
            vec![10, 30, 100, 10, 30]
        );
        // One design point per three budgets.
        assert_eq!(first[0].theta, first[2].theta);
        assert_ne!(first[0].theta, first[3].theta);
        let mut trials: Vec<Trial> = first
            .iter()
            .map(|s| trial(s, TrialState::Pending))
            .collect();
        let more = e.suggest(16, &trials).unwrap();
        assert_eq!(more[0].tag.as_deref(), Some("init:5"));
        trials.extend(more.iter().map(|s| trial(s, TrialState::Dead)));
        // Same inputs, same answer.
        assert_eq!(
            e.suggest(2, &trials).unwrap(),
            e.suggest(2, &trials).unwrap()
        );
        assert_eq!(
            e.suggest(1, &trials).unwrap()[0].tag.as_deref(),
            Some("init:21")
        );
    }

    #[test]
    fn checkpoint_studies_run_each_point_at_tau_max() {
        let mut e = Engine::new(spec(Strategy::Besd, true));
        let s = e.suggest(6, &[]).unwrap();
        assert!(s.iter().all(|s| s.tau == 100));
        for i in 0..6 {
            for j in 0..i {
                assert_ne!(s[i].theta, s[j].theta);
            }
        }
    }
}
