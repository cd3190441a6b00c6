//! Peak memory of one BESD suggestion at the modelled cap (n = 5,000): the packed Cholesky
//! factor alone is n(n+1)/2 doubles (100 MB), so a suggestion that copies it shows up as a
//! second or third 100 MB in the peak. Run it under `/usr/bin/time -v` in release mode:
//!
//! ```text
//! cargo build --release --example suggest_memory
//! /usr/bin/time -v target/release/examples/suggest_memory
//! ```
//!
//! It prints the peak resident set (VmHWM) after the model is built and after the suggestion,
//! and the factor's own size, so the suggestion's share can be read off directly, and the
//! suggestion's wall time.

use besd::engine::{Engine, Observation, Settings};
use besd::space::{Goal, Param, Space, Strategy, StudySpec};
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

const N: usize = 5000;
const D: usize = 4;
const BUDGETS: [u64; 3] = [200, 600, 1000];

fn main() {
    let params = (0..D)
        .map(|j| Param::float(&format!("x{j}"), 0.0, 9.0))
        .collect();
    let space = Space::new(params, BUDGETS.to_vec(), None).expect("a valid space");
    let spec = StudySpec::new(space, Goal::Minimize, Strategy::Besd, 10, 1, true).expect("spec");
    let mut engine = Engine::new(spec).with_settings(Settings::default());
    // Checkpointed runs, as the simulated workers report them: each θ at every budget.
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
    let mut theta: Vec<f64> = Vec::new();
    for i in 0..N {
        if i % 3 == 0 {
            theta = (0..D).map(|_| rng.random::<f64>() * 9.0).collect();
        }
        let tau = BUDGETS[i % 3];
        let g: f64 = theta.iter().map(|x| ((x - 4.0) / 3.0).powi(2)).sum();
        engine
            .observe(Observation {
                theta: theta.clone(),
                tau,
                y: g * tau as f64 / 1000.0 + 0.05 * rng.random::<f64>(),
                y_var: Some(0.001),
                tag: None,
            })
            .expect("a valid observation");
    }
    let factor_mb = (N * (N + 1) / 2 * 8) as f64 / 1e6;
    engine.model().expect("a model");
    let built = peak_mb();
    let start = std::time::Instant::now();
    let s = engine.suggest(1, &[]).expect("a suggestion");
    let took = start.elapsed().as_secs_f64();
    let after = peak_mb();
    println!("factor {factor_mb:.1} MB");
    println!("peak after the model is built {built:.1} MB");
    println!(
        "peak after one suggestion {after:.1} MB (+{:.1} MB)",
        after - built
    );
    println!("suggested {:?} at {} in {took:.2} s", s[0].theta, s[0].tau);
}

/// The process's peak resident set so far, in MB (Linux's VmHWM).
fn peak_mb() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
        .map_or(f64::NAN, |kb| kb / 1e3)
}
