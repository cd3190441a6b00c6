//! Dashboard pictures (issue 7) at 10,000 points each: the observations chart (10,000 dots,
//! 3 budgets, a belief of 1,000 steps with bands), the recommendation path on GW20 (10,000
//! recommendations, so 20,000 circles over the map) and on a plain 2-d space, and the
//! posterior heat map (60 × 60 cells with 10,000 points). Each figure is one whole SVG string.

use std::hint::black_box;

use besd::pictures::{
    cell_centres, observations_svg, path_svg, posterior_svg, Axis, BeliefPoint, HeatMap,
    ObservationDot, ObservationsChart, PathChart,
};
use besd::rl::Task;
use criterion::{criterion_group, criterion_main, Criterion};
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

const N: usize = 10_000;

fn axis(name: &str, low: f64, high: f64) -> Axis {
    Axis::linear(name, low, high)
}

fn bench(c: &mut Criterion) {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
    let budgets = [200u64, 600, 1000];
    let mut cost = 0.0;
    let dots: Vec<ObservationDot> = (0..N)
        .map(|_| {
            let budget = rng.random_range(0..3);
            cost += (budgets[budget] * 20) as f64;
            ObservationDot {
                cost,
                y: 50.0 + 100.0 * rng.random::<f64>(),
                budget,
            }
        })
        .collect();
    let belief: Vec<BeliefPoint> = dots
        .iter()
        .step_by(10)
        .map(|d| BeliefPoint {
            cost: d.cost,
            mean: 60.0 + 10.0 * rng.random::<f64>(),
            std: Some(2.0),
        })
        .collect();
    let grid_path: Vec<Vec<f64>> = (0..N)
        .map(|_| (0..4).map(|_| rng.random_range(0.0..19.0)).collect())
        .collect();
    let space = [axis("a", 0.0, 1.0), axis("b", 0.0, 1.0)];
    let plain_path: Vec<Vec<f64>> = (0..N)
        .map(|_| vec![rng.random::<f64>(), rng.random::<f64>()])
        .collect();
    let points: Vec<(f64, f64)> = (0..N)
        .map(|_| (rng.random::<f64>(), rng.random::<f64>()))
        .collect();
    let mean: Vec<f64> = cell_centres(&space[0], &space[1], 60, 60)
        .iter()
        .map(|(x, y)| (x - 0.3).powi(2) + (y - 0.6).powi(2))
        .collect();

    let mut g = c.benchmark_group("pictures");
    g.sample_size(20);
    g.bench_function("observations, 10k dots", |b| {
        b.iter(|| {
            observations_svg(black_box(&ObservationsChart {
                budgets: &budgets,
                dots: &dots,
                belief: &belief,
                maximize: false,
            }))
        })
    });
    g.bench_function("path on GW20, 10k recommendations", |b| {
        b.iter(|| {
            path_svg(black_box(&PathChart {
                path: &grid_path,
                space: &space,
                task: Some(Task::Gw20),
                x: 0,
                y: 1,
            }))
        })
    });
    g.bench_function("path in 2-d, 10k recommendations", |b| {
        b.iter(|| {
            path_svg(black_box(&PathChart {
                path: &plain_path,
                space: &space,
                task: None,
                x: 0,
                y: 1,
            }))
        })
    });
    g.bench_function("posterior 60x60, 10k points", |b| {
        b.iter(|| {
            posterior_svg(black_box(&HeatMap {
                x: &space[0],
                y: &space[1],
                nx: 60,
                ny: 60,
                mean: &mean,
                points: &points,
                best: Some((0.3, 0.6)),
                maximize: false,
            }))
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
