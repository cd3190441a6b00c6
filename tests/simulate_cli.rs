//! `besd simulate` from the outside: output shape, determinism, and usage errors (exit 2).

use std::process::{Command, Output};

fn simulate(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_besd"))
        .arg("simulate")
        .args(args)
        .output()
        .expect("the binary runs")
}

fn json(args: &[&str]) -> serde_json::Value {
    let out = simulate(args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("one JSON object")
}

#[test]
fn json_has_the_score_and_every_checkpoint() {
    let v = json(&[
        "--env", "gw10", "--theta", "1,8,7,3", "--seed", "3", "--json",
    ]);
    for key in ["y", "y_var", "steps_mean", "tau", "reps", "checkpoints"] {
        assert!(v.get(key).is_some(), "missing {key}: {v}");
    }
    assert_eq!(v["tau"], 1000);
    assert_eq!(v["reps"], 20);
    let cps = v["checkpoints"].as_array().unwrap();
    let taus: Vec<u64> = cps.iter().map(|c| c["tau"].as_u64().unwrap()).collect();
    assert_eq!(taus, [200, 600, 1000]);
    assert_eq!(cps[2]["y"], v["y"]);
    let y = v["y"].as_f64().unwrap();
    assert!(y > 0.0 && y <= 500f64.ln() + 1e-12);
}

#[test]
fn same_seed_same_bytes() {
    let args = ["--env", "mc", "--reps", "6", "--seed", "9", "--json"];
    let (a, b) = (simulate(&args), simulate(&args));
    assert!(a.status.success());
    assert_eq!(a.stdout, b.stdout);
    let other = simulate(&["--env", "mc", "--reps", "6", "--seed", "10", "--json"]);
    assert_ne!(a.stdout, other.stdout);
}

#[test]
fn tau_reps_map_and_wind_are_honoured() {
    let v = json(&[
        "--env", "gw20", "--tau", "5000", "--reps", "3", "--map", "4", "--wind", "0.5", "--json",
    ]);
    assert_eq!(v["tau"], 5000);
    assert_eq!(v["reps"], 3);
    assert_eq!(v["xi"]["map"], 4);
    assert_eq!(v["xi"]["wind"], 0.5);
    let taus: Vec<u64> = v["checkpoints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["tau"].as_u64().unwrap())
        .collect();
    assert_eq!(taus, [4000, 5000]);
    // Plain text output works too.
    let out = simulate(&["--env", "key", "--reps", "2", "--theta", "2,8,6,3"]);
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("steps_mean"));
}

#[test]
fn bad_input_is_a_usage_error() {
    let cases: &[(&[&str], &str)] = &[
        (&["--env", "gw30"], "unknown task"),
        (&["--env", "gw10", "--theta", "1,2,3"], "3 coordinates"),
        (&["--env", "gw10", "--theta", "1,2,3,10"], "outside"),
        (&["--env", "gw10", "--theta", "1,nan,3,4"], "outside"),
        (&["--env", "gw10", "--theta", "1,x,3,4"], "not a number"),
        (&["--env", "mc", "--theta", "-1.5,0"], "outside"),
        (&["--env", "gw10", "--tau", "0"], "--tau"),
        (&["--env", "gw10", "--tau", "-3"], "--tau"),
        (&["--env", "gw10", "--reps", "0"], "--reps"),
        (&["--env", "gw10", "--map", "5"], "map index 5"),
        (&["--env", "gw10", "--map", "-1"], "--map"),
        (&["--env", "gw10", "--wind", "1.5"], "wind"),
        (&["--env", "gw10", "--wind", "-0.1"], "wind"),
        (&["--env", "mc", "--map", "0"], "mc has neither"),
    ];
    for (args, needle) in cases {
        let out = simulate(args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err:?} lacks {needle:?}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert!(out.stdout.is_empty(), "{args:?}");
    }
}
