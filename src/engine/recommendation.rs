//! The recommendation: θ*, what the model believes of it at τ_max, and (for BESD) the best gain
//! per cost available now, the value of one more experiment, which tells a user when to stop.
//! Both are functions of the history and the settings alone, hence cached by n.

use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

use super::criteria::{observed_thetas, thetas_where};
use super::strategies::{Acquisition, Recommends};
use super::{BestObserved, Engine, EngineError};
use crate::acquisition::recommend::{best_mean, Effort as RecommendEffort};
use crate::gp::posterior::Posterior;
use crate::seed::{engine_stream, Purpose};

/// Which rule chose θ* (the study's strategy and `recommend_from` decide it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum RecommendationRule {
    /// The argmax (argmin when minimising) of the posterior mean at τ_max over Θ (besd).
    PosteriorMeanArgmax,
    /// The best observed θ, with the model's belief there once it has one.
    BestObservedOnModel,
    /// The best observed θ and the mean of its replicates at τ_max, without a model.
    BestObservedMean,
    /// The argmax (argmin) of the posterior mean at τ_max over the θs run to at least half of
    /// τ_max (besd on checkpointed studies; docs/acquisition.md).
    PosteriorMeanArgmaxLongRuns,
}

impl From<Recommends> for RecommendationRule {
    fn from(r: Recommends) -> Self {
        match r {
            Recommends::ModelArgmax => RecommendationRule::PosteriorMeanArgmax,
            Recommends::BestObservedOnModel => RecommendationRule::BestObservedOnModel,
            Recommends::BestObservedMean => RecommendationRule::BestObservedMean,
            Recommends::ModelArgmaxLongRuns => RecommendationRule::PosteriorMeanArgmaxLongRuns,
        }
    }
}

/// The answer to `GET /recommendation`: θ* at τ_max, its posterior (or observed) mean, the rule
/// that chose it, and the stopping signal.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Recommendation {
    pub theta: Vec<f64>,
    pub rule: RecommendationRule,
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
    pub rule: RecommendationRule,
    pub mean: f64,
    pub std: Option<f64>,
    /// Observations the model holds.
    pub n: usize,
}

impl Engine {
    /// The recommended design computed afresh. It depends on the history and the settings
    /// alone (the model and the search's seed are functions of them), hence the cache by n.
    pub(super) fn design_now(&mut self) -> Result<RecommendedDesign, EngineError> {
        let tau_max = self.spec.space.tau_max() as f64;
        let recommends = self.behaviour().recommends;
        match recommends {
            Recommends::ModelArgmax | Recommends::ModelArgmaxLongRuns => {
                let model = self.model_now()?;
                let post = &model.post;
                let long = (recommends == Recommends::ModelArgmaxLongRuns)
                    .then(|| {
                        // The long runs: budgets of at least half of τ_max.
                        let long_runs = thetas_where(post, |tau| 2.0 * tau >= tau_max);
                        self.best_mean_of(post, long_runs)
                    })
                    .flatten();
                let (z, rule) = match long {
                    Some(z) => (z, RecommendationRule::PosteriorMeanArgmaxLongRuns),
                    None => {
                        let mut rng = engine_stream(
                            Purpose::Recommend,
                            &[self.spec.seed, self.obs.len() as u64],
                        );
                        let z = self.recommended_theta(post, &mut rng);
                        (z, RecommendationRule::PosteriorMeanArgmax)
                    }
                };
                let (mean, var) = post.mean_var(&z, tau_max);
                Ok(RecommendedDesign {
                    theta: self.spec.space.decode(&z),
                    rule,
                    mean,
                    std: Some(var.sqrt()),
                    n: post.n(),
                })
            }
            Recommends::BestObservedOnModel => {
                let b = self.best_observed().expect("observations exist");
                Ok(match self.model_now() {
                    Ok(m) => {
                        let z = self.spec.space.encode(&b.theta);
                        let (mean, var) = m.post.mean_var(&z, tau_max);
                        RecommendedDesign {
                            theta: b.theta,
                            rule: RecommendationRule::BestObservedOnModel,
                            mean,
                            std: Some(var.sqrt()),
                            n: m.post.n(),
                        }
                    }
                    Err(_) => RecommendedDesign {
                        theta: b.theta,
                        rule: RecommendationRule::BestObservedOnModel,
                        mean: b.y,
                        std: None,
                        n: 0,
                    },
                })
            }
            Recommends::BestObservedMean => {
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
                    rule: RecommendationRule::BestObservedMean,
                    mean: same.iter().sum::<f64>() / same.len() as f64,
                    std: None,
                    n: self.obs.len(),
                })
            }
        }
    }

    /// The best gain per cost available now (no pending trials): the value of one more
    /// experiment, cached per n.
    pub(super) fn best_gain_per_cost(&mut self) -> Result<f64, EngineError> {
        let n = self.obs.len();
        if let Some((at, g)) = self.gain {
            if at == n {
                return Ok(g);
            }
        }
        let model = self.model_now()?;
        let mut rng = engine_stream(Purpose::Gain, &[self.spec.seed, n as u64]);
        let (_, _, g) = self.best_by(Acquisition::GainPerCost, &model.post, &model, &mut rng);
        self.gain = Some((n, g));
        Ok(g)
    }

    /// argmax of sign·μ(θ, τ_max) over Θ by multi-start, starting from the observed θs too, in
    /// the model's coordinates (decode it for θ).
    pub(super) fn recommended_theta(
        &self,
        post: &Posterior,
        rng: &mut Xoshiro256PlusPlus,
    ) -> Vec<f64> {
        let (lo, hi) = self.bounds();
        let extra = observed_thetas(post);
        let effort = RecommendEffort {
            screen: self.settings.screen,
            starts: self.settings.starts,
        };
        let tm = self.spec.space.tau_max() as f64;
        let sign = self.spec.goal.sign();
        let z = best_mean(post, tm, sign, &lo, &hi, &extra, effort, rng).0;
        if self.spec.space.is_continuous() {
            return z;
        }
        // The peak of a mixed space's mean moved to valid values, or an observed θ (valid
        // already) where that is better: θ* is always a design the user can run.
        self.best_mean_of(post, std::iter::once(self.spec.space.snap(&z)).chain(extra))
            .expect("one candidate at least")
    }

    /// The candidate with the best mean at τ_max (the first of equals); `None` if there is none.
    fn best_mean_of(
        &self,
        post: &Posterior,
        candidates: impl IntoIterator<Item = Vec<f64>>,
    ) -> Option<Vec<f64>> {
        let tm = self.spec.space.tau_max() as f64;
        let sign = self.spec.goal.sign();
        candidates
            .into_iter()
            .map(|z| (sign * post.mean(&z, tm), z))
            .fold(None, |best: Option<(f64, Vec<f64>)>, c| match best {
                Some(b) if b.0 >= c.0 => Some(b),
                _ => Some(c),
            })
            .map(|(_, z)| z)
    }
}
