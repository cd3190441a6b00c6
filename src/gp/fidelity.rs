//! The budget feature g(τ) in φ(τ) = (1, g(τ)) or (1, g(τ), g(τ)²), and the study's choice.
//!
//! - `linear` (the paper's): g(τ) = τ/τ_max;
//! - `power`: g(τ) = (τ/τ_max)^β with β learned. β = 1 is the linear kernel; β < 0 expresses a
//!   budget effect that flattens out with τ, as learning curves do (30/τ is β = −1), β near 0 one
//!   that is linear in ln τ;
//! - `quadratic`: φ(τ) = (1, g, g²) with g = τ/τ_max and a full 3 × 3 S. The budget effect may
//!   then differ in shape from one θ to the next (in the rank-2 forms every θ's effect is the
//!   same curve, scaled); with three budgets it is every covariance between them, the full
//!   coregionalisation;
//! - `shared`: the power form plus a learning curve shared by every design,
//!   w·(g(τ) − 1) with w ~ N(0, σ_c²): a budget effect common to all θ (README's 30/τ) is
//!   then one coefficient, not a function of θ the design's length scales must carry. It
//!   vanishes at τ_max, so f(θ, τ_max) keeps its prior and the acquisition its factorisation.
//!
//! g(τ_max) = 1 for every β, so S's normalisation at τ_max and the meaning of σ² do not depend
//! on the form. β's prior and box live here, beside the feature they shape.

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// Which budget feature a study's model uses. `auto` fits every form at every refit and keeps
/// the one whose MAP objective, penalised by ½ ln n per extra hyperparameter, is lowest (ties
/// go to the simpler), a quadratic fit only if it correlates every budget positively with
/// τ_max, so the choice is a deterministic function of the fit's data.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum FidelityKernel {
    /// The paper's kernel: linear in τ/τ_max (what stored studies without the field use).
    #[default]
    Linear,
    /// (τ/τ_max)^β with β learned.
    Power,
    /// φ(τ) = (1, τ/τ_max, (τ/τ_max)²) with a full 3 × 3 S.
    Quadratic,
    /// `power` plus a learning curve σ_c² (g(τ) − 1)(g(τ′) − 1) shared by every design.
    Shared,
    /// Per refit, the best of the other forms by the penalised MAP objective.
    Auto,
}

impl FidelityKernel {
    pub fn is_linear(&self) -> bool {
        *self == FidelityKernel::Linear
    }
}

/// The form of a fitted model: what `auto` resolved to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum FidelityForm {
    #[default]
    Linear,
    Power,
    Quadratic,
    Shared,
}

impl FidelityForm {
    /// The forms a study's choice fits, in the order ties are broken.
    pub fn candidates(choice: FidelityKernel) -> &'static [FidelityForm] {
        match choice {
            FidelityKernel::Linear => &[FidelityForm::Linear],
            FidelityKernel::Power => &[FidelityForm::Power],
            FidelityKernel::Quadratic => &[FidelityForm::Quadratic],
            FidelityKernel::Shared => &[FidelityForm::Shared],
            FidelityKernel::Auto => &[
                FidelityForm::Linear,
                FidelityForm::Power,
                FidelityForm::Quadratic,
                FidelityForm::Shared,
            ],
        }
    }

    /// The dimension of φ(τ).
    pub fn rank(self) -> usize {
        match self {
            FidelityForm::Linear | FidelityForm::Power | FidelityForm::Shared => 2,
            FidelityForm::Quadratic => 3,
        }
    }

    /// Whether β is learned (else it is 1).
    pub fn has_exponent(self) -> bool {
        matches!(self, FidelityForm::Power | FidelityForm::Shared)
    }

    /// Whether the fit profiles the constant prior mean (its generalised least-squares value
    /// under the hyperparameters) instead of taking the mean of y. The shared curve needs it:
    /// with m the mean of y, which an optimiser's samples pull towards the good designs, the
    /// curve's one coefficient soaks up the gap between m and the typical short run, and far
    /// from the long runs μ(θ, τ_max) falls back to an m that beats every design measured
    /// (Hartmann-6, BENCHMARKS.md). The other forms measured better without it.
    pub fn profiles_mean(self) -> bool {
        self.has_shared_curve()
    }

    /// Whether the shared learning curve's σ_c² is learned (else it is 0).
    pub fn has_shared_curve(self) -> bool {
        self == FidelityForm::Shared
    }

    /// The entries of S's Cholesky factor L.
    pub fn cholesky_len(self) -> usize {
        self.rank() * (self.rank() + 1) / 2
    }

    /// Hyperparameters beyond the linear kernel's: β, σ_c², or L's third row.
    pub fn extra_params(self) -> usize {
        self.cholesky_len() - 3
            + usize::from(self.has_exponent())
            + usize::from(self.has_shared_curve())
    }
}

/// β of the linear kernel.
pub const LINEAR_EXPONENT: f64 = 1.0;

/// β ~ N(1, 1.5²): centred on the paper's kernel, wide enough for 1/τ (β = −1) and ln τ (β ≈ 0).
pub const EXPONENT_PRIOR_MEAN: f64 = 1.0;
pub const EXPONENT_PRIOR_SD: f64 = 1.5;
/// Where the power form's fit starts β (its other hyperparameters start at the prior centres).
/// The objective is multimodal in β and a start at 1 stays in the linear basin, which `auto`'s
/// linear candidate already covers; measured on README's walkthrough at n = 15, a start at 1
/// ends at β = 0.78 (no better than linear once penalised), a start at −1 finds the learning
/// curve (β ≈ −0.6) and a recommendation within 0.05 of the optimum.
pub const EXPONENT_START: f64 = -1.0;
/// The optimiser's box for β.
pub const EXPONENT_BOX: (f64, f64) = (-3.0, 3.0);

/// g(τ) = (τ/τ_max)^β; exactly τ/τ_max at β = 1, so the linear kernel's numbers are today's.
pub fn feature(tau: f64, tau_max: f64, exponent: f64) -> f64 {
    let x = tau / tau_max;
    if exponent == LINEAR_EXPONENT {
        x
    } else {
        x.powf(exponent)
    }
}

/// ∂g/∂β = g · ln(τ/τ_max).
pub fn dfeature_dexponent(tau: f64, tau_max: f64, exponent: f64) -> f64 {
    feature(tau, tau_max, exponent) * (tau / tau_max).ln()
}

/// −log N(β; prior) up to a constant, and its derivative.
pub fn exponent_nlp(exponent: f64) -> (f64, f64) {
    let z = (exponent - EXPONENT_PRIOR_MEAN) / EXPONENT_PRIOR_SD;
    (0.5 * z * z, z / EXPONENT_PRIOR_SD)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn feature_is_one_at_tau_max_and_linear_at_beta_one() {
        for b in [-2.0, -1.0, 0.0, 0.5, 1.0, 2.5] {
            assert_eq!(feature(70.0, 70.0, b), 1.0);
        }
        assert_eq!(feature(21.0, 70.0, 1.0), 21.0 / 70.0);
        assert!((feature(10.0, 1000.0, -1.0) - 100.0).abs() < 1e-12);
    }

    #[test]
    fn exponent_derivative_matches_finite_differences() {
        for (tau, b) in [(10.0, -1.0), (300.0, 0.3), (999.0, 2.0)] {
            let e = 1e-6;
            let fd = (feature(tau, 1000.0, b + e) - feature(tau, 1000.0, b - e)) / (2.0 * e);
            let g = dfeature_dexponent(tau, 1000.0, b);
            assert!((g - fd).abs() < 1e-7 * (1.0 + fd.abs()), "{g} vs {fd}");
        }
    }
}
