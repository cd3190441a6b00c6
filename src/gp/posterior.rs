//! The GP posterior by a Cholesky factor kept in packed rows: row i of L is contiguous, so
//! appending an observation (or a fantasy) is one forward solve, O(n²), and both triangular
//! solves run over contiguous memory. No matrix is ever inverted.
//!
//! Many rows at once (a model built from scratch, or caught up after a pause) are factored in
//! aligned blocks of `BLOCK` rows by dense level-3 kernels (see `block`): rows of every
//! complete block [bB, (b+1)B) come from the blocked algorithm, the rows of the last, partial
//! block from forward solves. `extend` restores that form, recomputing a block that appends
//! completed row by row, so the factor's bits depend on the data alone, not on how `extend`
//! calls were grouped: a restarted server that rebuilds its model in one call answers exactly
//! as the one that grew it observation by observation. `append` (fantasies) stays one forward
//! solve.
//!
//! Total noise of a point is max(λ + v, jitter); when the factorisation meets a non-positive
//! pivot the jitter grows tenfold and the factor is rebuilt, so it never fails. The jitter in
//! force is published with the model.

use super::block::{self, BLOCK};
use super::kernel::{Features, Kernel};
use super::packed::PackedRows;
use rayon::prelude::*;

/// The GP posterior given some observations (and fantasies): means, variances, covariances and
/// their gradients, by a packed Cholesky factor grown in O(n²) a point. Cloning shares the
/// factor's rows, so a clone with a few fantasies appended costs only those rows.
#[derive(Debug, Clone)]
pub struct Posterior {
    kernel: Kernel,
    prior_mean: f64,
    jitter: f64,
    d: usize,
    thetas: Vec<f64>,
    taus: Vec<f64>,
    /// λ + v of each point, before the jitter floor.
    raw_noise: Vec<f64>,
    y: Vec<f64>,
    /// L, shared with the posterior this one was cloned from (fantasies own only their rows).
    chol: PackedRows,
    /// Rows 0..blocked of `chol` are complete blocks factored by the blocked algorithm.
    blocked: usize,
    /// β = L⁻¹ (y − m), extended by each append.
    beta: Vec<f64>,
    /// α = K⁻¹ (y − m) = L⁻ᵀ β.
    alpha: Vec<f64>,
}

const MAX_JITTER_STEPS: usize = 30;

impl Posterior {
    /// An empty posterior: the prior.
    pub fn prior(kernel: Kernel, prior_mean: f64, jitter: f64) -> Posterior {
        let d = kernel.dim();
        Posterior {
            kernel,
            prior_mean,
            jitter,
            d,
            thetas: Vec::new(),
            taus: Vec::new(),
            raw_noise: Vec::new(),
            y: Vec::new(),
            chol: PackedRows::default(),
            blocked: 0,
            beta: Vec::new(),
            alpha: Vec::new(),
        }
    }

    pub fn kernel(&self) -> &Kernel {
        &self.kernel
    }

    pub fn prior_mean(&self) -> f64 {
        self.prior_mean
    }

    /// The floor on total noise in force (grown if a factorisation needed it).
    pub fn jitter(&self) -> f64 {
        self.jitter
    }

    pub fn n(&self) -> usize {
        self.y.len()
    }

    pub fn theta(&self, i: usize) -> &[f64] {
        &self.thetas[i * self.d..(i + 1) * self.d]
    }

    pub fn tau(&self, i: usize) -> f64 {
        self.taus[i]
    }

    /// K⁻¹ (y − m).
    pub fn alpha(&self) -> &[f64] {
        &self.alpha
    }

    /// Adds one observation (or fantasy) y at (θ, τ) with noise λ + v: O(n²).
    pub fn append(&mut self, theta: &[f64], tau: f64, y: f64, raw_noise: f64) {
        self.thetas.extend_from_slice(theta);
        self.taus.push(tau);
        self.raw_noise.push(raw_noise);
        self.y.push(y);
        let i = self.y.len() - 1;
        if !self.factor_row(i) {
            self.refactor();
        }
        self.update_alpha();
    }

    /// Adds many points, refreshing α once at the end.
    pub fn extend(&mut self, points: impl IntoIterator<Item = (Vec<f64>, f64, f64, f64)>) {
        for (theta, tau, y, noise) in points {
            self.thetas.extend_from_slice(&theta);
            self.taus.push(tau);
            self.raw_noise.push(noise);
            self.y.push(y);
        }
        if !self.factor_from(self.beta.len()) {
            self.refactor();
        }
        self.update_alpha();
    }

    /// Factors every complete block from `blocked` on, then forward-solves the remaining rows
    /// from `from` (the rows factored so far) or from the last block recomputed, whichever is
    /// later; false on a non-positive pivot.
    fn factor_from(&mut self, from: usize) -> bool {
        let n = self.n();
        let mut next = from;
        while self.blocked + BLOCK <= n {
            if !self.factor_block(self.blocked) {
                return false;
            }
            self.blocked += BLOCK;
            next = self.blocked;
        }
        (next..n).all(|i| self.factor_row(i))
    }

    /// Rows s..s+BLOCK of L and their β by the blocked algorithm (rows 0..s in place).
    fn factor_block(&mut self, s: usize) -> bool {
        self.chol.truncate(s * (s + 1) / 2);
        self.beta.truncate(s);
        let k = BLOCK;
        // Kernel values cost as much as the flops at small d: they are filled in parallel,
        // each by the same call (same argument order) as in `factor_row`, so the bits agree.
        let mut cross = vec![0.0; s * k];
        cross
            .par_chunks_mut(s.max(1))
            .enumerate()
            .for_each(|(r, col)| {
                let (ti, i) = (self.taus[s + r], s + r);
                for (j, c) in col.iter_mut().enumerate() {
                    *c = self
                        .kernel
                        .k(self.theta(i), ti, self.theta(j), self.taus[j]);
                }
            });
        let mut corner = vec![0.0; k * k];
        for (c, col) in corner.chunks_mut(k).enumerate() {
            let j = s + c;
            col[c] = self.kernel.prior_var(self.taus[j]) + self.raw_noise[j].max(self.jitter);
            for (r, v) in col.iter_mut().enumerate().skip(c + 1) {
                let i = s + r;
                *v = self
                    .kernel
                    .k(self.theta(i), self.taus[i], self.theta(j), self.taus[j]);
            }
        }
        if !block::factor_rows(&mut self.chol.contiguous(), s, &mut cross, &mut corner) {
            return false;
        }
        for i in s..s + k {
            let r = self.row(i);
            let b = (self.y[i] - self.prior_mean - dot(&r[..i], &self.beta)) / r[i];
            self.beta.push(b);
        }
        true
    }

    /// Computes row i of L (rows 0..i are in place) and β_i; false on a non-positive pivot.
    fn factor_row(&mut self, i: usize) -> bool {
        let start = i * (i + 1) / 2;
        self.chol.truncate(start);
        self.beta.truncate(i);
        let ti = self.taus[i];
        let mut row = Vec::with_capacity(i + 1);
        for j in 0..i {
            row.push(
                self.kernel
                    .k(self.theta(i), ti, self.theta(j), self.taus[j]),
            );
        }
        self.forward_in_place(&mut row);
        let diag = self.kernel.prior_var(ti) + self.raw_noise[i].max(self.jitter) - dot(&row, &row);
        if !(diag > 0.0 && diag.is_finite()) {
            return false;
        }
        let lii = diag.sqrt();
        let b = (self.y[i] - self.prior_mean - dot(&row, &self.beta)) / lii;
        row.push(lii);
        self.chol.push_row(&row);
        self.beta.push(b);
        true
    }

    /// Rebuilds the whole factor with a tenfold jitter until it succeeds.
    fn refactor(&mut self) {
        let scale = self.kernel.signal_variance.max(f64::MIN_POSITIVE);
        for _ in 0..MAX_JITTER_STEPS {
            self.jitter = (self.jitter * 10.0).max(1e-12 * scale);
            self.chol.clear();
            self.beta.clear();
            self.blocked = 0;
            if self.factor_from(0) {
                return;
            }
        }
        panic!("Cholesky failed even with jitter {}", self.jitter);
    }

    fn update_alpha(&mut self) {
        let mut a = self.beta.clone();
        self.backward_in_place(&mut a);
        self.alpha = a;
    }

    fn row(&self, i: usize) -> &[f64] {
        self.chol.row(i)
    }

    /// b ← L⁻¹ b for the first b.len() rows.
    pub fn forward_in_place(&self, b: &mut [f64]) {
        for i in 0..b.len() {
            let r = self.row(i);
            b[i] = (b[i] - dot(&r[..i], &b[..i])) / r[i];
        }
    }

    /// b ← L⁻ᵀ b.
    pub fn backward_in_place(&self, b: &mut [f64]) {
        for j in (0..b.len()).rev() {
            let r = self.row(j);
            b[j] /= r[j];
            let bj = b[j];
            for (bi, lji) in b[..j].iter_mut().zip(&r[..j]) {
                *bi -= lji * bj;
            }
        }
    }

    /// b ← K⁻¹ b.
    pub fn solve_in_place(&self, b: &mut [f64]) {
        self.forward_in_place(b);
        self.backward_in_place(b);
    }

    /// Solves K xᵢ = bᵢ for many right-hand sides at once: each row of L is read once per pass
    /// for all of them, which at large n turns a memory-bound loop into a cache-resident one.
    pub fn solve_many(&self, cols: &mut [Vec<f64>]) {
        let n = self.n();
        for i in 0..n {
            let r = self.row(i);
            for c in cols.iter_mut() {
                c[i] = (c[i] - dot(&r[..i], &c[..i])) / r[i];
            }
        }
        for j in (0..n).rev() {
            let r = self.row(j);
            for c in cols.iter_mut() {
                c[j] /= r[j];
                let cj = c[j];
                for (ci, lji) in c[..j].iter_mut().zip(&r[..j]) {
                    *ci -= lji * cj;
                }
            }
        }
    }

    /// k(X, (θ, τ)) into `out` (length n).
    pub fn cross(&self, theta: &[f64], tau: f64, out: &mut Vec<f64>) {
        out.clear();
        out.extend((0..self.n()).map(|i| self.kernel.k(self.theta(i), self.taus[i], theta, tau)));
    }

    /// M52(θ_i, θ) for every observed i, and φ(τ_i)ᵀS: then k(x_i, (θ, τ)) = σ² m_i (Sφ_i)ᵀφ(τ)
    /// plus the shared curve's [`Kernel::shared`], which does not depend on θ.
    pub fn m52_column(&self, theta: &[f64], out: &mut Vec<f64>) {
        out.clear();
        out.extend((0..self.n()).map(|i| super::kernel::m52(self.kernel.r2(self.theta(i), theta))));
    }

    /// Sφ(τ_i) of observation i.
    pub fn s_phi(&self, i: usize) -> Features {
        self.kernel.s_phi(self.kernel.phi(self.taus[i]))
    }

    pub fn mean(&self, theta: &[f64], tau: f64) -> f64 {
        let mut k = Vec::new();
        self.cross(theta, tau, &mut k);
        self.prior_mean + dot(&k, &self.alpha)
    }

    /// Posterior mean and variance of f (no noise) at (θ, τ).
    pub fn mean_var(&self, theta: &[f64], tau: f64) -> (f64, f64) {
        let mut k = Vec::new();
        self.cross(theta, tau, &mut k);
        let mean = self.prior_mean + dot(&k, &self.alpha);
        self.forward_in_place(&mut k);
        let var = (self.kernel.prior_var(tau) - dot(&k, &k)).max(0.0);
        (mean, var)
    }

    /// Posterior covariance of f between two points.
    pub fn cov(&self, a: (&[f64], f64), b: (&[f64], f64)) -> f64 {
        let (mut ka, mut kb) = (Vec::new(), Vec::new());
        self.cross(a.0, a.1, &mut ka);
        self.cross(b.0, b.1, &mut kb);
        self.forward_in_place(&mut ka);
        self.forward_in_place(&mut kb);
        self.kernel.k(a.0, a.1, b.0, b.1) - dot(&ka, &kb)
    }

    /// Mean and its gradient in θ (budget fixed).
    pub fn mean_grad(&self, theta: &[f64], tau: f64) -> (f64, Vec<f64>) {
        let mut mean = self.prior_mean;
        let mut grad = vec![0.0; self.d];
        let mut g = vec![0.0; self.d];
        for i in 0..self.n() {
            let (xi, ti) = (self.theta(i), self.taus[i]);
            mean += self.alpha[i] * self.kernel.k(theta, tau, xi, ti);
            self.kernel.grad_a(theta, tau, xi, ti, &mut g);
            for (gr, gj) in grad.iter_mut().zip(&g) {
                *gr += self.alpha[i] * gj;
            }
        }
        (mean, grad)
    }

    /// Mean, variance and their gradients in θ (budget fixed).
    pub fn mean_var_grad(&self, theta: &[f64], tau: f64) -> (f64, f64, Vec<f64>, Vec<f64>) {
        let n = self.n();
        let d = self.d;
        let mut k = Vec::new();
        self.cross(theta, tau, &mut k);
        let mean = self.prior_mean + dot(&k, &self.alpha);
        // jac[j][i] = ∂k(θ, x_i)/∂θ_j.
        let mut jac = vec![vec![0.0; n]; d];
        let mut g = vec![0.0; d];
        for i in 0..n {
            self.kernel
                .grad_a(theta, tau, self.theta(i), self.taus[i], &mut g);
            for (col, gj) in jac.iter_mut().zip(&g) {
                col[i] = *gj;
            }
        }
        let dmean: Vec<f64> = jac.iter().map(|c| dot(c, &self.alpha)).collect();
        let mut v = k.clone();
        self.solve_in_place(&mut v);
        let kv = dot(&k, &v);
        let var = self.kernel.prior_var(tau) - kv;
        let dvar: Vec<f64> = jac.iter().map(|c| -2.0 * dot(c, &v)).collect();
        if var <= 0.0 {
            return (mean, 0.0, dmean, vec![0.0; d]);
        }
        (mean, var, dmean, dvar)
    }
}

/// A dot product with four accumulators, so the compiler can vectorise it.
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut s = [0.0; 4];
    let chunks = n / 4;
    for c in 0..chunks {
        let i = 4 * c;
        s[0] += a[i] * b[i];
        s[1] += a[i + 1] * b[i + 1];
        s[2] += a[i + 2] * b[i + 2];
        s[3] += a[i + 3] * b[i + 3];
    }
    let mut tail = 0.0;
    for i in 4 * chunks..n {
        tail += a[i] * b[i];
    }
    (s[0] + s[1]) + (s[2] + s[3]) + tail
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gp::kernel::Hyper;
    use nalgebra::{DMatrix, DVector};
    use rand::{Rng, SeedableRng};
    use rand_xoshiro::Xoshiro256PlusPlus;

    fn kernel(d: usize) -> Kernel {
        let h = Hyper {
            signal_variance: 1.3,
            length_scales: (0..d).map(|j| 0.4 + 0.3 * j as f64).collect(),
            tau_cholesky: vec![0.9, -0.4, 0.6],
            noise_variance: 0.05,
            tau_exponent: 1.0,
            shared_variance: 0.0,
        };
        Kernel::new(&h, 10.0)
    }

    struct Data {
        thetas: Vec<Vec<f64>>,
        taus: Vec<f64>,
        y: Vec<f64>,
        noise: Vec<f64>,
    }

    fn data(n: usize, d: usize, seed: u64) -> Data {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let thetas: Vec<Vec<f64>> = (0..n)
            .map(|_| (0..d).map(|_| rng.random()).collect())
            .collect();
        let taus = (0..n)
            .map(|_| [2.0, 5.0, 10.0][rng.random_range(0..3)])
            .collect();
        let y = (0..n).map(|_| rng.random::<f64>() * 3.0).collect();
        let noise = (0..n).map(|_| 0.05 + 0.1 * rng.random::<f64>()).collect();
        Data {
            thetas,
            taus,
            y,
            noise,
        }
    }

    fn build(k: &Kernel, m: f64, dt: &Data) -> Posterior {
        let mut p = Posterior::prior(k.clone(), m, 1e-10);
        p.extend((0..dt.y.len()).map(|i| (dt.thetas[i].clone(), dt.taus[i], dt.y[i], dt.noise[i])));
        p
    }

    /// Textbook dense GP algebra with nalgebra's LU solver, independent of the packed factor.
    fn dense(k: &Kernel, m: f64, dt: &Data, a: (&[f64], f64), b: (&[f64], f64)) -> (f64, f64) {
        let n = dt.y.len();
        let kxx = DMatrix::from_fn(n, n, |i, j| {
            k.k(&dt.thetas[i], dt.taus[i], &dt.thetas[j], dt.taus[j])
                + if i == j { dt.noise[i] } else { 0.0 }
        });
        let ka = DVector::from_fn(n, |i, _| k.k(&dt.thetas[i], dt.taus[i], a.0, a.1));
        let kb = DVector::from_fn(n, |i, _| k.k(&dt.thetas[i], dt.taus[i], b.0, b.1));
        let r = DVector::from_iterator(n, dt.y.iter().map(|y| y - m));
        let lu = kxx.lu();
        let mean = m + ka.dot(&lu.solve(&r).unwrap());
        let cov = k.k(a.0, a.1, b.0, b.1) - ka.dot(&lu.solve(&kb).unwrap());
        (mean, cov)
    }

    #[test]
    fn matches_a_dense_computation_on_random_data() {
        let k = kernel(3);
        for seed in 0..5 {
            let dt = data(40, 3, seed);
            let p = build(&k, 1.1, &dt);
            let a = [0.3, 0.8, 0.1];
            let b = [0.5, 0.2, 0.9];
            for tau in [2.0, 5.0, 10.0] {
                let (mean, var) = p.mean_var(&a, tau);
                let (dm, dv) = dense(&k, 1.1, &dt, (&a, tau), (&a, tau));
                assert!((mean - dm).abs() < 1e-9, "{mean} vs {dm}");
                assert!((var - dv).abs() < 1e-9, "{var} vs {dv}");
                let c = p.cov((&a, tau), (&b, 10.0));
                let (_, dc) = dense(&k, 1.1, &dt, (&a, tau), (&b, 10.0));
                assert!((c - dc).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn closed_forms_for_one_and_two_points() {
        let k = kernel(1);
        let m = 0.5;
        // n = 1: μ = m + k(x*, x)(y − m)/(k(x,x) + σn²), var = k** − k(x*,x)²/(k(x,x) + σn²).
        let (x, tx, y, s) = (0.2, 10.0, 2.0, 0.1);
        let mut p = Posterior::prior(k.clone(), m, 1e-12);
        p.append(&[x], tx, y, s);
        let (xs, ts) = (0.6, 5.0);
        let kxx = k.k(&[x], tx, &[x], tx) + s;
        let ksx = k.k(&[xs], ts, &[x], tx);
        let (mean, var) = p.mean_var(&[xs], ts);
        assert!((mean - (m + ksx * (y - m) / kxx)).abs() < 1e-14);
        assert!((var - (k.prior_var(ts) - ksx * ksx / kxx)).abs() < 1e-14);
        // n = 2: the 2×2 inverse written out.
        let (x2, t2, y2, s2) = (0.9, 2.0, -1.0, 0.2);
        p.append(&[x2], t2, y2, s2);
        let a11 = kxx;
        let a22 = k.k(&[x2], t2, &[x2], t2) + s2;
        let a12 = k.k(&[x], tx, &[x2], t2);
        let det = a11 * a22 - a12 * a12;
        let k1 = ksx;
        let k2 = k.k(&[xs], ts, &[x2], t2);
        let (r1, r2) = (y - m, y2 - m);
        let w1 = (a22 * r1 - a12 * r2) / det;
        let w2 = (-a12 * r1 + a11 * r2) / det;
        let quad = (a22 * k1 * k1 - 2.0 * a12 * k1 * k2 + a11 * k2 * k2) / det;
        let (mean, var) = p.mean_var(&[xs], ts);
        assert!((mean - (m + k1 * w1 + k2 * w2)).abs() < 1e-13);
        assert!((var - (k.prior_var(ts) - quad)).abs() < 1e-13);
    }

    #[test]
    fn duplicate_noiseless_points_escalate_the_jitter_instead_of_failing() {
        let k = kernel(2);
        let mut p = Posterior::prior(k, 0.0, 0.0);
        for _ in 0..4 {
            p.append(&[0.5, 0.5], 10.0, 1.0, 0.0);
        }
        assert!(p.jitter() > 0.0);
        let (mean, var) = p.mean_var(&[0.5, 0.5], 10.0);
        assert!((mean - 1.0).abs() < 1e-3 && (0.0..1e-3).contains(&var));
    }

    #[test]
    fn many_right_hand_sides_solve_like_one() {
        let p = build(&kernel(2), 0.0, &data(30, 2, 8));
        let mut cols: Vec<Vec<f64>> = (0..5)
            .map(|c| (0..30).map(|i| ((i * c) as f64).sin()).collect())
            .collect();
        let want: Vec<Vec<f64>> = cols
            .iter()
            .map(|c| {
                let mut c = c.clone();
                p.solve_in_place(&mut c);
                c
            })
            .collect();
        p.solve_many(&mut cols);
        assert_eq!(cols, want);
    }

    #[test]
    fn gradients_of_mean_and_variance_match_finite_differences() {
        let k = kernel(2);
        let dt = data(25, 2, 3);
        let p = build(&k, 0.7, &dt);
        let th = [0.37, 0.61];
        let (_, _, dm, dv) = p.mean_var_grad(&th, 5.0);
        for j in 0..2 {
            let e = 1e-6;
            let mut a = th;
            a[j] += e;
            let mut b = th;
            b[j] -= e;
            let (ma, va) = p.mean_var(&a, 5.0);
            let (mb, vb) = p.mean_var(&b, 5.0);
            assert!((dm[j] - (ma - mb) / (2.0 * e)).abs() < 1e-6);
            assert!((p.mean_grad(&th, 5.0).1[j] - dm[j]).abs() < 1e-12);
            assert!((dv[j] - (va - vb) / (2.0 * e)).abs() < 1e-6);
        }
    }

    fn points(dt: &Data) -> Vec<(Vec<f64>, f64, f64, f64)> {
        (0..dt.y.len())
            .map(|i| (dt.thetas[i].clone(), dt.taus[i], dt.y[i], dt.noise[i]))
            .collect()
    }

    /// The reference: one forward solve per row, as `append` always does.
    fn by_rows(k: &Kernel, m: f64, jitter: f64, pts: &[(Vec<f64>, f64, f64, f64)]) -> Posterior {
        let mut p = Posterior::prior(k.clone(), m, jitter);
        for (t, tau, y, v) in pts {
            p.append(t, *tau, *y, *v);
        }
        p
    }

    fn max_rel(a: &[f64], b: &[f64]) -> f64 {
        assert_eq!(a.len(), b.len());
        let scale = b.iter().fold(0.0f64, |s, x| s.max(x.abs())).max(1e-300);
        a.iter()
            .zip(b)
            .fold(0.0f64, |e, (x, y)| e.max((x - y).abs()))
            / scale
    }

    fn bits(p: &Posterior) -> Vec<u64> {
        (p.chol.to_vec().iter().chain(&p.beta).chain(&p.alpha))
            .map(|x| x.to_bits())
            .chain([p.jitter.to_bits()])
            .collect()
    }

    #[test]
    fn blocked_factor_matches_rows_and_a_dense_cholesky() {
        let k = kernel(3);
        let b = BLOCK;
        for n in [1, 2, b - 1, b, b + 1, 2 * b + 1, 600] {
            let dt = data(n, 3, n as u64);
            let pts = points(&dt);
            let rows = by_rows(&k, 0.4, 1e-10, &pts);
            // Dense K + noise and nalgebra's Cholesky, independent of both packed paths.
            let kxx = DMatrix::from_fn(n, n, |i, j| {
                k.k(&dt.thetas[i], dt.taus[i], &dt.thetas[j], dt.taus[j])
                    + if i == j { dt.noise[i] } else { 0.0 }
            });
            let l = kxx.cholesky().expect("SPD").l();
            let dense: Vec<f64> = (0..n)
                .flat_map(|i| (0..=i).map(move |j| (i, j)))
                .map(|(i, j)| l[(i, j)])
                .collect();
            assert!(max_rel(&rows.chol.to_vec(), &dense) < 1e-10);
            // Already factored: m rows; then k = n − m new ones in one call.
            for m in [
                0,
                1,
                n.saturating_sub(b + 1),
                n.saturating_sub(b),
                n.saturating_sub(b - 1),
                n - 1,
                n,
            ] {
                let mut p = Posterior::prior(k.clone(), 0.4, 1e-10);
                p.extend(pts[..m].iter().cloned());
                p.extend(pts[m..].iter().cloned());
                assert_eq!(p.blocked, n / b * b, "n {n} m {m}");
                let e = max_rel(&p.chol.to_vec(), &dense);
                assert!(e < 1e-10, "n {n} m {m}: factor off by {e:e}");
                assert!(max_rel(&p.chol.to_vec(), &rows.chol.to_vec()) < 1e-10);
                assert!(max_rel(&p.beta, &rows.beta) < 1e-10);
                assert!(max_rel(&p.alpha, &rows.alpha) < 1e-10);
                assert_eq!(p.jitter(), rows.jitter());
                for tau in [2.0, 10.0] {
                    let at = [0.3, 0.7, 0.5];
                    let ((m1, v1), (m2, v2)) = (p.mean_var(&at, tau), rows.mean_var(&at, tau));
                    assert!((m1 - m2).abs() < 1e-10 * m2.abs().max(1.0));
                    assert!((v1 - v2).abs() < 1e-10);
                }
            }
        }
    }

    #[test]
    fn the_bits_depend_on_the_data_not_on_how_calls_were_grouped() {
        let k = kernel(2);
        let n = 2 * BLOCK + 37;
        let pts = points(&data(n, 2, 11));
        let mut whole = Posterior::prior(k.clone(), 0.2, 1e-10);
        whole.extend(pts.iter().cloned());
        // Uneven chunks, some points appended one by one in between (completing blocks).
        let mut grown = Posterior::prior(k.clone(), 0.2, 1e-10);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
        let mut i = 0;
        while i < n {
            let c = rng.random_range(1..=BLOCK + 20).min(n - i);
            if rng.random::<bool>() {
                grown.extend(pts[i..i + c].iter().cloned());
            } else {
                for (t, tau, y, v) in &pts[i..i + c] {
                    grown.append(t, *tau, *y, *v);
                }
                grown.extend(std::iter::empty());
            }
            i += c;
        }
        assert_eq!(bits(&grown), bits(&whole));
        // Same bits on a second run and whatever the number of threads filling the kernel.
        for threads in [1, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let again = pool.install(|| {
                let mut p = Posterior::prior(k.clone(), 0.2, 1e-10);
                p.extend(pts.iter().cloned());
                p
            });
            assert_eq!(bits(&again), bits(&whole));
        }
    }

    #[test]
    fn near_singular_blocks_escalate_the_jitter_as_rows_do() {
        // 30 distinct points each observed 9 times with no noise: K is singular.
        let k = kernel(2);
        let dt = data(30, 2, 4);
        let f = |t: &[f64]| (3.0 * t[0]).sin() + t[1];
        let pts: Vec<_> = (0..9 * BLOCK / 4)
            .map(|i| {
                let t = dt.thetas[i % 30].clone();
                let y = f(&t);
                (t, 10.0, y, 0.0)
            })
            .collect();
        let rows = by_rows(&k, 0.0, 0.0, &pts);
        let mut p = Posterior::prior(k.clone(), 0.0, 0.0);
        p.extend(pts.iter().cloned());
        assert!(p.blocked >= 2 * BLOCK);
        assert!(p.jitter() > 0.0);
        assert_eq!(p.jitter(), rows.jitter());
        for t in &dt.thetas {
            let ((m1, v1), (m2, v2)) = (p.mean_var(t, 10.0), rows.mean_var(t, 10.0));
            assert!(
                (m1 - f(t)).abs() < 1e-6 && (m1 - m2).abs() < 1e-6,
                "{m1} {m2}"
            );
            assert!(v1 < 1e-6 && (v1 - v2).abs() < 1e-6);
        }
    }
}
