//! The refit schedule and the model cache: which MAP fit is in force at n, the fits made and
//! restored, and the posterior brought up to date lazily. The posterior is shared (`Arc`):
//! requests read it, fantasies overlay it, and only catching up with new observations writes
//! to it (in place, as nothing else holds it then).

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use super::{subsample, Engine, EngineError};
use crate::gp::fidelity::{FidelityForm, LINEAR_EXPONENT};
use crate::gp::hyper::{self, Priors, Starts};
use crate::gp::kernel::{Hyper, Kernel};
use crate::gp::posterior::Posterior;
use crate::seed::{engine_stream, Purpose};

/// The hyperparameters of one MAP fit and the number of observations it was made at.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fit {
    pub n: usize,
    /// m: the mean of the y the fit saw (profiled in the `shared` form, docs/model.md).
    pub prior_mean: f64,
    pub signal_variance: f64,
    pub length_scales: Vec<f64>,
    /// L's lower triangle row by row ([l00, l10, l11], or six entries in the quadratic form),
    /// before normalisation at τ_max.
    pub tau_cholesky: Vec<f64>,
    pub noise_variance: f64,
    /// The budget feature's form; fits stored before it existed are linear.
    #[serde(default)]
    pub fidelity_kernel: FidelityForm,
    /// β of g(τ) = (τ/τ_max)^β (1 in the linear form).
    #[serde(default = "linear_exponent")]
    pub tau_exponent: f64,
    /// σ_c², the shared learning curve's variance (0 but in the `shared` form).
    #[serde(default)]
    pub shared_variance: f64,
}

fn linear_exponent() -> f64 {
    LINEAR_EXPONENT
}

impl Fit {
    /// What deserialising cannot check: L has the entries its form needs (a stored or
    /// imported fit with any other count would be unusable).
    pub fn check(&self) -> Result<(), String> {
        let want = self.fidelity_kernel.cholesky_len();
        let curve = self.fidelity_kernel.has_shared_curve();
        if !(self.shared_variance >= 0.0 && self.shared_variance.is_finite())
            || (!curve && self.shared_variance != 0.0)
        {
            Err(format!(
                "shared_variance must be finite and non-negative, and 0 unless the form is \
                 shared; it is {} in the {:?} form",
                self.shared_variance, self.fidelity_kernel
            ))
        } else if self.tau_cholesky.len() == want {
            Ok(())
        } else {
            Err(format!(
                "tau_cholesky has {} entries; the {:?} form needs {want}",
                self.tau_cholesky.len(),
                self.fidelity_kernel
            ))
        }
    }

    /// The kernel's hyperparameters of this fit.
    pub fn hyper(&self) -> Hyper {
        Hyper {
            signal_variance: self.signal_variance,
            length_scales: self.length_scales.clone(),
            tau_cholesky: self.tau_cholesky.clone(),
            noise_variance: self.noise_variance,
            tau_exponent: self.tau_exponent,
            shared_variance: self.shared_variance,
        }
    }
}

/// The fitted model, in the terms of docs/model.md: enough to recompute the posterior.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct ModelSnapshot {
    /// m, the constant prior mean (the mean of the fit's y; profiled in the `shared` form).
    pub prior_mean: f64,
    /// σ², the prior variance of f at τ_max.
    pub signal_variance: f64,
    /// ρ_j in θ's units.
    pub length_scales: Vec<f64>,
    /// The budget feature's form: φ(τ) = (1, g) with g = (τ/τ_scale)^β (β = 1 for `linear`),
    /// or (1, g, g²) for `quadratic`.
    pub fidelity_kernel: FidelityForm,
    /// β, the exponent of the budget feature.
    pub tau_exponent: f64,
    /// σ_c², the variance of the learning curve every design shares: the kernel adds
    /// σ_c² (g(τ) − 1)(g(τ′) − 1) (0 but in the `shared` form).
    pub shared_variance: f64,
    /// S (2×2, or 3×3 for `quadratic`), normalised so that φ(τ_max)ᵀ S φ(τ_max) = 1.
    pub tau_covariance: Vec<Vec<f64>>,
    /// τ_max.
    pub tau_scale: f64,
    /// λ.
    pub noise_variance: f64,
    pub jitter: f64,
    /// Observations in the fit.
    pub n: usize,
}

/// The posterior in force and what it was built from.
#[derive(Debug, Clone)]
pub(crate) struct Model {
    /// The fit's n (0: prior centres, rebuilt at every n below the first threshold).
    pub(super) fit_n: usize,
    /// The epoch of the modelled subset it holds (see `Engine::modelled_at`).
    pub(super) epoch: usize,
    pub(super) hyper: Hyper,
    pub(super) form: FidelityForm,
    pub(super) post: Posterior,
    /// How many modelled observations the posterior holds.
    pub(super) included: usize,
    /// v̄(τ) per budget: mean posted y_var there, 0 if none.
    pub(super) vbar: Vec<f64>,
}

/// The floor on total noise, relative to σ² (grown tenfold when a factorisation needs it).
const BASE_JITTER: f64 = 1e-8;
/// Fits see at most this many observations (a seeded sample of those modelled, stratified by
/// budget): the marginal likelihood costs O(n³) per evaluation, and a few hundred points pin
/// down d + 5 hyperparameters well.
const FIT_CAP: usize = 300;
/// Random starts besides the prior centre and the fit before; the runs go in parallel.
pub const FIT_RANDOM_STARTS: usize = 1;

/// The largest refit threshold ≤ n (0 if none): 5, 10, 15, 20, then every 10 % growth.
pub(crate) fn last_threshold(n: usize) -> usize {
    let mut t = 0;
    let mut next = 5;
    while next <= n {
        t = next;
        next = if next < 20 {
            next + 5
        } else {
            next + next.div_ceil(10)
        };
    }
    t
}

impl Engine {
    /// Brings the model up to date with the observations: a fit at a new threshold of n, a
    /// rebuild at a new epoch of the modelled subset, or O(n²) appends in between. The model
    /// handed out is shared, never copied.
    pub(super) fn model_now(&mut self) -> Result<Arc<Model>, EngineError> {
        let eligible = self.eligible();
        let m = eligible.len();
        if m == 0 {
            return Err(EngineError::NotReady);
        }
        let modelled = self.modelled_at(&eligible, m);
        let idx = &modelled.idx;
        let count = idx.len();
        let t = last_threshold(m);
        let tau_max = self.spec.space.tau_max() as f64;
        let vbar = self.vbar(idx);
        let reusable = matches!(&self.model, Some(model) if t > 0
            && model.fit_n == t
            && model.epoch == modelled.epoch
            && model.included <= count);
        if !reusable {
            let (hyper, form, prior_mean) = if t == 0 {
                let data = self.fit_data(idx);
                let centre = Priors::new(&data, &self.widths()).centre(FidelityForm::Linear);
                (centre, FidelityForm::Linear, data.mean_y())
            } else {
                let fit_idx = self.modelled_at(&eligible, t).idx;
                let fit = self.fit_at(t, &fit_idx);
                (fit.hyper(), fit.fidelity_kernel, fit.prior_mean)
            };
            let kernel = Kernel::new(&hyper, tau_max);
            let jitter = BASE_JITTER * hyper.signal_variance;
            self.model = Some(Arc::new(Model {
                fit_n: t,
                epoch: modelled.epoch,
                post: Posterior::prior(kernel, prior_mean, jitter),
                hyper,
                form,
                included: 0,
                vbar: vec![],
            }));
        }
        let obs = &self.obs;
        let shared = self.model.as_mut().expect("just built");
        if shared.included < count {
            // Unique here (requests drop their handles before the next one), so no copy.
            let model = Arc::make_mut(shared);
            let lambda = model.hyper.noise_variance;
            model.post.extend(idx[model.included..].iter().map(|&i| {
                let o = &obs[i];
                (
                    self.spec.space.encode(&o.theta),
                    o.tau as f64,
                    o.y,
                    lambda + o.y_var.unwrap_or(0.0),
                )
            }));
            model.included = count;
            model.vbar = vbar;
        }
        Ok(Arc::clone(shared))
    }

    /// The fit made at threshold t on the modelled observations `idx` of then (restored, or
    /// made now and queued for persistence). It runs in standardised units, ỹ = (y − ȳ)/s
    /// and ṽ = v/s² with (ȳ, s) from `idx` (`FitData::scale`), on a seeded budget-stratified
    /// subsample of at most FIT_CAP points, and is kept in the user's units (σ² and λ times
    /// s², m = ȳ): so y → a·y + b gives the same length scales and S, σ² and λ times a², and
    /// a stored fit means what it always meant.
    fn fit_at(&mut self, t: usize, idx: &[usize]) -> Fit {
        if let Some(f) = self.fits.get(&t) {
            return f.clone();
        }
        let (mean, scale) = self.fit_data(idx).scale();
        let mut rng = engine_stream(Purpose::Subsample, &[self.spec.seed, t as u64]);
        let sub = subsample::stratified(
            idx,
            FIT_CAP,
            self.spec.space.budgets().len(),
            |i| self.budget_of(i),
            &mut rng,
        );
        let mut data = self.fit_data(&sub);
        for (y, v) in data.y.iter_mut().zip(data.v.iter_mut()) {
            *y = (*y - mean) / scale;
            *v /= scale * scale;
        }
        let mut rng = engine_stream(Purpose::Fit, &[self.spec.seed, t as u64]);
        let widths = self.widths();
        let tau_max = self.spec.space.tau_max() as f64;
        let jitter = BASE_JITTER * Priors::new(&data, &widths).signal_variance.mean;
        // The latest fit before this one, in this fit's units.
        let warm = self.fits.range(..t).next_back().map(|(_, f)| {
            let mut h = f.hyper();
            h.signal_variance /= scale * scale;
            h.noise_variance /= scale * scale;
            h.shared_variance /= scale * scale;
            (h, f.fidelity_kernel)
        });
        let starts = Starts {
            random: FIT_RANDOM_STARTS,
            warm: warm.as_ref().map(|(h, form)| (h, *form)),
        };
        let fitted = hyper::fit(
            &data,
            &widths,
            tau_max,
            jitter,
            starts,
            self.spec.fidelity_kernel,
            &mut rng,
        );
        let h = fitted.hyper;
        let fit = Fit {
            n: t,
            // A profiled mean is the fit's own constant (in the subsample's standard units).
            prior_mean: if fitted.form.profiles_mean() {
                mean + scale * (data.mean_y() + fitted.mean_shift)
            } else {
                mean
            },
            signal_variance: h.signal_variance * scale * scale,
            length_scales: h.length_scales,
            tau_cholesky: h.tau_cholesky,
            noise_variance: h.noise_variance * scale * scale,
            fidelity_kernel: fitted.form,
            tau_exponent: h.tau_exponent,
            shared_variance: h.shared_variance * scale * scale,
        };
        self.fits.insert(t, fit.clone());
        self.new_fits.push(fit.clone());
        fit
    }

    /// The ranges of the model's coordinates, which scale the length-scale priors.
    fn widths(&self) -> Vec<f64> {
        self.spec.space.model_widths()
    }
}
