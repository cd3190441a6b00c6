//! The engine on a mixed space (category, int, log float, float): every strategy hands out
//! values the user can run, the GP sees the space's encoding, and the searches do not keep
//! proposing the same rounded point.

use super::strategies::DesignBudgets;
use super::tests::trial;
use super::*;
use crate::bench::mixed::{near_optimum, score_at, space};
use crate::space::{Goal, Param, Space, Strategy};

fn spec(strategy: Strategy) -> StudySpec {
    StudySpec::new(space(), Goal::Minimize, strategy, 6, 3, false).unwrap()
}

/// Runs `rounds` suggest (2 at a time) → observe rounds, checking every θ handed out.
fn run(strategy: Strategy, rounds: usize) -> (Engine, Vec<Trial>) {
    let mut e = Engine::new(spec(strategy)).with_settings(Settings {
        screen: 150,
        theta_prime: 40,
        ..Settings::default()
    });
    let mut trials: Vec<Trial> = Vec::new();
    for _ in 0..rounds {
        let suggestions = e.suggest(2, &trials).unwrap();
        assert!(!suggestions.is_empty());
        for s in &suggestions {
            e.spec().space.check_theta(&s.theta).unwrap_or_else(|err| {
                panic!("{strategy:?} handed out {:?}: {err}", s.theta);
            });
            trials.push(trial(s, TrialState::Complete));
            e.observe(Observation {
                theta: s.theta.clone(),
                tau: s.tau,
                y: score_at(&s.theta, s.tau),
                y_var: None,
                tag: s.tag.clone(),
            })
            .unwrap();
        }
        let rec = e.recommend().unwrap();
        e.spec().space.check_theta(&rec.theta).unwrap();
    }
    (e, trials)
}

#[test]
fn every_strategy_hands_out_valid_values() {
    for strategy in [
        Strategy::Besd,
        Strategy::Ei,
        Strategy::Lcb,
        Strategy::Hyperband,
        Strategy::Random,
    ] {
        let (_, trials) = run(strategy, 12);
        // Every category and several integers are tried, and ints stay whole (check_theta).
        let metals: std::collections::BTreeSet<u64> =
            trials.iter().map(|t| t.theta[0] as u64).collect();
        assert_eq!(metals.len(), 3, "{strategy:?}: {metals:?}");
    }
}

#[test]
fn the_initial_design_is_spread_in_the_parameters_own_scales() {
    let spec = StudySpec::new(space(), Goal::Minimize, Strategy::Besd, 40, 1, true).unwrap();
    let e = Engine::new(spec);
    let points: Vec<Vec<f64>> = (0..40)
        .map(|k| {
            e.initial_trial(k, DesignBudgets::Ladder, Phase::Initial)
                .theta
        })
        .collect();
    for p in &points {
        e.spec().space.check_theta(p).unwrap();
    }
    // Log scale: a Latin hypercube in ln p puts a quarter of the points in each decade.
    let decade = |lo: f64, hi: f64| points.iter().filter(|p| p[2] >= lo && p[2] < hi).count();
    assert_eq!(decade(1e-4, 1e-3), 10);
    assert_eq!(decade(1e-3, 1e-2), 10);
    assert_eq!(decade(1e-2, 1e-1), 10);
    // Integers: 40 strata over 12 values give each value 2 to 5 points.
    for c in 1..=12 {
        let n = points.iter().filter(|p| p[1] == c as f64).count();
        assert!((2..=5).contains(&n), "cycles = {c}: {n} points");
    }
    for m in 0..3 {
        let n = points.iter().filter(|p| p[0] == m as f64).count();
        assert!((6..=22).contains(&n), "metal {m}: {n} points");
    }
}

/// The same observations given to a study of linear floats over the model's coordinates,
/// already encoded: the mixed study's predictions must be that GP's, exactly.
#[test]
fn the_gp_sees_the_encoded_input() {
    let mixed = space();
    let (lo, hi) = mixed.model_bounds();
    let twin_params = (0..lo.len())
        .map(|j| Param::float(&format!("z{j}"), lo[j], hi[j]))
        .collect();
    let twin = Space::new(twin_params, mixed.budgets().to_vec(), None).unwrap();
    let spec_of =
        |space| StudySpec::new(space, Goal::Minimize, Strategy::Besd, 6, 3, false).unwrap();
    let mut a = Engine::new(spec_of(mixed.clone()));
    let mut b = Engine::new(spec_of(twin));
    let (_, trials) = run(Strategy::Random, 6);
    for t in &trials {
        let y = score_at(&t.theta, t.tau);
        let obs = |theta: Vec<f64>| Observation {
            theta,
            tau: t.tau,
            y,
            y_var: None,
            tag: None,
        };
        a.observe(obs(t.theta.clone())).unwrap();
        b.observe(obs(mixed.encode(&t.theta))).unwrap();
    }
    let probes = [vec![0.0, 3.0, 0.5, 0.9], vec![2.0, 12.0, 1e-4, 0.0]];
    let pa: Vec<(Vec<f64>, u64)> = probes.iter().map(|p| (p.clone(), 100)).collect();
    let pb: Vec<(Vec<f64>, u64)> = probes.iter().map(|p| (mixed.encode(p), 100)).collect();
    let (ma, va) = a.predict(&pa).unwrap();
    let (mb, vb) = b.predict(&pb).unwrap();
    assert_eq!((ma, va), (mb, vb));
    assert_eq!(a.model().unwrap(), b.model().unwrap());
    assert_eq!(a.model().unwrap().length_scales.len(), 6);
}

#[test]
fn model_based_searches_do_not_repeat_rounded_points() {
    for strategy in [Strategy::Besd, Strategy::Ei] {
        let (e, trials) = run(strategy, 15);
        let mut seen = std::collections::HashSet::new();
        let repeats = trials
            .iter()
            .filter(|t| {
                let key: Vec<u64> = t.theta.iter().map(|x| x.to_bits()).collect();
                !seen.insert((key, t.tau))
            })
            .count();
        assert!(
            repeats <= 2,
            "{strategy:?}: {repeats} repeated (θ, τ) of {}",
            trials.len()
        );
        let rec = e.clone().recommend().unwrap();
        assert!(e.spec().space.check_theta(&rec.theta).is_ok());
    }
}

#[test]
fn besd_finds_the_neighbourhood_of_a_mixed_optimum() {
    let (mut e, _) = run(Strategy::Besd, 20);
    let rec = e.recommend().unwrap();
    assert!(near_optimum(&rec.theta, 0.15), "{:?}", rec.theta);
}
