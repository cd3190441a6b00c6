//! Operations, seen from outside the real `besd` binary: the warning for an open server that
//! listens beyond loopback, `besd token hash`, and tokens that never reach the logs.

use std::io::{BufRead, BufReader, Write};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use serde_json::{json, Value};
use tempfile::TempDir;

/// The SHA-256 of "abc" (FIPS 180-2, appendix B.1).
const ABC: &str = "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad";

struct Server {
    child: Child,
    base: String,
    /// Every stderr line so far (JSON log lines).
    lines: Arc<Mutex<Vec<String>>>,
    reader: std::thread::JoinHandle<()>,
}

impl Server {
    /// `besd serve` with `args` on a fresh database; returns once it says it is serving.
    fn start(dir: &TempDir, args: &[&str]) -> Server {
        let mut child = Command::new(env!("CARGO_BIN_EXE_besd"))
            .args(["serve", "--log-format", "json", "--db"])
            .arg(dir.path().join("besd.db"))
            .args(args)
            .env("RUST_LOG", "debug,sqlx=warn")
            .env_remove("BESD_TOKEN")
            .env_remove("BESD_TOKENS")
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("besd starts");
        let stderr = child.stderr.take().unwrap();
        let lines: Arc<Mutex<Vec<String>>> = Arc::default();
        let (tx, rx) = std::sync::mpsc::channel();
        let reader = std::thread::spawn({
            let lines = lines.clone();
            move || {
                for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                    if let Ok(log) = serde_json::from_str::<Value>(&line) {
                        if log["fields"]["message"] == "besd is serving" {
                            let addr = log["fields"]["addr"].as_str().unwrap().to_string();
                            let _ = tx.send(addr.replace("0.0.0.0", "127.0.0.1"));
                        }
                    }
                    lines.lock().unwrap().push(line);
                }
            }
        });
        let addr = rx
            .recv_timeout(Duration::from_secs(20))
            .expect("the server says where it listens");
        Server {
            child,
            base: format!("http://{addr}"),
            lines,
            reader,
        }
    }

    fn warnings(&self) -> Vec<String> {
        self.lines
            .lock()
            .unwrap()
            .iter()
            .filter(|l| l.contains("\"level\":\"WARN\""))
            .cloned()
            .collect()
    }

    fn stop(mut self) -> Vec<String> {
        self.child.kill().unwrap();
        self.child.wait().unwrap();
        // The reader ends at the end of stderr, having kept every line.
        self.reader.join().unwrap();
        self.lines.lock().unwrap().clone()
    }
}

#[test]
fn an_open_server_beyond_loopback_warns_once_at_start() {
    let dir = TempDir::new().unwrap();
    let open_wide = Server::start(&dir, &["--addr", "0.0.0.0:0"]);
    let warned = open_wide.warnings();
    assert_eq!(warned.len(), 1, "{warned:?}");
    assert!(warned[0].contains("without a token"), "{}", warned[0]);
    open_wide.stop();

    for args in [
        &["--addr", "127.0.0.1:0"][..],
        &["--addr", "0.0.0.0:0", "--token", "s3cret-token"][..],
    ] {
        let dir = TempDir::new().unwrap();
        let quiet = Server::start(&dir, args);
        let warned = quiet.warnings();
        assert!(warned.is_empty(), "{args:?}: {warned:?}");
        quiet.stop();
    }
}

fn besd(args: &[&str], stdin: &str) -> std::process::Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_besd"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(stdin.as_bytes())
        .unwrap();
    child.wait_with_output().unwrap()
}

#[test]
fn token_hash_prints_the_sha256_of_an_argument_or_stdin() {
    let from_arg = besd(&["token", "hash", "abc"], "");
    assert!(from_arg.status.success(), "{from_arg:?}");
    assert_eq!(
        String::from_utf8(from_arg.stdout).unwrap(),
        format!("{ABC}\n")
    );
    for input in ["abc\n", "abc\r\n", "abc"] {
        let from_stdin = besd(&["token", "hash"], input);
        assert_eq!(
            String::from_utf8(from_stdin.stdout).unwrap(),
            format!("{ABC}\n"),
            "{input:?}"
        );
    }
    let empty = besd(&["token", "hash"], "\n");
    assert_eq!(empty.status.code(), Some(2), "{empty:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn tokens_never_reach_the_logs_metrics_or_errors() {
    let admin = "admin-secret-4d1f8e";
    let writer = "writer-secret-9b2c6a";
    let wrong = "wrong-secret-0e7d3f";
    let dir = TempDir::new().unwrap();
    let hash = |t: &str| {
        String::from_utf8(besd(&["token", "hash", t], "").stdout)
            .unwrap()
            .trim()
            .to_string()
    };
    let file = dir.path().join("tokens.toml");
    std::fs::write(
        &file,
        format!(
            "[[token]]\nname = \"robot\"\nrole = \"write\"\nsha256 = \"{}\"\nprefix = \"lab-\"\n",
            hash(writer)
        ),
    )
    .unwrap();
    let server = Server::start(
        &dir,
        &[
            "--addr",
            "127.0.0.1:0",
            "--token",
            admin,
            "--tokens",
            file.to_str().unwrap(),
        ],
    );
    let client = reqwest::Client::builder()
        .redirect(reqwest::redirect::Policy::none())
        .build()
        .unwrap();
    let url = |p: &str| format!("{}{p}", server.base);
    let mut answers = String::new();
    let spec = json!({"name": "lab-a", "space": [{"name": "x", "low": 0.0, "high": 1.0}],
                      "budgets": [10, 100], "goal": "minimize", "initial_design": 2});
    let requests = [
        client.post(url("/studies")).bearer_auth(writer).json(&spec),
        client
            .post(url("/suggest"))
            .bearer_auth(writer)
            .json(&json!({"study": "lab-a"})),
        client.delete(url("/studies/lab-a")).bearer_auth(writer),
        client.get(url("/studies")).bearer_auth(wrong),
        client.get(url("/studies/zz")).bearer_auth(writer),
        client
            .post(url("/login"))
            .form(&[("token", wrong), ("next", "/")]),
        client
            .post(url("/login"))
            .form(&[("token", writer), ("next", "/")]),
        client.get(url("/metrics")).bearer_auth(admin),
        client.get(url("/openapi.yaml")).bearer_auth(admin),
    ];
    let mut statuses = Vec::new();
    for request in requests {
        let response = request.send().await.unwrap();
        statuses.push(response.status().as_u16());
        answers.push_str(&format!("{:?}\n", response.headers()));
        answers.push_str(&response.text().await.unwrap());
    }
    assert_eq!(statuses, [201, 200, 403, 401, 403, 401, 303, 200, 200]);
    let logs = server.stop().join("\n");
    assert!(logs.contains("besd is serving"), "the logs were captured");
    for secret in [admin, writer, wrong] {
        assert!(!logs.contains(secret), "a token in the logs");
        assert!(!logs.contains(&hash(secret)), "a token's hash in the logs");
        assert!(!answers.contains(secret), "a token in an answer");
        assert!(
            !answers.contains(&hash(secret)),
            "a token's hash in an answer"
        );
    }
}
