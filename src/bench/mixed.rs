//! A mixed-space test problem with a fidelity, for benchmarks and tests of parameter types:
//! one categorical parameter with 3 choices, one integer, one log-scale float and one float,
//! with the optimum in a known place. The score is a cost to minimise; a smaller budget sees
//! a biased version of it (the bias shrinks as 1/τ), as a shorter run would.

use crate::engine::{Engine, Observation, Settings, Trial, TrialState};
use crate::space::{Goal, Param, Space, Strategy, StudySpec};

/// The choices of the categorical parameter; the best is the second.
pub const METALS: [&str; 3] = ["Fe", "Co", "Ni"];
/// What each choice adds to the score.
const METAL_PENALTY: [f64; 3] = [0.6, 0.0, 0.35];
pub const BUDGETS: [u64; 3] = [10, 30, 100];

/// Θ: metal ∈ {Fe, Co, Ni}, cycles ∈ {1..12}, pressure ∈ [1e-4, 1] (log), temperature ∈ [0, 1].
pub fn space() -> Space {
    Space::new(
        vec![
            Param::categorical("metal", &METALS),
            Param::int("cycles", 1, 12),
            Param::float("pressure", 1e-4, 1.0).log(),
            Param::float("temperature", 0.0, 1.0),
        ],
        BUDGETS.to_vec(),
        None,
    )
    .expect("a valid space")
}

/// The minimiser (engine numeric form: Co, 7 cycles, pressure 1e-2, temperature 0.3).
pub fn optimum() -> Vec<f64> {
    vec![1.0, 7.0, 1e-2, 0.3]
}

/// f(θ) at τ_max, 0 at the optimum.
pub fn score(theta: &[f64]) -> f64 {
    let metal = METAL_PENALTY[theta[0] as usize];
    let cycles = 0.02 * (theta[1] - 7.0).powi(2);
    let pressure = 0.15 * (theta[2].log10() + 2.0).powi(2);
    let temperature = (theta[3] - 0.3).powi(2);
    metal + cycles + pressure + temperature
}

/// The score a run to budget τ reports: f plus a bias that vanishes at τ_max.
pub fn score_at(theta: &[f64], tau: u64) -> f64 {
    let tau_max = *BUDGETS.last().expect("budgets") as f64;
    score(theta) + 0.3 * (tau_max / tau as f64 - 1.0) / 9.0 * (1.0 + theta[3])
}

/// In the optimum's neighbourhood: the right metal and a score within `tol` of the optimum's.
pub fn near_optimum(theta: &[f64], tol: f64) -> bool {
    theta[0] == optimum()[0] && score(theta) <= tol
}

/// The cost a study of `strategy` spends until the θ it recommends is in the optimum's
/// neighbourhood (`near_optimum(θ, tol)`), one trial at a time; None if `max_cost` runs out.
/// Hyperband and random recommend their best observed θ, besd the model's θ*.
pub fn cost_to_reach(strategy: Strategy, seed: u64, tol: f64, max_cost: f64) -> Option<f64> {
    let spec = StudySpec::new(space(), Goal::Minimize, strategy, 8, seed, false).expect("spec");
    let mut engine = Engine::new(spec).with_settings(Settings {
        screen: 200,
        theta_prime: 50,
        ..Settings::default()
    });
    let mut trials: Vec<Trial> = Vec::new();
    let mut cost = 0.0;
    while cost < max_cost {
        let s = engine.suggest(1, &trials).expect("valid trials").remove(0);
        cost += s.tau as f64;
        engine
            .observe(Observation {
                theta: s.theta.clone(),
                tau: s.tau,
                y: score_at(&s.theta, s.tau),
                y_var: None,
                tag: s.tag.clone(),
            })
            .expect("valid observation");
        trials.push(Trial {
            theta: s.theta,
            tau: s.tau,
            tag: s.tag,
            state: TrialState::Complete,
        });
        let rec = engine.recommend().expect("observations exist");
        if near_optimum(&rec.theta, tol) {
            return Some(cost);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_optimum_is_where_it_is_said_to_be() {
        let s = space();
        assert!(s.check_theta(&optimum()).is_ok());
        assert_eq!(score(&optimum()), 0.0);
        assert_eq!(score_at(&optimum(), 100), 0.0);
        // Brute force over the discrete values and a grid of the continuous ones.
        let mut best = f64::INFINITY;
        for m in 0..3 {
            for c in 1..=12 {
                for i in 0..=40 {
                    for j in 0..=20 {
                        let p = 10f64.powf(-4.0 + 4.0 * i as f64 / 40.0);
                        let t = [m as f64, c as f64, p, j as f64 / 20.0];
                        best = best.min(score(&t));
                        assert!(score_at(&t, 10) >= score(&t));
                    }
                }
            }
        }
        assert!((0.0..1e-12).contains(&best), "{best}");
    }
}
