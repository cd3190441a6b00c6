//! The study engine: one per study, used by the server and by the experiment runner alike.
//! It holds the spec, the history and the model cache, and answers suggest / observe /
//! recommend / predict / acquisition / model as pure functions of those (and of the trials
//! passed to `suggest`).
//!
//! The model (DESIGN §3): the first `cap` observations (only those at τ_max for ei / lcb, whose
//! GP is on θ alone). Below the first refit threshold (n < 5) the hyperparameters sit at their
//! prior centres; from then on each threshold of n (5, 10, 15, 20, then every 10 %) gets one MAP
//! fit on the observations up to it, seeded from (seed, n), made once, handed out by
//! `take_new_fits` and accepted back by `restore_fit`; between thresholds observations are
//! appended to the Cholesky factor in O(n²), lazily, on the next request that needs the model.
//!
//! Suggestions: the initial design first (a Latin hypercube extended by further hypercubes while
//! results are awaited; not for hyperband, whose first rungs are hypercubes), then the strategy — besd, ei and lcb maximise their acquisition with the
//! pending trials and the earlier picks of the same call as kriging-believer fantasies;
//! hyperband and random follow the schedules of `acquisition::{hyperband, random}`, rebuilt from
//! the trials' tags. Randomness is seeded from (seed, n, trials.len()).

use std::collections::BTreeMap;

use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::acquisition::besd::{Besd, Budget};
use crate::acquisition::hyperband::{HbTrial, Hyperband};
use crate::acquisition::kg::Kg;
use crate::acquisition::random::RandomSearch;
use crate::acquisition::recommend::{best_mean, Effort as RecommendEffort};
use crate::acquisition::{ei, lcb};
use crate::design::{latin_hypercube, SpaceFilling};
use crate::gp::hyper::{self, FitData, Priors};
use crate::gp::kernel::{normalised_s, Hyper, Kernel};
use crate::gp::posterior::Posterior;
use crate::optimize::{maximize_screened, minimize, Settings as OptSettings};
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

/// A trial's state: the engine waits for those still to come (`is_to_come`).
pub use crate::trial::TrialStatus as TrialState;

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

/// θ* and what the model believes of it at τ_max.
#[derive(Debug, Clone, PartialEq)]
pub struct RecommendedDesign {
    pub theta: Vec<f64>,
    pub mean: f64,
    pub std: Option<f64>,
    /// Observations the model holds.
    pub n: usize,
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

/// How hard the engine searches; the defaults are chosen by measurement (BENCHMARKS.md).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Observations modelled at most (the first ones); the rest are stored, not modelled.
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

/// Observations the model holds at most (the first ones, in order); the rest are kept by the
/// store but not modelled. A setting of the engine, see [`Settings`].
pub const DEFAULT_CAP: usize = 5000;

#[derive(Debug, Clone)]
pub struct Engine {
    spec: StudySpec,
    obs: Vec<Observation>,
    /// Every fit known, by the n it was made at (made here or restored).
    fits: BTreeMap<usize, Fit>,
    /// Fits made since the last `take_new_fits`.
    new_fits: Vec<Fit>,
    settings: Settings,
    model: Option<Model>,
    /// The best gain per cost at (n): the value of one more experiment.
    gain: Option<(usize, f64)>,
    /// The recommended design at (n): every model request after a change asks for it.
    design: Option<(usize, RecommendedDesign)>,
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
        // Hyperband's first rungs are space-filling designs already.
        if self.spec.strategy == Strategy::Hyperband {
            return Ok(self.suggest_hyperband(count, trials));
        }
        if self.in_initial_phase(trials) {
            let next = next_init_index(trials);
            for k in next..next + count {
                out.push(self.initial_trial(k, Phase::Initial));
            }
            return Ok(out);
        }
        match self.spec.strategy {
            Strategy::Random => Ok(self.suggest_random(count, trials)),
            _ => self.suggest_model(count, trials),
        }
    }

    /// Model-based suggestions, one at a time, each entering the model as a fantasy (with the
    /// pending trials) before the next is chosen.
    fn suggest_model(
        &mut self,
        count: usize,
        trials: &[Trial],
    ) -> Result<Vec<Suggestion>, EngineError> {
        let single = self.single_fidelity();
        let model = match self.model_now() {
            Ok(m) => m.clone(),
            // ei / lcb before any observation at τ_max: keep filling space.
            Err(EngineError::NotReady) => {
                let next = next_init_index(trials);
                return Ok((next..next + count)
                    .map(|k| self.initial_trial(k, Phase::Model))
                    .collect());
            }
            Err(e) => return Err(e),
        };
        let tau_max = self.spec.space.tau_max();
        let mut post = model.post.clone();
        for t in trials.iter().filter(|t| t.state.is_to_come()) {
            if single && t.tau != tau_max {
                continue;
            }
            self.add_fantasy(&mut post, &model, &t.theta, t.tau);
        }
        let mut rng = seeded(&[
            self.spec.seed,
            self.obs.len() as u64,
            trials.len() as u64,
            PURPOSE_SUGGEST,
        ]);
        let mut out = Vec::with_capacity(count);
        for _ in 0..count {
            let (theta, tau, value) = match self.spec.strategy {
                Strategy::Ei => self.best_ei(&post, &mut rng),
                Strategy::Lcb => self.best_lcb(&post, &mut rng),
                _ => self.best_besd(&post, &model, &mut rng),
            };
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

    /// Hyperband's schedule, a pure function of the tagged trials and their scores.
    fn suggest_hyperband(&self, count: usize, trials: &[Trial]) -> Vec<Suggestion> {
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
    fn suggest_random(&self, count: usize, trials: &[Trial]) -> Vec<Suggestion> {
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

    /// Kriging believer: y = the current posterior mean, with the trial's noise λ + v̄(τ).
    fn add_fantasy(&self, post: &mut Posterior, model: &Model, theta: &[f64], tau: u64) {
        let y = post.mean(theta, tau as f64);
        post.append(theta, tau as f64, y, self.trial_noise(model, tau));
    }

    /// λ + v̄(τ): the noise of an experiment not yet run.
    fn trial_noise(&self, model: &Model, tau: u64) -> f64 {
        let b = self.spec.space.budget_index(tau).unwrap_or(0);
        model.hyper.noise_variance + model.vbar.get(b).copied().unwrap_or(0.0)
    }

    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (self.spec.space.lows(), self.spec.space.highs())
    }

    /// Distinct θs of the observations the model holds (first-seen order).
    fn observed_thetas(&self, post: &Posterior, upto: usize) -> Vec<Vec<f64>> {
        let mut seen = std::collections::HashSet::new();
        let mut out = Vec::new();
        for i in 0..upto.min(post.n()) {
            let t = post.theta(i);
            let key: Vec<u64> = t.iter().map(|v| v.to_bits()).collect();
            if seen.insert(key) {
                out.push(t.to_vec());
            }
        }
        out
    }

    fn best_ei(&self, post: &Posterior, rng: &mut Xoshiro256PlusPlus) -> (Vec<f64>, u64, f64) {
        let tau_max = self.spec.space.tau_max();
        let tm = tau_max as f64;
        let sign = self.spec.goal.sign();
        let observed = self.observed_thetas(post, post.n());
        let best = ei::incumbent(post, tm, sign, &observed);
        let (lo, hi) = self.bounds();
        let mut cands = latin_hypercube(self.settings.screen, &lo, &hi, rng);
        cands.extend(observed);
        let (theta, v) = maximize_screened(
            |x| ei::ei(post, x, tm, sign, best),
            |x| ei::ei_grad(post, x, tm, sign, best),
            &cands,
            self.settings.starts,
            &lo,
            &hi,
            OptSettings::default(),
        )
        .expect("candidates are never empty");
        (theta, tau_max, v)
    }

    fn best_lcb(&self, post: &Posterior, rng: &mut Xoshiro256PlusPlus) -> (Vec<f64>, u64, f64) {
        let tau_max = self.spec.space.tau_max();
        let tm = tau_max as f64;
        let sign = self.spec.goal.sign();
        let (lo, hi) = self.bounds();
        let mut cands = latin_hypercube(self.settings.screen, &lo, &hi, rng);
        cands.extend(self.observed_thetas(post, post.n()));
        let (theta, v) = maximize_screened(
            |x| lcb::lcb(post, x, tm, sign),
            |x| lcb::lcb_grad(post, x, tm, sign),
            &cands,
            self.settings.starts,
            &lo,
            &hi,
            OptSettings::default(),
        )
        .expect("candidates are never empty");
        // Reported in the user's frame: μ − κσ (minimise) or μ + κσ (maximise).
        (theta, tau_max, sign * v)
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
        let design = self.recommended_design()?;
        let best_gain_per_cost = match self.spec.strategy {
            Strategy::Besd => Some(self.best_gain_per_cost()?),
            _ => None,
        };
        Ok(Recommendation {
            theta: design.theta,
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

    /// The recommended design computed afresh. It depends on the history and the settings
    /// alone (the model and the search's seed are functions of them), hence the cache by n.
    fn design_now(&mut self) -> Result<RecommendedDesign, EngineError> {
        let tau_max = self.spec.space.tau_max() as f64;
        match self.spec.strategy {
            Strategy::Besd => {
                let model = self.model_now()?.clone();
                let mut rng = seeded(&[self.spec.seed, self.obs.len() as u64, PURPOSE_RECOMMEND]);
                let theta = self.recommended_theta(&model.post, &mut rng);
                let (mean, var) = model.post.mean_var(&theta, tau_max);
                Ok(RecommendedDesign {
                    theta,
                    mean,
                    std: Some(var.sqrt()),
                    n: model.post.n(),
                })
            }
            Strategy::Ei | Strategy::Lcb => {
                let b = self.best_observed().expect("observations exist");
                Ok(match self.model_now() {
                    Ok(m) => {
                        let (mean, var) = m.post.mean_var(&b.theta, tau_max);
                        let n = m.post.n();
                        RecommendedDesign {
                            theta: b.theta,
                            mean,
                            std: Some(var.sqrt()),
                            n,
                        }
                    }
                    Err(_) => RecommendedDesign {
                        theta: b.theta,
                        mean: b.y,
                        std: None,
                        n: 0,
                    },
                })
            }
            Strategy::Hyperband | Strategy::Random => {
                let b = self.best_observed().expect("observations exist");
                // The observed mean: replicates of the same θ and budget are averaged.
                let same: Vec<f64> = self
                    .obs
                    .iter()
                    .filter(|o| o.theta == b.theta && o.tau == b.tau)
                    .map(|o| o.y)
                    .collect();
                Ok(RecommendedDesign {
                    theta: b.theta,
                    mean: same.iter().sum::<f64>() / same.len() as f64,
                    std: None,
                    n: self.obs.len(),
                })
            }
        }
    }

    /// The best gain per cost available now (no pending trials): the value of one more
    /// experiment, cached per n.
    fn best_gain_per_cost(&mut self) -> Result<f64, EngineError> {
        let n = self.obs.len();
        if let Some((at, g)) = self.gain {
            if at == n {
                return Ok(g);
            }
        }
        let model = self.model_now()?.clone();
        let mut rng = seeded(&[self.spec.seed, n as u64, PURPOSE_GAIN]);
        let (_, _, g) = self.best_besd(&model.post, &model, &mut rng);
        self.gain = Some((n, g));
        Ok(g)
    }

    /// The budgets as the acquisition sees them: τ, cost and the noise of a new experiment.
    fn acq_budgets(&self, model: &Model, post: &Posterior) -> Vec<Budget> {
        let sp = &self.spec.space;
        sp.budgets()
            .iter()
            .zip(sp.costs())
            .map(|(&tau, &cost)| Budget {
                tau: tau as f64,
                cost,
                noise: self.trial_noise(model, tau).max(post.jitter()),
            })
            .collect()
    }

    /// Θ′ without the candidate: the observed and pending θs (all in `post`), the current
    /// recommendation, and the best L of a 2L-point Latin hypercube by posterior mean at τ_max.
    fn theta_prime(&self, post: &Posterior, rng: &mut Xoshiro256PlusPlus) -> Vec<Vec<f64>> {
        let (lo, hi) = self.bounds();
        let sign = self.spec.goal.sign();
        let tm = self.spec.space.tau_max() as f64;
        let l = self.settings.theta_prime;
        let mut pool: Vec<(f64, Vec<f64>)> = latin_hypercube(2 * l, &lo, &hi, rng)
            .into_iter()
            .map(|t| (sign * post.mean(&t, tm), t))
            .collect();
        pool.sort_by(|a, b| b.0.total_cmp(&a.0));
        let mut out = self.observed_thetas(post, post.n());
        out.push(self.recommended_theta(post, rng));
        out.extend(pool.into_iter().take(l).map(|(_, t)| t));
        out
    }

    /// θs screened by BESD: the setting up to n = 500, then shrinking as 1/n (at least 64), since
    /// each costs O(n²): a suggestion at n = 2000 stays within a few seconds.
    fn screen_count(&self, n: usize) -> usize {
        let s = self.settings.screen;
        if n <= SCREEN_FULL_UP_TO {
            s
        } else {
            (s * SCREEN_FULL_UP_TO / n).max(s.min(64))
        }
    }

    /// The best (θ, τ) by gain per cost: every budget screened on a Latin hypercube, the best pairs
    /// refined by L-BFGS-B with the analytic gradient.
    fn best_besd(
        &self,
        post: &Posterior,
        model: &Model,
        rng: &mut Xoshiro256PlusPlus,
    ) -> (Vec<f64>, u64, f64) {
        let prime = self.theta_prime(post, rng);
        let budgets = self.acq_budgets(model, post);
        let besd = Besd::new(post, self.spec.goal.sign(), &prime, true, budgets.clone());
        let (lo, hi) = self.bounds();
        let cands = latin_hypercube(self.screen_count(post.n()), &lo, &hi, rng);
        let lines = prime.len() + 1;
        let scores: Vec<Vec<f64>> = cands
            .par_chunks(SCREEN_BATCH)
            .map_init(
                || Kg::with_capacity(lines),
                |kg, chunk| {
                    besd.gis_batch(chunk, kg)
                        .into_iter()
                        .map(|g| {
                            g.iter()
                                .zip(&budgets)
                                .map(|(g, b)| g / b.cost)
                                .collect::<Vec<f64>>()
                        })
                        .collect::<Vec<_>>()
                },
            )
            .flatten()
            .collect();
        let mut pairs: Vec<(f64, usize, usize)> = scores
            .iter()
            .enumerate()
            .flat_map(|(i, s)| s.iter().enumerate().map(move |(b, v)| (*v, i, b)))
            .filter(|p| p.0.is_finite())
            .collect();
        pairs.sort_by(|a, b| b.0.total_cmp(&a.0).then((a.1, a.2).cmp(&(b.1, b.2))));
        let Some(&(v0, i0, b0)) = pairs.first() else {
            return (cands[0].clone(), budgets[0].tau as u64, 0.0);
        };
        let mut best = (cands[i0].clone(), b0, v0);
        let refined: Vec<(Vec<f64>, usize, f64)> = pairs
            .iter()
            .take(self.settings.starts)
            .collect::<Vec<_>>()
            .par_iter()
            .filter_map(|&&(_, i, b)| {
                let mut kg = Kg::with_capacity(lines);
                let cost = budgets[b].cost;
                minimize(
                    |x| {
                        let (g, grad) = besd.gis_grad(x, b, &mut kg);
                        (-g / cost, grad.into_iter().map(|d| -d / cost).collect())
                    },
                    std::slice::from_ref(&cands[i]),
                    &lo,
                    &hi,
                    OptSettings {
                        max_iterations: 30,
                        ..OptSettings::default()
                    },
                )
                .map(|m| (m.x, b, -m.value))
            })
            .collect();
        for r in refined {
            if r.2 > best.2 {
                best = r;
            }
        }
        (best.0, budgets[best.1].tau as u64, best.2)
    }

    /// The best y observed at τ_max (at any budget if none there yet).
    fn best_observed(&self) -> Option<BestObserved> {
        let tau_max = self.spec.space.tau_max();
        let sign = self.spec.goal.sign();
        let pick = |at_max: bool| {
            self.obs
                .iter()
                .filter(|o| !at_max || o.tau == tau_max)
                .max_by(|a, b| (sign * a.y).total_cmp(&(sign * b.y)))
        };
        pick(true).or_else(|| pick(false)).map(|o| BestObserved {
            theta: o.theta.clone(),
            tau: o.tau,
            y: o.y,
        })
    }

    /// argmax of sign·μ(θ, τ_max) over Θ by multi-start, starting from the observed θs too.
    fn recommended_theta(&self, post: &Posterior, rng: &mut Xoshiro256PlusPlus) -> Vec<f64> {
        let (lo, hi) = self.bounds();
        let extra = self.observed_thetas(post, post.n());
        let effort = RecommendEffort {
            screen: self.settings.screen,
            starts: self.settings.starts,
        };
        let tm = self.spec.space.tau_max() as f64;
        best_mean(
            post,
            tm,
            self.spec.goal.sign(),
            &lo,
            &hi,
            &extra,
            effort,
            rng,
        )
        .0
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

    /// The posterior mean of f alone, O(n) a point: for pictures over many points.
    pub fn predict_mean(&mut self, points: &[(Vec<f64>, u64)]) -> Result<Vec<f64>, EngineError> {
        self.check_points(points)?;
        let model = self.model_now()?;
        Ok(points
            .iter()
            .map(|(theta, tau)| model.post.mean(theta, *tau as f64))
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
        let model = self.model_now()?.clone();
        let post = &model.post;
        let (prime, own) = match discretization {
            Some(ds) => (ds.to_vec(), false),
            None => {
                let mut rng = seeded(&[self.spec.seed, self.obs.len() as u64, PURPOSE_ACQ]);
                (self.theta_prime(post, &mut rng), true)
            }
        };
        let budgets = self.acq_budgets(&model, post);
        let besd = Besd::new(post, self.spec.goal.sign(), &prime, own, budgets.clone());
        let mut kg = Kg::with_capacity(prime.len() + 1);
        let mut gis = Vec::with_capacity(points.len());
        let mut per_cost = Vec::with_capacity(points.len());
        for (theta, tau) in points {
            let b = self.spec.space.budget_index(*tau)?;
            let g = besd.gis_all(theta, &mut kg)[b];
            gis.push(g);
            per_cost.push(g / budgets[b].cost);
        }
        Ok((gis, per_cost))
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
            .take(self.settings.cap)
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
/// Random starts besides the prior centre; the two runs go in parallel on two cores.
pub const FIT_RANDOM_STARTS: usize = 1;
const PURPOSE_FIT: u64 = 0xF17;
/// θs screened together (their solves share passes over the Cholesky factor).
const SCREEN_BATCH: usize = 8;
const SCREEN_FULL_UP_TO: usize = 500;
const PURPOSE_SUGGEST: u64 = 0x5E6;
const PURPOSE_RECOMMEND: u64 = 0x4EC;
const PURPOSE_GAIN: u64 = 0x6A1;
const PURPOSE_ACQ: u64 = 0xAC9;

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

/// The next unit of the space-filling design: one past the highest handed out.
fn next_init_index(trials: &[Trial]) -> usize {
    trials
        .iter()
        .filter_map(|t| t.tag.as_deref().and_then(parse_init_tag))
        .map(|k| k + 1)
        .max()
        .unwrap_or(0)
}

/// Point `k` of the initial space-filling design: the first `initial_design` points are one
/// Latin hypercube, later ones (while results are awaited) further hypercubes of that size.
fn design_point(spec: &StudySpec, k: usize) -> Vec<f64> {
    let sp = &spec.space;
    SpaceFilling::new(&sp.lows(), &sp.highs(), spec.initial_design, spec.seed).point(k)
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
    use rand::Rng;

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
        trials.extend(more.iter().map(|s| trial(s, TrialState::Abandoned)));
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

    /// A study with observations from a smooth two-fidelity function (seeded).
    fn filled(strategy: Strategy, n: usize) -> Engine {
        let mut e = Engine::new(spec(strategy, false)).with_settings(small());
        feed(&mut e, n, 3);
        e
    }

    fn small() -> Settings {
        Settings {
            theta_prime: 30,
            screen: 60,
            starts: 2,
            ..Settings::default()
        }
    }

    fn feed(e: &mut Engine, n: usize, seed: u64) {
        let mut rng = seeded(&[seed]);
        for i in 0..n {
            let theta = vec![rng.random::<f64>(), 2.0 * rng.random::<f64>()];
            let tau = [10, 30, 100][i % 3];
            let y = (3.0 * theta[0]).sin()
                + 0.3 * theta[1]
                + tau as f64 / 200.0
                + 0.01 * rng.random::<f64>();
            let y_var = (i % 4 == 0).then_some(0.001);
            e.observe(Observation {
                theta,
                tau,
                y,
                y_var,
                tag: None,
            })
            .unwrap();
        }
    }

    /// The posterior recomputed from the published snapshot and the history, by a dense solve
    /// written from DESIGN §3 alone, equals what the engine predicts.
    #[test]
    fn model_snapshot_recomputes_the_predictions() {
        for n in [3, 12, 23] {
            let mut e = filled(Strategy::Besd, n);
            let m = e.model().unwrap();
            assert_eq!(m.n, n);
            let s = m.tau_covariance;
            let phi = |tau: u64| [1.0, tau as f64 / m.tau_scale];
            let q = |a: [f64; 2], b: [f64; 2]| {
                a[0] * (s[0][0] * b[0] + s[0][1] * b[1]) + a[1] * (s[1][0] * b[0] + s[1][1] * b[1])
            };
            let k = |x: &[f64], tx: u64, y: &[f64], ty: u64| {
                let r2: f64 = x
                    .iter()
                    .zip(y)
                    .zip(&m.length_scales)
                    .map(|((a, b), l)| ((a - b) / l).powi(2))
                    .sum();
                let r = r2.sqrt();
                let m52 = (1.0 + 5f64.sqrt() * r + 5.0 * r2 / 3.0) * (-(5f64.sqrt()) * r).exp();
                m.signal_variance * m52 * q(phi(tx), phi(ty))
            };
            let obs = &e.obs.clone();
            let gram = nalgebra::DMatrix::from_fn(n, n, |i, j| {
                let (a, b) = (&obs[i], &obs[j]);
                k(&a.theta, a.tau, &b.theta, b.tau)
                    + if i == j {
                        (m.noise_variance + a.y_var.unwrap_or(0.0)).max(m.jitter)
                    } else {
                        0.0
                    }
            });
            let r = nalgebra::DVector::from_iterator(n, obs.iter().map(|o| o.y - m.prior_mean));
            let lu = gram.lu();
            let w = lu.solve(&r).unwrap();
            let points = vec![
                (vec![0.2, 1.7], 100),
                (vec![0.9, 0.1], 10),
                (vec![0.5, 1.0], 30),
            ];
            let (mean, var) = e.predict(&points).unwrap();
            let mean_only = e.predict_mean(&points).unwrap();
            for (i, (p, (pm, pv))) in points.iter().zip(mean.iter().zip(&var)).enumerate() {
                let kx =
                    nalgebra::DVector::from_fn(n, |i, _| k(&obs[i].theta, obs[i].tau, &p.0, p.1));
                let dm = m.prior_mean + kx.dot(&w);
                let dv = k(&p.0, p.1, &p.0, p.1) - kx.dot(&lu.solve(&kx).unwrap());
                for got in [*pm, mean_only[i]] {
                    assert!(
                        (got - dm).abs() < 1e-8 * (1.0 + dm.abs()),
                        "n {n}: {got} vs {dm}"
                    );
                }
                assert!((pv - dv).abs() < 1e-8, "n {n}: {pv} vs {dv}");
            }
        }
    }

    #[test]
    fn refits_happen_at_thresholds_only() {
        assert_eq!(
            (1..=40)
                .map(last_threshold)
                .collect::<std::collections::BTreeSet<_>>(),
            [0, 5, 10, 15, 20, 22, 25, 28, 31, 35, 39]
                .into_iter()
                .collect()
        );
        let mut e = filled(Strategy::Besd, 4);
        e.model().unwrap();
        assert!(e.take_new_fits().is_empty());
        feed(&mut e, 8, 5); // n = 12: threshold 10
        e.model().unwrap();
        let fits = e.take_new_fits();
        assert_eq!(fits.iter().map(|f| f.n).collect::<Vec<_>>(), vec![10]);
        feed(&mut e, 2, 6); // n = 14: same fit, appended
        e.model().unwrap();
        assert!(e.take_new_fits().is_empty());
        assert_eq!(e.model().unwrap().n, 14);
    }

    #[test]
    fn a_restarted_engine_answers_exactly_the_same() {
        for strategy in [Strategy::Besd, Strategy::Ei, Strategy::Lcb] {
            let mut a = filled(strategy, 26);
            let trials: Vec<Trial> = (0..12)
                .map(|i| Trial {
                    theta: a.obs[i].theta.clone(),
                    tau: a.obs[i].tau,
                    tag: Some(format!("init:{i}")),
                    state: TrialState::Complete,
                })
                .collect();
            let sa = a.suggest(2, &trials).unwrap();
            let ra = a.recommend().unwrap();
            let fits = a.take_new_fits();
            assert!(!fits.is_empty());
            // Persisted as JSON and read back, as the server does.
            let json: Vec<String> = fits
                .iter()
                .map(|f| serde_json::to_string(f).unwrap())
                .collect();
            let mut b = Engine::new(a.spec.clone()).with_settings(small());
            for o in &a.obs {
                b.observe(o.clone()).unwrap();
            }
            for j in &json {
                b.restore_fit(serde_json::from_str(j).unwrap());
            }
            assert_eq!(b.suggest(2, &trials).unwrap(), sa, "{strategy:?}");
            assert_eq!(b.recommend().unwrap(), ra, "{strategy:?}");
            assert!(
                b.take_new_fits().is_empty(),
                "restored fits are reused, not redone"
            );
            assert_eq!(b.model().unwrap(), a.model().unwrap());
        }
    }

    #[test]
    fn concurrent_suggestions_differ_and_pending_trials_repel() {
        for strategy in [Strategy::Besd, Strategy::Ei, Strategy::Lcb] {
            let mut e = filled(strategy, 24);
            let trials: Vec<Trial> = Vec::new();
            let batch = e.suggest(4, &trials).unwrap();
            assert!(batch
                .iter()
                .all(|s| s.phase == Phase::Model && s.acquisition.is_some()));
            for i in 0..4 {
                for j in 0..i {
                    assert_ne!(
                        (&batch[i].theta, batch[i].tau),
                        (&batch[j].theta, batch[j].tau),
                        "{strategy:?}"
                    );
                }
            }
            // The same first trial handed out as pending: the next suggestion moves on.
            let pending = vec![trial(&batch[0], TrialState::Pending)];
            let next = e.suggest(1, &pending).unwrap();
            assert_ne!(
                (&next[0].theta, next[0].tau),
                (&batch[0].theta, batch[0].tau)
            );
        }
    }

    #[test]
    fn acquisition_with_a_discretization_uses_exactly_it() {
        let mut e = filled(Strategy::Besd, 15);
        let pts = vec![(vec![0.3, 0.4], 10), (vec![0.3, 0.4], 100)];
        let disc = vec![vec![0.1, 0.1], vec![0.9, 1.9]];
        let (gis, per_cost) = e.acquisition(&pts, Some(&disc)).unwrap();
        assert!(gis.iter().all(|g| *g >= 0.0));
        assert!((per_cost[0] - gis[0] / 10.0).abs() < 1e-15);
        assert!((per_cost[1] - gis[1] / 100.0).abs() < 1e-15);
        // One line in Θ′: nothing to gain.
        let (gis, _) = e.acquisition(&pts, Some(&disc[..1])).unwrap();
        assert_eq!(gis, vec![0.0, 0.0]);
        assert!(e.acquisition(&[(vec![0.3], 10)], None).is_err());
    }

    #[test]
    fn recommendations_follow_the_strategy() {
        let mut e = filled(Strategy::Besd, 20);
        let r = e.recommend().unwrap();
        assert_eq!(r.tau, 100);
        assert!(r.std.is_some() && r.best_gain_per_cost.is_some_and(|g| g >= 0.0));
        // The model's own argmin: no observed θ has a lower mean at τ_max.
        let pts: Vec<(Vec<f64>, u64)> = e.obs.iter().map(|o| (o.theta.clone(), 100)).collect();
        let (means, _) = e.predict(&pts).unwrap();
        assert!(means.iter().all(|m| *m >= r.mean - 1e-9));
        let mut h = filled(Strategy::Random, 20);
        let r = h.recommend().unwrap();
        let bo = r.best_observed.clone().unwrap();
        assert_eq!((r.theta, r.mean, r.std), (bo.theta, bo.y, None));
        assert_eq!(bo.tau, 100);
    }

    #[test]
    fn hyperband_runs_its_schedule_over_the_tagged_trials() {
        let mut e = Engine::new(spec(Strategy::Hyperband, false));
        let rung0 = e.suggest(81, &[]).unwrap();
        assert!(rung0
            .iter()
            .all(|s| s.tau == 10 && s.tag.as_deref().unwrap().starts_with("hb:0:0:")));
        let mut trials = Vec::new();
        for s in &rung0 {
            let y = s.theta[0] + s.theta[1];
            e.observe(Observation {
                theta: s.theta.clone(),
                tau: s.tau,
                y,
                y_var: None,
                tag: s.tag.clone(),
            })
            .unwrap();
            trials.push(trial(s, TrialState::Complete));
        }
        // Minimise: the 27 promoted are the 27 smallest θ₀ + θ₁, now at the middle budget.
        let rung1 = e.suggest(27, &trials).unwrap();
        assert!(rung1.iter().all(|s| s.tau == 30));
        let mut sums: Vec<f64> = rung0.iter().map(|s| s.theta[0] + s.theta[1]).collect();
        sums.sort_by(f64::total_cmp);
        for s in &rung1 {
            assert!(s.theta[0] + s.theta[1] <= sums[26] + 1e-12);
        }
        let r = e.recommend().unwrap();
        assert_eq!(r.mean, sums[0]);
        assert_eq!(r.std, None);
    }

    #[test]
    fn the_model_holds_at_most_cap_observations() {
        let settings = Settings { cap: 10, ..small() };
        let mut e = Engine::new(spec(Strategy::Besd, false)).with_settings(settings);
        feed(&mut e, 10, 3);
        let before = e.predict(&[(vec![0.4, 1.1], 100)]).unwrap();
        feed(&mut e, 5, 4);
        assert_eq!(e.n(), 15);
        assert_eq!(e.model().unwrap().n, 10);
        assert_eq!(e.predict(&[(vec![0.4, 1.1], 100)]).unwrap(), before);
    }

    /// Degenerate histories (one θ over and over, constant y, y_var = 0, huge |y|) still give
    /// finite answers everywhere: no NaN and no failed factorisation reaches a caller.
    #[test]
    fn degenerate_histories_give_finite_answers() {
        for (y0, spread) in [(3.0, 0.0), (1e12, 0.0), (-1e12, 1e9), (0.0, 1e-300)] {
            let mut e = Engine::new(spec(Strategy::Besd, false)).with_settings(small());
            for i in 0..12 {
                e.observe(Observation {
                    theta: vec![0.5, 1.0],
                    tau: [10, 30, 100][i % 3],
                    y: y0 + spread * (i as f64),
                    y_var: Some(0.0),
                    tag: None,
                })
                .unwrap();
            }
            let m = e.model().unwrap();
            assert!(
                m.signal_variance.is_finite() && m.signal_variance > 0.0,
                "{m:?}"
            );
            let s = e.suggest(2, &[]).unwrap();
            assert!(
                s.iter().all(|s| s.acquisition.is_some_and(f64::is_finite)),
                "{s:?}"
            );
            let r = e.recommend().unwrap();
            assert!(
                r.mean.is_finite() && r.std.is_some_and(f64::is_finite),
                "{r:?}"
            );
            let (mean, var) = e.predict(&[(vec![0.1, 0.2], 10)]).unwrap();
            assert!(mean[0].is_finite() && var[0].is_finite() && var[0] >= 0.0);
        }
    }
}
