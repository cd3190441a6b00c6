//! `besd experiment` end to end: the quick run on GW10 into a temporary directory, its files
//! and the consistency of their numbers; determinism; usage errors; and the BESD arm through
//! a real `besd serve` with worker processes.

use std::collections::{BTreeMap, BTreeSet};
use std::net::TcpListener;
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

mod support;
use support::read_csv;

const BESD: &str = env!("CARGO_BIN_EXE_besd");

fn besd(args: &[&str]) -> Output {
    Command::new(BESD).args(args).output().expect("besd runs")
}

/// `besd experiment --env gw10 --quick --seeds 1` with `extra` arguments, into `out`; it must
/// succeed.
fn quick_gw10(out: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["experiment", "--env", "gw10", "--quick", "--seeds", "1"];
    args.extend_from_slice(extra);
    args.extend(["--out", out.to_str().unwrap()]);
    let o = besd(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    o
}

/// GW10 quick: (10 + 10) runs of 1000 interactions × 20 replications, on 10 grid points.
const BUDGET: f64 = 20.0 * 1000.0 * 20.0;

#[test]
fn quick_gw10_writes_consistent_curves_table_and_plots() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = quick_gw10(&out, &[]);
    // Quiet in a pipe: no progress bars on stderr.
    assert!(
        o.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );

    let (header, rows) = read_csv(&out.join("curves.csv"));
    assert_eq!(
        header,
        [
            "task",
            "algorithm",
            "seed",
            "iteration",
            "cumulative_cost",
            "theta",
            "test_steps_mean",
            "test_log_steps_mean"
        ]
    );
    let grid: Vec<f64> = (1..=10).map(|k| BUDGET * k as f64 / 10.0).collect();
    let mut algorithms = BTreeSet::new();
    let mut steps_at: BTreeMap<(String, String), f64> = BTreeMap::new();
    for r in &rows {
        assert_eq!(r.len(), 8, "{r:?}");
        assert_eq!(r[0], "gw10");
        algorithms.insert(r[1].clone());
        let cost: f64 = r[4].parse().unwrap();
        assert!(grid.iter().any(|g| (g - cost).abs() < 1e-6), "{cost}");
        let steps: f64 = r[6].parse().unwrap();
        let log_steps: f64 = r[7].parse().unwrap();
        // Steps are greedy episode lengths, capped at 500 on GW10.
        assert!((1.0..=500.0).contains(&steps), "{steps}");
        // Jensen: the mean of ln(steps) is at most ln of the mean.
        assert!(log_steps <= steps.ln() + 1e-12, "{log_steps} vs {steps}");
        if r[1] == "ql" {
            assert_eq!(r[5], "");
        } else {
            let theta: Vec<f64> = r[5].split(';').map(|x| x.parse().unwrap()).collect();
            assert_eq!(theta.len(), 4);
            assert!(theta.iter().all(|x| (0.0..=9.0).contains(x)), "{theta:?}");
            // The model-based arms start after their initial design of 10 runs to τ_max.
            if r[1] != "hyperband" {
                let iteration: usize = r[3].parse().unwrap();
                assert!(iteration >= 10 && cost >= 10.0 * 1000.0 * 20.0, "{r:?}");
            }
        }
        steps_at.insert((r[1].clone(), r[4].clone()), steps);
    }
    let want: BTreeSet<String> = ["besd", "ei", "lcb", "hyperband", "ql"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    assert_eq!(algorithms, want);
    // Every algorithm is scored at the end of the budget.
    for a in &want {
        assert!(
            steps_at.contains_key(&(a.clone(), BUDGET.to_string())),
            "{a}"
        );
    }

    let (header, table) = read_csv(&out.join("table1.csv"));
    assert_eq!(
        header,
        [
            "task",
            "algorithm",
            "seed",
            "theta",
            "test_steps_mean",
            "ratio"
        ]
    );
    let plain = steps_at[&("ql".to_string(), BUDGET.to_string())];
    assert_eq!(table.len(), 5);
    for r in &table {
        let steps: f64 = r[4].parse().unwrap();
        let ratio: f64 = r[5].parse().unwrap();
        assert!((ratio - steps / plain).abs() < 1e-12, "{r:?}");
        // Table 1 holds each run's last recommendation: the curve's value at the budget.
        assert_eq!(steps, steps_at[&(r[1].clone(), BUDGET.to_string())]);
    }

    // Table 1 as a learning curve: each final recommendation at every τ_max/10 = 100
    // training interactions, its last checkpoint the table's ratio.
    let (header, curve) = read_csv(&out.join("table1_curve.csv"));
    assert_eq!(
        header,
        [
            "task",
            "algorithm",
            "tau",
            "seeds",
            "steps_mean",
            "plain_steps_mean",
            "ratio_mean",
            "ratio_se"
        ]
    );
    for a in ["besd", "ei", "lcb", "hyperband"] {
        let mine: Vec<&Vec<String>> = curve
            .iter()
            .filter(|r| r[0] == "gw10" && r[1] == a)
            .collect();
        assert_eq!(mine.len(), 10, "{a}");
        for (k, r) in mine.iter().enumerate() {
            assert_eq!(r[2], (100 * (k + 1)).to_string(), "{a}");
            assert_eq!(r[3], "1");
            let steps: f64 = r[4].parse().unwrap();
            let plain_k: f64 = r[5].parse().unwrap();
            let ratio: f64 = r[6].parse().unwrap();
            assert!((1.0..=500.0).contains(&steps) && (1.0..=500.0).contains(&plain_k));
            assert!((ratio - steps / plain_k).abs() < 1e-12, "{r:?}");
            assert_eq!(r[7], "0", "one seed: no standard error");
        }
        let last = mine[9];
        let row = table.iter().find(|r| r[1] == a).unwrap();
        assert_eq!(last[4], row[4], "{a}: the curve ends at the table's steps");
        assert_eq!(
            last[6].parse::<f64>().unwrap(),
            row[5].parse::<f64>().unwrap()
        );
        assert_eq!(last[5].parse::<f64>().unwrap(), plain);
    }
    assert_eq!(curve.len(), 40, "no row for the plain agent itself");
    let svg = std::fs::read_to_string(out.join("gw10_table1.svg")).unwrap();
    for label in [
        "BESD",
        "Hyperband",
        "QL (no subgoals) = 1",
        "training interactions",
    ] {
        assert!(svg.contains(label), "{label}");
    }

    let svg = std::fs::read_to_string(out.join("gw10.svg")).unwrap();
    for label in [
        "BESD",
        "EI",
        "LCB",
        "Hyperband",
        "QL (no subgoals)",
        "cumulative cost",
    ] {
        assert!(svg.contains(label), "{label}");
    }
    let png = std::fs::read(out.join("gw10.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");

    // Deterministic per seed, whatever else runs beside it.
    let again = dir.path().join("again");
    quick_gw10(&again, &["--algorithms", "hyperband,ql"]);
    let (_, second) = read_csv(&again.join("curves.csv"));
    let first: Vec<&Vec<String>> = rows
        .iter()
        .filter(|r| r[1] == "hyperband" || r[1] == "ql")
        .collect();
    assert_eq!(first, second.iter().collect::<Vec<_>>());
}

#[test]
fn usage_errors_exit_2_and_name_the_problem() {
    for (args, needle) in [
        (vec!["experiment", "--env", "gw30"], "gw30"),
        (
            vec!["experiment", "--env", "gw10", "--algorithms", "besd,bo"],
            "bo",
        ),
        (
            vec!["experiment", "--env", "gw10", "--seeds", "0"],
            "--seeds",
        ),
        (
            vec!["experiment", "--env", "gw10", "--server", "ftp://x"],
            "ftp://x",
        ),
        (
            vec![
                "experiment",
                "--env",
                "gw10",
                "--algorithms",
                "ei",
                "--server",
                "http://127.0.0.1:1",
            ],
            "besd",
        ),
        (vec!["experiment"], "--env"),
        (
            vec![
                "worker", "--server", "http://x", "--study", "a/b", "--env", "gw10",
            ],
            "a/b",
        ),
        (
            vec![
                "worker", "--server", "http://x", "--study", "s", "--env", "cartpole",
            ],
            "cartpole",
        ),
    ] {
        let o = besd(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

struct Server(Child);

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn serve(db: &Path) -> (Server, String) {
    let port = free_port();
    let addr = format!("127.0.0.1:{port}");
    let child = Command::new(BESD)
        .args(["serve", "--addr", &addr, "--db", db.to_str().unwrap()])
        .env("RUST_LOG", "warn")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let server = Server(child);
    let deadline = Instant::now() + Duration::from_secs(30);
    while std::net::TcpStream::connect(&addr).is_err() {
        assert!(Instant::now() < deadline, "the server did not come up");
        std::thread::sleep(Duration::from_millis(50));
    }
    (server, format!("http://{addr}"))
}

#[test]
fn the_besd_arm_runs_through_the_server_with_worker_processes() {
    let dir = tempfile::tempdir().unwrap();
    let (_server, url) = serve(&dir.path().join("besd.db"));
    let out = dir.path().join("out");
    quick_gw10(&out, &["--algorithms", "besd,ql", "--server", &url]);
    let (_, rows) = read_csv(&out.join("curves.csv"));
    let besd: Vec<&Vec<String>> = rows.iter().filter(|r| r[1] == "besd").collect();
    assert!(!besd.is_empty());
    // The budget was spent, and the last recommendation came from at least the initial
    // design plus a model-chosen trial.
    let last = besd.last().unwrap();
    assert_eq!(last[4], BUDGET.to_string());
    assert!(last[3].parse::<usize>().unwrap() > 10, "{last:?}");
}
