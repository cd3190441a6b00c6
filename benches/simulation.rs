//! Training throughput of the simulated tasks: environment steps per second for one agent on
//! one thread, and for a whole observation (`rl::score`, replications on all cores, greedy
//! evaluations at every budget included).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

use besd::rl::evaluate::{car_params, grid_agent};
use besd::rl::mountain_car::McAgent;
use besd::rl::qlearning::GridAgent;
use besd::rl::{score, Env, Task};

const STEPS: u64 = 100_000;

fn theta(task: Task) -> Vec<f64> {
    match task {
        Task::Gw10 | Task::Key => vec![1.0, 8.0, 7.0, 3.0],
        Task::Gw20 => vec![8.0, 15.0, 16.0, 12.0],
        Task::Mc => vec![-0.9, 0.2],
    }
}

fn env(task: Task) -> Env {
    match task {
        Task::Mc => Env::MountainCar {
            start_x: -0.5,
            noise: 0.005,
        },
        Task::Key => task.grid_env(0, 0.0).unwrap(),
        _ => task.grid_env(1, 0.03).unwrap(),
    }
}

fn single_thread(c: &mut Criterion) {
    let mut g = c.benchmark_group("train_one_thread");
    g.throughput(Throughput::Elements(STEPS));
    for task in Task::ALL {
        let th = theta(task);
        match env(task) {
            Env::Grid { map, wind } => {
                let fresh = grid_agent(task, map, wind, &th).unwrap();
                g.bench_function(BenchmarkId::from_parameter(task), |b| {
                    b.iter(|| {
                        let mut agent = fresh.clone();
                        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
                        agent.train(STEPS, &mut rng);
                        agent.episodes()
                    })
                });
                for k in [2usize, 4, 8] {
                    let name = format!("{task}_lockstep{k}");
                    g.throughput(Throughput::Elements(STEPS * k as u64));
                    g.bench_function(BenchmarkId::from_parameter(name), |b| {
                        b.iter(|| {
                            let mut agents = vec![fresh.clone(); k];
                            let mut rngs: Vec<_> = (0..k as u64)
                                .map(Xoshiro256PlusPlus::seed_from_u64)
                                .collect();
                            GridAgent::train_together(&mut agents, &mut rngs, STEPS);
                            agents[0].episodes()
                        })
                    });
                    g.throughput(Throughput::Elements(STEPS));
                }
            }
            Env::MountainCar { start_x, noise } => {
                let params = car_params(task, start_x, noise);
                g.bench_function(BenchmarkId::from_parameter(task), |b| {
                    b.iter(|| {
                        let mut agent = McAgent::new(&th, params);
                        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
                        agent.train(STEPS, &mut rng);
                        agent.episodes()
                    })
                });
            }
        }
    }
    g.finish();
}

fn all_cores(c: &mut Criterion) {
    let mut g = c.benchmark_group("observation_all_cores");
    g.sample_size(20);
    for task in Task::ALL {
        let reps = 4 * task.replications();
        g.throughput(Throughput::Elements(reps as u64 * task.tau_max()));
        let (th, e) = (theta(task), env(task));
        g.bench_function(BenchmarkId::from_parameter(task), |b| {
            b.iter(|| score(task, &e, Some(&th), task.budgets(), reps, 7).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, single_thread, all_cores);
criterion_main!(benches);
