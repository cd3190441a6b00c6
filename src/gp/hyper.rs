//! MAP hyperparameters (appendix A): the log marginal likelihood plus normal hyper-priors on
//! each hyperparameter itself, maximised over u = (log σ², log ρ, L's triangle, [β],
//! [log σ_c²], log λ) by
//! multi-start L-BFGS-B with the analytic gradient, the chosen form's best start then run to
//! convergence.
//!
//! Priors (mean, standard deviation):
//! - σ² ~ N(c, c/2), c = max(var(y) − λ̂, var(y)/10), var(y) = s² of [`FitData::scale`]
//!   (the spread itself; 10⁻⁶(1 + ȳ²) only when the y's have no resolvable spread);
//! - ρ_j ~ N(w_j, w_j/2), w_j the width of θ_j's interval;
//! - L's diagonal ~ N(1, 1), its off-diagonal ~ N(0, 1): weak, centred on S ∝ I, i.e. a
//!   correlation of about 0.7 (rank 2) or 0.58 (the quadratic form) between τ → 0 and τ_max;
//! - λ ~ N(λ̂, 2λ̂), weak; λ̂ = the mean posted y_var, posted zeros included (floored at
//!   var(y)/100), else var(y)/10;
//! - σ_c² (the `shared` form's learning curve) ~ N(c, c), weak: a shared curve is as likely as
//!   the design's own part, and nearly none costs half a nat.
//!
//! The MAP is of the hyperparameters themselves: the log-space coordinates only help the
//! optimiser, so no Jacobian term enters. The box for the optimiser: σ² within 10^±3 of c, ρ_j
//! within 10^±2 of w_j, L's diagonal in [10⁻³, 10²], its off-diagonal within ±100, λ in
//! [10⁻⁸, 10] · var(y), σ_c² within 10^±4 of c.
//! β (power and shared forms) has its prior and box in `gp/fidelity.rs`.

use nalgebra::{DMatrix, DVector};
use rand::Rng;

use super::fidelity::{self, FidelityForm, FidelityKernel};
use super::kernel::{k_and_grad_u, n_params, triangle, Hyper, Kernel, Params};
use crate::optimize::{minimize, Minimum, Settings};
use rayon::prelude::*;

/// The data a fit sees: θ, τ, y and the posted variance v (0 when none) of each point.
#[derive(Debug, Clone, Default)]
pub struct FitData {
    pub thetas: Vec<Vec<f64>>,
    pub taus: Vec<f64>,
    pub y: Vec<f64>,
    pub v: Vec<f64>,
    /// Whether each point's v was posted (a posted 0 is a noiseless claim, not silence);
    /// empty means "posted where v > 0".
    pub posted: Vec<bool>,
}

impl FitData {
    pub fn len(&self) -> usize {
        self.y.len()
    }

    pub fn is_empty(&self) -> bool {
        self.y.is_empty()
    }

    pub fn mean_y(&self) -> f64 {
        self.y.iter().sum::<f64>() / self.y.len().max(1) as f64
    }

    /// (ȳ, s): the mean of y and its spread, the units a fit works in. s is the standard
    /// deviation of y, so (y − ȳ)/s does not depend on y's offset or scale. Only a spread the
    /// data cannot resolve (below 10⁻¹² |ȳ|, or under 10⁻¹⁰⁰, whose square underflows) falls
    /// back to the fixed 10⁻³ √(1 + ȳ²).
    pub fn scale(&self) -> (f64, f64) {
        let m = self.mean_y();
        let n = self.len().max(1) as f64;
        let sd = (self.y.iter().map(|y| (y - m).powi(2)).sum::<f64>() / n).sqrt();
        if sd > 1e-12 * m.abs() && sd > 1e-100 {
            (m, sd)
        } else {
            (m, 1e-3 * (1.0 + m * m).sqrt())
        }
    }

    fn is_posted(&self, i: usize) -> bool {
        self.posted.get(i).copied().unwrap_or(self.v[i] > 0.0)
    }
}

/// A normal prior N(mean, sd²).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Normal {
    pub mean: f64,
    pub sd: f64,
}

impl Normal {
    fn half(mean: f64) -> Normal {
        Normal {
            mean,
            sd: mean / 2.0,
        }
    }

    /// −log density up to a constant, and its derivative in the value.
    fn nlp(&self, x: f64) -> (f64, f64) {
        let z = (x - self.mean) / self.sd;
        (0.5 * z * z, z / self.sd)
    }
}

/// How far inside its box, in u, a fit must end to be a refit's start.
const EDGE: f64 = 0.1;

/// The priors of the MAP fit, centred by the data (its y spread and the parameters' ranges),
/// with the box the optimiser searches in. They keep a fit on few points from collapsing
/// (length scales to zero or infinity, all noise or none).
#[derive(Debug, Clone, PartialEq)]
pub struct Priors {
    pub signal_variance: Normal,
    pub length_scales: Vec<Normal>,
    /// L's triangle at rank 3, row by row (the rank-2 forms use the first three).
    pub tau_cholesky: [Normal; 6],
    pub noise_variance: Normal,
    pub shared_variance: Normal,
    /// Box for (σ², ρ) in u, wide around the prior centres.
    lower: Vec<f64>,
    upper: Vec<f64>,
    /// λ's box in u.
    noise_box: (f64, f64),
    /// σ_c²'s box in u.
    shared_box: (f64, f64),
}

impl Priors {
    pub fn new(data: &FitData, widths: &[f64]) -> Priors {
        let var = data.scale().1.powi(2);
        let posted: Vec<f64> = (0..data.len())
            .filter(|&i| data.is_posted(i))
            .map(|i| data.v[i])
            .collect();
        let lambda_hat = if posted.is_empty() {
            var / 10.0
        } else {
            (posted.iter().sum::<f64>() / posted.len() as f64).max(var / 100.0)
        };
        let c = (var - lambda_hat).max(var / 10.0);
        let length_scales: Vec<Normal> = widths.iter().map(|&w| Normal::half(w)).collect();
        let mut lower = vec![(c * 1e-3).ln()];
        let mut upper = vec![(c * 1e3).ln()];
        for w in widths {
            lower.push((w * 1e-2).ln());
            upper.push((w * 1e2).ln());
        }
        let diagonal = Normal { mean: 1.0, sd: 1.0 };
        let off = Normal { mean: 0.0, sd: 1.0 };
        Priors {
            signal_variance: Normal::half(c),
            length_scales,
            tau_cholesky: [diagonal, off, diagonal, off, off, diagonal],
            noise_variance: Normal {
                mean: lambda_hat,
                sd: 2.0 * lambda_hat,
            },
            shared_variance: Normal { mean: c, sd: c },
            lower,
            upper,
            noise_box: ((var * 1e-8).ln(), (var * 10.0).ln()),
            shared_box: ((c * 1e-4).ln(), (c * 1e4).ln()),
        }
    }

    /// The hyperparameters at the prior centres of `form` (linear's: the model before the
    /// first fit).
    pub fn centre(&self, form: FidelityForm) -> Hyper {
        Hyper {
            signal_variance: self.signal_variance.mean,
            length_scales: self.length_scales.iter().map(|p| p.mean).collect(),
            tau_cholesky: self.tau_cholesky[..form.cholesky_len()]
                .iter()
                .map(|p| p.mean)
                .collect(),
            noise_variance: self.noise_variance.mean,
            tau_exponent: fidelity::LINEAR_EXPONENT,
            shared_variance: if form.has_shared_curve() {
                self.shared_variance.mean
            } else {
                0.0
            },
        }
    }

    /// The optimiser's box for u in `form`: L's diagonal in [10⁻³, 10²] (log), its
    /// off-diagonal within ±100, β's from `gp/fidelity.rs`, σ_c²'s, λ's last.
    fn bounds(&self, form: FidelityForm) -> (Vec<f64>, Vec<f64>) {
        let (mut lower, mut upper) = (self.lower.clone(), self.upper.clone());
        for (a, b) in triangle(form.rank()) {
            let (l, h) = if a == b {
                ((1e-3f64).ln(), (1e2f64).ln())
            } else {
                (-1e2, 1e2)
            };
            lower.push(l);
            upper.push(h);
        }
        if form.has_exponent() {
            lower.push(fidelity::EXPONENT_BOX.0);
            upper.push(fidelity::EXPONENT_BOX.1);
        }
        if form.has_shared_curve() {
            lower.push(self.shared_box.0);
            upper.push(self.shared_box.1);
        }
        lower.push(self.noise_box.0);
        upper.push(self.noise_box.1);
        (lower, upper)
    }

    /// Whether `h` lies inside `form`'s box by more than a tenth in u (10 % of a scale).
    fn holds_inside(&self, h: &Hyper, form: FidelityForm) -> bool {
        let (lower, upper) = self.bounds(form);
        Params::to_u(h, form)
            .iter()
            .zip(lower.iter().zip(&upper))
            .all(|(u, (l, h))| *u > l + EDGE && *u < h - EDGE)
    }

    /// −log prior at u, and its gradient in u (β's and σ_c²'s terms where learned, λ's last).
    fn nlp(&self, h: &Hyper, form: FidelityForm, grad: &mut [f64]) -> f64 {
        let d = h.length_scales.len();
        let last = grad.len() - 1;
        let mut total = 0.0;
        let mut add = |i: usize, p: &Normal, x: f64, dxdu: f64| {
            let (v, g) = p.nlp(x);
            total += v;
            grad[i] += g * dxdu;
        };
        add(
            0,
            &self.signal_variance,
            h.signal_variance,
            h.signal_variance,
        );
        for j in 0..d {
            let l = h.length_scales[j];
            add(1 + j, &self.length_scales[j], l, l);
        }
        for (i, (a, b)) in triangle(form.rank()).enumerate() {
            let l = h.tau_cholesky[i];
            add(
                d + 1 + i,
                &self.tau_cholesky[i],
                l,
                if a == b { l } else { 1.0 },
            );
        }
        add(
            last,
            &self.noise_variance,
            h.noise_variance,
            h.noise_variance,
        );
        let at = Params::exponent_index(d, form);
        if form.has_shared_curve() {
            add(
                at + 1,
                &self.shared_variance,
                h.shared_variance,
                h.shared_variance,
            );
        }
        if form.has_exponent() {
            let (v, g) = fidelity::exponent_nlp(h.tau_exponent);
            total += v;
            grad[at] += g;
        }
        total
    }
}

/// The negative log posterior at one u, its gradient in u, and the profiled mean's shift.
#[derive(Debug, Clone, PartialEq)]
pub struct Objective {
    pub value: f64,
    pub grad: Vec<f64>,
    /// m̂ − `prior_mean` in a form that [profiles the mean](FidelityForm::profiles_mean), else 0.
    pub mean_shift: f64,
}

/// The negative log posterior −log p(y | h) − log p(h) (constants dropped) and its gradient
/// in u. `jitter` floors the total noise λ + v_i, as in the posterior. In a form that profiles
/// the mean, the constant mean is `prior_mean` plus its generalised least-squares shift under h.
pub fn neg_log_posterior(
    u: &[f64],
    form: FidelityForm,
    data: &FitData,
    priors: &Priors,
    prior_mean: f64,
    tau_max: f64,
    jitter: f64,
) -> Objective {
    let n = data.len();
    let d = data.thetas.first().map_or(0, |t| t.len());
    let h = Params::from_u(u, form);
    let np = n_params(d, form);
    let p = np - 1;
    // One pass over the pairs: kernel values, and their u-derivatives kept for the gradient.
    let mut dk = vec![0.0; n * (n + 1) / 2 * p];
    let mut k = DMatrix::zeros(n, n);
    let mut at = 0;
    for i in 0..n {
        for j in 0..=i {
            let v = k_and_grad_u(
                &h,
                form,
                &data.thetas[i],
                data.taus[i],
                &data.thetas[j],
                data.taus[j],
                tau_max,
                &mut dk[at..at + p],
            );
            at += p;
            k[(i, j)] = v;
            k[(j, i)] = v;
        }
    }
    let floored: Vec<bool> = (0..n)
        .map(|i| h.noise_variance + data.v[i] < jitter)
        .collect();
    for i in 0..n {
        k[(i, i)] += (h.noise_variance + data.v[i]).max(jitter);
    }
    let Some(chol) = k.cholesky() else {
        return Objective {
            value: f64::NAN,
            grad: vec![f64::NAN; np],
            mean_shift: 0.0,
        };
    };
    let mut r = DVector::from_iterator(n, data.y.iter().map(|y| y - prior_mean));
    let mut alpha = chol.solve(&r);
    let mut shift = 0.0;
    if form.profiles_mean() {
        // m̂ minimises ½ (y − m)ᵀ K⁻¹ (y − m), so (envelope theorem) the gradient below, taken
        // with m fixed at m̂, is the profiled objective's.
        let ones = DVector::from_element(n, 1.0);
        let a1 = chol.solve(&ones);
        shift = alpha.sum() / a1.sum();
        r.add_scalar_mut(-shift);
        alpha -= a1 * shift;
    }
    let log_det: f64 = chol
        .l_dirty()
        .diagonal()
        .iter()
        .map(|l| l.ln())
        .sum::<f64>()
        * 2.0;
    let nlml = 0.5 * r.dot(&alpha) + 0.5 * log_det;
    // The trace term of the gradient needs K⁻¹ itself; it comes from the Cholesky factor.
    let kinv = chol.inverse();
    let mut grad = vec![0.0; np];
    let mut at = 0;
    for i in 0..n {
        for j in 0..=i {
            let w = (alpha[i] * alpha[j] - kinv[(i, j)]) * if i == j { 0.5 } else { 1.0 };
            for (gq, dq) in grad[..p].iter_mut().zip(&dk[at..at + p]) {
                *gq -= w * dq;
            }
            at += p;
        }
        if !floored[i] {
            grad[p] -= 0.5 * (alpha[i] * alpha[i] - kinv[(i, i)]) * h.noise_variance;
        }
    }
    let prior = priors.nlp(&h, form, &mut grad);
    Objective {
        value: nlml + prior,
        grad,
        mean_shift: shift,
    }
}

/// A MAP fit: the hyperparameters, their form and the objective at them.
#[derive(Debug, Clone, PartialEq)]
pub struct Fitted {
    pub hyper: Hyper,
    pub form: FidelityForm,
    /// The negative log posterior at `hyper` (+∞ if no start converged).
    pub objective: f64,
    /// How far the profiled constant mean lies from the mean of the data's y (0 in the forms
    /// that take the mean of y).
    pub mean_shift: f64,
}

/// Where a fit's optimiser starts, besides the prior centre.
#[derive(Debug, Clone, Copy)]
pub struct Starts<'a> {
    /// Random starts around the centre.
    pub random: usize,
    /// The previous fit (its hyperparameters in this fit's units, and its form): a refit that
    /// starts there keeps the mode it had unless the new data favour another (a mode switch
    /// on a few more points moves the recommendation across the space for nothing).
    pub warm: Option<(&'a Hyper, FidelityForm)>,
}

impl Starts<'_> {
    pub fn random(random: usize) -> Self {
        Starts { random, warm: None }
    }
}

/// The MAP hyperparameters from the prior centre and `starts`, for
/// each form the study's `choice` fits; `auto` keeps the form with the lower objective plus
/// ½ ln n per extra hyperparameter (a BIC-like price, so that a richer form must earn its
/// keep), the simpler form on ties; a quadratic fit whose budgets disagree
/// ([`budgets_agree`]) only if no other form is fitted. Each form draws its starts from `rng`
/// in turn, so the linear fit alone consumes the stream exactly as it always has.
pub fn fit(
    data: &FitData,
    widths: &[f64],
    tau_max: f64,
    jitter: f64,
    starts: Starts,
    choice: FidelityKernel,
    rng: &mut impl Rng,
) -> Fitted {
    let priors = Priors::new(data, widths);
    // A fit on the box's edge (a length scale or λ at its floor, say) was stopped by the box,
    // not by the data: started there, a refit would keep that degenerate mode, which a fresh
    // start can leave.
    let starts = Starts {
        warm: starts
            .warm
            .filter(|&(h, from)| priors.holds_inside(h, from)),
        ..starts
    };
    let penalty = 0.5 * (data.len().max(1) as f64).ln();
    // Ranked first by whether a quadratic fit's budgets disagree, then by the penalised
    // objective. The rank-2 forms are not held to it: README's walkthrough reaches its learning
    // curve through a power fit that disagrees (docs/model.md).
    // ψ(τ_max) = 0, so data at τ_max alone (EI's and LCB's studies model only those) cannot
    // identify a shared curve: there `shared` would be `linear` with a free mean.
    let curve_unseen = data.taus.iter().all(|&t| t >= tau_max);
    let mut best: Option<((bool, f64), Fitted)> = None;
    for &form in FidelityForm::candidates(choice) {
        if choice == FidelityKernel::Auto && curve_unseen && form.has_shared_curve() {
            continue;
        }
        let f = Target::new(data, &priors, form, tau_max, jitter).screen(starts, rng);
        let score = f.objective + penalty * form.extra_params() as f64;
        let disagrees =
            form == FidelityForm::Quadratic && !budgets_agree(&f.hyper, &data.taus, tau_max);
        let key = (disagrees, score);
        if best.as_ref().is_none_or(|(b, _)| key < *b) {
            best = Some((key, f));
        }
    }
    // Only the chosen form is run to convergence: the choice needs the screened objectives
    // alone, and polishing every form would multiply the polish's cost by their number.
    let chosen = best.expect("every choice has a form").1;
    Target::new(data, &priors, chosen.form, tau_max, jitter).polish(chosen)
}

/// Whether the fit correlates the result at every budget of the data positively with the
/// result at τ_max. A fit that does not says that a design that does better on a short run
/// does worse on a full one, everywhere in Θ: with few full runs the quadratic form's free S
/// can buy a better objective that way, and its μ(θ, τ_max) then turns a design's bad short
/// runs into a predicted optimum (Branin, seed 7: the quadratic fit correlated τ = 10 with
/// τ_max at −0.91 and recommended the corner where f is 145 above the minimum).
fn budgets_agree(h: &Hyper, taus: &[f64], tau_max: f64) -> bool {
    let k = Kernel::new(h, tau_max);
    let top = k.phi(tau_max);
    taus.iter().all(|&t| k.tau_part(k.phi(t), top) >= 0.0)
}

/// One form's fit: its objective on the data under the priors, and the runs that minimise it.
struct Target<'a> {
    data: &'a FitData,
    priors: &'a Priors,
    form: FidelityForm,
    tau_max: f64,
    jitter: f64,
}

impl<'a> Target<'a> {
    fn new(
        data: &'a FitData,
        priors: &'a Priors,
        form: FidelityForm,
        tau_max: f64,
        jitter: f64,
    ) -> Self {
        Target {
            data,
            priors,
            form,
            tau_max,
            jitter,
        }
    }

    fn at(&self, u: &[f64]) -> Objective {
        let (data, priors) = (self.data, self.priors);
        neg_log_posterior(
            u,
            self.form,
            data,
            priors,
            data.mean_y(),
            self.tau_max,
            self.jitter,
        )
    }

    /// One L-BFGS-B run from `start` in the form's box.
    fn run(&self, start: &[f64], settings: Settings) -> Option<Minimum> {
        let (lower, upper) = self.priors.bounds(self.form);
        minimize(
            |u| {
                let o = self.at(u);
                (o.value, o.grad)
            },
            &[start.to_vec()],
            &lower,
            &upper,
            settings,
        )
    }

    fn fitted(&self, m: &Minimum) -> Fitted {
        Fitted {
            hyper: Params::from_u(&m.x, self.form),
            form: self.form,
            objective: m.value,
            mean_shift: if self.form.profiles_mean() {
                self.at(&m.x).mean_shift
            } else {
                0.0
            },
        }
    }

    /// The best of the starts, each run with the loose stop.
    fn screen(&self, starts: Starts, rng: &mut impl Rng) -> Fitted {
        let (priors, form) = (self.priors, self.form);
        let (lower, upper) = priors.bounds(form);
        let mut centre = priors.centre(form);
        if form.has_exponent() {
            centre.tau_exponent = fidelity::EXPONENT_START;
        }
        let centre = Params::to_u(&centre, form);
        let clamp = |u: Vec<f64>| -> Vec<f64> {
            u.iter()
                .zip(lower.iter().zip(&upper))
                .map(|(v, (l, h))| v.clamp(*l, *h))
                .collect()
        };
        let mut points = vec![centre.clone()];
        for _ in 0..starts.random {
            points.push(clamp(
                centre
                    .iter()
                    .map(|c| c + rng.random_range(-1.5..1.5))
                    .collect(),
            ));
        }
        // Last, so that the random draws and the order of equal optima are as without it.
        if let Some((h, from)) = starts.warm {
            points.push(clamp(Params::to_u(&recast(h, from, form), form)));
        }
        // The starts run in parallel; the best is taken in start order, so the fit is
        // deterministic.
        let runs: Vec<Option<Minimum>> = points.par_iter().map(|s| self.run(s, SCREEN)).collect();
        let best = runs
            .into_iter()
            .flatten()
            .fold(None::<Minimum>, |b, r| match b {
                Some(b) if b.value <= r.value => Some(b),
                _ => Some(r),
            });
        match best {
            Some(b) => self.fitted(&b),
            None => Fitted {
                hyper: priors.centre(form),
                form,
                objective: f64::INFINITY,
                mean_shift: 0.0,
            },
        }
    }

    /// `f` run to convergence from where its starts stopped. A run can end early, in a line
    /// search that fails beside a bound (the quadratic form's l₂₂ at its floor), so it is
    /// restarted, with a fresh curvature estimate, while that still gains.
    fn polish(&self, mut f: Fitted) -> Fitted {
        for _ in 0..POLISH_RUNS {
            if !f.objective.is_finite() {
                break;
            }
            // A run keeps the best point it evaluated, its start included: it never ends worse.
            let settings = polish_settings(self.data.len());
            let Some(m) = self.run(&Params::to_u(&f.hyper, f.form), settings) else {
                break;
            };
            let gain = f.objective - m.value;
            if gain > 0.0 {
                f = self.fitted(&m);
            }
            if gain <= 1e-10 * f.objective.abs().max(1.0) {
                break;
            }
        }
        f
    }
}

/// At most this many polishing runs, each from where the last ended.
const POLISH_RUNS: usize = 4;

/// The starts' runs: loose, as they only have to find the best mode.
const SCREEN: Settings = Settings {
    max_iterations: 60,
    factr: 1e9,
    pgtol: 1e-6,
};

/// The chosen start's runs to the optimum. A loose stop leaves a fit wherever its path reached
/// a shallow direction (the shared form's l₁₁, say, with curvature 0.03 in u), and that path
/// turns on the last bits of the data: y → y + 1 then moved the shared form's fit by 10⁻³.
/// Converged, the fit is the MAP itself, and the same for every such y.
///
/// An evaluation costs O(n³), so beyond n = 50 a run's iterations fall as 1/n² (20 at n = 250,
/// 13 at the fits' cap of 300): a large fit is carried only part of the way, a small one to
/// the optimum. Capped so, the polish adds 40 % to a linear refit at n = 200 (BENCHMARKS.md).
fn polish_settings(n: usize) -> Settings {
    let iterations = 500.0 * (50.0 / n.max(1) as f64).powi(2);
    Settings {
        max_iterations: (iterations as usize).clamp(1, 500),
        factr: 1e2,
        pgtol: 1e-9,
    }
}

/// Hyperparameters of one form as a start for another: L cut to the form's rank or padded with
/// zeros (a diagonal at the box's floor once clamped), so that a rank-2 fit recast as quadratic
/// is the same model; β kept between the forms that learn it (the others fix it at 1); σ_c²
/// kept by `shared`, which starts a recast fit at the floor of its box (the same model too).
fn recast(h: &Hyper, from: FidelityForm, form: FidelityForm) -> Hyper {
    let tau_cholesky = triangle(form.rank())
        .zip(
            h.tau_cholesky
                .iter()
                .map(Some)
                .chain(std::iter::repeat(None)),
        )
        .map(|((a, b), l)| match l {
            Some(l) => *l,
            None if a == b => f64::MIN_POSITIVE,
            None => 0.0,
        })
        .collect();
    Hyper {
        tau_cholesky,
        tau_exponent: if form.has_exponent() && from.has_exponent() {
            h.tau_exponent
        } else {
            fidelity::LINEAR_EXPONENT
        },
        shared_variance: match (from.has_shared_curve(), form.has_shared_curve()) {
            (true, true) => h.shared_variance,
            (false, true) => f64::MIN_POSITIVE,
            _ => 0.0,
        },
        ..h.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    fn random_data(n: usize, d: usize, seed: u64) -> FitData {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        FitData {
            thetas: (0..n)
                .map(|_| (0..d).map(|_| rng.random()).collect())
                .collect(),
            taus: (0..n)
                .map(|_| [3.0, 6.0, 10.0][rng.random_range(0..3)])
                .collect(),
            y: (0..n).map(|_| rng.random::<f64>()).collect(),
            v: (0..n)
                .map(|i| if i % 3 == 0 { 0.01 } else { 0.0 })
                .collect(),
            posted: vec![],
        }
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let data = random_data(30, 2, 1);
        let priors = Priors::new(&data, &[1.0, 1.0]);
        let linear = vec![-1.0, -0.8, -0.3, 0.2, -0.5, -0.1, -3.0];
        let power = vec![-1.0, -0.8, -0.3, 0.2, -0.5, -0.1, -0.7, -3.0];
        let quadratic = vec![-1.0, -0.8, -0.3, 0.2, -0.5, -0.1, 0.4, -0.6, -0.2, -3.0];
        // The shared form's gradient is that of the objective with the mean profiled.
        let shared = vec![-1.0, -0.8, -0.3, 0.2, -0.5, -0.1, -0.7, -1.2, -3.0];
        for (u, form) in [
            (linear, FidelityForm::Linear),
            (power, FidelityForm::Power),
            (quadratic, FidelityForm::Quadratic),
            (shared, FidelityForm::Shared),
        ] {
            assert_eq!(u.len(), n_params(2, form));
            let nlp = |u: &[f64]| {
                let o = neg_log_posterior(u, form, &data, &priors, 0.4, 10.0, 1e-9);
                (o.value, o.grad)
            };
            let (_, g) = nlp(&u);
            for i in 0..u.len() {
                let e = 1e-5;
                let mut up = u.clone();
                up[i] += e;
                let mut dn = u.clone();
                dn[i] -= e;
                let fd = (nlp(&up).0 - nlp(&dn).0) / (2.0 * e);
                assert!(
                    (g[i] - fd).abs() < 1e-5 * (1.0 + fd.abs()),
                    "{form:?} u[{i}]: {} vs {fd}",
                    g[i]
                );
            }
        }
    }

    /// The shared form's constant mean is the generalised least-squares one, 1ᵀK⁻¹y / 1ᵀK⁻¹1,
    /// here from a dense LU solve of K written out from the kernel; and its objective is the
    /// least over m of the objective with m fixed.
    #[test]
    fn the_shared_form_profiles_the_mean_by_least_squares() {
        let mut data = random_data(25, 2, 5);
        for (y, t) in data.y.iter_mut().zip(&data.taus) {
            *y += 3.0 / t;
        }
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(2);
        let f = fit(
            &data,
            &[1.0, 1.0],
            10.0,
            1e-9,
            Starts::random(1),
            FidelityKernel::Shared,
            &mut rng,
        );
        let k = Kernel::new(&f.hyper, 10.0);
        let n = data.len();
        let gram = DMatrix::from_fn(n, n, |i, j| {
            k.k(&data.thetas[i], data.taus[i], &data.thetas[j], data.taus[j])
                + if i == j {
                    f.hyper.noise_variance + data.v[i]
                } else {
                    0.0
                }
        });
        let lu = gram.clone().lu();
        let ki1 = lu.solve(&DVector::from_element(n, 1.0)).unwrap();
        let kiy = lu.solve(&DVector::from_vec(data.y.clone())).unwrap();
        let gls = kiy.sum() / ki1.sum();
        let m = data.mean_y();
        assert!(
            (m + f.mean_shift - gls).abs() < 1e-9,
            "{} vs {gls}",
            m + f.mean_shift
        );
        assert!(
            f.mean_shift.abs() > 1e-3,
            "the test's data move the mean: {f:?}"
        );
        // With m fixed, the power form's objective is that of the same K: least at m̂.
        let quad = |m: f64| {
            let r = DVector::from_iterator(n, data.y.iter().map(|y| y - m));
            0.5 * r.dot(&lu.solve(&r).unwrap())
        };
        for dm in [-0.1, -0.01, 0.01, 0.1] {
            assert!(quad(gls + dm) > quad(gls));
        }
    }

    /// Draws f from a GP with known hyperparameters at random points and checks that the MAP
    /// fit recovers the length scales within 40 % (a stated tolerance for n = 150, d = 2).
    #[test]
    fn map_recovers_known_length_scales() {
        let truth = Hyper {
            signal_variance: 1.0,
            length_scales: vec![0.15, 0.6],
            tau_cholesky: vec![0.3, 0.7, 0.2],
            noise_variance: 0.01,
            tau_exponent: 1.0,
            shared_variance: 0.0,
        };
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(11);
        let n = 150;
        let mut data = FitData {
            thetas: (0..n).map(|_| vec![rng.random(), rng.random()]).collect(),
            taus: (0..n)
                .map(|_| [3.0, 6.0, 10.0][rng.random_range(0..3)])
                .collect(),
            y: vec![],
            v: vec![0.0; n],
            posted: vec![],
        };
        let k = Kernel::new(&truth, 10.0);
        let gram = DMatrix::from_fn(n, n, |i, j| {
            k.k(&data.thetas[i], data.taus[i], &data.thetas[j], data.taus[j])
                + if i == j { 1e-9 } else { 0.0 }
        });
        let l = gram.cholesky().unwrap().unpack();
        let z = DVector::from_fn(n, |_, _| {
            // Box–Muller.
            let (a, b): (f64, f64) = (rng.random(), rng.random());
            (-2.0 * (1.0 - a).ln()).sqrt() * (std::f64::consts::TAU * b).cos()
        });
        let f = l * z;
        data.y = (0..n)
            .map(|i| {
                let (a, b): (f64, f64) = (rng.random(), rng.random());
                let e = (-2.0 * (1.0 - a).ln()).sqrt() * (std::f64::consts::TAU * b).cos();
                f[i] + 0.1 * e
            })
            .collect();
        let h = fit(
            &data,
            &[1.0, 1.0],
            10.0,
            1e-9,
            Starts::random(1),
            FidelityKernel::Linear,
            &mut rng,
        )
        .hyper;
        for (got, want) in h.length_scales.iter().zip(&truth.length_scales) {
            assert!((got / want - 1.0).abs() < 0.4, "{:?}", h);
        }
        assert!((h.noise_variance / 0.01).ln().abs() < 1.0, "{h:?}");
    }

    /// `auto` keeps the form the budget effect has: the linear form (or power with β ≈ 1) where
    /// it is linear in τ and the power form where it is a learning curve c/τ (then β < 0), each with a size that
    /// depends on θ and averages 0; the shared form where either is the same for every θ.
    #[test]
    fn auto_picks_the_form_the_budget_effect_has() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        let n = 45;
        let thetas: Vec<Vec<f64>> = (0..n).map(|_| vec![rng.random(), rng.random()]).collect();
        let taus: Vec<f64> = (0..n).map(|i| [10.0, 30.0, 100.0][i % 3]).collect();
        let noise: Vec<f64> = (0..n).map(|_| 0.01 * (rng.random::<f64>() - 0.5)).collect();
        let auto = |effect: &dyn Fn(&[f64], f64) -> f64| {
            let data = FitData {
                y: (0..n)
                    .map(|i| {
                        let t = &thetas[i];
                        (3.0 * t[0]).sin() + 0.5 * t[1] + effect(t, taus[i]) + noise[i]
                    })
                    .collect(),
                thetas: thetas.clone(),
                taus: taus.clone(),
                v: vec![0.0; n],
                posted: vec![],
            };
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
            fit(
                &data,
                &[1.0, 1.0],
                100.0,
                1e-9,
                Starts::random(1),
                FidelityKernel::Auto,
                &mut rng,
            )
        };
        // Of either sign across Θ, so no part of it is shared.
        let size = |t: &[f64]| 4.0 * (t[0] - 0.5);
        type Effect<'a> = &'a dyn Fn(&[f64], f64) -> f64;
        let cases: [(Effect, FidelityForm); 4] = [
            (&|t, tau| size(t) * 10.0 / tau, FidelityForm::Power),
            (&|t, tau| size(t) * tau / 100.0, FidelityForm::Linear),
            (&|_, tau| 10.0 / tau, FidelityForm::Shared),
            (&|_, tau| tau / 100.0, FidelityForm::Shared),
        ];
        for (i, (effect, form)) in cases.into_iter().enumerate() {
            let f = auto(effect);
            // A power fit with β ≈ 1 is the linear form, up to the penalty's coin toss.
            let same =
                f.form == form || (form, f.form) == (FidelityForm::Linear, FidelityForm::Power);
            assert!(same, "case {i}: {f:?}");
            let beta = f.hyper.tau_exponent;
            let curve = i % 2 == 0;
            assert!(
                if curve {
                    beta < 0.0
                } else {
                    (beta - 1.0).abs() < 0.1
                },
                "case {i}: {f:?}"
            );
        }
    }

    /// A fit is the MAP itself, not wherever a loosely stopped run reached: its projected
    /// gradient vanishes in every form. Here the starts' loose stops leave components of
    /// 1.1·10⁻³ (linear) to 2.6 (quadratic); polished, the forms reach 10⁻⁷–10⁻⁵, but the
    /// quadratic one 8·10⁻⁴, as its l₂₂ sits on its floor and no line search gains beside it.
    #[test]
    fn every_form_ends_at_a_stationary_point() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(6);
        let n = 45;
        let thetas: Vec<Vec<f64>> = (0..n).map(|_| vec![rng.random(), rng.random()]).collect();
        let taus: Vec<f64> = (0..n).map(|i| [10.0, 30.0, 100.0][i % 3]).collect();
        let data = FitData {
            y: (0..n)
                .map(|i| {
                    let t = &thetas[i];
                    (3.0 * t[0]).sin()
                        + 0.5 * t[1] * (1.0 + 10.0 / taus[i])
                        + 10.0 / taus[i]
                        + 0.05 * (rng.random::<f64>() - 0.5)
                })
                .collect(),
            thetas,
            taus,
            v: vec![0.0; n],
            posted: vec![],
        };
        let (widths, tau_max, jitter) = ([1.0, 1.0], 100.0, 1e-9);
        let priors = Priors::new(&data, &widths);
        for (choice, form) in [
            (FidelityKernel::Linear, FidelityForm::Linear),
            (FidelityKernel::Power, FidelityForm::Power),
            (FidelityKernel::Quadratic, FidelityForm::Quadratic),
            (FidelityKernel::Shared, FidelityForm::Shared),
        ] {
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(2);
            let f = fit(
                &data,
                &widths,
                tau_max,
                jitter,
                Starts::random(1),
                choice,
                &mut rng,
            );
            let u = Params::to_u(&f.hyper, form);
            let (lower, upper) = priors.bounds(form);
            let g =
                neg_log_posterior(&u, form, &data, &priors, data.mean_y(), tau_max, jitter).grad;
            // A component pressed against its bound is stationary in the box.
            let worst = (0..u.len())
                .map(|i| {
                    let held = (u[i] <= lower[i] + 1e-9 && g[i] > 0.0)
                        || (u[i] >= upper[i] - 1e-9 && g[i] < 0.0);
                    if held {
                        0.0
                    } else {
                        g[i].abs()
                    }
                })
                .fold(0.0, f64::max);
            assert!(worst < 1e-3, "{form:?}: gradient {g:?} at {u:?}");
        }
    }

    /// Where the budget effect's shape differs from one θ to the next (here
    /// y = f₀(θ) + (1 − s) f₁(θ) + (1 − s)² f₂(θ), s = τ/τ_max, three independent functions),
    /// a rank-2 S cannot hold it and the linear fit calls the rest noise; `auto` keeps the
    /// quadratic form, whose noise estimate is within a factor 3 of the truth.
    #[test]
    fn auto_picks_the_quadratic_form_where_the_budget_effect_depends_on_theta() {
        // Checkpointed runs, as BESD makes them: every θ at the three budgets, so the three
        // values at one θ pin its budget effect down.
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(4);
        let n = 60;
        let designs: Vec<Vec<f64>> = (0..n / 3)
            .map(|_| vec![rng.random(), rng.random()])
            .collect();
        let thetas: Vec<Vec<f64>> = (0..n).map(|i| designs[i / 3].clone()).collect();
        let taus: Vec<f64> = (0..n).map(|i| [10.0, 30.0, 100.0][i % 3]).collect();
        let sd = 0.01;
        let data = FitData {
            y: (0..n)
                .map(|i| {
                    let (t, g) = (&thetas[i], 1.0 - taus[i] / 100.0);
                    let e = (std::f64::consts::TAU * rng.random::<f64>()).cos()
                        * (-2.0 * (1.0 - rng.random::<f64>()).ln()).sqrt();
                    (3.0 * t[0]).sin()
                        + 0.5 * t[1]
                        + g * (2.0 * t[1]).cos()
                        + g * g * 2.0 * (t[0] - 0.5)
                        + sd * e
                })
                .collect(),
            thetas,
            taus,
            v: vec![0.0; n],
            posted: vec![],
        };
        let run = |choice| {
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
            fit(
                &data,
                &[1.0, 1.0],
                100.0,
                1e-9,
                Starts::random(1),
                choice,
                &mut rng,
            )
        };
        let auto = run(FidelityKernel::Auto);
        assert_eq!(auto.form, FidelityForm::Quadratic, "{auto:?}");
        let truth = sd * sd;
        assert!(
            (auto.hyper.noise_variance / truth).ln().abs() < 3f64.ln(),
            "{auto:?}"
        );
        let linear = run(FidelityKernel::Linear);
        assert!(linear.hyper.noise_variance > 10.0 * truth, "{linear:?}");
    }

    /// A fit recast for another form is the same model: β = 1 for the power form, a third row
    /// of L at zero for the quadratic one.
    #[test]
    fn a_fit_recast_for_another_form_is_the_same_model() {
        let h = Hyper {
            signal_variance: 1.3,
            length_scales: vec![0.4, 0.7],
            tau_cholesky: vec![0.3, 0.7, 0.2],
            noise_variance: 0.01,
            tau_exponent: 1.0,
            shared_variance: 0.0,
        };
        let linear = Kernel::new(&h, 10.0);
        for form in [FidelityForm::Power, FidelityForm::Quadratic] {
            let r = recast(&h, FidelityForm::Linear, form);
            assert_eq!(r.tau_cholesky.len(), form.cholesky_len());
            let k = Kernel::new(&r, 10.0);
            for (a, ta, b, tb) in [
                ([0.1, 0.2], 3.0, [0.5, 0.9], 10.0),
                ([0.3, 0.3], 1.0, [0.3, 0.4], 6.0),
            ] {
                let (want, got) = (linear.k(&a, ta, &b, tb), k.k(&a, ta, &b, tb));
                assert!(
                    (got - want).abs() < 1e-12 * want.abs(),
                    "{form:?}: {got} {want}"
                );
            }
        }
        // Back from the quadratic form: L's leading block, and a power fit keeps its β.
        let q = Hyper {
            tau_cholesky: vec![0.3, 0.7, 0.2, 0.1, -0.4, 0.5],
            ..h.clone()
        };
        let back = recast(&q, FidelityForm::Quadratic, FidelityForm::Linear);
        assert_eq!(back.tau_cholesky, vec![0.3, 0.7, 0.2]);
        let p = Hyper {
            tau_exponent: -0.6,
            ..h.clone()
        };
        assert_eq!(
            recast(&p, FidelityForm::Power, FidelityForm::Power).tau_exponent,
            -0.6
        );
        assert_eq!(
            recast(&p, FidelityForm::Power, FidelityForm::Linear).tau_exponent,
            1.0
        );
    }

    /// Data with two explanations, a fast wave in θ₁ (short ρ₁, little noise) or noise (long
    /// ρ₁): from the prior centre the optimiser settles for noise; started at the wave's
    /// hyperparameters, as a refit starts at the fit before it, it keeps the better mode.
    #[test]
    fn a_warm_start_keeps_the_better_mode() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
        let n = 120;
        let thetas: Vec<Vec<f64>> = (0..n).map(|_| vec![rng.random(), rng.random()]).collect();
        let data = FitData {
            y: thetas
                .iter()
                .map(|t| (60.0 * t[0]).sin() + 0.3 * t[1] + 0.01 * (rng.random::<f64>() - 0.5))
                .collect(),
            thetas,
            taus: vec![10.0; n],
            v: vec![0.0; n],
            posted: vec![],
        };
        let form = FidelityForm::Linear;
        let run = |starts| {
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
            fit(
                &data,
                &[1.0, 1.0],
                10.0,
                1e-9,
                starts,
                FidelityKernel::Linear,
                &mut rng,
            )
        };
        let cold = run(Starts::random(0));
        let wave = Hyper {
            signal_variance: 0.5,
            length_scales: vec![0.03, 1.0],
            tau_cholesky: vec![1.0, 0.0, 1.0],
            noise_variance: 1e-4,
            tau_exponent: 1.0,
            shared_variance: 0.0,
        };
        let priors = Priors::new(&data, &[1.0, 1.0]);
        let at_wave = neg_log_posterior(
            &Params::to_u(&wave, form),
            form,
            &data,
            &priors,
            data.mean_y(),
            10.0,
            1e-9,
        )
        .value;
        assert!(at_wave < cold.objective - 10.0, "{at_wave} {cold:?}");
        let warm = run(Starts {
            random: 0,
            warm: Some((&wave, form)),
        });
        assert!(warm.objective <= at_wave, "{warm:?}");
        assert!(warm.hyper.length_scales[0] < 0.2, "{warm:?}");
        // The same fit with ρ₂ on its box's floor is no start: the refit is the cold one.
        let edge = Hyper {
            length_scales: vec![0.03, 0.01],
            ..wave.clone()
        };
        let at_edge = run(Starts {
            random: 0,
            warm: Some((&edge, form)),
        });
        assert_eq!(at_edge.objective, cold.objective, "{at_edge:?}");
    }
}
