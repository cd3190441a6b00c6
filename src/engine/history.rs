//! The history Hⁿ: every observation in arrival order, the subset the model holds, and the
//! best result observed.

use serde::{Deserialize, Serialize};

use super::{subsample, Engine};
use crate::gp::hyper::FitData;
use crate::seed::{engine_stream, Purpose};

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

/// The best result observed (at τ_max if any): what a model-free strategy recommends, and
/// what every recommendation reports next to the model's own choice.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BestObserved {
    pub theta: Vec<f64>,
    pub tau: u64,
    pub y: f64,
}

/// The modelled subset at some n: which observations, and the epoch they were chosen at.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Modelled {
    /// Observations up to this eligible count were thinned once; the ones after it are all
    /// kept (0 below the cap: nothing thinned). The model is rebuilt when it changes.
    pub epoch: usize,
    /// Indices into the history, the thinned part first (in order), then every later one.
    pub idx: Vec<usize>,
}

impl Engine {
    /// Indices of the observations the model may hold: all of them (only those at τ_max for
    /// ei / lcb, whose GP is on θ alone), in arrival order.
    pub(super) fn eligible(&self) -> Vec<usize> {
        let tau_max = self.spec.space.tau_max();
        let single = self.behaviour().single_fidelity;
        (0..self.obs.len())
            .filter(|&i| !single || self.obs[i].tau == tau_max)
            .collect()
    }

    /// The modelled subset once the first `m` of `eligible` have arrived. Up to the cap: all
    /// of them. Beyond it the model never freezes: at each epoch (the cap, then every
    /// cap/5 further observations) everything so far is thinned to cap − cap/5 points (the
    /// newest half of that kept whole, the older part a seeded budget-stratified sample that
    /// always holds the best observed), and every observation after the epoch is added as it
    /// comes. So the model holds at most `cap`, takes in every new result, is rebuilt once
    /// an epoch, and the subset is a function of the history and the seed alone.
    pub(super) fn modelled_at(&self, eligible: &[usize], m: usize) -> Modelled {
        let cap = self.settings.cap;
        let m = m.min(eligible.len());
        if m <= cap {
            return Modelled {
                epoch: 0,
                idx: eligible[..m].to_vec(),
            };
        }
        let block = (cap / 5).max(1);
        let epoch = cap + (m - cap) / block * block;
        let mut idx = self.thinned(&eligible[..epoch], cap - block);
        idx.extend_from_slice(&eligible[epoch..m]);
        Modelled { epoch, idx }
    }

    /// `k` of `prefix`: its newest k/2 whole, the rest a budget-stratified sample of the older
    /// part that includes the best observed among them (in history order).
    fn thinned(&self, prefix: &[usize], k: usize) -> Vec<usize> {
        if k == 0 {
            return Vec::new();
        }
        let (older, newest) = prefix.split_at(prefix.len() - k / 2);
        let best = self.best_among(older);
        let pool: Vec<usize> = older.iter().copied().filter(|&i| Some(i) != best).collect();
        let budgets = self.spec.space.budgets();
        let mut rng = engine_stream(
            Purpose::Subsample,
            &[self.spec.seed, prefix.len() as u64, k as u64],
        );
        let mut out = subsample::stratified(
            &pool,
            k - k / 2 - usize::from(best.is_some()),
            budgets.len(),
            |i| self.budget_of(i),
            &mut rng,
        );
        out.extend(best);
        out.sort_unstable();
        out.extend_from_slice(newest);
        out
    }

    /// The index of `obs[i].tau` among the budgets.
    pub(super) fn budget_of(&self, i: usize) -> usize {
        self.spec
            .space
            .budgets()
            .iter()
            .position(|&t| t == self.obs[i].tau)
            .unwrap_or(0)
    }

    /// The observations `idx` as a MAP fit reads them.
    pub(super) fn fit_data(&self, idx: &[usize]) -> FitData {
        let mut d = FitData::default();
        for &i in idx {
            let o = &self.obs[i];
            d.thetas.push(self.spec.space.encode(&o.theta));
            d.taus.push(o.tau as f64);
            d.y.push(o.y);
            d.v.push(o.y_var.unwrap_or(0.0));
            d.posted.push(o.y_var.is_some());
        }
        d
    }

    /// v̄(τ) per budget over the observations `idx`: the mean posted y_var there, 0 if none.
    pub(super) fn vbar(&self, idx: &[usize]) -> Vec<f64> {
        let budgets = self.spec.space.budgets();
        let mut sum = vec![0.0; budgets.len()];
        let mut cnt = vec![0usize; budgets.len()];
        for &i in idx {
            if let Some(v) = self.obs[i].y_var {
                let b = self.budget_of(i);
                sum[b] += v;
                cnt[b] += 1;
            }
        }
        sum.iter()
            .zip(&cnt)
            .map(|(s, &c)| if c > 0 { s / c as f64 } else { 0.0 })
            .collect()
    }

    /// The best y observed at τ_max (at any budget if none there yet).
    pub(super) fn best_observed(&self) -> Option<BestObserved> {
        let all: Vec<usize> = (0..self.obs.len()).collect();
        self.best_among(&all).map(|i| {
            let o = &self.obs[i];
            BestObserved {
                theta: o.theta.clone(),
                tau: o.tau,
                y: o.y,
            }
        })
    }

    /// The index of the best y among `idx` at τ_max (at any budget if none there).
    fn best_among(&self, idx: &[usize]) -> Option<usize> {
        let tau_max = self.spec.space.tau_max();
        let sign = self.spec.goal.sign();
        let pick = |at_max: bool| {
            idx.iter()
                .copied()
                .filter(|&i| !at_max || self.obs[i].tau == tau_max)
                .max_by(|&a, &b| (sign * self.obs[a].y).total_cmp(&(sign * self.obs[b].y)))
        };
        pick(true).or_else(|| pick(false))
    }
}
