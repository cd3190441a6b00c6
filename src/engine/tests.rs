use super::*;
use crate::gp::fidelity::{FidelityForm, FidelityKernel};
use crate::seed::{chain, generator, GOLDEN};
use crate::space::{Goal, InitialDesign, Param, RecommendFrom, Space, Strategy};
use rand::Rng;

pub(crate) fn spec(strategy: Strategy, checkpoints: bool) -> StudySpec {
    let params = (0..2)
        .map(|j| Param::float(&format!("x{j}"), 0.0, 1.0 + j as f64))
        .collect();
    let space = Space::new(params, vec![10, 30, 100], None).unwrap();
    StudySpec::new(space, Goal::Minimize, strategy, 4, 7, checkpoints).unwrap()
}

pub(super) fn trial(s: &Suggestion, state: TrialState) -> Trial {
    Trial {
        theta: s.theta.clone(),
        tau: s.tau,
        tag: s.tag.clone(),
        state,
    }
}

#[test]
fn not_ready_before_the_first_observation() {
    let mut e = Engine::new(spec(Strategy::Besd, false));
    assert_eq!(e.n(), 0);
    assert_eq!(e.model().unwrap_err(), EngineError::NotReady);
    assert_eq!(e.recommend().unwrap_err(), EngineError::NotReady);
    assert_eq!(
        e.predict(&[(vec![0.5, 0.5], 100)]).unwrap_err(),
        EngineError::NotReady
    );
}

#[test]
fn observe_rejects_bad_input() {
    let mut e = Engine::new(spec(Strategy::Besd, false));
    let ok = Observation {
        theta: vec![0.5, 1.5],
        tau: 30,
        y: 1.0,
        y_var: Some(0.0),
        tag: None,
    };
    assert!(e.observe(ok.clone()).is_ok());
    let bad = [
        Observation {
            theta: vec![0.5],
            ..ok.clone()
        },
        Observation {
            theta: vec![0.5, 2.5],
            ..ok.clone()
        },
        Observation {
            tau: 31,
            ..ok.clone()
        },
        Observation {
            y: f64::NAN,
            ..ok.clone()
        },
        Observation {
            y_var: Some(-1.0),
            ..ok.clone()
        },
    ];
    for b in bad {
        assert!(e.observe(b).is_err());
    }
    assert_eq!(e.n(), 1);
}

#[test]
fn initial_design_covers_every_budget_then_extends() {
    let mut e = Engine::new(spec(Strategy::Besd, false));
    let first = e.suggest(5, &[]).unwrap();
    assert!(first.iter().all(|s| s.phase == Phase::Initial));
    assert_eq!(
        first.iter().map(|s| s.tau).collect::<Vec<_>>(),
        vec![10, 30, 100, 10, 30]
    );
    // One design point per three budgets.
    assert_eq!(first[0].theta, first[2].theta);
    assert_ne!(first[0].theta, first[3].theta);
    let mut trials: Vec<Trial> = first
        .iter()
        .map(|s| trial(s, TrialState::Pending))
        .collect();
    let more = e.suggest(16, &trials).unwrap();
    assert_eq!(more[0].tag.as_deref(), Some("init:5"));
    trials.extend(more.iter().map(|s| trial(s, TrialState::Abandoned)));
    // Same inputs, same answer.
    assert_eq!(
        e.suggest(2, &trials).unwrap(),
        e.suggest(2, &trials).unwrap()
    );
    assert_eq!(
        e.suggest(1, &trials).unwrap()[0].tag.as_deref(),
        Some("init:21")
    );
}

/// The initial phase of a study, run to its end with every trial completing at once.
fn initial_phase(spec: StudySpec) -> Vec<Suggestion> {
    let mut e = Engine::new(spec);
    let mut trials: Vec<Trial> = Vec::new();
    let mut out = Vec::new();
    loop {
        let s = e.suggest(1, &trials).unwrap().remove(0);
        if s.phase != Phase::Initial {
            return out;
        }
        e.observe(Observation {
            theta: s.theta.clone(),
            tau: s.tau,
            y: s.theta[0],
            y_var: None,
            tag: s.tag.clone(),
        })
        .unwrap();
        trials.push(trial(&s, TrialState::Complete));
        out.push(s);
    }
}

#[test]
fn a_cost_aware_design_is_a_ladder_over_the_budgets() {
    let cost_aware = |strategy, checkpoints| StudySpec {
        initial_design: InitialDesign::COST_AWARE,
        ..spec(strategy, checkpoints)
    };
    // d + 1 = 3 points at τ₁ = 10, then ⌊3·10/30⌋ = 1 of them at 30; one run at 100 would
    // cost more than the three at 10, so the model chooses when to go there.
    let ladder = initial_phase(cost_aware(Strategy::Besd, false));
    let taus: Vec<u64> = ladder.iter().map(|s| s.tau).collect();
    assert_eq!(taus, vec![10, 10, 10, 30]);
    assert_eq!(ladder[0].theta, ladder[3].theta);
    assert!(ladder[0].theta != ladder[1].theta && ladder[1].theta != ladder[2].theta);
    // The paper's design of as many points costs 3·(10 + 30 + 100) = 420.
    let every = initial_phase(
        StudySpec::new(
            spec(Strategy::Besd, false).space,
            Goal::Minimize,
            Strategy::Besd,
            3,
            7,
            false,
        )
        .unwrap(),
    );
    assert_eq!(every.iter().map(|s| s.tau).sum::<u64>(), 420);
    // EI models τ_max alone, so its points run there only; a checkpointed study keeps ten
    // runs to τ_max.
    let ei = initial_phase(cost_aware(Strategy::Ei, false));
    assert_eq!(ei.iter().map(|s| s.tau).collect::<Vec<_>>(), vec![100; 3]);
    let grid = initial_phase(cost_aware(Strategy::Besd, true));
    assert_eq!(
        grid.iter().map(|s| s.tau).collect::<Vec<_>>(),
        vec![100; 10]
    );
}

#[test]
fn a_ladder_runs_every_point_at_a_budget_that_costs_what_the_first_does() {
    let params = (0..2)
        .map(|j| Param::float(&format!("x{j}"), 0.0, 1.0))
        .collect();
    let space = Space::new(params, vec![1, 2, 3], Some(vec![1.0, 2.0, 1.0])).unwrap();
    let spec = StudySpec::new(space, Goal::Minimize, Strategy::Besd, 1, 7, false).unwrap();
    let design = initial_phase(StudySpec {
        initial_design: InitialDesign::COST_AWARE,
        ..spec
    });
    let taus: Vec<u64> = design.iter().map(|s| s.tau).collect();
    assert_eq!(taus, vec![1, 1, 1, 2, 3, 3, 3]);
    assert_eq!(design[0].theta, design[3].theta);
}

#[test]
fn a_ladder_still_waiting_for_results_climbs_again_on_new_points() {
    let spec = StudySpec {
        initial_design: InitialDesign::COST_AWARE,
        ..spec(Strategy::Besd, false)
    };
    // Seven trials at once, no results yet: the 4 units of the ladder, then the ladder again
    // from its start on the next hypercube's points.
    let s = Engine::new(spec).suggest(7, &[]).unwrap();
    assert!(s.iter().all(|s| s.phase == Phase::Initial));
    let taus: Vec<u64> = s.iter().map(|s| s.tau).collect();
    assert_eq!(taus, vec![10, 10, 10, 30, 10, 10, 10]);
    for new in 4..7 {
        for first in 0..3 {
            assert_ne!(
                s[new].theta, s[first].theta,
                "a new point, not point {first} again"
            );
        }
    }
}

#[test]
fn cost_aware_ei_without_a_result_at_tau_max_keeps_filling_space_there() {
    let spec = StudySpec {
        initial_design: InitialDesign::COST_AWARE,
        ..spec(Strategy::Ei, false)
    };
    let design = Engine::new(spec.clone()).suggest(3, &[]).unwrap();
    // Three imports at τ₁ end the initial phase, but EI models τ_max alone: no model yet.
    let mut e = Engine::new(spec);
    for x in [0.2, 0.5, 0.8] {
        e.observe(Observation {
            theta: vec![x, x],
            tau: 10,
            y: x,
            y_var: None,
            tag: None,
        })
        .unwrap();
    }
    let s = e.suggest(2, &[]).unwrap();
    let next = e
        .suggest(
            1,
            &[
                trial(&s[0], TrialState::Pending),
                trial(&s[1], TrialState::Pending),
            ],
        )
        .unwrap();
    for (got, want) in s.iter().chain(&next).zip(&design) {
        assert_eq!((got.tau, got.phase), (100, Phase::Model));
        assert_eq!((&got.theta, &got.tag), (&want.theta, &want.tag));
    }
}

#[test]
fn a_ladder_share_that_is_whole_in_decimals_is_not_rounded_down() {
    // m = d + 1 = 3 points at τ₁ and 3 · 0.3 / 0.9 = 1 of them at τ₂, though the quotient is
    // 0.9999999999999999 in floating point.
    let params = (0..2)
        .map(|j| Param::float(&format!("x{j}"), 0.0, 1.0))
        .collect();
    let space = Space::new(params, vec![1, 3], Some(vec![0.3, 0.9])).unwrap();
    let spec = StudySpec::new(space, Goal::Minimize, Strategy::Besd, 1, 7, false).unwrap();
    let design = initial_phase(StudySpec {
        initial_design: InitialDesign::COST_AWARE,
        ..spec
    });
    let taus: Vec<u64> = design.iter().map(|s| s.tau).collect();
    assert_eq!(taus, vec![1, 1, 1, 3]);
}

#[test]
fn checkpoint_studies_run_each_point_at_tau_max() {
    let mut e = Engine::new(spec(Strategy::Besd, true));
    let s = e.suggest(6, &[]).unwrap();
    assert!(s.iter().all(|s| s.tau == 100));
    for i in 0..6 {
        for j in 0..i {
            assert_ne!(s[i].theta, s[j].theta);
        }
    }
}

/// A study with observations from a smooth two-fidelity function (seeded).
fn filled(strategy: Strategy, n: usize) -> Engine {
    let mut e = Engine::new(spec(strategy, false)).with_settings(small());
    feed(&mut e, n, 3);
    e
}

fn small() -> Settings {
    Settings {
        theta_prime: 30,
        screen: 60,
        starts: 2,
        ..Settings::default()
    }
}

fn feed(e: &mut Engine, n: usize, seed: u64) {
    let mut rng = generator(chain(GOLDEN, &[seed]));
    for i in 0..n {
        let theta = vec![rng.random::<f64>(), 2.0 * rng.random::<f64>()];
        let tau = [10, 30, 100][i % 3];
        let y = (3.0 * theta[0]).sin()
            + 0.3 * theta[1]
            + tau as f64 / 200.0
            + 0.01 * rng.random::<f64>();
        let y_var = (i % 4 == 0).then_some(0.001);
        e.observe(Observation {
            theta,
            tau,
            y,
            y_var,
            tag: None,
        })
        .unwrap();
    }
}

/// The posterior recomputed from the published snapshot and the history, by a dense solve
/// written from docs/model.md alone, equals what the engine predicts.
#[test]
fn model_snapshot_recomputes_the_predictions() {
    for (kernel, n) in [
        (FidelityKernel::Linear, 3),
        (FidelityKernel::Linear, 12),
        (FidelityKernel::Linear, 23),
        (FidelityKernel::Power, 12),
        (FidelityKernel::Power, 23),
        (FidelityKernel::Quadratic, 12),
        (FidelityKernel::Quadratic, 23),
        (FidelityKernel::Shared, 12),
        (FidelityKernel::Shared, 23),
    ] {
        let spec = spec(Strategy::Besd, false).with_fidelity_kernel(kernel);
        let mut e = Engine::new(spec).with_settings(small());
        feed(&mut e, n, 3);
        let m = e.model().unwrap();
        assert_eq!(m.n, n);
        let form = FidelityForm::candidates(kernel)[0];
        assert_eq!(m.fidelity_kernel, form);
        assert_eq!(m.tau_exponent != 1.0, form.has_exponent(), "{m:?}");
        assert_eq!(m.shared_variance > 0.0, form.has_shared_curve(), "{m:?}");
        // φ(τ) = (1, g) or, quadratic, (1, g, g²): as many entries as S has rows.
        let s = &m.tau_covariance;
        let rank = if kernel == FidelityKernel::Quadratic {
            3
        } else {
            2
        };
        assert_eq!(m.fidelity_kernel.rank(), rank);
        assert!(
            s.len() == rank && s.iter().all(|row| row.len() == rank),
            "{s:?}"
        );
        let g = |tau: u64| (tau as f64 / m.tau_scale).powf(m.tau_exponent);
        let phi = |tau: u64| [1.0, g(tau), g(tau) * g(tau)][..rank].to_vec();
        let q = |a: Vec<f64>, b: Vec<f64>| -> f64 {
            (0..rank)
                .map(|i| (0..rank).map(|j| a[i] * s[i][j] * b[j]).sum::<f64>())
                .sum()
        };
        let k = |x: &[f64], tx: u64, y: &[f64], ty: u64| {
            let r2: f64 = x
                .iter()
                .zip(y)
                .zip(&m.length_scales)
                .map(|((a, b), l)| ((a - b) / l).powi(2))
                .sum();
            let r = r2.sqrt();
            let m52 = (1.0 + 5f64.sqrt() * r + 5.0 * r2 / 3.0) * (-(5f64.sqrt()) * r).exp();
            m.signal_variance * m52 * q(phi(tx), phi(ty))
                + m.shared_variance * (g(tx) - 1.0) * (g(ty) - 1.0)
        };
        let obs = &e.obs.clone();
        let gram = nalgebra::DMatrix::from_fn(n, n, |i, j| {
            let (a, b) = (&obs[i], &obs[j]);
            k(&a.theta, a.tau, &b.theta, b.tau)
                + if i == j {
                    (m.noise_variance + a.y_var.unwrap_or(0.0)).max(m.jitter)
                } else {
                    0.0
                }
        });
        let r = nalgebra::DVector::from_iterator(n, obs.iter().map(|o| o.y - m.prior_mean));
        let lu = gram.lu();
        let w = lu.solve(&r).unwrap();
        let points = vec![
            (vec![0.2, 1.7], 100),
            (vec![0.9, 0.1], 10),
            (vec![0.5, 1.0], 30),
        ];
        let (mean, var) = e.predict(&points).unwrap();
        let mean_only = e.predict_mean(&points).unwrap();
        for (i, (p, (pm, pv))) in points.iter().zip(mean.iter().zip(&var)).enumerate() {
            let kx = nalgebra::DVector::from_fn(n, |i, _| k(&obs[i].theta, obs[i].tau, &p.0, p.1));
            let dm = m.prior_mean + kx.dot(&w);
            let dv = k(&p.0, p.1, &p.0, p.1) - kx.dot(&lu.solve(&kx).unwrap());
            for got in [*pm, mean_only[i]] {
                assert!(
                    (got - dm).abs() < 1e-8 * (1.0 + dm.abs()),
                    "n {n}: {got} vs {dm}"
                );
            }
            assert!((pv - dv).abs() < 1e-8, "n {n}: {pv} vs {dv}");
        }
    }
}

#[test]
fn refits_happen_at_thresholds_only() {
    assert_eq!(
        (1..=40)
            .map(last_threshold)
            .collect::<std::collections::BTreeSet<_>>(),
        [0, 5, 10, 15, 20, 22, 25, 28, 31, 35, 39]
            .into_iter()
            .collect()
    );
    let mut e = filled(Strategy::Besd, 4);
    e.model().unwrap();
    assert!(e.take_new_fits().is_empty());
    feed(&mut e, 8, 5); // n = 12: threshold 10
    e.model().unwrap();
    let fits = e.take_new_fits();
    assert_eq!(fits.iter().map(|f| f.n).collect::<Vec<_>>(), vec![10]);
    feed(&mut e, 2, 6); // n = 14: same fit, appended
    e.model().unwrap();
    assert!(e.take_new_fits().is_empty());
    assert_eq!(e.model().unwrap().n, 14);
}

#[test]
fn a_restarted_engine_answers_exactly_the_same() {
    for strategy in [Strategy::Besd, Strategy::Ei, Strategy::Lcb] {
        let mut a = filled(strategy, 26);
        let trials: Vec<Trial> = (0..12)
            .map(|i| Trial {
                theta: a.obs[i].theta.clone(),
                tau: a.obs[i].tau,
                tag: Some(format!("init:{i}")),
                state: TrialState::Complete,
            })
            .collect();
        let sa = a.suggest(2, &trials).unwrap();
        let ra = a.recommend().unwrap();
        let fits = a.take_new_fits();
        assert!(!fits.is_empty());
        // Persisted as JSON and read back, as the server does.
        let json: Vec<String> = fits
            .iter()
            .map(|f| serde_json::to_string(f).unwrap())
            .collect();
        let mut b = Engine::new(a.spec.clone()).with_settings(small());
        for o in &a.obs {
            b.observe(o.clone()).unwrap();
        }
        for j in &json {
            b.restore_fit(serde_json::from_str(j).unwrap());
        }
        assert_eq!(b.suggest(2, &trials).unwrap(), sa, "{strategy:?}");
        assert_eq!(b.recommend().unwrap(), ra, "{strategy:?}");
        assert!(
            b.take_new_fits().is_empty(),
            "restored fits are reused, not redone"
        );
        assert_eq!(b.model().unwrap(), a.model().unwrap());
    }
}

#[test]
fn concurrent_suggestions_differ_and_pending_trials_repel() {
    for strategy in [Strategy::Besd, Strategy::Ei, Strategy::Lcb] {
        let mut e = filled(strategy, 24);
        let trials: Vec<Trial> = Vec::new();
        let batch = e.suggest(4, &trials).unwrap();
        assert!(batch
            .iter()
            .all(|s| s.phase == Phase::Model && s.acquisition.is_some()));
        for i in 0..4 {
            for j in 0..i {
                assert_ne!(
                    (&batch[i].theta, batch[i].tau),
                    (&batch[j].theta, batch[j].tau),
                    "{strategy:?}"
                );
            }
        }
        // The same first trial handed out as pending: the next suggestion moves on.
        let pending = vec![trial(&batch[0], TrialState::Pending)];
        let next = e.suggest(1, &pending).unwrap();
        assert_ne!(
            (&next[0].theta, next[0].tau),
            (&batch[0].theta, batch[0].tau)
        );
    }
}

#[test]
fn acquisition_with_a_discretization_uses_exactly_it() {
    let mut e = filled(Strategy::Besd, 15);
    let pts = vec![(vec![0.3, 0.4], 10), (vec![0.3, 0.4], 100)];
    let disc = vec![vec![0.1, 0.1], vec![0.9, 1.9]];
    let (gis, per_cost) = e.acquisition(&pts, Some(&disc)).unwrap();
    assert!(gis.iter().all(|g| *g >= 0.0));
    assert!((per_cost[0] - gis[0] / 10.0).abs() < 1e-15);
    assert!((per_cost[1] - gis[1] / 100.0).abs() < 1e-15);
    // One line in Θ′: nothing to gain.
    let (gis, _) = e.acquisition(&pts, Some(&disc[..1])).unwrap();
    assert_eq!(gis, vec![0.0, 0.0]);
    assert!(e.acquisition(&[(vec![0.3], 10)], None).is_err());
}

#[test]
fn recommendations_follow_the_strategy() {
    let mut e = filled(Strategy::Besd, 20);
    let r = e.recommend().unwrap();
    assert_eq!(r.tau, 100);
    assert_eq!(r.rule, RecommendationRule::PosteriorMeanArgmax);
    assert!(r.std.is_some() && r.best_gain_per_cost.is_some_and(|g| g >= 0.0));
    // The model's own argmin: no observed θ has a lower mean at τ_max.
    let pts: Vec<(Vec<f64>, u64)> = e.obs.iter().map(|o| (o.theta.clone(), 100)).collect();
    let (means, _) = e.predict(&pts).unwrap();
    assert!(means.iter().all(|m| *m >= r.mean - 1e-9));
    let mut h = filled(Strategy::Random, 20);
    let r = h.recommend().unwrap();
    let bo = r.best_observed.clone().unwrap();
    assert_eq!(r.rule, RecommendationRule::BestObservedMean);
    assert_eq!((r.theta, r.mean, r.std), (bo.theta, bo.y, None));
    assert_eq!(bo.tau, 100);
}

#[test]
fn hyperband_runs_its_schedule_over_the_tagged_trials() {
    let mut e = Engine::new(spec(Strategy::Hyperband, false));
    let rung0 = e.suggest(81, &[]).unwrap();
    assert!(rung0
        .iter()
        .all(|s| s.tau == 10 && s.tag.as_deref().unwrap().starts_with("hb:0:0:")));
    let mut trials = Vec::new();
    for s in &rung0 {
        let y = s.theta[0] + s.theta[1];
        e.observe(Observation {
            theta: s.theta.clone(),
            tau: s.tau,
            y,
            y_var: None,
            tag: s.tag.clone(),
        })
        .unwrap();
        trials.push(trial(s, TrialState::Complete));
    }
    // Minimise: the 27 promoted are the 27 smallest θ₀ + θ₁, now at the middle budget.
    let rung1 = e.suggest(27, &trials).unwrap();
    assert!(rung1.iter().all(|s| s.tau == 30));
    let mut sums: Vec<f64> = rung0.iter().map(|s| s.theta[0] + s.theta[1]).collect();
    sums.sort_by(f64::total_cmp);
    for s in &rung1 {
        assert!(s.theta[0] + s.theta[1] <= sums[26] + 1e-12);
    }
    let r = e.recommend().unwrap();
    assert_eq!(r.mean, sums[0]);
    assert_eq!(r.std, None);
}

/// Beyond the cap the model holds at most `cap` observations yet keeps taking in new ones
/// (the newest plus a thinned older part): results that arrive later still move the
/// recommendation, and the subset is the same for a restarted engine.
#[test]
fn beyond_the_cap_new_observations_still_move_the_model() {
    let settings = Settings { cap: 10, ..small() };
    let mut e = Engine::new(spec(Strategy::Besd, false)).with_settings(settings);
    feed(&mut e, 10, 3);
    let before = e.predict(&[(vec![0.4, 1.1], 100)]).unwrap();
    let r0 = e.recommend().unwrap();
    feed(&mut e, 5, 4);
    assert_eq!(e.n(), 15);
    assert!(e.model().unwrap().n <= 10);
    assert_ne!(e.predict(&[(vec![0.4, 1.1], 100)]).unwrap(), before);
    // feed's y lie in about [−1, 1.6]: a far better result at a new θ, reported last, must
    // become the recommendation (a model frozen at the first ten would never see it).
    for _ in 0..3 {
        e.observe(Observation {
            theta: vec![0.9, 0.2],
            tau: 100,
            y: -5.0,
            y_var: None,
            tag: None,
        })
        .unwrap();
    }
    let r1 = e.recommend().unwrap();
    assert!(e.model().unwrap().n <= 10);
    assert!(
        (r1.theta[0] - 0.9).abs() < 0.1 && (r1.theta[1] - 0.2).abs() < 0.2,
        "{r1:?}"
    );
    assert!(r1.mean < r0.mean - 1.0, "{r1:?} vs {r0:?}");
    let mut b = Engine::new(e.spec.clone()).with_settings(settings);
    for o in &e.obs {
        b.observe(o.clone()).unwrap();
    }
    for f in e.take_new_fits() {
        b.restore_fit(f);
    }
    assert_eq!(b.recommend().unwrap(), r1);
    assert_eq!(b.model().unwrap(), e.model().unwrap());
}

/// Degenerate histories (one θ over and over, constant y, y_var = 0, huge |y|) still give
/// finite answers everywhere: no NaN and no failed factorisation reaches a caller.
#[test]
fn degenerate_histories_give_finite_answers() {
    for (y0, spread) in [(3.0, 0.0), (1e12, 0.0), (-1e12, 1e9), (0.0, 1e-300)] {
        let mut e = Engine::new(spec(Strategy::Besd, false)).with_settings(small());
        for i in 0..12 {
            e.observe(Observation {
                theta: vec![0.5, 1.0],
                tau: [10, 30, 100][i % 3],
                y: y0 + spread * (i as f64),
                y_var: Some(0.0),
                tag: None,
            })
            .unwrap();
        }
        let m = e.model().unwrap();
        assert!(
            m.signal_variance.is_finite() && m.signal_variance > 0.0,
            "{m:?}"
        );
        let s = e.suggest(2, &[]).unwrap();
        assert!(
            s.iter().all(|s| s.acquisition.is_some_and(f64::is_finite)),
            "{s:?}"
        );
        let r = e.recommend().unwrap();
        assert!(
            r.mean.is_finite() && r.std.is_some_and(f64::is_finite),
            "{r:?}"
        );
        let (mean, var) = e.predict(&[(vec![0.1, 0.2], 10)]).unwrap();
        assert!(mean[0].is_finite() && var[0].is_finite() && var[0] >= 0.0);
    }
}

/// A fit as the code before standardisation stored it (JSON in the user's units) is used as
/// it stands: the same hyperparameters in force and published, nothing refitted.
#[test]
fn a_fit_stored_by_the_previous_code_is_read_in_the_users_units() {
    let mut e = Engine::new(spec(Strategy::Besd, false)).with_settings(small());
    feed(&mut e, 12, 3);
    let stored = r#"{"n":10,"prior_mean":1.25,"signal_variance":0.37,"length_scales":[0.41,1.3],
        "tau_cholesky":[0.9,0.2,0.5],"noise_variance":0.0021}"#;
    e.restore_fit(serde_json::from_str(stored).unwrap());
    let m = e.model().unwrap();
    assert!(e.take_new_fits().is_empty());
    assert_eq!(
        (m.prior_mean, m.signal_variance, m.noise_variance),
        (1.25, 0.37, 0.0021)
    );
    assert_eq!(m.length_scales, vec![0.41, 1.3]);
    assert_eq!(m.n, 12);
}

/// README's walkthrough through the engine: trial 1 reported by hand, one import, then 14
/// suggest → observe rounds of (x − 0.3)² + (y − 0.7)² + 30/τ. Returns the recommendation's
/// true value at τ_max minus the optimum there (30/1000).
fn readme_walkthrough_regret(fidelity_kernel: FidelityKernel) -> f64 {
    let params = ["lr", "momentum"]
        .map(|name| Param::float(name, 0.0, 1.0))
        .to_vec();
    let space = Space::new(params, vec![100, 300, 1000], None).unwrap();
    let spec = StudySpec::new(space, Goal::Minimize, Strategy::Besd, 4, 0, false)
        .unwrap()
        .with_fidelity_kernel(fidelity_kernel);
    let mut e = Engine::new(spec);
    let f = |t: &[f64], tau: u64| (t[0] - 0.3).powi(2) + (t[1] - 0.7).powi(2) + 30.0 / tau as f64;
    let mut trials: Vec<Trial> = vec![];
    let run = |e: &mut Engine, trials: &mut Vec<Trial>, y: Option<(f64, f64)>| {
        let s = e.suggest(1, trials).unwrap().remove(0);
        trials.push(trial(&s, TrialState::Pending));
        let (y, y_var) = y.unwrap_or((f(&s.theta, s.tau), 0.0));
        e.observe(Observation {
            theta: s.theta.clone(),
            tau: s.tau,
            y,
            y_var: (y_var > 0.0).then_some(y_var),
            tag: s.tag.clone(),
        })
        .unwrap();
        trials.last_mut().unwrap().state = TrialState::Complete;
    };
    run(&mut e, &mut trials, Some((0.42, 0.01)));
    e.observe(Observation {
        theta: vec![0.1, 0.9],
        tau: 1000,
        y: 0.35,
        y_var: None,
        tag: None,
    })
    .unwrap();
    for _ in 0..14 {
        run(&mut e, &mut trials, None);
    }
    assert_eq!(e.n(), 16);
    let r = e.recommend().unwrap();
    f(&r.theta, 1000) - 0.03
}

#[test]
fn readme_demo_recommends_near_the_optimum() {
    let regret = readme_walkthrough_regret(FidelityKernel::Auto);
    assert!(regret < 0.05, "regret {regret}");
}

/// What the demo target is about: the paper's kernel cannot express 30/τ and misses it.
#[test]
fn readme_demo_misses_with_the_linear_kernel() {
    let regret = readme_walkthrough_regret(FidelityKernel::Linear);
    assert!(regret > 0.05, "regret {regret}");
}

/// A checkpointed besd study recommends among its long runs (budgets 10, 30, 100: those to
/// 100, at least half of τ_max): the one whose posterior mean at τ_max is best (checked against
/// the engine's own predictions of every one), not the space's argmax, which lies where only
/// shorter runs were made.
#[test]
fn long_runs_recommendation_is_the_best_mean_among_long_runs() {
    let obs = |theta: [f64; 2], tau, y| Observation {
        theta: theta.to_vec(),
        tau,
        y,
        y_var: None,
        tag: None,
    };
    let history = [
        obs([0.2, 0.4], 100, 1.0),
        obs([0.8, 1.6], 100, 0.6),
        obs([0.5, 1.0], 100, 0.8),
        // Only shorter runs where the function is lowest.
        obs([0.05, 1.9], 10, -1.0),
        obs([0.1, 1.8], 30, -0.9),
    ];
    let study = |from| {
        let mut e = Engine::new(spec(Strategy::Besd, true).with_recommend_from(from))
            .with_settings(small());
        for o in &history {
            e.observe(o.clone()).unwrap();
        }
        e
    };
    let mut e = study(RecommendFrom::LongRuns);
    let r = e.recommend().unwrap();
    assert_eq!(r.rule, RecommendationRule::PosteriorMeanArgmaxLongRuns);
    let long: Vec<(Vec<f64>, u64)> = history[..3]
        .iter()
        .map(|o| (o.theta.clone(), 100))
        .collect();
    let (means, _) = e.predict(&long).unwrap();
    let best = (0..3)
        .min_by(|&a, &b| means[a].total_cmp(&means[b]))
        .unwrap();
    assert_eq!(r.theta, long[best].0);
    assert_eq!(r.mean, means[best]);
    // The paper's rule goes where the shorter runs point.
    let mut paper = study(RecommendFrom::Space);
    let p = paper.recommend().unwrap();
    assert_eq!(p.rule, RecommendationRule::PosteriorMeanArgmax);
    assert!(p.mean < r.mean && !long.iter().any(|(t, _)| *t == p.theta));
    // With no long run yet, the rule falls back to the space's argmax and says so.
    let mut early =
        Engine::new(spec(Strategy::Besd, true).with_recommend_from(RecommendFrom::LongRuns))
            .with_settings(small());
    for o in &history[3..] {
        early.observe(o.clone()).unwrap();
    }
    assert_eq!(
        early.recommend().unwrap().rule,
        RecommendationRule::PosteriorMeanArgmax
    );
}

/// A stored or imported fit must be a model `/model` can publish: σ_c² only in the shared form,
/// and never negative.
#[test]
fn a_fit_check_refuses_a_shared_curve_outside_its_form() {
    let fit = |form, shared_variance| model_cache::Fit {
        n: 10,
        prior_mean: 0.0,
        signal_variance: 1.0,
        length_scales: vec![0.5, 0.5],
        tau_cholesky: vec![1.0, 0.0, 1.0],
        noise_variance: 0.01,
        fidelity_kernel: form,
        tau_exponent: -0.5,
        shared_variance,
    };
    assert!(fit(FidelityForm::Shared, 0.3).check().is_ok());
    assert!(fit(FidelityForm::Shared, 0.0).check().is_ok());
    assert!(fit(FidelityForm::Power, 0.0).check().is_ok());
    let err = fit(FidelityForm::Power, 0.3).check().unwrap_err();
    assert!(err.contains("shared_variance"), "{err}");
    assert!(fit(FidelityForm::Shared, -1.0).check().is_err());
    assert!(fit(FidelityForm::Shared, f64::NAN).check().is_err());
}
