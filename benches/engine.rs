//! Engine speed (issue 3): d = 4, 3 budgets, default settings; the histories are checkpointed
//! runs (each θ observed at all three budgets), as the simulated workers produce them.
//! - one BESD suggestion at n = 200 and n = 2000 (model already fitted),
//! - one MAP refit at n = 200, of the linear kernel and of `auto` (every form, the best kept),
//! - the posterior factorised from scratch at n = 2000 (a restarted server's first request),
//! - one recommendation at n = 200 (argmax of the mean; the gain-per-cost figure is cached per n
//!   and costs one suggestion the first time).

use std::hint::black_box;
use std::time::Duration;

use besd::engine::{Engine, Observation, Settings, Trial, FIT_RANDOM_STARTS};
use besd::gp::fidelity::FidelityKernel;
use besd::gp::hyper::{fit, FitData, Starts};
use besd::space::{Goal, Param, Space, Strategy, StudySpec};
use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

const D: usize = 4;
const BUDGETS: [u64; 3] = [200, 600, 1000];

fn spec() -> StudySpec {
    let params = (0..D)
        .map(|j| Param::float(&format!("x{j}"), 0.0, 9.0))
        .collect();
    let space = Space::new(params, BUDGETS.to_vec(), None).unwrap();
    StudySpec::new(space, Goal::Minimize, Strategy::Besd, 10, 1, true).unwrap()
}

/// A smooth multi-fidelity test score: low budgets see a shifted, scaled version.
fn score(theta: &[f64], tau: u64, rng: &mut impl Rng) -> f64 {
    let t = tau as f64 / 1000.0;
    let g: f64 = theta
        .iter()
        .enumerate()
        .map(|(j, x)| ((x - 3.0 - j as f64) / 3.0).powi(2))
        .sum();
    5.0 + g * (0.5 + 0.5 * t)
        + (1.0 - t) * (theta[0] / 3.0).sin()
        + 0.05 * (rng.random::<f64>() - 0.5)
}

/// n observations of checkpointed runs: one run per θ, a result at every budget it passes, as
/// the simulated workers report them.
fn observations(n: usize) -> Vec<Observation> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(n as u64);
    let mut theta: Vec<f64> = Vec::new();
    (0..n)
        .map(|i| {
            if i % 3 == 0 {
                theta = (0..D).map(|_| rng.random::<f64>() * 9.0).collect();
            }
            let tau = BUDGETS[i % 3];
            Observation {
                theta: theta.clone(),
                tau,
                y: score(&theta, tau, &mut rng),
                y_var: Some(0.001),
                tag: None,
            }
        })
        .collect()
}

fn engine_with(n: usize) -> Engine {
    let mut e = Engine::new(spec()).with_settings(Settings::default());
    for o in observations(n) {
        e.observe(o).unwrap();
    }
    e.model().unwrap();
    e
}

fn no_trials() -> Vec<Trial> {
    Vec::new()
}

fn benches(c: &mut Criterion) {
    let mut g = c.benchmark_group("engine");
    g.sample_size(10).measurement_time(Duration::from_secs(10));
    let mut e200 = engine_with(200);
    g.bench_function("suggest_n200", |b| {
        b.iter(|| black_box(e200.suggest(1, &no_trials()).unwrap()))
    });
    // The engine keeps the recommendation per n, so each iteration starts from a copy that
    // has the model but has not searched for θ* yet: the first request after a change.
    let fresh = e200.clone();
    g.bench_function("recommend_n200", |b| {
        b.iter_batched(
            || fresh.clone(),
            |mut e| black_box(e.recommended_design().unwrap()),
            BatchSize::LargeInput,
        )
    });
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
    let mut data = FitData::default();
    for i in 0..200 {
        let theta: Vec<f64> = (0..D).map(|_| rng.random::<f64>() * 9.0).collect();
        data.y.push(score(&theta, BUDGETS[i % 3], &mut rng));
        data.taus.push(BUDGETS[i % 3] as f64);
        data.thetas.push(theta);
        data.v.push(0.001);
    }
    // The linear kernel, and a new study's default: every form fitted, the best kept. Each
    // starts, as in the engine, from the fit at the threshold before (182) too.
    for (name, kernel) in [
        ("refit_n200", FidelityKernel::Linear),
        ("refit_n200_auto", FidelityKernel::Auto),
    ] {
        let fit_on = |data: &FitData, starts| {
            let mut r = Xoshiro256PlusPlus::seed_from_u64(1);
            fit(data, &[9.0; D], 1000.0, 1e-8, starts, kernel, &mut r)
        };
        let head = FitData {
            thetas: data.thetas[..182].to_vec(),
            taus: data.taus[..182].to_vec(),
            y: data.y[..182].to_vec(),
            v: data.v[..182].to_vec(),
            posted: vec![],
        };
        let before = fit_on(&head, Starts::random(FIT_RANDOM_STARTS));
        let starts = Starts {
            random: FIT_RANDOM_STARTS,
            warm: Some((&before.hyper, before.form)),
        };
        g.bench_function(name, |b| b.iter(|| black_box(fit_on(&data, starts))));
    }
    let mut e2000 = engine_with(2000);
    g.bench_function("suggest_n2000", |b| {
        b.iter(|| black_box(e2000.suggest(1, &no_trials()).unwrap()))
    });
    // What a restarted server pays on its first model request: the fit is restored, the
    // posterior over 2000 observations is factorised from scratch.
    let fits = e2000.take_new_fits();
    let history = observations(2000);
    let fresh = || {
        let mut e = Engine::new(spec());
        for o in &history {
            e.observe(o.clone()).unwrap();
        }
        for f in &fits {
            e.restore_fit(f.clone());
        }
        e
    };
    g.bench_function("posterior_from_scratch_n2000", |b| {
        b.iter_batched(
            fresh,
            |mut e| black_box(e.model().unwrap()),
            BatchSize::LargeInput,
        )
    });

    g.finish();
}

criterion_group!(engine, benches);
criterion_main!(engine);
