//! The recommendation θ* = argmax μⁿ(θ, τ_max) (argmin when minimising): a Latin hypercube plus
//! the given points (the observed θs) screened, then multi-start L-BFGS-B on the mean.

use rand::Rng;

use crate::design::latin_hypercube;
use crate::gp::posterior::Posterior;
use crate::optimize::{maximize_screened, Settings};

/// How hard the recommendation searches.
#[derive(Debug, Clone, Copy)]
pub struct Effort {
    pub screen: usize,
    pub starts: usize,
}

impl Default for Effort {
    fn default() -> Self {
        Effort {
            screen: 1000,
            starts: 5,
        }
    }
}

/// The best θ for the signed mean `sign · μ(θ, τ_max)` and the (unsigned) mean there.
#[allow(clippy::too_many_arguments)]
pub fn best_mean(
    post: &Posterior,
    tau_max: f64,
    sign: f64,
    lo: &[f64],
    hi: &[f64],
    extra: &[Vec<f64>],
    effort: Effort,
    rng: &mut impl Rng,
) -> (Vec<f64>, f64) {
    let mut cands = latin_hypercube(effort.screen, lo, hi, rng);
    cands.extend(extra.iter().cloned());
    let (theta, v) = maximize_screened(
        |x| sign * post.mean(x, tau_max),
        |x| {
            let (m, g) = post.mean_grad(x, tau_max);
            (sign * m, g.into_iter().map(|g| sign * g).collect())
        },
        &cands,
        effort.starts,
        lo,
        hi,
        Settings::default(),
    )
    .expect("at least one candidate");
    (theta, sign * v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gp::kernel::{Hyper, Kernel};
    use rand::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    #[test]
    fn finds_the_peak_of_a_known_mean() {
        // One observation far above the prior mean: the posterior mean peaks exactly there.
        let h = Hyper {
            signal_variance: 1.0,
            length_scales: vec![0.3, 0.3],
            tau_cholesky: vec![1.0, 0.0, 1.0],
            noise_variance: 0.01,
            tau_exponent: 1.0,
            shared_variance: 0.0,
        };
        let mut p = Posterior::prior(Kernel::new(&h, 10.0), 0.0, 1e-10);
        p.append(&[0.62, 0.27], 10.0, 3.0, 0.01);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let (lo, hi) = ([0.0, 0.0], [1.0, 1.0]);
        let (t, m) = best_mean(&p, 10.0, 1.0, &lo, &hi, &[], Effort::default(), &mut rng);
        assert!(
            (t[0] - 0.62).abs() < 1e-3 && (t[1] - 0.27).abs() < 1e-3,
            "{t:?}"
        );
        assert!((m - p.mean(&[0.62, 0.27], 10.0)).abs() < 1e-9);
        // Minimising: the mean falls with the distance from the bump, so the corner farthest
        // from it, (0, 1), is the minimum.
        let (t, m) = best_mean(&p, 10.0, -1.0, &lo, &hi, &[], Effort::default(), &mut rng);
        assert_eq!(t, vec![0.0, 1.0]);
        assert!((m - p.mean(&[0.0, 1.0], 10.0)).abs() < 1e-12);
    }
}
