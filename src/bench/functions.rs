//! Test functions with a fidelity s ∈ (0, 1], each from a published definition, minimised;
//! s = 1 is the function itself. The bench maps a budget τ to s = τ/τ_max.
//!
//! - Branin and Hartmann-6: BoTorch's `AugmentedBranin` and `AugmentedHartmann`
//!   (botorch.test_functions.multi_fidelity), with the fidelity entering as there: Branin's
//!   b = 5.1/(4π²) − 0.1·(1 − s), Hartmann's α₁ = 1 − 0.1·(1 − s). These are the formulas of
//!   /work/shared/tools/mf_peers.py, so its numbers compare with the bench's.
//! - Borehole: the water flow through a borehole (Morris, Mitchell and Ylvisaker 1993) as the
//!   high fidelity and the low-fidelity code of Xiong, Qian and Wu (2013, "Sequential design and
//!   analysis of high-accuracy and low-accuracy computer codes", Technometrics 55(1)), made
//!   continuous by linear interpolation f(x, s) = s·f_H(x) + (1 − s)·f_L(x).
//! - Demo: README's walkthrough objective (x − 0.3)² + (y − 0.7)² + 30/τ on [0, 1]² with
//!   τ_max = 1000, i.e. 0.03/s.

use std::f64::consts::PI;

/// BoTorch's AugmentedBranin on [−5, 10] × [0, 15].
pub fn branin(x: &[f64], s: f64) -> f64 {
    let (x1, x2) = (x[0], x[1]);
    let b = 5.1 / (4.0 * PI * PI) - 0.1 * (1.0 - s);
    let t = x2 - b * x1 * x1 + 5.0 / PI * x1 - 6.0;
    t * t + 10.0 * (1.0 - 1.0 / (8.0 * PI)) * x1.cos() + 10.0
}

/// A minimiser of Branin at s = 1 (one of three).
pub const BRANIN_ARGMIN: [f64; 2] = [PI, 2.275];

const HARTMANN_A: [[f64; 6]; 4] = [
    [10.0, 3.0, 17.0, 3.5, 1.7, 8.0],
    [0.05, 10.0, 17.0, 0.1, 8.0, 14.0],
    [3.0, 3.5, 1.7, 10.0, 17.0, 8.0],
    [17.0, 8.0, 0.05, 10.0, 0.1, 14.0],
];
const HARTMANN_P: [[f64; 6]; 4] = [
    [0.1312, 0.1696, 0.5569, 0.0124, 0.8283, 0.5886],
    [0.2329, 0.4135, 0.8307, 0.3736, 0.1004, 0.9991],
    [0.2348, 0.1451, 0.3522, 0.2883, 0.3047, 0.6650],
    [0.4047, 0.8828, 0.8732, 0.5743, 0.1091, 0.0381],
];

/// BoTorch's AugmentedHartmann (six dimensions) on [0, 1]⁶.
pub fn hartmann6(x: &[f64], s: f64) -> f64 {
    let alpha = [1.0 - 0.1 * (1.0 - s), 1.2, 3.0, 3.2];
    -(0..4)
        .map(|i| {
            let r: f64 = (0..6)
                .map(|j| HARTMANN_A[i][j] * (x[j] - HARTMANN_P[i][j]).powi(2))
                .sum();
            alpha[i] * (-r).exp()
        })
        .sum::<f64>()
}

/// The minimiser of Hartmann-6 at s = 1 (Surjanovic and Bingham's library of test functions).
pub const HARTMANN6_ARGMIN: [f64; 6] = [
    0.201_689_52,
    0.150_010_69,
    0.476_873_98,
    0.275_332_43,
    0.311_651_62,
    0.657_300_54,
];

/// The borehole's box, in the order r_w, r, T_u, H_u, T_l, H_l, L, K_w.
pub const BOREHOLE_BOX: [(f64, f64); 8] = [
    (0.05, 0.15),
    (100.0, 50_000.0),
    (63_070.0, 115_600.0),
    (990.0, 1110.0),
    (63.1, 116.0),
    (700.0, 820.0),
    (1120.0, 1680.0),
    (9855.0, 12_045.0),
];

/// Water flow through a borehole, high fidelity (`low = false`) or Xiong et al.'s low fidelity.
fn borehole_at(x: &[f64], low: bool) -> f64 {
    let [rw, r, tu, hu, tl, hl, l, kw] = [x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7]];
    let log = (r / rw).ln();
    let (scale, one) = if low { (5.0, 1.5) } else { (2.0 * PI, 1.0) };
    scale * tu * (hu - hl) / (log * (one + 2.0 * l * tu / (log * rw * rw * kw) + tu / tl))
}

/// The borehole interpolated between its two fidelities: s·f_H + (1 − s)·f_L.
pub fn borehole(x: &[f64], s: f64) -> f64 {
    s * borehole_at(x, false) + (1.0 - s) * borehole_at(x, true)
}

/// The minimiser of the borehole at s = 1: the flow rises with r_w, T_u, H_u, T_l and K_w and
/// falls with r, H_l and L, so it is the corner that takes the other end of each range.
pub const BOREHOLE_ARGMIN: [f64; 8] =
    [0.05, 50_000.0, 63_070.0, 990.0, 63.1, 820.0, 1680.0, 9855.0];

/// README's walkthrough objective with s = τ/1000.
pub fn demo(x: &[f64], s: f64) -> f64 {
    (x[0] - 0.3).powi(2) + (x[1] - 0.7).powi(2) + 30.0 / (1000.0 * s)
}

pub const DEMO_ARGMIN: [f64; 2] = [0.3, 0.7];

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_xoshiro::Xoshiro256PlusPlus;

    /// No point of a random sample and of a fine neighbourhood of the claimed minimiser is
    /// lower than it: an independent check of the published optima.
    fn is_minimum(f: fn(&[f64], f64) -> f64, bounds: &[(f64, f64)], argmin: &[f64]) {
        let best = f(argmin, 1.0);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        for k in 0..200_000 {
            let x: Vec<f64> = if k % 2 == 0 {
                bounds
                    .iter()
                    .map(|&(lo, hi)| rng.random_range(lo..hi))
                    .collect()
            } else {
                argmin
                    .iter()
                    .zip(bounds)
                    .map(|(&m, &(lo, hi))| {
                        (m + (hi - lo) * 1e-3 * rng.random_range(-1.0..1.0)).clamp(lo, hi)
                    })
                    .collect()
            };
            assert!(f(&x, 1.0) >= best - 1e-7, "{x:?} beats {argmin:?}");
        }
    }

    #[test]
    fn published_optima_are_minima() {
        is_minimum(branin, &[(-5.0, 10.0), (0.0, 15.0)], &BRANIN_ARGMIN);
        is_minimum(hartmann6, &[(0.0, 1.0); 6], &HARTMANN6_ARGMIN);
        is_minimum(borehole, &BOREHOLE_BOX, &BOREHOLE_ARGMIN);
        is_minimum(demo, &[(0.0, 1.0); 2], &DEMO_ARGMIN);
    }

    #[test]
    fn values_match_the_literature() {
        // Branin's and Hartmann-6's published minima, the borehole at the centre of its box.
        assert!((branin(&BRANIN_ARGMIN, 1.0) - 0.397_887).abs() < 1e-6);
        assert!((branin(&[-PI, 12.275], 1.0) - 0.397_887).abs() < 1e-6);
        assert!((hartmann6(&HARTMANN6_ARGMIN, 1.0) + 3.322_37).abs() < 1e-5);
        assert!((demo(&DEMO_ARGMIN, 1.0) - 0.03).abs() < 1e-15);
        assert!((demo(&DEMO_ARGMIN, 0.1) - 0.3).abs() < 1e-15);
        // The borehole by hand at the centre x = (0.1, 25050, 89335, 1050, 89.55, 760, 1400,
        // 10950): ln(r/r_w) = ln(250500) = 12.431214; 2·L·T_u/(ln·r_w²·K_w) = 2·1400·89335 /
        // (12.431214·0.01·10950) = 183760.43; T_u/T_l = 997.5991; H_u − H_l = 290.
        let centre: Vec<f64> = BOREHOLE_BOX
            .iter()
            .map(|(lo, hi)| (lo + hi) / 2.0)
            .collect();
        let denominator = |one: f64| 12.431_214 * (one + 183_760.43 + 997.599_1);
        let high = borehole(&centre, 1.0);
        let by_hand = 2.0 * PI * 89_335.0 * 290.0 / denominator(1.0);
        assert!((high - by_hand).abs() < 1e-6 * by_hand, "{high} {by_hand}");
        assert!((high - 70.8729).abs() < 1e-3, "{high}");
        let low = borehole(&centre, 0.0);
        let by_hand = 5.0 * 89_335.0 * 290.0 / denominator(1.5);
        assert!((low - by_hand).abs() < 1e-6 * by_hand, "{low} {by_hand}");
        assert!((borehole(&centre, 0.25) - (0.25 * high + 0.75 * low)).abs() < 1e-9);
    }

    #[test]
    fn the_fidelity_enters_as_in_botorch() {
        // Branin at x = (2, 3): s = 0.1 lowers b by 0.09, so t rises by 0.09·x₁² = 0.36.
        let t = 3.0 - 5.1 / (4.0 * PI * PI) * 4.0 + 5.0 / PI * 2.0 - 6.0;
        let rise = (t + 0.36).powi(2) - t * t;
        assert!((branin(&[2.0, 3.0], 0.1) - branin(&[2.0, 3.0], 1.0) - rise).abs() < 1e-12);
        // Hartmann at the first centre, where exp(−r₁) = 1: α₁ drops by 0.09, f rises by 0.09.
        let p = HARTMANN_P[0];
        assert!((hartmann6(&p, 0.1) - hartmann6(&p, 1.0) - 0.09).abs() < 1e-12);
    }
}
