//! The study engine: one per study, used by the server and by the experiment runner alike.
//! It holds the spec, the history and the model cache, and answers suggest / observe /
//! recommend / predict / acquisition / model as pure functions of those.

use std::collections::BTreeMap;

use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

use crate::gp::hyper::{self, FitData, Priors};
use crate::gp::kernel::{normalised_s, Hyper, Kernel};
use crate::gp::posterior::Posterior;
use crate::space::{SpecError, Strategy, StudySpec};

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
    /// m: the mean of the y the fit saw.
    pub prior_mean: f64,
    pub signal_variance: f64,
    pub length_scales: Vec<f64>,
    /// L = [[l00, 0], [l10, l11]] before normalisation at τ_max.
    pub tau_cholesky: [f64; 3],
    pub noise_variance: f64,
}

impl Fit {
    pub fn hyper(&self) -> Hyper {
        Hyper {
            signal_variance: self.signal_variance,
            length_scales: self.length_scales.clone(),
            tau_cholesky: self.tau_cholesky,
            noise_variance: self.noise_variance,
        }
    }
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
    model: Option<Model>,
}

/// The posterior in force and what it was built from.
#[derive(Debug, Clone)]
struct Model {
    /// The fit's n (0: prior centres, rebuilt at every n below the first threshold).
    fit_n: usize,
    hyper: Hyper,
    post: Posterior,
    /// How many modelled observations the posterior holds.
    included: usize,
    /// v̄(τ) per budget: mean posted y_var there, 0 if none.
    vbar: Vec<f64>,
}

impl Engine {
    pub fn new(spec: StudySpec) -> Engine {
        Engine {
            spec,
            obs: Vec::new(),
            fits: BTreeMap::new(),
            new_fits: Vec::new(),
            cap: DEFAULT_CAP,
            model: None,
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
        self.model = None;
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
        points: &[(Vec<f64>, u64)],
    ) -> Result<(Vec<f64>, Vec<f64>), EngineError> {
        self.check_points(points)?;
        let model = self.model_now()?;
        Ok(points
            .iter()
            .map(|(theta, tau)| model.post.mean_var(theta, *tau as f64))
            .unzip())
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
        self.model_now()?;
        unimplemented!()
    }

    pub fn model(&mut self) -> Result<ModelSnapshot, EngineError> {
        let tau_max = self.spec.space.tau_max() as f64;
        let m = self.model_now()?;
        Ok(ModelSnapshot {
            prior_mean: m.post.prior_mean(),
            signal_variance: m.hyper.signal_variance,
            length_scales: m.hyper.length_scales.clone(),
            tau_covariance: normalised_s(m.hyper.tau_cholesky),
            tau_scale: tau_max,
            noise_variance: m.hyper.noise_variance,
            jitter: m.post.jitter(),
            n: m.post.n(),
        })
    }

    fn check_points(&self, points: &[(Vec<f64>, u64)]) -> Result<(), EngineError> {
        for (theta, tau) in points {
            self.spec.space.check_theta(theta)?;
            self.spec.space.budget_index(*tau)?;
        }
        Ok(())
    }

    /// The GP on θ alone at τ_max (ei, lcb) models only the observations made there.
    fn single_fidelity(&self) -> bool {
        matches!(self.spec.strategy, Strategy::Ei | Strategy::Lcb)
    }

    /// Indices of the modelled observations: the first `cap` (at τ_max only for ei / lcb).
    fn modelled(&self) -> Vec<usize> {
        let tau_max = self.spec.space.tau_max();
        let single = self.single_fidelity();
        (0..self.obs.len())
            .filter(|&i| !single || self.obs[i].tau == tau_max)
            .take(self.cap)
            .collect()
    }

    fn fit_data(&self, idx: &[usize]) -> FitData {
        let mut d = FitData::default();
        for &i in idx {
            let o = &self.obs[i];
            d.thetas.push(o.theta.clone());
            d.taus.push(o.tau as f64);
            d.y.push(o.y);
            d.v.push(o.y_var.unwrap_or(0.0));
        }
        d
    }

    /// Brings the model up to date with the observations: a fit at a new threshold of n, or
    /// O(n²) appends between thresholds.
    fn model_now(&mut self) -> Result<&Model, EngineError> {
        let idx = self.modelled();
        if idx.is_empty() {
            return Err(EngineError::NotReady);
        }
        let count = idx.len();
        let t = last_threshold(count);
        let tau_max = self.spec.space.tau_max() as f64;
        let vbar = self.vbar(&idx);
        let reusable =
            matches!(&self.model, Some(m) if t > 0 && m.fit_n == t && m.included <= count);
        if !reusable {
            let (hyper, prior_mean) = if t == 0 {
                let data = self.fit_data(&idx);
                (Priors::new(&data, &self.widths()).centre(), data.mean_y())
            } else {
                let fit = self.fit_at(t, &idx[..t]);
                (fit.hyper(), fit.prior_mean)
            };
            let kernel = Kernel::new(&hyper, tau_max);
            let jitter = BASE_JITTER * hyper.signal_variance;
            self.model = Some(Model {
                fit_n: t,
                post: Posterior::prior(kernel, prior_mean, jitter),
                hyper,
                included: 0,
                vbar: vec![],
            });
        }
        let obs = &self.obs;
        let model = self.model.as_mut().expect("just built");
        let lambda = model.hyper.noise_variance;
        model.post.extend(idx[model.included..].iter().map(|&i| {
            let o = &obs[i];
            (
                o.theta.clone(),
                o.tau as f64,
                o.y,
                lambda + o.y_var.unwrap_or(0.0),
            )
        }));
        model.included = count;
        model.vbar = vbar;
        Ok(model)
    }

    /// The fit made at threshold t (restored, or made now and queued for persistence).
    fn fit_at(&mut self, t: usize, idx: &[usize]) -> Fit {
        if let Some(f) = self.fits.get(&t) {
            return f.clone();
        }
        let sub: Vec<usize> = if idx.len() > FIT_CAP {
            (0..FIT_CAP).map(|k| idx[k * idx.len() / FIT_CAP]).collect()
        } else {
            idx.to_vec()
        };
        let data = self.fit_data(&sub);
        let mut rng = seeded(&[self.spec.seed, t as u64, PURPOSE_FIT]);
        let widths = self.widths();
        let tau_max = self.spec.space.tau_max() as f64;
        let jitter = BASE_JITTER * Priors::new(&data, &widths).signal_variance.mean;
        let h = hyper::fit(&data, &widths, tau_max, jitter, FIT_RANDOM_STARTS, &mut rng);
        let fit = Fit {
            n: t,
            prior_mean: self.fit_data(idx).mean_y(),
            signal_variance: h.signal_variance,
            length_scales: h.length_scales,
            tau_cholesky: h.tau_cholesky,
            noise_variance: h.noise_variance,
        };
        self.fits.insert(t, fit.clone());
        self.new_fits.push(fit.clone());
        fit
    }

    fn widths(&self) -> Vec<f64> {
        self.spec.space.params().iter().map(|p| p.width()).collect()
    }

    fn vbar(&self, idx: &[usize]) -> Vec<f64> {
        let budgets = self.spec.space.budgets();
        let mut sum = vec![0.0; budgets.len()];
        let mut cnt = vec![0usize; budgets.len()];
        for &i in idx {
            if let Some(v) = self.obs[i].y_var {
                let b = budgets
                    .iter()
                    .position(|&t| t == self.obs[i].tau)
                    .unwrap_or(0);
                sum[b] += v;
                cnt[b] += 1;
            }
        }
        sum.iter()
            .zip(&cnt)
            .map(|(s, &c)| if c > 0 { s / c as f64 } else { 0.0 })
            .collect()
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

/// The floor on total noise, relative to σ² (grown tenfold when a factorisation needs it).
const BASE_JITTER: f64 = 1e-8;
/// Fits see at most this many observations (evenly spaced among those modelled): the
/// marginal likelihood costs O(n³) per evaluation, and a few hundred points pin down d + 5
/// hyperparameters well.
pub const FIT_CAP: usize = 300;
const FIT_RANDOM_STARTS: usize = 3;
const PURPOSE_FIT: u64 = 0xF17;

/// The largest refit threshold ≤ n (0 if none): 5, 10, 15, 20, then every 10 % growth.
pub fn last_threshold(n: usize) -> usize {
    let mut t = 0;
    let mut next = 5;
    while next <= n {
        t = next;
        next = if next < 20 {
            next + 5
        } else {
            next + next.div_ceil(10)
        };
    }
    t
}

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
