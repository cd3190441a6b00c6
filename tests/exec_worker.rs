//! `besd run` as users run it: the real binary against the real server (in process, port 0,
//! a temporary database, a token), with small shell scripts as the command. Each test checks
//! one rule of issue 15 through what the server ends up holding and which processes are left.

use std::path::{Path, PathBuf};
use std::process::{Output, Stdio};
use std::time::{Duration, Instant};

use besd::server::{self, App};
use besd::store::Store;
use besd::worker::{Client, RetryPolicy};
use serde_json::{json, Value};

const TOKEN: &str = "s3cret-t0ken";

struct Server {
    url: String,
    client: Client,
    _stop: tokio::sync::oneshot::Sender<()>,
    dir: tempfile::TempDir,
}

async fn spawn_server() -> Server {
    let dir = tempfile::tempdir().unwrap();
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let url = format!("http://{}", listener.local_addr().unwrap());
    let store = Store::open(&dir.path().join("besd.db")).await.unwrap();
    let app = App::new(store, Some(TOKEN));
    let (tx, rx) = tokio::sync::oneshot::channel::<()>();
    tokio::spawn(async move {
        server::run(listener, app, async {
            let _ = rx.await;
        })
        .await
        .unwrap()
    });
    let retry = RetryPolicy {
        attempts: 5,
        base: Duration::from_millis(20),
        max: Duration::from_millis(200),
    };
    Server {
        client: Client::new(&url, Some(TOKEN.into()), retry).unwrap(),
        url,
        _stop: tx,
        dir,
    }
}

impl Server {
    fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    /// Writes a spec file: two parameters (one whose name is not an identifier) and three
    /// budgets.
    fn spec(&self, high: f64) -> PathBuf {
        let path = self.path(&format!("spec-{high}.json"));
        let spec = json!({
            "space": [{"name": "x", "low": 0.0, "high": high},
                      {"name": "learning-rate", "low": 0.001, "high": 0.1}],
            "budgets": [1, 2, 4],
            "goal": "minimize",
        });
        std::fs::write(&path, spec.to_string()).unwrap();
        path
    }

    /// `besd run` against this server for `study` (created from `spec(1.0)`), running
    /// `sh -c script` in the test's directory; the token comes from the environment.
    fn run(&self, study: &str, flags: &[&str], script: &str) -> tokio::process::Command {
        self.command(study, Some(self.spec(1.0)), flags, script)
    }

    fn command(
        &self,
        study: &str,
        spec: Option<PathBuf>,
        flags: &[&str],
        script: &str,
    ) -> tokio::process::Command {
        let mut c = tokio::process::Command::new(env!("CARGO_BIN_EXE_besd"));
        c.arg("run")
            .args(["--server", &self.url, "--study", study])
            .args(flags)
            .current_dir(self.dir.path())
            .env("BESD_TOKEN", TOKEN)
            .env_remove("BESD_SERVER")
            .env_remove("RUST_LOG")
            .kill_on_drop(true);
        if let Some(spec) = spec {
            c.arg("--spec").arg(spec);
        }
        c.args(["--", "sh", "-c", script, "sh"]);
        c
    }

    async fn trials(&self, study: &str) -> Vec<Value> {
        let answer = self
            .client
            .get(&format!("/studies/{study}/trials"))
            .await
            .unwrap();
        answer["trials"].as_array().unwrap().clone()
    }

    async fn observations(&self, study: &str) -> Vec<Value> {
        let answer = self
            .client
            .get(&format!("/studies/{study}/observations"))
            .await
            .unwrap();
        answer["observations"].as_array().unwrap().clone()
    }
}

async fn finish(mut c: tokio::process::Command) -> Output {
    tokio::time::timeout(Duration::from_secs(120), c.output())
        .await
        .expect("besd run finishes")
        .unwrap()
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// A process that exists and is not a zombie (a reparented zombie may never be reaped in a
/// container whose init does not reap).
fn alive(pid: i32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(stat) => !matches!(
            stat.rsplit(')')
                .next()
                .and_then(|r| r.split_whitespace().next()),
            Some("Z" | "X")
        ),
        Err(_) => false,
    }
}

async fn gone_within(pid: i32, limit: Duration) -> bool {
    let until = Instant::now() + limit;
    while Instant::now() < until {
        if !alive(pid) {
            return true;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    false
}

/// Waits for a script to write a pid into `path`.
async fn pid_in(path: &Path) -> i32 {
    let until = Instant::now() + Duration::from_secs(30);
    loop {
        if let Some(pid) = std::fs::read_to_string(path)
            .ok()
            .and_then(|s| s.trim().parse().ok())
        {
            return pid;
        }
        assert!(Instant::now() < until, "no pid in {}", path.display());
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_command_gets_theta_and_tau_in_its_environment_and_arguments_but_never_the_token() {
    let s = spawn_server().await;
    let mut c = s.run(
        "env",
        &["--max-trials", "1"],
        r#"printf '%s\n' "$@" > args; env > env; echo 1.5"#,
    );
    c.args([
        "{x}",
        "{learning-rate}",
        "{tau}",
        "{trial}",
        "{nope}",
        "${x}",
    ]);
    let out = finish(c).await;
    assert!(out.status.success(), "{}", text(&out.stderr));
    for stream in [&out.stdout, &out.stderr] {
        assert!(!text(stream).contains(TOKEN));
    }

    let trial = &s.trials("env").await[0];
    assert_eq!(trial["state"], "complete");
    let (x, lr) = (f(&trial["theta"][0]), f(&trial["theta"][1]));
    let id = trial["trial"].as_i64().unwrap();
    let tau = trial["tau"].as_u64().unwrap();

    let args = std::fs::read_to_string(s.path("args")).unwrap();
    let args: Vec<&str> = args.lines().collect();
    assert_eq!(args[0].parse::<f64>().unwrap(), x);
    assert_eq!(args[1].parse::<f64>().unwrap(), lr);
    assert_eq!(args[2], tau.to_string());
    assert_eq!(args[3], id.to_string());
    // Unknown names are left as written; a known one is replaced wherever it is.
    assert_eq!(args[4], "{nope}");
    assert_eq!(args[5], format!("${}", args[0]));

    let env = std::fs::read_to_string(s.path("env")).unwrap();
    let var = |name: &str| {
        env.lines()
            .find_map(|l| l.strip_prefix(&format!("{name}=")))
            .unwrap_or_else(|| panic!("{name} missing"))
            .to_string()
    };
    assert_eq!(var("BESD_STUDY"), "env");
    assert_eq!(var("BESD_TRIAL"), id.to_string());
    assert_eq!(var("BESD_TAU"), tau.to_string());
    assert_eq!(var("BESD_PARAM_X").parse::<f64>().unwrap(), x);
    assert_eq!(var("BESD_PARAM_LEARNING_RATE").parse::<f64>().unwrap(), lr);
    let params: Value = serde_json::from_str(&var("BESD_PARAMS")).unwrap();
    assert_eq!(params, json!({"x": x, "learning-rate": lr}));
    assert!(!env.contains("BESD_TOKEN") && !env.contains(TOKEN));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn results_are_a_number_or_an_object_and_each_is_posted_once_with_the_token_flag() {
    let s = spawn_server().await;
    let mut c = s.run(
        "results",
        &["--max-trials", "4", "--token", TOKEN],
        r#"echo "training $BESD_TRIAL"
           if [ $((BESD_TRIAL % 2)) = 1 ]; then echo 2.5; else echo '{"y": -1, "y_var": 0.25}'; fi
           echo "bye" >&2"#,
    );
    c.env_remove("BESD_TOKEN");
    let out = finish(c).await;
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(text(&out.stderr).contains("4 trial(s) completed, 0 failed"));
    // The command's output passes through.
    assert!(text(&out.stdout).contains("training 1"));

    let trials = s.trials("results").await;
    assert_eq!(trials.len(), 4);
    let obs = s.observations("results").await;
    assert_eq!(obs.len(), 4, "{obs:?}");
    for t in &trials {
        assert_eq!(t["state"], "complete");
        let id = t["trial"].as_i64().unwrap();
        let mine: Vec<&Value> = obs.iter().filter(|o| o["trial"] == id).collect();
        assert_eq!(mine.len(), 1, "trial {id}: {mine:?}");
        assert_eq!(mine[0]["tau"], t["tau"]);
        if id % 2 == 1 {
            assert_eq!((f(&mine[0]["y"]), &mine[0]["y_var"]), (2.5, &Value::Null));
        } else {
            assert_eq!((f(&mine[0]["y"]), f(&mine[0]["y_var"])), (-1.0, 0.25));
        }
    }
}

/// Enqueues a trial at the largest budget, so the next suggestion is one with checkpoints.
async fn enqueue_long_trial(s: &Server, study: &str) {
    let create = json!({"name": study, "space": [{"name": "x", "low": 0.0, "high": 1.0},
        {"name": "learning-rate", "low": 0.001, "high": 0.1}], "budgets": [1, 2, 4],
        "goal": "minimize"});
    s.client.post("/studies", &create).await.unwrap();
    s.client
        .post(
            "/trials",
            &json!({"study": study, "theta": [0.5, 0.01], "tau": 4}),
        )
        .await
        .unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn checkpoints_are_posted_as_they_arrive_and_count_after_a_crash() {
    let s = spawn_server().await;
    enqueue_long_trial(&s, "ckpt").await;
    let c = s.run(
        "ckpt",
        &["--max-trials", "1"],
        r#"echo '{"tau": 1, "y": 0.5}'
           while [ ! -e go ]; do sleep 0.02; done
           echo '{"tau": 2, "y": 0.25, "y_var": 0.01}'
           head -c 3000 /dev/zero | tr '\0' 'a' >&2; echo >&2; echo 'boom: out of memory' >&2
           exit 3"#,
    );
    let worker = tokio::spawn(finish(c));
    // The command is waiting for `go`: the first checkpoint must be on the server already.
    let until = Instant::now() + Duration::from_secs(30);
    while s.observations("ckpt").await.is_empty() {
        assert!(Instant::now() < until, "the checkpoint was not posted");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    std::fs::write(s.path("go"), "").unwrap();
    let out = worker.await.unwrap();
    assert!(out.status.success(), "{}", text(&out.stderr));

    let trial = &s.trials("ckpt").await[0];
    assert_eq!(trial["state"], "failed");
    let reason = trial["reason"].as_str().unwrap();
    assert!(reason.starts_with("exit status: 3; stderr: "), "{reason}");
    assert!(reason.ends_with("boom: out of memory"), "{reason}");
    // A tail, not the whole of stderr.
    assert!(reason.len() < 2000, "{}", reason.len());
    let obs = s.observations("ckpt").await;
    let got: Vec<(u64, f64)> = obs
        .iter()
        .map(|o| (o["tau"].as_u64().unwrap(), f(&o["y"])))
        .collect();
    assert_eq!(got, [(1, 0.5), (2, 0.25)]);
    assert_eq!(f(&obs[1]["y_var"]), 0.01);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn malformed_output_fails_the_trial_with_a_clear_reason() {
    let s = spawn_server().await;
    let script = r#"case $BESD_TRIAL in
        1) echo '{"y": 1, "y_variance": 0.1}' ;;
        2) echo 'all done' ;;
        3) echo nan ;;
        4) echo '{"tau": 3, "y": 1}' ;;
        5) echo '{"y": "1.5"}' ;;
        *) exit 1 ;;
      esac"#;
    let out = finish(s.run("bad", &["--max-trials", "5", "--max-failures", "0"], script)).await;
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(text(&out.stderr).contains("0 trial(s) completed, 5 failed"));
    let mut trials = s.trials("bad").await;
    trials.sort_by_key(|t| t["trial"].as_i64());
    let want = [
        "unknown field `y_variance`",
        "no result: the last output line is neither a number nor {\"y\": ..}: \"all done\"",
        "y = NaN is not a finite number",
        "tau = 3 is not one of the study's budgets [1, 2, 4]",
        "invalid type: string \"1.5\", expected f64",
    ];
    for (t, want) in trials.iter().zip(want) {
        assert_eq!(t["state"], "failed");
        let reason = t["reason"].as_str().unwrap();
        assert!(reason.starts_with("malformed output: "), "{reason}");
        assert!(reason.contains(want), "{reason} lacks {want}");
    }
    assert!(s.observations("bad").await.is_empty());

    // A command that keeps failing stops the worker rather than the whole study's trials.
    let out = finish(s.run("bad", &["--max-failures", "2"], script)).await;
    assert_eq!(out.status.code(), Some(1));
    let err = text(&out.stderr);
    assert!(
        err.contains("2 trials failed in a row; the last: exit status: 1"),
        "{err}"
    );
    assert_eq!(s.trials("bad").await.len(), 7);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_timeout_kills_the_whole_process_group_and_fails_the_trial() {
    let s = spawn_server().await;
    // The grandchild ignores SIGTERM: only the SIGKILL after the grace period stops it.
    let script = r#"sh -c 'trap "" TERM; echo $$ > grandchild; while :; do sleep 0.05; done' &
        echo $$ > child; wait"#;
    let started = Instant::now();
    let out = finish(s.run("slow", &["--max-trials", "1", "--timeout", "1"], script)).await;
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(started.elapsed() >= Duration::from_secs(1));
    for file in ["child", "grandchild"] {
        let pid = pid_in(&s.path(file)).await;
        assert!(!alive(pid), "the {file} {pid} survived");
    }
    let trial = &s.trials("slow").await[0];
    assert_eq!(trial["state"], "failed");
    assert_eq!(trial["reason"], "timed out after 1 s");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_stopped_worker_abandons_its_trial_and_leaves_no_process_behind() {
    for (study, signal) in [("term", libc::SIGTERM), ("int", libc::SIGINT)] {
        let s = spawn_server().await;
        enqueue_long_trial(&s, study).await;
        let script = r#"sleep 1000 & echo $! > grandchild; echo $$ > child
            echo '{"tau": 1, "y": 0.5}'; wait"#;
        let mut c = s.run(study, &[], script);
        c.stdout(Stdio::piped()).stderr(Stdio::piped());
        let worker = c.spawn().unwrap();
        let child = pid_in(&s.path("child")).await;
        let grandchild = pid_in(&s.path("grandchild")).await;
        let until = Instant::now() + Duration::from_secs(30);
        while s.observations(study).await.is_empty() {
            assert!(Instant::now() < until, "the checkpoint was not posted");
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        // SAFETY: signals the worker this test started.
        #[allow(unsafe_code)]
        unsafe {
            libc::kill(worker.id().unwrap() as i32, signal)
        };
        let out = tokio::time::timeout(Duration::from_secs(20), worker.wait_with_output())
            .await
            .expect("the worker stops")
            .unwrap();
        assert!(out.status.success(), "{}", text(&out.stderr));
        assert!(text(&out.stderr).contains("0 trial(s) completed, 0 failed, interrupted"));
        for pid in [child, grandchild] {
            assert!(!alive(pid), "{study}: process {pid} survived");
        }
        let trial = &s.trials(study).await[0];
        assert_eq!(trial["state"], "abandoned", "{study}");
        // The checkpoint it reached before the signal still counts.
        assert_eq!(s.observations(study).await.len(), 1);
    }
}

#[cfg(target_os = "linux")]
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_killed_worker_takes_its_command_with_it() {
    let s = spawn_server().await;
    let mut c = s.run("killed", &[], "echo $$ > child; exec sleep 1000");
    let mut worker = c.spawn().unwrap();
    let child = pid_in(&s.path("child")).await;
    // The pid is written before the exec: wait for the sleep to be what runs under it.
    let until = Instant::now() + Duration::from_secs(10);
    while !std::fs::read_to_string(format!("/proc/{child}/cmdline"))
        .unwrap_or_default()
        .starts_with("sleep")
    {
        assert!(Instant::now() < until);
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    worker.kill().await.unwrap();
    assert!(
        gone_within(child, Duration::from_secs(10)).await,
        "{child} survived"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_spec_creates_the_study_once_and_a_different_one_is_refused() {
    let s = spawn_server().await;
    // Without --spec, a study that does not exist is an error, not a guess.
    let c = s.command("made", None, &[], "echo 1");
    let out = finish(c).await;
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out.stderr).contains("study \"made\" does not exist; give --spec to create it"));

    // Two workers start together with the same spec: one creates, the other finds it.
    let a = tokio::spawn(finish(s.run("made", &["--max-trials", "3"], "echo 1")));
    let b = tokio::spawn(finish(s.run("made", &["--max-trials", "3"], "echo 2")));
    for out in [a.await.unwrap(), b.await.unwrap()] {
        assert!(out.status.success(), "{}", text(&out.stderr));
    }
    let trials = s.trials("made").await;
    assert_eq!(trials.len(), 6);
    assert!(trials.iter().all(|t| t["state"] == "complete"));
    let obs = s.observations("made").await;
    let mut ids: Vec<i64> = obs.iter().map(|o| o["trial"].as_i64().unwrap()).collect();
    ids.sort_unstable();
    ids.dedup();
    assert_eq!((obs.len(), ids.len()), (6, 6));

    let c = s.command("made", Some(s.spec(2.0)), &[], "echo 1");
    let out = finish(c).await;
    assert_eq!(out.status.code(), Some(1));
    assert!(
        text(&out.stderr).contains("POST /studies: 409"),
        "{}",
        text(&out.stderr)
    );
}
