//! The acquisition criteria the search maximises: BESD's gain in score per unit cost (the
//! knowledge gradient of `acquisition::kg` over Θ′, at every budget), and the single-fidelity
//! baselines EI and LCB at τ_max. Each says how to score a batch of θs and how to differentiate
//! at one budget; `search::maximise` does the rest for all three.

use rand_xoshiro::Xoshiro256PlusPlus;

use super::model_cache::Model;
use super::search::{maximise, Criterion};
use super::strategies::Acquisition;
use super::{Engine, EngineError};
use crate::acquisition::besd::{Besd, Budget};
use crate::acquisition::kg::Kg;
use crate::acquisition::{ei, lcb};
use crate::design::latin_hypercube;
use crate::gp::posterior::Posterior;
use crate::optimize::Settings as OptSettings;
use crate::seed::{engine_stream, Purpose};

/// BESD screens its setting up to this n, then fewer θs (see `screen_count`), and refines
/// with fewer iterations (see `refine_iterations`).
const SCREEN_FULL_UP_TO: usize = 500;
/// L-BFGS-B iterations of one BESD refinement up to that n.
const REFINE_ITERATIONS: usize = 30;

/// GiS(θ, τ) / cost(τ) over a fixed Θ′, one arm per budget.
struct GainPerCost<'a> {
    besd: Besd<'a>,
    budgets: Vec<Budget>,
    /// Lines of the knowledge gradient: Θ′ and the candidate's own θ.
    lines: usize,
    /// See `refine_iterations`.
    iterations: usize,
}

impl Criterion for GainPerCost<'_> {
    type Scratch = Kg;

    fn scratch(&self) -> Kg {
        Kg::with_capacity(self.lines)
    }

    fn screen(&self, batch: &[Vec<f64>], kg: &mut Kg) -> Vec<Vec<f64>> {
        self.besd
            .gis_batch(batch, kg)
            .into_iter()
            .map(|g| {
                g.iter()
                    .zip(&self.budgets)
                    .map(|(g, b)| g / b.cost)
                    .collect()
            })
            .collect()
    }

    fn value_grad(&self, theta: &[f64], arm: usize, kg: &mut Kg) -> (f64, Vec<f64>) {
        let cost = self.budgets[arm].cost;
        let (g, grad) = self.besd.gis_grad(theta, arm, kg);
        (g / cost, grad.into_iter().map(|d| d / cost).collect())
    }

    /// Each evaluation costs O(n²) and the screened starts are already good.
    fn refine_settings(&self) -> OptSettings {
        OptSettings {
            max_iterations: self.iterations,
            ..OptSettings::default()
        }
    }
}

/// Expected improvement at τ_max over the incumbent `best` (signed frame).
struct Ei<'a> {
    post: &'a Posterior,
    tau_max: f64,
    sign: f64,
    best: f64,
}

impl Criterion for Ei<'_> {
    type Scratch = ();

    fn scratch(&self) {}

    fn screen(&self, batch: &[Vec<f64>], _: &mut ()) -> Vec<Vec<f64>> {
        batch
            .iter()
            .map(|x| vec![ei::ei(self.post, x, self.tau_max, self.sign, self.best)])
            .collect()
    }

    fn value_grad(&self, theta: &[f64], _: usize, _: &mut ()) -> (f64, Vec<f64>) {
        ei::ei_grad(self.post, theta, self.tau_max, self.sign, self.best)
    }
}

/// sign·μ + κσ at τ_max: the lower confidence bound, maximised in the signed frame.
struct Lcb<'a> {
    post: &'a Posterior,
    tau_max: f64,
    sign: f64,
}

impl Criterion for Lcb<'_> {
    type Scratch = ();

    fn scratch(&self) {}

    fn screen(&self, batch: &[Vec<f64>], _: &mut ()) -> Vec<Vec<f64>> {
        batch
            .iter()
            .map(|x| vec![lcb::lcb(self.post, x, self.tau_max, self.sign)])
            .collect()
    }

    fn value_grad(&self, theta: &[f64], _: usize, _: &mut ()) -> (f64, Vec<f64>) {
        lcb::lcb_grad(self.post, theta, self.tau_max, self.sign)
    }
}

impl Engine {
    /// The best (θ, τ) by `acquisition` on `post`, and its value as reported to the user. The
    /// search runs in the model's coordinates over snapped candidates; θ comes back decoded.
    pub(super) fn best_by(
        &self,
        acquisition: Acquisition,
        post: &Posterior,
        model: &Model,
        rng: &mut Xoshiro256PlusPlus,
    ) -> (Vec<f64>, u64, f64) {
        let (lo, hi) = self.bounds();
        let discrete = self.spec.space.model_discrete();
        let sp = &self.spec.space;
        let starts = self.settings.starts;
        let sign = self.spec.goal.sign();
        let tau_max = self.spec.space.tau_max();
        let tm = tau_max as f64;
        // The trials still to come and the earlier picks of this call: the fantasies.
        let fantasies = model.post.n()..post.n();
        let taken_at = |arm_of: &dyn Fn(f64) -> Option<usize>| -> Vec<(Vec<f64>, usize)> {
            fantasies
                .clone()
                .filter_map(|i| arm_of(post.tau(i)).map(|a| (post.theta(i).to_vec(), a)))
                .collect()
        };
        match acquisition {
            Acquisition::GainPerCost => {
                let prime = self.theta_prime(post, rng);
                let budgets = self.acq_budgets(model, post);
                let criterion = GainPerCost {
                    besd: Besd::new(post, sign, &prime, true, budgets.clone()),
                    lines: prime.len() + 1,
                    iterations: refine_iterations(post.n()),
                    budgets,
                };
                let cands = latin_hypercube(self.screen_count(post.n()), &lo, &hi, rng);
                let cands = sp.candidates(cands);
                let taken = taken_at(&|tau| criterion.budgets.iter().position(|b| b.tau == tau));
                let best = maximise(&criterion, &cands, starts, &lo, &hi, &discrete, &taken);
                let tau = criterion.budgets[best.arm].tau as u64;
                (sp.decode(&best.theta), tau, best.value)
            }
            Acquisition::Ei => {
                let observed = observed_thetas(post);
                let best = ei::incumbent(post, tm, sign, &observed);
                let criterion = Ei {
                    post,
                    tau_max: tm,
                    sign,
                    best,
                };
                let mut cands = sp.candidates(latin_hypercube(self.settings.screen, &lo, &hi, rng));
                cands.extend(observed);
                let taken = taken_at(&|tau| (tau == tm).then_some(0));
                let best = maximise(&criterion, &cands, starts, &lo, &hi, &discrete, &taken);
                (sp.decode(&best.theta), tau_max, best.value)
            }
            Acquisition::Lcb => {
                let criterion = Lcb {
                    post,
                    tau_max: tm,
                    sign,
                };
                let mut cands = sp.candidates(latin_hypercube(self.settings.screen, &lo, &hi, rng));
                cands.extend(observed_thetas(post));
                let taken = taken_at(&|tau| (tau == tm).then_some(0));
                let best = maximise(&criterion, &cands, starts, &lo, &hi, &discrete, &taken);
                // Reported in the user's frame: μ − κσ (minimise) or μ + κσ (maximise).
                (sp.decode(&best.theta), tau_max, sign * best.value)
            }
        }
    }

    /// GiS and GiS per cost of each point; with a discretization, exactly that Θ′, else the
    /// engine's own (seeded for pictures).
    pub(super) fn gain_at(
        &self,
        model: &Model,
        points: &[(Vec<f64>, u64)],
        discretization: Option<&[Vec<f64>]>,
    ) -> Result<(Vec<f64>, Vec<f64>), EngineError> {
        let post = &model.post;
        let sp = &self.spec.space;
        let (prime, own) = match discretization {
            Some(ds) => (ds.iter().map(|t| sp.encode(t)).collect(), false),
            None => {
                let mut rng = engine_stream(
                    Purpose::Acquisition,
                    &[self.spec.seed, self.obs.len() as u64],
                );
                (self.theta_prime(post, &mut rng), true)
            }
        };
        let budgets = self.acq_budgets(model, post);
        let besd = Besd::new(post, self.spec.goal.sign(), &prime, own, budgets.clone());
        let mut kg = Kg::with_capacity(prime.len() + 1);
        let mut gis = Vec::with_capacity(points.len());
        let mut per_cost = Vec::with_capacity(points.len());
        for (theta, tau) in points {
            let b = self.spec.space.budget_index(*tau)?;
            let g = besd.gis_all(&sp.encode(theta), &mut kg)[b];
            gis.push(g);
            per_cost.push(g / budgets[b].cost);
        }
        Ok((gis, per_cost))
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
        let pool = self
            .spec
            .space
            .candidates(latin_hypercube(2 * l, &lo, &hi, rng));
        let mut pool: Vec<(f64, Vec<f64>)> = pool
            .into_iter()
            .map(|t| (sign * post.mean(&t, tm), t))
            .collect();
        pool.sort_by(|a, b| b.0.total_cmp(&a.0));
        let mut out = observed_thetas(post);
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
}

/// BESD's refinement iterations: 30 up to n = 500, then shrinking as 1/n (at least 8). Each
/// iteration costs a few passes over the O(n²) factor; since refinement moves at every scale
/// it uses them, and at n = 5,000 thirty of them would take most of a suggestion's seconds.
fn refine_iterations(n: usize) -> usize {
    if n <= SCREEN_FULL_UP_TO {
        REFINE_ITERATIONS
    } else {
        (REFINE_ITERATIONS * SCREEN_FULL_UP_TO / n).max(8)
    }
}

/// Distinct θs of the points `post` holds, observed or fantasised (first-seen order).
pub(super) fn observed_thetas(post: &Posterior) -> Vec<Vec<f64>> {
    thetas_where(post, |_| true)
}

/// Distinct θs of the points `post` holds at the budgets `keep` takes (first-seen order).
pub(super) fn thetas_where(post: &Posterior, keep: impl Fn(f64) -> bool) -> Vec<Vec<f64>> {
    let mut seen = std::collections::HashSet::new();
    let mut out = Vec::new();
    for i in (0..post.n()).filter(|&i| keep(post.tau(i))) {
        let t = post.theta(i);
        let key: Vec<u64> = t.iter().map(|v| v.to_bits()).collect();
        if seen.insert(key) {
            out.push(t.to_vec());
        }
    }
    out
}
