//! Measures mountain car's landscape: the mean greedy steps of subgoal designs against the
//! plain agent on the experiment's MC test set, for approximator settings given on the command
//! line (README "Simulation" reports what it printed). Every design trains on the same random
//! streams per environment (common random numbers), so the ratios compare like with like.
//!
//!     cargo run --release --example mc_landscape -- [count_tilings ...]

use besd::experiment::testset::test_set;
use besd::rl::mountain_car::{McAgent, McConfig, McParams};
use besd::rl::{Env, Task};
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use rayon::prelude::*;

/// Greedy steps of one agent per test environment after τ_max, and the share at the cap.
fn measure(config: McConfig, theta: &[f64], envs: &[Env]) -> (f64, f64) {
    let task = Task::Mc;
    let steps: Vec<f64> = envs
        .par_iter()
        .enumerate()
        .map(|(k, env)| {
            let Env::MountainCar { start_x, noise } = *env else {
                unreachable!("the MC test set")
            };
            let params = McParams {
                start_x,
                noise,
                episode_cap: task.episode_cap(),
                tau_max: task.tau_max(),
                config,
            };
            let mut agent = McAgent::new(theta, params);
            agent.train(
                task.tau_max(),
                &mut Xoshiro256PlusPlus::seed_from_u64(2 * k as u64),
            );
            agent.greedy_steps(&mut Xoshiro256PlusPlus::seed_from_u64(2 * k as u64 + 1))
        })
        .collect();
    let n = steps.len() as f64;
    let capped = steps.iter().filter(|&&s| s >= 199.5).count() as f64;
    (steps.iter().sum::<f64>() / n, capped / n)
}

fn main() {
    let counts: Vec<usize> = std::env::args()
        .skip(1)
        .map(|a| a.parse().expect("count_tilings are integers"))
        .collect();
    let envs = test_set(Task::Mc, false);
    let mut designs: Vec<(String, Vec<f64>)> = vec![
        ("do-nothing (-0.5, -0.5)".into(), vec![-0.5, -0.5]),
        ("swing (-0.9, 0.2)".into(), vec![-0.9, 0.2]),
    ];
    let grid = [-1.2, -0.75, -0.3, 0.15, 0.6];
    for &a in &grid {
        for &b in &grid {
            designs.push((format!("grid ({a}, {b})"), vec![a, b]));
        }
    }
    for count_tilings in counts {
        let config = McConfig {
            count_tilings,
            ..McConfig::default()
        };
        let (plain, plain_cap) = measure(config, &[], &envs);
        println!(
            "count_tilings {count_tilings}: plain {plain:.1} steps ({:.0} % at the cap), {} envs",
            100.0 * plain_cap,
            envs.len()
        );
        let mut ratios = Vec::new();
        for (name, theta) in &designs {
            let (steps, cap) = measure(config, theta, &envs);
            ratios.push(steps / plain);
            println!(
                "  {name:<26} {steps:6.1} steps  ratio {:.3}  ({:.0} % at the cap)",
                steps / plain,
                100.0 * cap
            );
        }
        let best = ratios.iter().cloned().fold(f64::INFINITY, f64::min);
        let mean = ratios.iter().sum::<f64>() / ratios.len() as f64;
        println!("  best ratio {best:.3}, mean ratio {mean:.3}");
    }
}
