//! k((θ,τ),(θ′,τ′)) = σ² · M52(r) · φ(τ)ᵀ S φ(τ′), r² = Σ_j ((θ_j − θ′_j)/ρ_j)², φ(τ) = (1, g(τ)),
//! g(τ) = (τ/τ_max)^β (β = 1: the paper's linear kernel; see [`super::fidelity`]),
//! S = L Lᵀ normalised so that φ(τ_max)ᵀ S φ(τ_max) = 1.
//!
//! M52 is evaluated and differentiated as a function of r², so derivatives with respect to θ
//! are finite (and 0) at r = 0.

use serde::{Deserialize, Serialize};

use super::fidelity::{self, FidelityForm, LINEAR_EXPONENT};

/// The hyperparameters (σ², ρ, L, λ) in their natural units: the signal variance, the length
/// scales of θ, the Cholesky factor of the budget covariance S and the noise variance. A MAP fit
/// finds them; [`Kernel::new`] prepares them for evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Hyper {
    pub signal_variance: f64,
    /// ρ_j in θ's units.
    pub length_scales: Vec<f64>,
    /// L = [[l00, 0], [l10, l11]] (any overall scale: S is normalised).
    pub tau_cholesky: [f64; 3],
    /// λ, the learned noise variance.
    pub noise_variance: f64,
    /// β of the budget feature g(τ) = (τ/τ_max)^β (1: the linear kernel).
    #[serde(default = "linear_exponent")]
    pub tau_exponent: f64,
}

fn linear_exponent() -> f64 {
    LINEAR_EXPONENT
}

/// M52 as a function of r².
pub fn m52(r2: f64) -> f64 {
    let r = (5.0 * r2).sqrt();
    (1.0 + r + r * r / 3.0) * (-r).exp()
}

/// dM52/d(r²) = −(5/6)(1 + √5 r) e^{−√5 r}: finite at r = 0.
pub fn dm52_dr2(r2: f64) -> f64 {
    let r = (5.0 * r2).sqrt();
    -(5.0 / 6.0) * (1.0 + r) * (-r).exp()
}

/// The multi-fidelity covariance of the module docs, ready for evaluation (S normalised, 1/ρ²
/// precomputed): the one function every posterior, fit and acquisition evaluates, O(n²) times
/// a suggestion, hence the precomputation.
#[derive(Debug, Clone, PartialEq)]
pub struct Kernel {
    pub signal_variance: f64,
    pub inv_ls2: Vec<f64>,
    /// S, normalised at τ_max.
    pub s: [[f64; 2]; 2],
    pub tau_max: f64,
    /// β of g(τ).
    pub tau_exponent: f64,
}

impl Kernel {
    pub fn new(h: &Hyper, tau_max: f64) -> Kernel {
        Kernel {
            signal_variance: h.signal_variance,
            inv_ls2: h.length_scales.iter().map(|l| 1.0 / (l * l)).collect(),
            s: normalised_s(h.tau_cholesky),
            tau_max,
            tau_exponent: h.tau_exponent,
        }
    }

    pub fn dim(&self) -> usize {
        self.inv_ls2.len()
    }

    /// g(τ), the budget feature.
    pub fn feature(&self, tau: f64) -> f64 {
        fidelity::feature(tau, self.tau_max, self.tau_exponent)
    }

    /// φ(τ) = (1, g(τ)).
    pub fn phi(&self, tau: f64) -> [f64; 2] {
        [1.0, self.feature(tau)]
    }

    pub fn r2(&self, a: &[f64], b: &[f64]) -> f64 {
        a.iter()
            .zip(b)
            .zip(&self.inv_ls2)
            .map(|((a, b), w)| (a - b) * (a - b) * w)
            .sum()
    }

    /// φᵀ S φ′.
    pub fn tau_part(&self, p: [f64; 2], q: [f64; 2]) -> f64 {
        let s = &self.s;
        p[0] * (s[0][0] * q[0] + s[0][1] * q[1]) + p[1] * (s[1][0] * q[0] + s[1][1] * q[1])
    }

    /// S φ: k(z, (θ′, τ′)) = σ² M52 · (Sφ(τ))ᵀ φ(τ′).
    pub fn s_phi(&self, p: [f64; 2]) -> [f64; 2] {
        let s = &self.s;
        [
            s[0][0] * p[0] + s[0][1] * p[1],
            s[1][0] * p[0] + s[1][1] * p[1],
        ]
    }

    pub fn k(&self, a: &[f64], ta: f64, b: &[f64], tb: f64) -> f64 {
        self.signal_variance * m52(self.r2(a, b)) * self.tau_part(self.phi(ta), self.phi(tb))
    }

    /// Prior variance of f at budget τ.
    pub fn prior_var(&self, tau: f64) -> f64 {
        let p = self.phi(tau);
        self.signal_variance * self.tau_part(p, p)
    }

    /// ∂k/∂a_j for j in 0..d (a's budget fixed): σ² · dM52/dr² · 2(a_j − b_j)/ρ_j² · φᵀSφ′.
    pub fn grad_a(&self, a: &[f64], ta: f64, b: &[f64], tb: f64, out: &mut [f64]) {
        let c = self.signal_variance
            * dm52_dr2(self.r2(a, b))
            * self.tau_part(self.phi(ta), self.phi(tb));
        for j in 0..a.len() {
            out[j] = c * 2.0 * (a[j] - b[j]) * self.inv_ls2[j];
        }
    }
}

/// S = L Lᵀ / (φ(τ_max)ᵀ L Lᵀ φ(τ_max)).
pub fn normalised_s(l: [f64; 3]) -> [[f64; 2]; 2] {
    let [l00, l10, l11] = l;
    let s00 = l00 * l00;
    let s01 = l00 * l10;
    let s11 = l10 * l10 + l11 * l11;
    let nu = s00 + 2.0 * s01 + s11;
    [[s00 / nu, s01 / nu], [s01 / nu, s11 / nu]]
}

/// The number of hyperparameters in the optimised vector u (see [`Params`]).
pub fn n_params(d: usize, form: FidelityForm) -> usize {
    d + 5 + form.extra_params()
}

/// The optimisation coordinates u = (log σ², log ρ_1..d, log l00, l10, log l11, [β], log λ): the
/// positive ones in log space, L's off-diagonal and β unconstrained; β only in the power form
/// (the linear form pins it at 1). λ is always last.
#[derive(Debug, Clone, Copy)]
pub struct Params;

impl Params {
    pub fn to_u(h: &Hyper, form: FidelityForm) -> Vec<f64> {
        let mut u = vec![h.signal_variance.ln()];
        u.extend(h.length_scales.iter().map(|l| l.ln()));
        u.push(h.tau_cholesky[0].ln());
        u.push(h.tau_cholesky[1]);
        u.push(h.tau_cholesky[2].ln());
        if form == FidelityForm::Power {
            u.push(h.tau_exponent);
        }
        u.push(h.noise_variance.ln());
        u
    }

    pub fn from_u(u: &[f64], form: FidelityForm) -> Hyper {
        let d = u.len() - 5 - form.extra_params();
        Hyper {
            signal_variance: u[0].exp(),
            length_scales: u[1..=d].iter().map(|v| v.exp()).collect(),
            tau_cholesky: [u[d + 1].exp(), u[d + 2], u[d + 3].exp()],
            noise_variance: u[u.len() - 1].exp(),
            tau_exponent: match form {
                FidelityForm::Linear => LINEAR_EXPONENT,
                FidelityForm::Power => u[d + 4],
            },
        }
    }
}

/// The kernel entry k(i, j) and its derivatives with respect to u's kernel coordinates
/// (σ², ρ, L, [β]: all but the last, λ), written into `grad` (length n_params − 1).
#[allow(clippy::too_many_arguments)]
pub fn k_and_grad_u(
    h: &Hyper,
    form: FidelityForm,
    a: &[f64],
    ta: f64,
    b: &[f64],
    tb: f64,
    tau_max: f64,
    grad: &mut [f64],
) -> f64 {
    let d = a.len();
    let sig = h.signal_variance;
    let mut r2 = 0.0;
    for j in 0..d {
        let z = (a[j] - b[j]) / h.length_scales[j];
        grad[1 + j] = z * z; // stash (Δ/ρ)² for the length-scale derivatives
        r2 += z * z;
    }
    let m = m52(r2);
    let dm = dm52_dr2(r2);
    // q = (Lᵀφ)·(Lᵀφ′) / |Lᵀφ_max|².
    let [l00, l10, l11] = h.tau_cholesky;
    let beta = h.tau_exponent;
    let p = [1.0, fidelity::feature(ta, tau_max, beta)];
    let pq = [1.0, fidelity::feature(tb, tau_max, beta)];
    let u = [l00 * p[0] + l10 * p[1], l11 * p[1]];
    let v = [l00 * pq[0] + l10 * pq[1], l11 * pq[1]];
    let w = [l00 + l10, l11];
    let num = u[0] * v[0] + u[1] * v[1];
    let nu = w[0] * w[0] + w[1] * w[1];
    let q = num / nu;
    let k = sig * m * q;
    grad[0] = k;
    for j in 0..d {
        // ∂r²/∂log ρ_j = −2 (Δ_j/ρ_j)².
        grad[1 + j] = sig * dm * (-2.0 * grad[1 + j]) * q;
    }
    let dnum = [
        p[0] * v[0] + u[0] * pq[0],
        p[1] * v[0] + u[0] * pq[1],
        p[1] * v[1] + u[1] * pq[1],
    ];
    let dnu = [2.0 * w[0], 2.0 * w[0], 2.0 * w[1]];
    let dq: [f64; 3] = std::array::from_fn(|i| (dnum[i] - q * dnu[i]) / nu);
    let sm = sig * m;
    grad[d + 1] = sm * dq[0] * l00;
    grad[d + 2] = sm * dq[1];
    grad[d + 3] = sm * dq[2] * l11;
    if form == FidelityForm::Power {
        // g(τ_max) = 1 whatever β, so only num moves: ∂num/∂g_a = (l10, l11)·v, likewise for b.
        let dga = fidelity::dfeature_dexponent(ta, tau_max, beta);
        let dgb = fidelity::dfeature_dexponent(tb, tau_max, beta);
        let dnum = (l10 * v[0] + l11 * v[1]) * dga + (l10 * u[0] + l11 * u[1]) * dgb;
        grad[d + 4] = sm * dnum / nu;
    }
    k
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, SymmetricEigen};
    use proptest::prelude::*;

    fn hyper(d: usize) -> Hyper {
        Hyper {
            signal_variance: 1.7,
            length_scales: (0..d).map(|j| 0.3 + 0.2 * j as f64).collect(),
            tau_cholesky: [0.8, -0.3, 0.5],
            noise_variance: 0.1,
            tau_exponent: 1.0,
        }
    }

    fn power(d: usize, beta: f64) -> Hyper {
        Hyper {
            tau_exponent: beta,
            ..hyper(d)
        }
    }

    #[test]
    fn m52_matches_its_closed_form_in_r() {
        for r in [0.0, 0.1, 0.7, 2.0, 9.0] {
            let s5 = 5f64.sqrt();
            let direct = (1.0 + s5 * r + 5.0 * r * r / 3.0) * (-s5 * r).exp();
            assert!((m52(r * r) - direct).abs() < 1e-15);
            let h = 1e-6;
            let fd =
                (m52(r * r + h) - m52((r * r - h).max(0.0))) / (r * r + h - (r * r - h).max(0.0));
            assert!((dm52_dr2(r * r) - fd).abs() < 1e-5, "r = {r}");
        }
    }

    #[test]
    fn s_is_normalised_at_tau_max() {
        let k = Kernel::new(&hyper(2), 50.0);
        assert!((k.tau_part(k.phi(50.0), k.phi(50.0)) - 1.0).abs() < 1e-15);
        assert!((k.prior_var(50.0) - 1.7).abs() < 1e-14);
    }

    #[test]
    fn hyper_gradients_match_finite_differences() {
        let cases = [
            (hyper(3), FidelityForm::Linear),
            (power(3, -1.0), FidelityForm::Power),
            (power(3, 0.4), FidelityForm::Power),
        ];
        for (h, form) in cases {
            let (a, b) = ([0.1, 0.5, -0.2], [0.4, 0.1, 0.3]);
            let (ta, tb, tmax) = (20.0, 70.0, 100.0);
            let u0 = Params::to_u(&h, form);
            assert_eq!(u0.len(), n_params(3, form));
            let back = Params::from_u(&u0, form);
            assert_eq!(back.tau_exponent, h.tau_exponent);
            assert!((back.noise_variance / h.noise_variance - 1.0).abs() < 1e-14);
            let mut g = vec![0.0; u0.len() - 1];
            k_and_grad_u(&h, form, &a, ta, &b, tb, tmax, &mut g);
            let mut scratch = g.clone();
            for i in 0..g.len() {
                let eps = 1e-6;
                let mut up = u0.clone();
                up[i] += eps;
                let mut dn = u0.clone();
                dn[i] -= eps;
                let hp = Params::from_u(&up, form);
                let hm = Params::from_u(&dn, form);
                let kp = k_and_grad_u(&hp, form, &a, ta, &b, tb, tmax, &mut scratch);
                let km = k_and_grad_u(&hm, form, &a, ta, &b, tb, tmax, &mut scratch);
                let fd = (kp - km) / (2.0 * eps);
                assert!(
                    (g[i] - fd).abs() < 1e-7 * (1.0 + fd.abs()),
                    "{form:?} u[{i}]: {} vs {fd}",
                    g[i]
                );
            }
            // The value agrees with the Kernel form, and with φ(τ) = (1, (τ/τ_max)^β) written out.
            let k = Kernel::new(&h, tmax);
            let direct = k.k(&a, ta, &b, tb);
            let v = k_and_grad_u(&h, form, &a, ta, &b, tb, tmax, &mut scratch);
            assert!((v - direct).abs() < 1e-14);
            let s = normalised_s(h.tau_cholesky);
            let (ga, gb) = (
                (ta / tmax).powf(h.tau_exponent),
                (tb / tmax).powf(h.tau_exponent),
            );
            let q = s[0][0] + s[0][1] * (ga + gb) + s[1][1] * ga * gb;
            let by_hand = h.signal_variance * m52(k.r2(&a, &b)) * q;
            assert!((by_hand - direct).abs() < 1e-12 * direct.abs().max(1.0));
        }
    }

    #[test]
    fn theta_gradient_matches_finite_differences_and_vanishes_at_r_zero() {
        for h in [hyper(3), power(3, -1.3)] {
            theta_gradient_case(&h);
        }
    }

    fn theta_gradient_case(h: &Hyper) {
        let k = Kernel::new(h, 100.0);
        let (a, b) = ([0.1, 0.5, -0.2], [0.4, 0.1, 0.3]);
        let mut g = [0.0; 3];
        k.grad_a(&a, 30.0, &b, 100.0, &mut g);
        for j in 0..3 {
            let eps = 1e-6;
            let mut ap = a;
            ap[j] += eps;
            let mut am = a;
            am[j] -= eps;
            let fd = (k.k(&ap, 30.0, &b, 100.0) - k.k(&am, 30.0, &b, 100.0)) / (2.0 * eps);
            assert!((g[j] - fd).abs() < 1e-8, "{j}: {} vs {fd}", g[j]);
        }
        k.grad_a(&a, 30.0, &a, 100.0, &mut g);
        assert_eq!(g, [0.0; 3]);
    }

    proptest! {
        #[test]
        fn gram_matrices_are_positive_semidefinite(
            pts in prop::collection::vec((-2.0f64..2.0, -2.0f64..2.0, 1u64..=4), 1..25),
            l in (0.05f64..3.0, -3.0f64..3.0, 0.01f64..3.0),
            ls in (0.05f64..5.0, 0.05f64..5.0),
            beta in -3.0f64..3.0,
        ) {
            let h = Hyper {
                signal_variance: 2.0,
                length_scales: vec![ls.0, ls.1],
                tau_cholesky: [l.0, l.1, l.2],
                noise_variance: 0.0,
                tau_exponent: beta,
            };
            let k = Kernel::new(&h, 4.0);
            let n = pts.len();
            let g = DMatrix::from_fn(n, n, |i, j| {
                let (a, b) = (&pts[i], &pts[j]);
                k.k(&[a.0, a.1], a.2 as f64, &[b.0, b.1], b.2 as f64)
            });
            let eig = SymmetricEigen::new(g.clone());
            let scale = g.diagonal().max().max(1e-300);
            prop_assert!(eig.eigenvalues.min() > -1e-10 * scale * n as f64, "{}", eig.eigenvalues.min());
        }
    }
}
