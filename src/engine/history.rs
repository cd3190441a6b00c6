//! The history Hⁿ: every observation in arrival order, the subset the model holds, and the
//! best result observed.

use serde::{Deserialize, Serialize};

use super::Engine;
use crate::gp::hyper::FitData;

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

impl Engine {
    /// Indices of the modelled observations: the first `cap` (at τ_max only for ei / lcb).
    pub(super) fn modelled(&self) -> Vec<usize> {
        let tau_max = self.spec.space.tau_max();
        let single = self.behaviour().single_fidelity;
        (0..self.obs.len())
            .filter(|&i| !single || self.obs[i].tau == tau_max)
            .take(self.settings.cap)
            .collect()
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

    /// The best y observed at τ_max (at any budget if none there yet).
    pub(super) fn best_observed(&self) -> Option<BestObserved> {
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
}
