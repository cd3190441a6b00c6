//! Fantasies (the kriging believer): a trial handed out but not yet answered enters the model
//! as if it had returned the current posterior mean, with the noise an experiment there would
//! have. Its variance then shrinks, so the next pick goes elsewhere. Fantasies are appended to
//! a copy of the posterior whose Cholesky factor shares the model's rows: only the fantasised
//! rows are new memory.

use super::model_cache::Model;
use super::{Engine, Trial};
use crate::gp::posterior::Posterior;

impl Engine {
    /// The model's posterior with the pending trials as fantasies (only those at τ_max when
    /// the GP is on θ alone).
    pub(super) fn with_pending(&self, model: &Model, trials: &[Trial]) -> Posterior {
        let single = self.behaviour().single_fidelity;
        let tau_max = self.spec.space.tau_max();
        let mut post = model.post.clone();
        for t in trials.iter().filter(|t| t.state.is_to_come()) {
            if single && t.tau != tau_max {
                continue;
            }
            self.add_fantasy(&mut post, model, &t.theta, t.tau);
        }
        post
    }

    /// Kriging believer: y = the current posterior mean, with the trial's noise λ + v̄(τ).
    pub(super) fn add_fantasy(&self, post: &mut Posterior, model: &Model, theta: &[f64], tau: u64) {
        let z = self.spec.space.encode(theta);
        let y = post.mean(&z, tau as f64);
        post.append(&z, tau as f64, y, self.trial_noise(model, tau));
    }

    /// λ + v̄(τ): the noise of an experiment not yet run.
    pub(super) fn trial_noise(&self, model: &Model, tau: u64) -> f64 {
        let b = self.spec.space.budget_index(tau).unwrap_or(0);
        model.hyper.noise_variance + model.vbar.get(b).copied().unwrap_or(0.0)
    }
}
