//! BESD's acquisition (docs/acquisition.md): the gain in score of one more experiment z = (θ, τ), per cost,
//!
//!   a_i = sign · μⁿ(θ′_i, τ_max),   b_i = Covⁿ((θ′_i, τ_max), z) / √(Varⁿ(z) + λ(z)),
//!   GiS(z) = h(a, b),   acquisition(z) = GiS(z) / cost(τ),
//!
//! over a discretisation Θ′ fixed for the whole suggestion, plus (optionally) the candidate's
//! own θ at τ_max, whose a and b then move with θ and enter the gradient.
//!
//! The kernel factorises as k(x, (θ, τ)) = σ² M52(θ_x, θ) (Sφ_x)ᵀ φ(τ), linear in φ(τ) of
//! dimension r (2, or 3 in the quadratic form): r solves per θ give the covariances at every
//! budget. For one budget the gradient costs one more solve, by the adjoint
//! e = K⁻¹ K(X, Θ′) g instead of d solves for ∂k/∂θ.
//!
//! The `shared` form adds σ_c² ψ(τ_x) ψ(τ) to k(x, (θ, τ)): the same for every θ, so its
//! solve is made once per Θ′ ([`SharedCurve`]); as ψ(τ_max) = 0 it leaves K(Θ′ at τ_max, X)
//! as it is.
//!
//! K(Θ′ at τ_max, X) is σ² M52(θ′_i, θ_x) · (Sφ_x)·φ(τ_max): the M52 factor depends on θ_x
//! alone, so it is stored once per distinct observed θ, not per observation, and its
//! symmetric part once (`prime_block`). A checkpointed history (each θ at every budget) then
//! keeps about 14 MB of it at n = 5,000 instead of 75 MB beside the 100 MB factor
//! (BENCHMARKS.md, memory).

use crate::acquisition::kg::Kg;
use crate::acquisition::prime_block::PrimeBlock;
use crate::gp::kernel::{dm52_dr2, m52, Features, RANK};
use crate::gp::posterior::{dot, Posterior};

/// One budget as the acquisition sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Budget {
    pub tau: f64,
    pub cost: f64,
    /// λ + v̄(τ), floored at the jitter: the noise of an experiment there.
    pub noise: f64,
}

/// BESD's acquisition over one posterior and one fixed Θ′: GiS at every budget of a θ, and its
/// gradient at one. What depends on Θ′ alone (μ there, the M52 part of K(Θ′, X)) is computed
/// once here, since a suggestion scores hundreds of θs against the same Θ′.
#[derive(Debug, Clone)]
pub struct Besd<'a> {
    post: &'a Posterior,
    sign: f64,
    /// Θ′ (fixed part), flattened.
    prime: Vec<f64>,
    /// sign · μ at Θ′.
    a: Vec<f64>,
    /// σ² M52(θ′_i, θ_u) for the distinct observed θs u (L × U): with `pm`, the whole of
    /// K(Θ′ at τ_max, X).
    kp: PrimeBlock,
    /// For every observation, the index u of its θ among the distinct ones.
    group: Vec<usize>,
    /// U, the number of distinct observed θs.
    uniq: usize,
    /// Sφ(τ_x) of every observation.
    sphi: Vec<Features>,
    /// (Sφ_x)·φ(τ_max) of every observation.
    pm: Vec<f64>,
    /// Sφ(τ_max).
    w: Features,
    own: bool,
    /// The shared learning curve's part, if the kernel has one.
    shared: Option<SharedCurve>,
    pub budgets: Vec<Budget>,
}

/// The θ-independent part of k(X, (θ, τ)) = … + ψ(τ) c, c_x = σ_c² ψ(τ_x), and what the
/// acquisition needs of it.
#[derive(Debug, Clone)]
struct SharedCurve {
    c: Vec<f64>,
    /// K⁻¹ c.
    u: Vec<f64>,
    /// K(Θ′ at τ_max, X) K⁻¹ c.
    prime: Vec<f64>,
    /// cᵀ K⁻¹ c.
    quad: f64,
}

/// Per-θ quantities shared by every budget.
struct Column {
    /// M52(θ_x, θ) for every observation.
    m: Vec<f64>,
    /// M52(θ′_i, θ) for Θ′.
    mp: Vec<f64>,
}

impl<'a> Besd<'a> {
    /// `prime`: the fixed part of Θ′; `own`: whether the candidate's θ joins it.
    pub fn new(
        post: &'a Posterior,
        sign: f64,
        prime: &[Vec<f64>],
        own: bool,
        budgets: Vec<Budget>,
    ) -> Besd<'a> {
        let k = post.kernel();
        let tau_max = k.tau_max;
        let n = post.n();
        let mut first = std::collections::HashMap::new();
        let mut distinct: Vec<usize> = Vec::new();
        let group: Vec<usize> = (0..n)
            .map(|x| {
                let key: Vec<u64> = post.theta(x).iter().map(|v| v.to_bits()).collect();
                *first.entry(key).or_insert_with(|| {
                    distinct.push(x);
                    distinct.len() - 1
                })
            })
            .collect();
        let columns: Vec<&[f64]> = distinct.iter().map(|&x| post.theta(x)).collect();
        let kp = PrimeBlock::new(prime, &columns, |a, b| k.signal_variance * m52(k.r2(a, b)));
        let sphi: Vec<Features> = (0..n).map(|x| post.s_phi(x)).collect();
        let mut besd = Besd {
            post,
            sign,
            a: prime.iter().map(|t| sign * post.mean(t, tau_max)).collect(),
            prime: prime.concat(),
            kp,
            group,
            uniq: distinct.len(),
            pm: sphi.iter().map(|s| s.iter().sum()).collect(),
            sphi,
            w: k.s_phi(k.phi(tau_max)),
            own,
            shared: None,
            budgets,
        };
        if k.shared_variance != 0.0 {
            let c: Vec<f64> = (0..n)
                .map(|x| k.shared_variance * k.psi(post.tau(x)))
                .collect();
            let mut u = c.clone();
            post.solve_in_place(&mut u);
            besd.shared = Some(SharedCurve {
                prime: besd.kp_times(&u),
                quad: dot(&c, &u),
                c,
                u,
            });
        }
        besd
    }

    fn d(&self) -> usize {
        self.post.kernel().dim()
    }

    fn lines(&self) -> usize {
        self.a.len()
    }

    fn prime_theta(&self, i: usize) -> &[f64] {
        let d = self.d();
        &self.prime[i * d..(i + 1) * d]
    }

    fn column(&self, theta: &[f64]) -> Column {
        let k = self.post.kernel();
        Column {
            m: (0..self.post.n())
                .map(|x| m52(k.r2(self.post.theta(x), theta)))
                .collect(),
            mp: (0..self.lines())
                .map(|i| m52(k.r2(self.prime_theta(i), theta)))
                .collect(),
        }
    }

    /// u summed over the observations of each distinct θ, weighted by pm: K(Θ′, X) u is then
    /// the stored rows times this.
    fn collapse(&self, u: &[f64]) -> Vec<f64> {
        let mut c = vec![0.0; self.uniq];
        for ((g, p), v) in self.group.iter().zip(&self.pm).zip(u) {
            c[*g] += p * v;
        }
        c
    }

    /// K(Θ′, X) u.
    fn kp_times(&self, u: &[f64]) -> Vec<f64> {
        if self.uniq == 0 {
            return vec![0.0; self.lines()];
        }
        self.kp
            .times_many(std::slice::from_ref(&self.collapse(u)))
            .remove(0)
    }

    /// GiS at θ for every budget (no cost division).
    pub fn gis_all(&self, theta: &[f64], kg: &mut Kg) -> Vec<f64> {
        self.gis_batch(std::slice::from_ref(&theta.to_vec()), kg)
            .remove(0)
    }

    /// GiS for every budget at each of a batch of θs: their solves and their products with
    /// K(Θ′, X) share one pass over the factor and over K(Θ′, X).
    pub fn gis_batch(&self, thetas: &[Vec<f64>], kg: &mut Kg) -> Vec<Vec<f64>> {
        let k = self.post.kernel();
        let s2 = k.signal_variance;
        let n = self.post.n();
        let cols: Vec<Column> = thetas.iter().map(|t| self.column(t)).collect();
        // r right-hand sides per θ: k(X, (θ, τ)) = Σ_q φ_q(τ) A_q.
        let r = k.rank;
        let rhs: Vec<Vec<f64>> = cols
            .iter()
            .flat_map(|c| {
                (0..r).map(move |q| (0..n).map(|x| s2 * c.m[x] * self.sphi[x][q]).collect())
            })
            .collect();
        let mut u = rhs.clone();
        self.post.solve_many(&mut u);
        let mut prod = vec![vec![0.0; self.lines()]; u.len()];
        if self.uniq > 0 {
            let collapsed: Vec<Vec<f64>> = u.iter().map(|uc| self.collapse(uc)).collect();
            prod = self.kp.times_many(&collapsed);
        }
        let mut a = self.a.clone();
        if self.own {
            a.push(0.0);
        }
        let mut b = vec![0.0; a.len()];
        let mut out = Vec::with_capacity(thetas.len());
        for (t_i, col) in cols.iter().enumerate() {
            let ks = &rhs[r * t_i..r * (t_i + 1)];
            let us = &u[r * t_i..r * (t_i + 1)];
            let cs = &prod[r * t_i..r * (t_i + 1)];
            // Q_pq = A_pᵀ K⁻¹ A_q, and the own line's k(X, (θ, τ_max)) = Σ_q A_q.
            let mut qm = [[0.0; RANK]; RANK];
            for p in 0..r {
                for q in p..r {
                    qm[p][q] = dot(&ks[p], &us[q]);
                    qm[q][p] = qm[p][q];
                }
            }
            let kown: Vec<f64> = (0..n).map(|x| ks.iter().map(|kq| kq[x]).sum()).collect();
            let o: Vec<f64> = us.iter().map(|uq| dot(&kown, uq)).collect();
            // The shared curve's cross terms: A_pᵀ K⁻¹ c, and the own line's.
            let shared = self.shared.as_ref().map(|sc| {
                let qc: Features =
                    std::array::from_fn(|p| if p < r { dot(&ks[p], &sc.u) } else { 0.0 });
                (sc, qc, dot(&kown, &sc.u))
            });
            if self.own {
                a[self.lines()] =
                    self.sign * (self.post.prior_mean() + dot(&kown, self.post.alpha()));
            }
            let per_budget = self
                .budgets
                .iter()
                .map(|bud| {
                    let phi = k.phi(bud.tau);
                    let ws = dot(&self.w, &phi);
                    // φᵀQφ over the upper triangle, in the order of the rank-2 formula
                    // q00 + 2t q01 + t² q11 (so that its numbers stay the same to the bit).
                    let mut explained = 0.0;
                    for p in 0..r {
                        for q in p..r {
                            let twice = if p == q { 1.0 } else { 2.0 };
                            explained += twice * phi[p] * phi[q] * qm[p][q];
                        }
                    }
                    let psi = k.psi(bud.tau);
                    if let Some((sc, qc, _)) = &shared {
                        let cross: f64 = (0..r).map(|p| phi[p] * qc[p]).sum();
                        explained += 2.0 * psi * cross + psi * psi * sc.quad;
                    }
                    let var = (k.prior_var(bud.tau) - explained).max(0.0);
                    let s = (var + bud.noise).sqrt();
                    for i in 0..self.lines() {
                        let mut c: f64 = (0..r).map(|q| phi[q] * cs[q][i]).sum();
                        if let Some((sc, _, _)) = &shared {
                            c += psi * sc.prime[i];
                        }
                        b[i] = (s2 * col.mp[i] * ws - c) / s;
                    }
                    if self.own {
                        let mut c: f64 = (0..r).map(|q| phi[q] * o[q]).sum();
                        if let Some((_, _, oc)) = &shared {
                            c += psi * oc;
                        }
                        b[self.lines()] = (s2 * ws - c) / s;
                    }
                    kg.value(&a, &b)
                })
                .collect();
            out.push(per_budget);
        }
        out
    }

    /// GiS at (θ, budget) and its gradient in θ.
    pub fn gis_grad(&self, theta: &[f64], budget: usize, kg: &mut Kg) -> (f64, Vec<f64>) {
        let k = self.post.kernel();
        let d = self.d();
        let n = self.post.n();
        let s2 = k.signal_variance;
        let bud = self.budgets[budget];
        let phi = k.phi(bud.tau);
        let ws = dot(&self.w, &phi);
        let col = self.column(theta);
        // Per observation: (Sφ_x)·φ(τ) and (Sφ_x)·φ(τ_max).
        let pz: Vec<f64> = self.sphi.iter().map(|s| dot(s, &phi)).collect();
        let pm = &self.pm;
        let mut kz: Vec<f64> = (0..n).map(|x| s2 * col.m[x] * pz[x]).collect();
        if let Some(sc) = &self.shared {
            // θ-independent, so the gradient below needs no term of its own.
            let psi = k.psi(bud.tau);
            for (kx, c) in kz.iter_mut().zip(&sc.c) {
                *kx += psi * c;
            }
        }
        let kown: Vec<f64> = (0..n).map(|x| s2 * col.m[x] * pm[x]).collect();
        // Both solves share one pass over the factor.
        let mut solved = if self.own {
            vec![kz.clone(), kown.clone()]
        } else {
            vec![kz.clone()]
        };
        self.post.solve_many(&mut solved);
        let uown = if self.own {
            solved.pop().expect("two")
        } else {
            Vec::new()
        };
        let u = solved.pop().expect("one");
        let c = self.kp_times(&u);
        let var = (k.prior_var(bud.tau) - dot(&kz, &u)).max(0.0);
        let s = (var + bud.noise).sqrt();
        let lines = self.lines() + usize::from(self.own);
        let mut a = self.a.clone();
        let mut b: Vec<f64> = (0..self.lines())
            .map(|i| (s2 * col.mp[i] * ws - c[i]) / s)
            .collect();
        if self.own {
            a.push(self.sign * (self.post.prior_mean() + dot(&kown, self.post.alpha())));
            b.push((s2 * ws - dot(&kown, &u)) / s);
        }
        let mut da = vec![0.0; lines];
        let mut db = vec![0.0; lines];
        let h = kg.value_and_grad(&a, &b, &mut da, &mut db);
        // Adjoint of the Θ′ covariances: e = K⁻¹ K(X, Θ′) g, g_i = ∂h/∂b_i / s.
        let g: Vec<f64> = db[..self.lines()].iter().map(|dbi| dbi / s).collect();
        let eu = self.kp.transpose_times(&g);
        let mut e: Vec<f64> = (0..n).map(|x| self.pm[x] * eu[self.group[x]]).collect();
        self.post.solve_in_place(&mut e);
        let sum_db_b: f64 = db.iter().zip(&b).map(|(g, b)| g * b).sum();
        let (g_own, da_own) = if self.own {
            (db[self.lines()] / s, da[self.lines()])
        } else {
            (0.0, 0.0)
        };
        let alpha = self.post.alpha();
        // ∂h/∂θ_j = Σ_x dm_xj σ² [pz_x Pz_x + pm_x Pown_x] + σ² ws Σ_i g_i dmp_ij.
        let mut grad = vec![0.0; d];
        for x in 0..n {
            let mut p_z = -e[x] + sum_db_b / (s * s) * u[x];
            let mut p_own = 0.0;
            if self.own {
                p_z -= g_own * uown[x];
                p_own = -g_own * u[x] + da_own * self.sign * alpha[x];
            }
            let coef = s2 * (pz[x] * p_z + pm[x] * p_own);
            if coef != 0.0 {
                let xt = self.post.theta(x);
                let dm = dm52_dr2(k.r2(xt, theta));
                for j in 0..d {
                    grad[j] += coef * dm * 2.0 * (theta[j] - xt[j]) * k.inv_ls2[j];
                }
            }
        }
        for (i, dbi) in db[..self.lines()].iter().enumerate() {
            let g = dbi / s;
            if g != 0.0 {
                let pt = self.prime_theta(i);
                let dm = dm52_dr2(k.r2(pt, theta));
                let coef = s2 * ws * g * dm;
                for j in 0..d {
                    grad[j] += coef * 2.0 * (theta[j] - pt[j]) * k.inv_ls2[j];
                }
            }
        }
        (h, grad)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gp::kernel::{Hyper, Kernel};
    use nalgebra::{DMatrix, DVector};
    use rand::{Rng, SeedableRng};
    use rand_xoshiro::Xoshiro256PlusPlus;

    const TAU_MAX: f64 = 9.0;

    /// The linear kernel, the power kernel's β < 0 that bends the budget effect, the
    /// quadratic form's rank-3 S, and the shared learning curve.
    fn kernels() -> [Hyper; 4] {
        let linear = Hyper {
            signal_variance: 0.8,
            length_scales: vec![0.35, 0.5],
            tau_cholesky: vec![0.7, 0.4, 0.3],
            noise_variance: 0.02,
            tau_exponent: 1.0,
            shared_variance: 0.0,
        };
        let power = Hyper {
            tau_exponent: -0.7,
            ..linear.clone()
        };
        let quadratic = Hyper {
            tau_cholesky: vec![0.7, 0.4, 0.3, 0.1, 0.3, 0.2],
            ..linear.clone()
        };
        let shared = Hyper {
            shared_variance: 0.5,
            ..power.clone()
        };
        [linear, power, quadratic, shared]
    }

    struct Problem {
        thetas: Vec<Vec<f64>>,
        taus: Vec<f64>,
        y: Vec<f64>,
        noise: Vec<f64>,
        post: Posterior,
    }

    fn problem(n: usize, seed: u64, hyper: &Hyper) -> Problem {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let kernel = Kernel::new(hyper, TAU_MAX);
        let mut post = Posterior::prior(kernel, 0.3, 1e-10);
        let mut p = Problem {
            thetas: vec![],
            taus: vec![],
            y: vec![],
            noise: vec![],
            post: post.clone(),
        };
        for _ in 0..n {
            let t = vec![rng.random::<f64>(), rng.random::<f64>()];
            let tau = [1.0, 4.0, 9.0][rng.random_range(0..3)];
            let y = (4.0 * t[0]).sin() * (tau / TAU_MAX) + t[1];
            let v = 0.02 + 0.01 * rng.random::<f64>();
            post.append(&t, tau, y, v);
            p.thetas.push(t);
            p.taus.push(tau);
            p.y.push(y);
            p.noise.push(v);
        }
        p.post = post;
        p
    }

    fn budgets() -> Vec<Budget> {
        vec![
            Budget {
                tau: 1.0,
                cost: 1.0,
                noise: 0.02,
            },
            Budget {
                tau: 4.0,
                cost: 3.0,
                noise: 0.03,
            },
            Budget {
                tau: 9.0,
                cost: 9.0,
                noise: 0.02,
            },
        ]
    }

    #[test]
    fn gradient_matches_finite_differences() {
        for h in kernels() {
            gradient_case(&h);
        }
    }

    fn gradient_case(h: &Hyper) {
        let p = problem(15, 1, h);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
        let mut prime: Vec<Vec<f64>> = (0..20).map(|_| vec![rng.random(), rng.random()]).collect();
        prime.push(p.thetas[3].clone());
        // Θ′ as the engine builds it: the observed θs first (the symmetric part of the block).
        let mut leading = p.thetas.clone();
        leading.extend(prime[..6].iter().cloned());
        let mut kg = Kg::new();
        for (own, prime) in [
            (true, &prime),
            (false, &prime),
            (true, &leading),
            (false, &leading),
        ] {
            for sign in [1.0, -1.0] {
                let besd = Besd::new(&p.post, sign, prime, own, budgets());
                // θ on a point of Θ′ (r = 0 there) only without the own line: with it, the two
                // lines coincide and h has a genuine kink.
                let mut thetas = vec![vec![0.31, 0.72], vec![0.8, 0.15]];
                if !own {
                    thetas.push(p.thetas[3].clone());
                }
                for theta in thetas {
                    let all = besd.gis_all(&theta, &mut kg);
                    for (b, want) in all.iter().enumerate() {
                        let (v, g) = besd.gis_grad(&theta, b, &mut kg);
                        assert!((v - want).abs() < 1e-12 * (1.0 + v), "{v} vs {want}");
                        assert!(v > 0.0);
                        for j in 0..2 {
                            let e = 1e-6;
                            let mut up = theta.clone();
                            up[j] += e;
                            let mut dn = theta.clone();
                            dn[j] -= e;
                            let fd = (besd.gis_all(&up, &mut kg)[b]
                                - besd.gis_all(&dn, &mut kg)[b])
                                / (2.0 * e);
                            assert!(
                                (g[j] - fd).abs() < 1e-6 * (1.0 + fd.abs()),
                                "L {:?} β {} own {own} sign {sign} b {b} j {j} θ {theta:?}: {} vs {fd}",
                                h.tau_cholesky,
                                h.tau_exponent,
                                g[j]
                            );
                        }
                    }
                }
            }
        }
    }

    /// GiS against a brute-force Monte Carlo of the one-step look-ahead
    /// E[max_i sign·μⁿ⁺¹(θ′_i)] − max_i sign·μⁿ(θ′_i), with μⁿ⁺¹ from a dense solve of the
    /// n + 1 system (linear in the new y) and y drawn from the predictive distribution.
    #[test]
    fn gis_matches_a_monte_carlo_look_ahead() {
        for h in kernels() {
            monte_carlo_case(&h);
        }
    }

    fn monte_carlo_case(h: &Hyper) {
        let p = problem(8, 2, h);
        let k = p.post.kernel().clone();
        let prime = vec![
            vec![0.1, 0.2],
            vec![0.5, 0.9],
            vec![0.85, 0.4],
            vec![0.3, 0.6],
        ];
        let mut kg = Kg::new();
        for (sign, own, theta, b) in [
            (1.0, false, vec![0.45, 0.7], 1usize),
            (-1.0, true, vec![0.2, 0.3], 0),
            (1.0, true, vec![0.9, 0.5], 2),
        ] {
            let bud = budgets()[b];
            let besd = Besd::new(&p.post, sign, &prime, own, budgets());
            let gis = besd.gis_all(&theta, &mut kg)[b];
            let mut pts = prime.clone();
            if own {
                pts.push(theta.clone());
            }
            // Dense system with the candidate appended.
            let n = p.y.len();
            let mut xs = p.thetas.clone();
            xs.push(theta.clone());
            let mut ts = p.taus.clone();
            ts.push(bud.tau);
            let mut noise = p.noise.clone();
            noise.push(bud.noise);
            let kk = |i: usize, j: usize| k.k(&xs[i], ts[i], &xs[j], ts[j]);
            let big = DMatrix::from_fn(n + 1, n + 1, |i, j| {
                kk(i, j) + if i == j { noise[i] } else { 0.0 }
            });
            let small = big.view((0, 0), (n, n)).into_owned();
            let r = DVector::from_iterator(n, p.y.iter().map(|y| y - 0.3));
            let small_lu = small.clone().lu();
            let big_lu = big.lu();
            let mean_n = |x: &[f64], tau: f64| {
                let kx = DVector::from_fn(n, |i, _| k.k(&xs[i], ts[i], x, tau));
                0.3 + kx.dot(&small_lu.solve(&r).unwrap())
            };
            // Predictive of the new y.
            let kz = DVector::from_fn(n, |i, _| kk(i, n));
            let mz = mean_n(&theta, bud.tau);
            let vz = kk(n, n) + bud.noise - kz.dot(&small_lu.solve(&kz).unwrap());
            // μⁿ⁺¹(x) = c_x + d_x y.
            let coef: Vec<(f64, f64)> = pts
                .iter()
                .map(|x| {
                    let kx = DVector::from_fn(n + 1, |i, _| k.k(&xs[i], ts[i], x, TAU_MAX));
                    let w = big_lu.solve(&kx).unwrap();
                    let c = 0.3 + (0..n).map(|i| w[i] * r[i]).sum::<f64>() - w[n] * 0.3;
                    (c, w[n])
                })
                .collect();
            let now = pts
                .iter()
                .map(|x| sign * mean_n(x, TAU_MAX))
                .fold(f64::NEG_INFINITY, f64::max);
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(17);
            let draws = 2_000_000;
            let (mut sum, mut sum2) = (0.0, 0.0);
            for _ in 0..draws {
                let (u1, u2): (f64, f64) = (rng.random(), rng.random());
                let z = (-2.0 * (1.0 - u1).ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
                let y = mz + vz.sqrt() * z;
                let best = coef
                    .iter()
                    .map(|(c, d)| sign * (c + d * y))
                    .fold(f64::NEG_INFINITY, f64::max);
                sum += best - now;
                sum2 += (best - now).powi(2);
            }
            let mc = sum / draws as f64;
            let se = ((sum2 / draws as f64 - mc * mc) / draws as f64).sqrt();
            assert!(
                (gis - mc).abs() < 4.0 * se + 1e-9,
                "GiS {gis} vs MC {mc} ± {se}"
            );
            assert!(gis > 10.0 * se, "the case must not be trivial: {gis}");
        }
    }
}
