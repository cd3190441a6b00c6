//! The mixed-space benchmark of issue 14 (one category of 3, one integer, one log-scale float,
//! one float, with a fidelity; the optimum in a known place): besd reaches the optimum's
//! neighbourhood at a fraction of random search's cost.

use besd::bench::mixed::cost_to_reach;
use besd::space::Strategy;

/// What a run that never got there counts as: its whole allowance.
const MAX_COST: f64 = 20_000.0;
const TOL: f64 = 0.05;

fn median_cost(strategy: Strategy, seeds: std::ops::Range<u64>) -> f64 {
    let mut costs: Vec<f64> = seeds
        .map(|seed| cost_to_reach(strategy, seed, TOL, MAX_COST).unwrap_or(MAX_COST))
        .collect();
    eprintln!("{strategy:?}: costs to reach the neighbourhood {costs:?}");
    costs.sort_by(f64::total_cmp);
    costs[costs.len() / 2]
}

#[test]
fn besd_reaches_the_mixed_optimum_at_a_fraction_of_random_search_cost() {
    let besd = median_cost(Strategy::Besd, 0..3);
    let random = median_cost(Strategy::Random, 0..3);
    eprintln!("median cost: besd {besd}, random {random}");
    assert!(besd < 0.5 * random, "besd {besd}, random {random}");
}
