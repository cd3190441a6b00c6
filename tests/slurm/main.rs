//! deploy/slurm's job array on a real one-node Slurm: 8 exec workers (`besd run`) optimise
//! deploy/example's objective against one server with a token; every trial is completed once,
//! with the score the objective gives, and nothing is lost or duplicated. Skips loudly where
//! Slurm is not installed or cannot start, unless `BESD_SLURM_TEST=require`.

mod cluster;

use std::collections::{BTreeMap, BTreeSet};
use std::io::Write;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use cluster::Cluster;
use serde_json::Value;

/// `BESD_SLURM_TEST=require` turns "Slurm cannot run here" from a skip into a failure (CI).
const REQUIRE: &str = "BESD_SLURM_TEST";
const TOKEN: &str = "slurm-s3cret";
const STUDY: &str = "slurm-demo";
const WORKERS: usize = 8;
const TRIALS_EACH: usize = 3;

fn skip_or_fail(why: &str) {
    let required = std::env::var(REQUIRE).is_ok_and(|v| v == "require");
    assert!(
        !required,
        "{REQUIRE}=require but Slurm cannot run here: {why}"
    );
    // Straight to stderr: the test harness would swallow eprintln! of a passing test.
    let _ = writeln!(
        std::io::stderr(),
        "\n*** SKIPPED: the Slurm test cannot run here: {why} \
         (apt-get install slurm-wlm munge, as root); set {REQUIRE}=require to fail instead ***\n"
    );
}

/// The real binary on a free port with a temporary database and a token.
struct Server {
    child: Child,
    url: String,
}

impl Server {
    fn start(dir: &Path) -> Server {
        let log = dir.join("server.log");
        let mut child = Command::new(env!("CARGO_BIN_EXE_besd"))
            .args([
                "serve",
                "--addr",
                "127.0.0.1:0",
                "--log-format",
                "json",
                "--db",
            ])
            .arg(dir.join("besd.db"))
            .env("BESD_TOKEN", TOKEN)
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&log).unwrap())
            .spawn()
            .expect("besd serve starts");
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            let text = std::fs::read_to_string(&log).unwrap_or_default();
            let addr = text
                .lines()
                .filter_map(|l| serde_json::from_str::<Value>(l).ok())
                .find(|l| l["fields"]["message"] == "besd is serving")
                .map(|l| l["fields"]["addr"].as_str().unwrap().to_string());
            if let Some(addr) = addr {
                return Server {
                    child,
                    url: format!("http://{addr}"),
                };
            }
            assert!(
                child.try_wait().unwrap().is_none(),
                "besd serve exited:\n{text}"
            );
            assert!(
                Instant::now() < deadline,
                "besd serve did not start:\n{text}"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn get(url: &str) -> Value {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    runtime.block_on(async {
        let response = reqwest::Client::new()
            .get(url)
            .bearer_auth(TOKEN)
            .send()
            .await
            .expect("the server answers");
        assert!(
            response.status().is_success(),
            "GET {url}: {}",
            response.status()
        );
        response.json().await.unwrap()
    })
}

/// deploy/example/objective.sh's score, computed independently.
fn objective(theta: &[f64], tau: f64) -> f64 {
    (theta[0] - 0.3).powi(2) + 0.25 * (theta[1] - 0.5).powi(2) + 5.0 / tau
}

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

#[test]
fn a_slurm_job_array_of_exec_workers_completes_the_study_with_nothing_lost_or_duplicated() {
    if let Some(why) = Cluster::unavailable() {
        return skip_or_fail(&why);
    }
    let cluster = match Cluster::start() {
        Ok(c) => c,
        Err(why) => return skip_or_fail(&why),
    };
    let server = Server::start(cluster.dir.path());
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    let script = repo.join("deploy/slurm/besd-workers.sbatch");
    let spec = repo.join("deploy/example/study.json");
    let objective_sh = repo.join("deploy/example/objective.sh");
    let out = cluster.dir.path().join("worker-%a.out");
    let started = Instant::now();
    let job = cluster
        .sbatch(
            &[
                &format!("--array=0-{}", WORKERS - 1),
                &format!("--output={}", out.display()),
                &format!("--chdir={}", cluster.dir.path().display()),
                script.to_str().unwrap(),
                "sh",
                objective_sh.to_str().unwrap(),
            ],
            &[
                ("BESD_SERVER", &server.url),
                ("BESD_STUDY", STUDY),
                ("BESD_SPEC", spec.to_str().unwrap()),
                ("BESD_TOKEN", TOKEN),
                ("BESD_MAX_TRIALS", &TRIALS_EACH.to_string()),
                ("BESD_BIN", env!("CARGO_BIN_EXE_besd")),
            ],
        )
        .expect("sbatch takes the job array");
    cluster
        .wait_for_job(&job, Duration::from_secs(300))
        .unwrap();
    let elapsed = started.elapsed();
    let outputs: Vec<String> = (0..WORKERS)
        .map(|i| {
            let path = cluster.dir.path().join(format!("worker-{i}.out"));
            std::fs::read_to_string(path).unwrap_or_default()
        })
        .collect();

    let records = cluster.job_records(&job).unwrap();
    assert_eq!(records.len(), WORKERS, "{records:#?}");
    for record in &records {
        assert!(
            record.contains("JobState=COMPLETED") && record.contains("ExitCode=0:0"),
            "{record}\n{}",
            outputs.join("\n---\n")
        );
        assert!(
            !record.contains(TOKEN),
            "the token shows in the job's record: {record}"
        );
    }

    let total = WORKERS * TRIALS_EACH;
    let study = get(&format!("{}/studies/{STUDY}", server.url));
    let counts = &study["trials"];
    assert_eq!(counts["complete"], total, "{study}");
    for state in ["queued", "pending", "failed", "abandoned", "expired"] {
        assert_eq!(counts[state], 0, "{state}: {study}");
    }
    let trials = get(&format!("{}/studies/{STUDY}/trials?limit=1000", server.url));
    let trials = trials["trials"].as_array().unwrap();
    assert_eq!(trials.len(), total);
    let mut per_worker: BTreeMap<String, usize> = BTreeMap::new();
    for t in trials {
        assert_eq!(t["results"].as_array().unwrap().len(), 1, "{t}");
        *per_worker
            .entry(t["worker"].as_str().unwrap().to_string())
            .or_default() += 1;
    }
    let expected: BTreeMap<String, usize> = (0..WORKERS)
        .map(|i| (format!("slurm-{job}-{i}"), TRIALS_EACH))
        .collect();
    assert_eq!(per_worker, expected);

    let observations = get(&format!("{}/studies/{STUDY}/observations", server.url));
    let observations = observations["observations"].as_array().unwrap();
    assert_eq!(observations.len(), total);
    let answered: BTreeSet<i64> = observations
        .iter()
        .map(|o| o["trial"].as_i64().unwrap())
        .collect();
    let handed_out: BTreeSet<i64> = trials
        .iter()
        .map(|t| t["trial"].as_i64().unwrap())
        .collect();
    assert_eq!(answered, handed_out, "one observation per trial");
    for o in observations {
        let theta = numbers(&o["theta"]);
        let tau = o["tau"].as_f64().unwrap();
        let y = o["y"].as_f64().unwrap();
        let want = objective(&theta, tau);
        assert!(
            (y - want).abs() <= 1e-12 * want.abs().max(1.0),
            "{o}: want {want}"
        );
    }
    let log = std::fs::read_to_string(cluster.dir.path().join("server.log")).unwrap();
    assert!(
        !log.contains(TOKEN) && !outputs.concat().contains(TOKEN),
        "the token was logged"
    );
    let _ = writeln!(
        std::io::stderr(),
        "slurm: {WORKERS} array tasks, {total} trials in {:.1} s",
        elapsed.as_secs_f64()
    );
}
