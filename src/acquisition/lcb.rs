//! The lower confidence bound μ − κσ on the GP over θ at τ_max (κ = 2, σ the posterior standard
//! deviation of f); for a maximise goal its mirror μ + κσ. In the signed (maximise) frame both
//! are sign·μ + κσ, to be maximised.

use super::ei::negligible_sd;
use crate::gp::posterior::Posterior;

pub const KAPPA: f64 = 2.0;

/// sign·μ + κσ and its gradient in θ.
pub fn lcb_grad(post: &Posterior, theta: &[f64], tau_max: f64, sign: f64) -> (f64, Vec<f64>) {
    let (mean, var, dmean, dvar) = post.mean_var_grad(theta, tau_max);
    let sd = var.sqrt();
    let grad = dmean
        .iter()
        .zip(&dvar)
        .map(|(dm, dv)| {
            sign * dm
                + if !negligible_sd(post, sd) {
                    KAPPA * dv / (2.0 * sd)
                } else {
                    0.0
                }
        })
        .collect();
    (sign * mean + KAPPA * sd, grad)
}

pub fn lcb(post: &Posterior, theta: &[f64], tau_max: f64, sign: f64) -> f64 {
    let (mean, var) = post.mean_var(theta, tau_max);
    sign * mean + KAPPA * var.sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::acquisition::ei::tests::posterior;

    #[test]
    fn value_is_mu_minus_two_sigma_and_gradient_matches_finite_differences() {
        let p = posterior(10, 4);
        let th = [0.3, 0.6];
        let (m, v) = p.mean_var(&th, 10.0);
        assert!((-lcb(&p, &th, 10.0, -1.0) - (m - 2.0 * v.sqrt())).abs() < 1e-14);
        assert!((lcb(&p, &th, 10.0, 1.0) - (m + 2.0 * v.sqrt())).abs() < 1e-14);
        for sign in [1.0, -1.0] {
            let (_, g) = lcb_grad(&p, &th, 10.0, sign);
            for j in 0..2 {
                let e = 1e-6;
                let mut a = th;
                a[j] += e;
                let mut b = th;
                b[j] -= e;
                let fd = (lcb(&p, &a, 10.0, sign) - lcb(&p, &b, 10.0, sign)) / (2.0 * e);
                assert!((g[j] - fd).abs() < 1e-6, "{} vs {fd}", g[j]);
            }
        }
    }
}
