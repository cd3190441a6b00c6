//! k((θ,τ),(θ′,τ′)) = σ² · M52(r) · φ(τ)ᵀ S φ(τ′), r² = Σ_j ((θ_j − θ′_j)/ρ_j)²,
//! φ(τ) = (1, g(τ)) or, in the quadratic form, (1, g(τ), g(τ)²), g(τ) = (τ/τ_max)^β (β = 1:
//! the paper's linear kernel; see [`super::fidelity`]), S = L Lᵀ normalised so that
//! φ(τ_max)ᵀ S φ(τ_max) = 1; in the `shared` form plus σ_c² ψ(τ) ψ(τ′), ψ = g − 1, the
//! learning curve every design shares (0 at τ_max).
//!
//! φ and S are stored at the largest rank, [`RANK`]; the rank-2 forms leave the third
//! coordinate 0, so their numbers are exactly those of a 2 × 2 S.
//!
//! M52 is evaluated and differentiated as a function of r², so derivatives with respect to θ
//! are finite (and 0) at r = 0.

use serde::{Deserialize, Serialize};

use super::fidelity::{self, FidelityForm, LINEAR_EXPONENT};

/// The largest dimension of φ.
pub const RANK: usize = 3;

/// φ(τ), or Sφ(τ), padded with zeros to [`RANK`].
pub type Features = [f64; RANK];

/// The hyperparameters (σ², ρ, L, λ) in their natural units: the signal variance, the length
/// scales of θ, the Cholesky factor of the budget covariance S and the noise variance. A MAP fit
/// finds them; [`Kernel::new`] prepares them for evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Hyper {
    pub signal_variance: f64,
    /// ρ_j in θ's units.
    pub length_scales: Vec<f64>,
    /// L's lower triangle row by row: [l00, l10, l11] (rank 2) or [l00, l10, l11, l20, l21, l22]
    /// (rank 3), at any overall scale (S is normalised).
    pub tau_cholesky: Vec<f64>,
    /// λ, the learned noise variance.
    pub noise_variance: f64,
    /// β of the budget feature g(τ) = (τ/τ_max)^β (1: the linear kernel).
    #[serde(default = "linear_exponent")]
    pub tau_exponent: f64,
    /// σ_c², the variance of the shared learning curve's coefficient (0 but in `shared`).
    #[serde(default)]
    pub shared_variance: f64,
}

fn linear_exponent() -> f64 {
    LINEAR_EXPONENT
}

/// The rank of S that a lower triangle of `len` entries spans.
pub fn rank_of(len: usize) -> usize {
    match len {
        3 => 2,
        6 => 3,
        _ => panic!("a budget Cholesky factor has 3 or 6 entries, not {len}"),
    }
}

/// The entries (a, b), b ≤ a, of a lower triangle with `rank` rows, in their storage order
/// (row by row): the i-th item is stored at index i.
pub fn triangle(rank: usize) -> impl Iterator<Item = (usize, usize)> {
    (0..rank).flat_map(|a| (0..=a).map(move |b| (a, b)))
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

/// φ(τ) for S of `rank`, given g(τ).
fn features(g: f64, rank: usize) -> Features {
    [1.0, g, if rank == RANK { g * g } else { 0.0 }]
}

/// The multi-fidelity covariance of the module docs, ready for evaluation (S normalised, 1/ρ²
/// precomputed): the one function every posterior, fit and acquisition evaluates, O(n²) times
/// a suggestion, hence the precomputation.
#[derive(Debug, Clone, PartialEq)]
pub struct Kernel {
    pub signal_variance: f64,
    pub inv_ls2: Vec<f64>,
    /// S, normalised at τ_max (zero beyond `rank`).
    pub s: [Features; RANK],
    /// The dimension of φ: 2, or 3 in the quadratic form.
    pub rank: usize,
    pub tau_max: f64,
    /// β of g(τ).
    pub tau_exponent: f64,
    /// σ_c² of the shared learning curve.
    pub shared_variance: f64,
}

impl Kernel {
    pub fn new(h: &Hyper, tau_max: f64) -> Kernel {
        Kernel {
            signal_variance: h.signal_variance,
            inv_ls2: h.length_scales.iter().map(|l| 1.0 / (l * l)).collect(),
            s: normalised_s(&h.tau_cholesky),
            rank: rank_of(h.tau_cholesky.len()),
            tau_max,
            tau_exponent: h.tau_exponent,
            shared_variance: h.shared_variance,
        }
    }

    pub fn dim(&self) -> usize {
        self.inv_ls2.len()
    }

    /// g(τ), the budget feature.
    pub fn feature(&self, tau: f64) -> f64 {
        fidelity::feature(tau, self.tau_max, self.tau_exponent)
    }

    /// φ(τ).
    pub fn phi(&self, tau: f64) -> Features {
        features(self.feature(tau), self.rank)
    }

    /// ψ(τ) = g(τ) − 1, the shared learning curve's shape (0 at τ_max).
    pub fn psi(&self, tau: f64) -> f64 {
        self.feature(tau) - 1.0
    }

    /// σ_c² ψ(τ) ψ(τ′): the shared curve's covariance, independent of θ.
    pub fn shared(&self, ta: f64, tb: f64) -> f64 {
        if self.shared_variance == 0.0 {
            0.0
        } else {
            self.shared_variance * self.psi(ta) * self.psi(tb)
        }
    }

    pub fn r2(&self, a: &[f64], b: &[f64]) -> f64 {
        a.iter()
            .zip(b)
            .zip(&self.inv_ls2)
            .map(|((a, b), w)| (a - b) * (a - b) * w)
            .sum()
    }

    /// φᵀ S φ′, over the form's rank only (evaluated O(n²) times a suggestion).
    pub fn tau_part(&self, p: Features, q: Features) -> f64 {
        let sq = self.s_phi(q);
        (0..self.rank).map(|i| p[i] * sq[i]).sum()
    }

    /// S φ: k(z, (θ′, τ′)) = σ² M52 · (Sφ(τ))ᵀ φ(τ′).
    pub fn s_phi(&self, p: Features) -> Features {
        let mut out = [0.0; RANK];
        for (o, row) in out.iter_mut().zip(&self.s[..self.rank]) {
            *o = (0..self.rank).map(|j| row[j] * p[j]).sum();
        }
        out
    }

    pub fn k(&self, a: &[f64], ta: f64, b: &[f64], tb: f64) -> f64 {
        self.signal_variance * m52(self.r2(a, b)) * self.tau_part(self.phi(ta), self.phi(tb))
            + self.shared(ta, tb)
    }

    /// Prior variance of f at budget τ.
    pub fn prior_var(&self, tau: f64) -> f64 {
        let p = self.phi(tau);
        self.signal_variance * self.tau_part(p, p) + self.shared(tau, tau)
    }

    /// ∂k/∂a_j for j in 0..d (a's budget fixed): σ² · dM52/dr² · 2(a_j − b_j)/ρ_j² · φᵀSφ′
    /// (the shared curve does not depend on θ).
    pub fn grad_a(&self, a: &[f64], ta: f64, b: &[f64], tb: f64, out: &mut [f64]) {
        let c = self.signal_variance
            * dm52_dr2(self.r2(a, b))
            * self.tau_part(self.phi(ta), self.phi(tb));
        for j in 0..a.len() {
            out[j] = c * 2.0 * (a[j] - b[j]) * self.inv_ls2[j];
        }
    }
}

fn dot(a: &Features, b: &Features) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// L as a matrix from its lower triangle, zero beyond its rank.
fn cholesky_matrix(l: &[f64]) -> [Features; RANK] {
    let mut m = [[0.0; RANK]; RANK];
    for ((a, b), v) in triangle(rank_of(l.len())).zip(l) {
        m[a][b] = *v;
    }
    m
}

/// S = L Lᵀ / (φ(τ_max)ᵀ L Lᵀ φ(τ_max)); φ(τ_max) = (1, 1, 1), as g(τ_max) = 1.
pub fn normalised_s(l: &[f64]) -> [Features; RANK] {
    let m = cholesky_matrix(l);
    let s: [Features; RANK] = std::array::from_fn(|i| std::array::from_fn(|j| dot(&m[i], &m[j])));
    // Summed as s00 + 2 s01 + s11 + …, the order the rank-2 kernel always used, so that its
    // numbers stay the same to the last bit.
    let mut nu = 0.0;
    for (i, row) in s.iter().enumerate() {
        for (j, v) in row[..=i].iter().enumerate() {
            nu += if i == j { *v } else { 2.0 * v };
        }
    }
    s.map(|row| row.map(|v| v / nu))
}

/// The number of hyperparameters in the optimised vector u (see [`Params`]).
pub fn n_params(d: usize, form: FidelityForm) -> usize {
    d + 5 + form.extra_params()
}

/// The optimisation coordinates u = (log σ², log ρ_1..d, L's triangle, [β], [log σ_c²],
/// log λ): the positive ones in log space (L's diagonal too), L's off-diagonal and β
/// unconstrained; β only in the forms that learn it (the others pin it at 1), σ_c² only in
/// `shared` (the others pin it at 0). λ is always last.
#[derive(Debug, Clone, Copy)]
pub struct Params;

impl Params {
    pub fn to_u(h: &Hyper, form: FidelityForm) -> Vec<f64> {
        let mut u = vec![h.signal_variance.ln()];
        u.extend(h.length_scales.iter().map(|l| l.ln()));
        for ((a, b), l) in triangle(form.rank()).zip(&h.tau_cholesky) {
            u.push(if a == b { l.ln() } else { *l });
        }
        if form.has_exponent() {
            u.push(h.tau_exponent);
        }
        if form.has_shared_curve() {
            u.push(h.shared_variance.ln());
        }
        u.push(h.noise_variance.ln());
        u
    }

    /// Where β sits in u (when the form learns it); σ_c² follows it.
    pub fn exponent_index(d: usize, form: FidelityForm) -> usize {
        d + 1 + form.cholesky_len()
    }

    pub fn from_u(u: &[f64], form: FidelityForm) -> Hyper {
        let nl = form.cholesky_len();
        let d = u.len()
            - 2
            - nl
            - usize::from(form.has_exponent())
            - usize::from(form.has_shared_curve());
        let at = Params::exponent_index(d, form);
        let tau_cholesky = triangle(form.rank())
            .zip(&u[d + 1..d + 1 + nl])
            .map(|((a, b), v)| if a == b { v.exp() } else { *v })
            .collect();
        Hyper {
            signal_variance: u[0].exp(),
            length_scales: u[1..=d].iter().map(|v| v.exp()).collect(),
            tau_cholesky,
            noise_variance: u[u.len() - 1].exp(),
            tau_exponent: if form.has_exponent() {
                u[at]
            } else {
                LINEAR_EXPONENT
            },
            shared_variance: if form.has_shared_curve() {
                u[at + 1].exp()
            } else {
                0.0
            },
        }
    }
}

/// The kernel entry k(i, j) and its derivatives with respect to u's kernel coordinates
/// (σ², ρ, L, [β], [σ_c²]: all but the last, λ), written into `grad` (length n_params − 1).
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
    // q = (Lᵀφ)·(Lᵀφ′) / |Lᵀφ_max|², φ_max = (1, 1, 1).
    let rank = form.rank();
    let l = cholesky_matrix(&h.tau_cholesky);
    let beta = h.tau_exponent;
    let p = features(fidelity::feature(ta, tau_max, beta), rank);
    let pq = features(fidelity::feature(tb, tau_max, beta), rank);
    let lt = |x: &Features| -> Features {
        std::array::from_fn(|c| (c..RANK).map(|r| l[r][c] * x[r]).sum())
    };
    let (u, v, w) = (lt(&p), lt(&pq), lt(&[1.0; RANK]));
    let num = dot(&u, &v);
    let nu = dot(&w, &w);
    let q = num / nu;
    let k = sig * m * q;
    grad[0] = k;
    for j in 0..d {
        // ∂r²/∂log ρ_j = −2 (Δ_j/ρ_j)².
        grad[1 + j] = sig * dm * (-2.0 * grad[1 + j]) * q;
    }
    let sm = sig * m;
    for (i, (r, c)) in triangle(rank).enumerate() {
        // ∂num/∂L_rc = φ_r v_c + u_c φ′_r, ∂nu/∂L_rc = 2 w_c; the diagonal is in log space.
        let dnum = p[r] * v[c] + u[c] * pq[r];
        let dq = (dnum - q * 2.0 * w[c]) / nu;
        grad[d + 1 + i] = sm * dq * if r == c { l[r][c] } else { 1.0 };
    }
    let at = Params::exponent_index(d, form);
    if form.has_exponent() {
        // g(τ_max) = 1 whatever β, so only num moves: ∂num/∂g_a = (l10, l11)·v, likewise for b.
        let dga = fidelity::dfeature_dexponent(ta, tau_max, beta);
        let dgb = fidelity::dfeature_dexponent(tb, tau_max, beta);
        let dnum =
            (l[1][0] * v[0] + l[1][1] * v[1]) * dga + (l[1][0] * u[0] + l[1][1] * u[1]) * dgb;
        grad[at] = sm * dnum / nu;
        if form.has_shared_curve() {
            // σ_c² ψ_a ψ_b with ψ = g − 1: ∂/∂β = σ_c² (ψ′_a ψ_b + ψ_a ψ′_b), ∂/∂log σ_c² = itself.
            let c = h.shared_variance;
            let (pa, pb) = (p[1] - 1.0, pq[1] - 1.0);
            grad[at] += c * (dga * pb + pa * dgb);
            grad[at + 1] = c * pa * pb;
            return k + c * pa * pb;
        }
    }
    k
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector, SymmetricEigen};
    use proptest::prelude::*;

    fn hyper(d: usize) -> Hyper {
        Hyper {
            signal_variance: 1.7,
            length_scales: (0..d).map(|j| 0.3 + 0.2 * j as f64).collect(),
            tau_cholesky: vec![0.8, -0.3, 0.5],
            noise_variance: 0.1,
            tau_exponent: 1.0,
            shared_variance: 0.0,
        }
    }

    fn power(d: usize, beta: f64) -> Hyper {
        Hyper {
            tau_exponent: beta,
            ..hyper(d)
        }
    }

    fn shared(d: usize, beta: f64) -> Hyper {
        Hyper {
            shared_variance: 0.6,
            ..power(d, beta)
        }
    }

    fn quadratic(d: usize) -> Hyper {
        Hyper {
            tau_cholesky: vec![0.8, -0.3, 0.5, 0.4, -0.6, 0.7],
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
        for h in [hyper(2), quadratic(2)] {
            let k = Kernel::new(&h, 50.0);
            assert!((k.tau_part(k.phi(50.0), k.phi(50.0)) - 1.0).abs() < 1e-15);
            assert!((k.prior_var(50.0) - 1.7).abs() < 1e-14);
        }
    }

    #[test]
    fn hyper_gradients_match_finite_differences() {
        let cases = [
            (hyper(3), FidelityForm::Linear),
            (power(3, -1.0), FidelityForm::Power),
            (power(3, 0.4), FidelityForm::Power),
            (quadratic(3), FidelityForm::Quadratic),
            (shared(3, -1.2), FidelityForm::Shared),
            (shared(3, 0.7), FidelityForm::Shared),
        ];
        for (h, form) in cases {
            let (a, b) = ([0.1, 0.5, -0.2], [0.4, 0.1, 0.3]);
            let (ta, tb, tmax) = (20.0, 70.0, 100.0);
            let u0 = Params::to_u(&h, form);
            assert_eq!(u0.len(), n_params(3, form));
            let back = Params::from_u(&u0, form);
            assert_eq!(back.tau_exponent, h.tau_exponent);
            assert!((back.shared_variance - h.shared_variance).abs() < 1e-14);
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
            // The value agrees with the Kernel form, and with φ(τ) = (1, g) or (1, g, g²),
            // g = (τ/τ_max)^β, S = L Lᵀ / |Lᵀ(1, …, 1)|² written out with nalgebra, and the
            // shared curve σ_c² (g_a − 1)(g_b − 1).
            let k = Kernel::new(&h, tmax);
            let direct = k.k(&a, ta, &b, tb);
            let v = k_and_grad_u(&h, form, &a, ta, &b, tb, tmax, &mut scratch);
            assert!((v - direct).abs() < 1e-14);
            let r = form.rank();
            let mut l = DMatrix::zeros(r, r);
            let mut entries = h.tau_cholesky.iter();
            for i in 0..r {
                for j in 0..=i {
                    l[(i, j)] = *entries.next().expect("a full triangle");
                }
            }
            let s = &l * l.transpose();
            let phi = |t: f64| {
                let g = (t / tmax).powf(h.tau_exponent);
                DVector::from_iterator(r, [1.0, g, g * g].into_iter().take(r))
            };
            let ones = DVector::from_element(r, 1.0);
            let q = (phi(ta).transpose() * &s * phi(tb))[0] / (ones.transpose() * &s * &ones)[0];
            let g = |t: f64| (t / tmax).powf(h.tau_exponent);
            let by_hand = h.signal_variance * m52(k.r2(&a, &b)) * q
                + h.shared_variance * (g(ta) - 1.0) * (g(tb) - 1.0);
            assert!((by_hand - direct).abs() < 1e-12 * direct.abs().max(1.0));
        }
    }

    #[test]
    fn theta_gradient_matches_finite_differences_and_vanishes_at_r_zero() {
        for h in [hyper(3), power(3, -1.3), quadratic(3), shared(3, -0.9)] {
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
            third in prop::option::of((-3.0f64..3.0, -3.0f64..3.0, 0.01f64..3.0)),
            ls in (0.05f64..5.0, 0.05f64..5.0),
            beta in -3.0f64..3.0,
            curve in prop::option::of(0.0f64..5.0),
        ) {
            // Rank 3 is the quadratic form, whose β is 1.
            let (tau_cholesky, tau_exponent) = match third {
                None => (vec![l.0, l.1, l.2], beta),
                Some(t) => (vec![l.0, l.1, l.2, t.0, t.1, t.2], 1.0),
            };
            let h = Hyper {
                signal_variance: 2.0,
                length_scales: vec![ls.0, ls.1],
                tau_cholesky,
                noise_variance: 0.0,
                tau_exponent,
                shared_variance: curve.unwrap_or(0.0),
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
