//! y → a·y + b (a > 0) and costs → c·costs must not change what the engine does: the same
//! suggestions, the recommendation and the model transformed accordingly. The engine gets this
//! by working in standardised units (fits on (y − ȳ)/s, refinement in the screen's frame, KG
//! and EI tolerances relative to spreads), not by loose tolerances here: the bounds below are
//! what floating-point rounding of the transformed data leaves, checked over a, b, c across
//! 10⁻⁶ … 10⁶.

use proptest::prelude::*;
use proptest::strategy::Strategy as _;

use super::*;
use crate::gp::fidelity::FidelityKernel;
use crate::seed::{chain, generator, GOLDEN};
use crate::space::{Goal, Param, Space, Strategy};
use rand::Rng;

const BUDGETS: [u64; 3] = [10, 30, 100];
const COSTS: [f64; 3] = [1.0, 2.5, 7.0];

fn engine(strategy: Strategy, kernel: FidelityKernel, cost: f64) -> Engine {
    let params = (0..2)
        .map(|j| Param::float(&format!("x{j}"), 0.0, 1.0 + j as f64))
        .collect();
    let costs = COSTS.iter().map(|c| c * cost).collect();
    let space = Space::new(params, BUDGETS.to_vec(), Some(costs)).unwrap();
    let spec = StudySpec::new(space, Goal::Minimize, strategy, 4, 7, false)
        .unwrap()
        .with_fidelity_kernel(kernel);
    Engine::new(spec).with_settings(Settings {
        theta_prime: 30,
        screen: 60,
        starts: 2,
        ..Settings::default()
    })
}

/// 23 observations of a smooth two-fidelity function (past the fits at 5, 10, 15 and 20),
/// with y and the posted variances transformed by a·y + b.
fn observations(a: f64, b: f64) -> Vec<Observation> {
    let mut rng = generator(chain(GOLDEN, &[41]));
    (0..23)
        .map(|i| {
            let theta = vec![rng.random::<f64>(), 2.0 * rng.random::<f64>()];
            let tau = BUDGETS[i % 3];
            let y = (3.0 * theta[0]).sin() + 0.3 * theta[1] + tau as f64 / 200.0
                - 0.2 * rng.random::<f64>();
            Observation {
                theta,
                tau,
                y: a * y + b,
                y_var: match i % 4 {
                    0 => Some(a * a * 0.001),
                    1 => Some(0.0),
                    _ => None,
                },
                tag: None,
            }
        })
        .collect()
}

struct Answers {
    suggestions: Vec<Suggestion>,
    recommendation: Recommendation,
    model: ModelSnapshot,
}

fn answers(strategy: Strategy, kernel: FidelityKernel, a: f64, b: f64, c: f64) -> Answers {
    let mut e = engine(strategy, kernel, c);
    let obs = observations(a, b);
    let trials: Vec<Trial> = obs
        .iter()
        .take(12)
        .enumerate()
        .map(|(i, o)| Trial {
            theta: o.theta.clone(),
            tau: o.tau,
            tag: Some(format!("init:{i}")),
            state: TrialState::Complete,
        })
        .collect();
    for o in obs {
        e.observe(o).unwrap();
    }
    Answers {
        suggestions: e.suggest(2, &trials).unwrap(),
        recommendation: e.recommend().unwrap(),
        model: e.model().unwrap(),
    }
}

/// |x − y| within `rel` of their size (and of `unit`, the scale of the quantity).
fn close(x: f64, y: f64, rel: f64, unit: f64) -> bool {
    (x - y).abs() <= rel * (x.abs().max(y.abs()) + unit)
}

/// θs within 10⁻⁴ of each parameter's width (1 and 2).
fn same_theta(x: &[f64], y: &[f64]) -> bool {
    x.iter()
        .zip(y)
        .zip([1.0, 2.0])
        .all(|((x, y), w)| (x - y).abs() <= 1e-4 * w)
}

/// Compares the answers on (a, b, c) with those on the untransformed problem.
fn check(
    strategy: Strategy,
    kernel: FidelityKernel,
    a: f64,
    b: f64,
    c: f64,
) -> Result<(), TestCaseError> {
    let base = answers(strategy, kernel, 1.0, 0.0, 1.0);
    let got = answers(strategy, kernel, a, b, c);
    prop_assert_eq!(base.model.fidelity_kernel, got.model.fidelity_kernel);
    for (s, t) in base.suggestions.iter().zip(&got.suggestions) {
        prop_assert_eq!(s.tau, t.tau, "{:?} vs {:?}", s, t);
        prop_assert!(
            same_theta(&s.theta, &t.theta),
            "suggested {:?} vs {:?}",
            s.theta,
            t.theta
        );
        // BESD's gain per cost scales as a / c; EI as a; LCB as a, shifted by b.
        let want = match strategy {
            Strategy::Besd => s.acquisition.map(|v| v * a / c),
            Strategy::Lcb => s.acquisition.map(|v| a * v + b),
            _ => s.acquisition.map(|v| a * v),
        };
        let (w, g) = (want.unwrap(), t.acquisition.unwrap());
        // LCB's μ − κσ may sit near 0 while b is large: then b's rounding is the unit.
        prop_assert!(
            close(w, g, 1e-4, 1e-9 * (a + b.abs())),
            "acquisition {} vs {}",
            w,
            g
        );
    }
    let (r, q) = (&base.recommendation, &got.recommendation);
    prop_assert!(
        same_theta(&r.theta, &q.theta),
        "recommended {:?} vs {:?}",
        r.theta,
        q.theta
    );
    prop_assert!(
        close((q.mean - b) / a, r.mean, 1e-5, 1.0),
        "mean {} vs {}",
        q.mean,
        r.mean
    );
    prop_assert!(
        close(q.std.unwrap() / a, r.std.unwrap(), 1e-4, 0.0),
        "std {:?} vs {:?}",
        q.std,
        r.std
    );
    if let (Some(x), Some(y)) = (r.best_gain_per_cost, q.best_gain_per_cost) {
        prop_assert!(
            close(y * c / a, x, 1e-4, 0.0),
            "gain per cost {} vs {}",
            y,
            x
        );
    }
    let (m, k) = (&base.model, &got.model);
    prop_assert!(
        close((k.prior_mean - b) / a, m.prior_mean, 1e-6, 1.0),
        "m {} vs {}",
        k.prior_mean,
        m.prior_mean
    );
    for (x, y, what) in [
        (m.signal_variance, k.signal_variance / (a * a), "σ²"),
        (m.noise_variance, k.noise_variance / (a * a), "λ"),
        (m.jitter, k.jitter / (a * a), "jitter"),
        (m.shared_variance, k.shared_variance / (a * a), "σ_c²"),
        (m.tau_exponent, k.tau_exponent, "β"),
    ] {
        prop_assert!(close(x, y, 1e-4, 0.0), "{}: {} vs {}", what, x, y);
    }
    for (x, y) in m.length_scales.iter().zip(&k.length_scales) {
        prop_assert!(
            close(*x, *y, 1e-4, 0.0),
            "ρ {:?} vs {:?}",
            m.length_scales,
            k.length_scales
        );
    }
    // S is normalised to 1 at τ_max; an entry the data leave at 0 (off the diagonal, for EI's
    // and LCB's data at τ_max alone) is compared on that scale, to 10⁻⁸ of it.
    for (x, y) in m
        .tau_covariance
        .iter()
        .flatten()
        .zip(k.tau_covariance.iter().flatten())
    {
        prop_assert!(
            close(*x, *y, 1e-4, 1e-4),
            "S {:?} vs {:?}",
            m.tau_covariance,
            k.tau_covariance
        );
    }
    prop_assert_eq!(m.n, k.n);
    Ok(())
}

/// a, c log-uniform in [10⁻⁶, 10⁶]; b of either sign, |b| log-uniform in [10⁻⁶, 10⁶] but at
/// most 10⁶ a, so the transformed y keep ten significant digits of their spread.
fn transform() -> impl proptest::strategy::Strategy<Value = (f64, f64, f64)> {
    (-6.0f64..6.0, -6.0f64..6.0, any::<bool>(), -6.0f64..6.0).prop_filter_map(
        "b far beyond a's resolution",
        |(la, lb, neg, lc)| {
            let (a, b, c) = (10f64.powf(la), 10f64.powf(lb), 10f64.powf(lc));
            (b <= 1e6 * a).then_some((a, if neg { -b } else { b }, c))
        },
    )
}

/// Every fidelity kernel a study can ask for; `auto` (the default) picks among the others.
const KERNELS: [FidelityKernel; 5] = [
    FidelityKernel::Linear,
    FidelityKernel::Power,
    FidelityKernel::Quadratic,
    FidelityKernel::Shared,
    FidelityKernel::Auto,
];

proptest! {
    #![proptest_config(ProptestConfig::with_cases(8))]

    #[test]
    fn besd_is_invariant_under_affine_y_and_scaled_costs((a, b, c) in transform()) {
        for kernel in KERNELS {
            check(Strategy::Besd, kernel, a, b, c)?;
        }
    }

    #[test]
    fn ei_and_lcb_are_invariant_under_affine_y((a, b, c) in transform()) {
        for kernel in [FidelityKernel::Linear, FidelityKernel::Auto] {
            check(Strategy::Ei, kernel, a, b, c)?;
            check(Strategy::Lcb, kernel, a, b, c)?;
        }
    }
}

/// The extremes by hand, so a failure names them.
#[test]
fn the_extreme_transforms() {
    for (a, b, c) in [
        (1e-6, 1.0, 1e6),
        (1e6, -1e6, 1e-6),
        (3.0, 1e5, 1.0),
        (1e-3, -1e-9, 1e3),
    ] {
        for strategy in [Strategy::Besd, Strategy::Ei, Strategy::Lcb] {
            for kernel in KERNELS {
                check(strategy, kernel, a, b, c)
                    .unwrap_or_else(|e| panic!("{strategy:?} {kernel:?} a {a} b {b} c {c}: {e}"));
            }
        }
    }
}
