//! The idea end to end: on a cheap synthetic multi-fidelity problem whose low budgets are biased
//! but cheap, BESD's recommendation after a fixed total cost has lower true regret than random
//! search and than single-fidelity EI, averaged over 10 seeds.

use besd::engine::{Engine, Observation, Settings, Trial, TrialState};
use besd::space::{Goal, Param, Space, Strategy, StudySpec};
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

const BUDGETS: [u64; 3] = [1, 3, 9];
const TOTAL_COST: f64 = 110.0;

/// The true score (minimise) is f at τ_max.
fn truth(t: &[f64]) -> f64 {
    (t[0] - 0.72).powi(2) + 2.0 * (t[1] - 0.3).powi(2) + 0.1 * (6.0 * t[0]).sin()
}

/// Lower budgets see the truth plus a smooth bias that shrinks with τ.
fn observe_at(t: &[f64], tau: u64, rng: &mut impl Rng) -> f64 {
    let gap = 1.0 - tau as f64 / 9.0;
    truth(t)
        + gap * (0.25 * (t[0] - 0.5) + 0.15 * (3.0 * t[1]).cos())
        + 0.02 * (rng.random::<f64>() - 0.5)
}

fn best_truth() -> f64 {
    let mut best = f64::INFINITY;
    for i in 0..=400 {
        for j in 0..=400 {
            best = best.min(truth(&[i as f64 / 400.0, j as f64 / 400.0]));
        }
    }
    best
}

fn regret(strategy: Strategy, seed: u64, best: f64) -> f64 {
    // Small Θ′ and screening keep the test fast; the defaults are benchmarked separately.
    let settings = Settings {
        theta_prime: 40,
        screen: 80,
        starts: 2,
        ..Settings::default()
    };
    run(strategy, seed, best, settings).0
}

/// Regret of the recommendation after TOTAL_COST, and the mean time of one suggestion.
fn run(strategy: Strategy, seed: u64, best: f64, settings: Settings) -> (f64, f64) {
    let params = (0..2)
        .map(|j| Param::float(&format!("x{j}"), 0.0, 1.0))
        .collect();
    let space = Space::new(params, BUDGETS.to_vec(), None).unwrap();
    let spec = StudySpec::new(space, Goal::Minimize, strategy, 4, seed, false).unwrap();
    let mut engine = Engine::new(spec).with_settings(settings);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(1000 + seed);
    let mut trials: Vec<Trial> = Vec::new();
    let mut spent = 0.0;
    let (mut took, mut calls) = (0.0, 0);
    while spent < TOTAL_COST {
        let clock = std::time::Instant::now();
        let s = engine.suggest(1, &trials).unwrap().remove(0);
        took += clock.elapsed().as_secs_f64();
        calls += 1;
        spent += s.tau as f64;
        let y = observe_at(&s.theta, s.tau, &mut rng);
        engine
            .observe(Observation {
                theta: s.theta.clone(),
                tau: s.tau,
                y,
                y_var: None,
                tag: s.tag.clone(),
            })
            .unwrap();
        trials.push(Trial {
            theta: s.theta,
            tau: s.tau,
            tag: s.tag,
            state: TrialState::Complete,
        });
    }
    let regret = truth(&engine.recommend().unwrap().theta) - best;
    (regret, took / calls as f64)
}

/// The measurement behind the default size L of Θ′ (BENCHMARKS.md): mean regret and mean time
/// per suggestion over 20 seeds for several L, default screening. Run in release:
/// `cargo test --release --test engine_regret -- --ignored --nocapture`.
#[test]
#[ignore]
fn theta_prime_size_sweep() {
    let best = best_truth();
    for l in [10, 50, 200, 500, 1000, 2000] {
        let settings = Settings {
            theta_prime: l,
            ..Settings::default()
        };
        let seeds = 20;
        let (mut r, mut t) = (0.0, 0.0);
        for seed in 0..seeds {
            let (ri, ti) = run(Strategy::Besd, seed, best, settings);
            r += ri;
            t += ti;
        }
        println!(
            "L = {l:5}: mean regret {:.5}, mean suggest {:.1} ms",
            r / seeds as f64,
            1e3 * t / seeds as f64
        );
    }
}

#[test]
fn besd_beats_random_search_and_single_fidelity_ei() {
    let best = best_truth();
    let seeds = 10;
    let mean =
        |s: Strategy| (0..seeds).map(|seed| regret(s, seed, best)).sum::<f64>() / seeds as f64;
    let besd = mean(Strategy::Besd);
    let random = mean(Strategy::Random);
    let ei = mean(Strategy::Ei);
    eprintln!(
        "mean regret after cost {TOTAL_COST}: besd {besd:.4}, random {random:.4}, ei {ei:.4}"
    );
    assert!(besd < random, "besd {besd} vs random {random}");
    assert!(besd < ei, "besd {besd} vs ei {ei}");
}
