//! Expected improvement on the GP over θ at τ_max (the paper's single-fidelity baseline), over
//! the best posterior mean at an observed point. Values are in the signed (maximise) frame.

use crate::gp::posterior::Posterior;

/// φ(z), the standard normal density.
pub fn normal_pdf(z: f64) -> f64 {
    (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt()
}

/// Φ(z), the standard normal distribution function (accurate in both tails).
pub fn normal_cdf(z: f64) -> f64 {
    0.5 * libm::erfc(-z / std::f64::consts::SQRT_2)
}

/// Whether a posterior standard deviation is too small to divide by: below 10⁻¹² of the prior's
/// σ, so the test reads the same whatever the units of y.
pub(crate) fn negligible_sd(post: &Posterior, sd: f64) -> bool {
    sd < 1e-12 * post.kernel().signal_variance.sqrt()
}

/// The incumbent: the best signed posterior mean at the observed θs.
pub fn incumbent(post: &Posterior, tau_max: f64, sign: f64, observed: &[Vec<f64>]) -> f64 {
    observed
        .iter()
        .map(|t| sign * post.mean(t, tau_max))
        .fold(f64::NEG_INFINITY, f64::max)
}

/// EI = Δ Φ(Δ/σ) + σ φ(Δ/σ), Δ = sign·μ − best, and its gradient in θ.
pub fn ei_grad(
    post: &Posterior,
    theta: &[f64],
    tau_max: f64,
    sign: f64,
    best: f64,
) -> (f64, Vec<f64>) {
    let (mean, var, dmean, dvar) = post.mean_var_grad(theta, tau_max);
    let delta = sign * mean - best;
    let sd = var.sqrt();
    if negligible_sd(post, sd) {
        let g = if delta > 0.0 {
            dmean.iter().map(|g| sign * g).collect()
        } else {
            vec![0.0; theta.len()]
        };
        return (delta.max(0.0), g);
    }
    let z = delta / sd;
    let (cdf, pdf) = (normal_cdf(z), normal_pdf(z));
    let value = delta * cdf + sd * pdf;
    let grad = dmean
        .iter()
        .zip(&dvar)
        .map(|(dm, dv)| cdf * sign * dm + pdf * dv / (2.0 * sd))
        .collect();
    (value, grad)
}

pub fn ei(post: &Posterior, theta: &[f64], tau_max: f64, sign: f64, best: f64) -> f64 {
    let (mean, var) = post.mean_var(theta, tau_max);
    let delta = sign * mean - best;
    let sd = var.sqrt();
    if negligible_sd(post, sd) {
        return delta.max(0.0);
    }
    let z = delta / sd;
    delta * normal_cdf(z) + sd * normal_pdf(z)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::gp::kernel::{Hyper, Kernel};
    use rand::{Rng, SeedableRng};
    use rand_xoshiro::Xoshiro256PlusPlus;

    pub(crate) fn posterior(n: usize, seed: u64) -> Posterior {
        let h = Hyper {
            signal_variance: 1.0,
            length_scales: vec![0.3, 0.5],
            tau_cholesky: vec![1.0, 0.0, 1.0],
            noise_variance: 0.01,
            tau_exponent: 1.0,
            shared_variance: 0.0,
        };
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let mut p = Posterior::prior(Kernel::new(&h, 10.0), 0.0, 1e-10);
        for _ in 0..n {
            let t = [rng.random::<f64>(), rng.random::<f64>()];
            p.append(&t, 10.0, (6.0 * t[0]).sin() + t[1], 0.01);
        }
        p
    }

    #[test]
    fn ei_matches_monte_carlo_and_its_gradient_finite_differences() {
        let p = posterior(12, 2);
        let th = [0.41, 0.73];
        let best = 0.8;
        for sign in [1.0, -1.0] {
            let (v, g) = ei_grad(&p, &th, 10.0, sign, best);
            assert!((v - ei(&p, &th, 10.0, sign, best)).abs() < 1e-14);
            // E[max(sign·f − best, 0)] by sampling f ~ N(μ, σ²).
            let (m, var) = p.mean_var(&th, 10.0);
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(9);
            let draws = 400_000;
            let mut acc = 0.0;
            for _ in 0..draws {
                let (a, b): (f64, f64) = (rng.random(), rng.random());
                let z = (-2.0 * (1.0 - a).ln()).sqrt() * (std::f64::consts::TAU * b).cos();
                acc += (sign * (m + var.sqrt() * z) - best).max(0.0);
            }
            let mc = acc / draws as f64;
            assert!((v - mc).abs() < 4e-3 * (1.0 + var.sqrt()), "{v} vs {mc}");
            for j in 0..2 {
                let e = 1e-6;
                let mut a = th;
                a[j] += e;
                let mut b = th;
                b[j] -= e;
                let fd = (ei(&p, &a, 10.0, sign, best) - ei(&p, &b, 10.0, sign, best)) / (2.0 * e);
                assert!((g[j] - fd).abs() < 1e-6, "{} vs {fd}", g[j]);
            }
        }
    }

    #[test]
    fn normal_functions_match_known_values() {
        assert!((normal_cdf(0.0) - 0.5).abs() < 1e-16);
        assert!((normal_cdf(1.959963984540054) - 0.975).abs() < 1e-15);
        assert!((normal_cdf(-10.0) - 7.619853024160527e-24).abs() < 1e-37);
        assert!((normal_pdf(1.0) - 0.24197072451914337).abs() < 1e-16);
    }
}
