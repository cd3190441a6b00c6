//! The Python client (clients/python) passes its pytest suite against the `besd` binary this
//! build made. Skips loudly where pytest is not installed, unless `BESD_PYTHON_TEST=require`.

use std::io::{Read, Write};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// `BESD_PYTHON_TEST=require` turns a missing pytest from a skip into a failure (CI).
const REQUIRE: &str = "BESD_PYTHON_TEST";
const PYTHON: &str = "python3";
/// The suite takes about 12 s; a hang (a heartbeat thread that never stops) must not stall CI.
const LIMIT: Duration = Duration::from_secs(300);

fn has_pytest() -> bool {
    Command::new(PYTHON)
        .args(["-c", "import pytest"])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

#[test]
fn the_python_client_passes_its_tests_against_the_real_server() {
    if !has_pytest() {
        let required = std::env::var(REQUIRE).is_ok_and(|v| v == "require");
        assert!(
            !required,
            "{REQUIRE}=require but `{PYTHON} -m pytest` is not available (pip install pytest)"
        );
        // Straight to stderr: the test harness would swallow eprintln! of a passing test.
        let _ = writeln!(
            std::io::stderr(),
            "\n*** SKIPPED: the Python client's tests need pytest (pip install pytest); \
             set {REQUIRE}=require to fail instead ***\n"
        );
        return;
    }
    let root = env!("CARGO_MANIFEST_DIR");
    let mut child = Command::new(PYTHON)
        .args([
            "-m",
            "pytest",
            "-q",
            "-p",
            "no:cacheprovider",
            "clients/python/tests",
        ])
        .current_dir(root)
        .env("BESD_BIN", env!("CARGO_BIN_EXE_besd"))
        // The source tree, not whatever version pip installed.
        .env("PYTHONPATH", format!("{root}/clients/python/src"))
        .env("PYTHONDONTWRITEBYTECODE", "1")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("python3 starts");
    let mut stdout = child.stdout.take().unwrap();
    let mut stderr = child.stderr.take().unwrap();
    let readers = (
        std::thread::spawn(move || {
            let mut s = String::new();
            let _ = stdout.read_to_string(&mut s);
            s
        }),
        std::thread::spawn(move || {
            let mut s = String::new();
            let _ = stderr.read_to_string(&mut s);
            s
        }),
    );
    let started = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break Some(status);
        }
        if started.elapsed() > LIMIT {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let (out, err) = (readers.0.join().unwrap(), readers.1.join().unwrap());
    match status {
        Some(s) if s.success() => {
            let summary = out.lines().last().unwrap_or_default();
            let _ = writeln!(std::io::stderr(), "python client: {summary}");
        }
        Some(s) => panic!("pytest failed ({s}):\n{out}\n{err}"),
        None => panic!("pytest ran over {LIMIT:?}:\n{out}\n{err}"),
    }
}
