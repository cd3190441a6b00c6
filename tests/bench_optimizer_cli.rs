//! `besd bench-optimizer` end to end: its CSV files and their consistency, determinism across
//! thread counts, usage errors, and one behavioural check that BESD beats random search.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Command, Output};

mod support;
use support::read_csv;

const BESD: &str = env!("CARGO_BIN_EXE_besd");

fn besd(args: &[&str]) -> Output {
    Command::new(BESD).args(args).output().expect("besd runs")
}

fn bench(out: &Path, extra: &[&str]) -> String {
    let mut args = vec!["bench-optimizer", "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    let o = besd(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8(o.stdout).unwrap()
}

const SMALL: &[&str] = &[
    "--problems",
    "demo,gw10",
    "--strategies",
    "besd,random",
    "--seeds",
    "2",
    "--cost-budget",
    "demo=6000,gw10=300000",
];

#[test]
fn writes_consistent_csv_and_the_same_files_on_any_number_of_threads() {
    let dir = tempfile::tempdir().unwrap();
    let one = dir.path().join("one");
    let two = dir.path().join("two");
    let stdout = bench(&one, &[SMALL, &["--jobs", "1"]].concat());
    bench(&two, &[SMALL, &["--jobs", "2"]].concat());
    for name in ["regret.csv", "summary.csv", "trace.csv"] {
        assert_eq!(
            std::fs::read(one.join(name)).unwrap(),
            std::fs::read(two.join(name)).unwrap(),
            "{name} differs between --jobs 1 and --jobs 2"
        );
    }
    for problem in ["demo", "gw10"] {
        assert!(
            stdout.contains(&format!("wall time {problem}: ")),
            "{stdout}"
        );
    }

    let (header, rows) = read_csv(&one.join("regret.csv"));
    assert_eq!(
        header,
        ["problem", "arm", "seed", "fraction", "cost", "regret"]
    );
    // problems × arms × seeds × fractions, in that order.
    assert_eq!(rows.len(), 2 * 2 * 2 * 4);
    let budget = |p: &str| if p == "demo" { 6000.0 } else { 300_000.0 };
    let mut by_arm: BTreeMap<(String, String, String), Vec<f64>> = BTreeMap::new();
    for (i, r) in rows.iter().enumerate() {
        let fraction: f64 = r[3].parse().unwrap();
        assert_eq!(fraction, [0.25, 0.5, 0.75, 1.0][i % 4]);
        assert_eq!(r[2], ((i / 4) % 2).to_string());
        assert_eq!(r[4].parse::<f64>().unwrap(), fraction * budget(&r[0]));
        let regret: f64 = r[5].parse().unwrap();
        // Regret is against the true optimum (a lower bound on the grids): never negative.
        assert!(regret.is_finite() && regret >= 0.0, "{r:?}");
        by_arm
            .entry((r[0].clone(), r[1].clone(), r[3].clone()))
            .or_default()
            .push(regret);
    }

    // Each regret at a fraction is that of the last trial whose cumulative cost fits in it.
    let (header, trace) = read_csv(&one.join("trace.csv"));
    assert_eq!(
        header,
        ["problem", "arm", "seed", "trial", "tau", "phase", "cost", "regret"]
    );
    for r in &rows {
        let cost: f64 = r[4].parse().unwrap();
        let run: Vec<&Vec<String>> = trace.iter().filter(|t| t[..3] == r[..3]).collect();
        assert!(!run.is_empty());
        let costs: Vec<f64> = run.iter().map(|t| t[6].parse().unwrap()).collect();
        assert!(costs.windows(2).all(|w| w[0] < w[1]));
        assert!(*costs.last().unwrap() <= budget(&r[0]));
        let in_force = run
            .iter()
            .rev()
            .find(|t| t[6].parse::<f64>().unwrap() <= cost)
            .expect("a recommendation by 25 % of these budgets");
        assert_eq!(in_force[7], r[5], "{r:?}");
    }
    for t in &trace {
        let budgets: &[&str] = if t[0] == "demo" {
            &["100", "300", "1000"]
        } else {
            &["200", "600", "1000"]
        };
        assert!(budgets.contains(&t[4].as_str()), "{t:?}");
        assert!(["initial", "model"].contains(&t[5].as_str()), "{t:?}");
    }

    let (header, rows) = read_csv(&one.join("summary.csv"));
    assert_eq!(
        header,
        [
            "problem",
            "arm",
            "fraction",
            "cost",
            "seeds",
            "regret_mean",
            "regret_se",
            "initial_cost_share"
        ]
    );
    assert_eq!(rows.len(), 2 * 2 * 4);
    for r in &rows {
        let values = &by_arm[&(r[0].clone(), r[1].clone(), r[2].clone())];
        assert_eq!(r[4], "2");
        let mean = (values[0] + values[1]) / 2.0;
        let se = (values[0] - values[1]).abs() / 2.0;
        assert!((r[5].parse::<f64>().unwrap() - mean).abs() <= 1e-12 * mean.abs().max(1.0));
        assert!((r[6].parse::<f64>().unwrap() - se).abs() <= 1e-12 * se.max(1.0));
        let share: f64 = r[7].parse().unwrap();
        if r[0] == "demo" {
            // A new study's cost-aware design of 3 points: besd's ladder runs all 3 at 100
            // and one of them at 300; random's runs the 3 at τ_max = 1000.
            let spent = if r[1] == "besd" { 600.0 } else { 3000.0 };
            assert!((share - spent / 6000.0).abs() < 1e-12, "{r:?}");
        } else {
            // The paper's 10 checkpointed runs at τ_max = 1000 with 20 replications.
            assert!((share - 200_000.0 / 300_000.0).abs() < 1e-12, "{r:?}");
        }
    }
}

#[test]
fn besd_ends_ahead_of_random_search_on_the_borehole() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    bench(
        &out,
        &[
            "--problems",
            "borehole",
            "--strategies",
            "besd,random",
            "--seeds",
            "3",
            "--cost-budget",
            "1800",
        ],
    );
    let (_, rows) = read_csv(&out.join("summary.csv"));
    let final_mean = |arm: &str| -> f64 {
        rows.iter()
            .find(|r| r[1] == arm && r[2] == "1")
            .map(|r| r[5].parse().unwrap())
            .unwrap()
    };
    let (besd, random) = (final_mean("besd"), final_mean("random"));
    assert!(besd < random, "besd {besd} against random {random}");
}

#[test]
fn each_fidelity_kernel_is_an_arm_of_every_strategy() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    bench(
        &out,
        &[
            "--problems",
            "demo",
            "--strategies",
            "besd,random",
            "--fidelity-kernels",
            "linear,auto",
            "--seeds",
            "1",
        ],
    );
    let (_, rows) = read_csv(&out.join("summary.csv"));
    let arms: Vec<&str> = rows.iter().step_by(4).map(|r| r[1].as_str()).collect();
    assert_eq!(
        arms,
        ["besd/linear", "besd/auto", "random/linear", "random/auto"]
    );
}

#[test]
fn usage_errors_exit_with_status_2() {
    for args in [
        &["--problems", "park"][..],
        &["--strategies", "tpe"],
        &["--fidelity-kernels", "cubic"],
        &["--seeds", "0"],
        &["--cost-budget", "-3"],
        &["--cost-budget", "branin=x"],
        &["--noise", "-1"],
        &["--jobs", "0"],
    ] {
        let o = besd(&[&["bench-optimizer"], args].concat());
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        assert!(String::from_utf8_lossy(&o.stderr).contains("error:"));
    }
}
