//! `besd bench-load`: the service under load, over loopback HTTP against a real `besd serve`
//! (a child process, started from this same binary with its default settings) on a fresh
//! database (WAL, synchronous=FULL), beside the baseline it has to beat: one SQLite connection
//! committing one row per transaction. Prints a Markdown table.
//!
//! 1. baseline: one connection, one INSERT per transaction, for `--seconds`;
//! 2. `/observe` from `--clients` concurrent clients, for `--seconds`;
//! 3. `/suggest` on a study of `--suggest-n` observations, repeated, while the same clients
//!    post observations to another study; the observe latencies counted there are those of
//!    requests that ran entirely while a suggest was computing.
//!
//! The server is a process of its own so that its CPU time is its own: the table reports it
//! per observe beside the load generator's. Both still share the machine's cores.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, ensure, Context};
use clap::Args;
use serde_json::{json, Value};

use super::CliError;

#[derive(Debug, Args)]
pub(crate) struct BenchLoadArgs {
    /// Concurrent HTTP clients.
    #[arg(long, default_value_t = 32)]
    pub(crate) clients: usize,
    /// Seconds each throughput phase runs.
    #[arg(long, default_value_t = 5.0)]
    pub(crate) seconds: f64,
    /// Observations in the study whose suggestions are timed.
    #[arg(long, default_value_t = 200)]
    pub(crate) suggest_n: usize,
    /// Suggestions timed (each by a new worker, so each computes).
    #[arg(long, default_value_t = 10)]
    pub(crate) suggests: usize,
    /// Directory for the scratch databases (default: the system's temporary directory).
    #[arg(long)]
    pub(crate) dir: Option<PathBuf>,
    /// Passed to the server's `--engine-threads` (0: one per core).
    #[arg(long, default_value_t = 0)]
    pub(crate) engine_threads: usize,
}

pub(crate) fn run(args: BenchLoadArgs) -> Result<(), CliError> {
    if args.clients == 0 || !args.seconds.is_finite() || args.seconds <= 0.0 || args.suggests == 0 {
        return Err(CliError::usage(
            "--clients, --seconds and --suggests must be positive",
        ));
    }
    if args.suggest_n < INITIAL_DESIGN {
        return Err(CliError::usage(format!(
            "--suggest-n must be at least {INITIAL_DESIGN}, the initial design, so suggestions come from the model"
        )));
    }
    let dir = args.dir.clone().unwrap_or_else(std::env::temp_dir);
    let scratch = dir.join(format!("besd-bench-load-{}", std::process::id()));
    std::fs::create_dir_all(&scratch)
        .with_context(|| format!("cannot create {}", scratch.display()))?;
    let runtime = tokio::runtime::Runtime::new().context("cannot start the async runtime")?;
    let result = runtime.block_on(bench(&args, &scratch));
    let _ = std::fs::remove_dir_all(&scratch);
    result.map_err(CliError::Other)
}

/// Latencies of one kind of request, in seconds.
#[derive(Default)]
struct Latencies(Vec<f64>);

impl Latencies {
    fn quantile_ms(&mut self, q: f64) -> f64 {
        if self.0.is_empty() {
            return f64::NAN;
        }
        self.0.sort_by(f64::total_cmp);
        let rank = ((q * self.0.len() as f64).ceil() as usize).clamp(1, self.0.len());
        self.0[rank - 1] * 1e3
    }

    fn row(&mut self, what: &str, clients: usize, seconds: Option<f64>) -> String {
        let rate = seconds.map_or("—".to_string(), |s| {
            format!("{:.0}", self.0.len() as f64 / s)
        });
        format!(
            "| {what} | {clients} | {} | {rate} | {:.2} | {:.2} | {:.2} |",
            self.0.len(),
            self.quantile_ms(0.5),
            self.quantile_ms(0.99),
            self.quantile_ms(1.0),
        )
    }
}

async fn bench(args: &BenchLoadArgs, scratch: &Path) -> anyhow::Result<()> {
    let seconds = Duration::from_secs_f64(args.seconds);
    println!("| measurement | clients | requests | per second | p50 ms | p99 ms | max ms |");
    println!("|---|---|---|---|---|---|---|");

    let path = scratch.join("baseline.db");
    let mut baseline =
        tokio::task::spawn_blocking(move || single_row_baseline(&path, seconds)).await??;
    println!(
        "{}",
        baseline.row(
            "baseline: 1 connection, 1 row per transaction, synchronous=FULL",
            1,
            Some(args.seconds)
        )
    );

    let server = Server::start(scratch, args.engine_threads).await?;
    let base = server.base.clone();
    let client = reqwest::Client::builder()
        .pool_max_idle_per_host(args.clients)
        .build()?;
    for name in ["observe", "heavy", "beside"] {
        create_study(&client, &base, name).await?;
    }

    // 2. Observe throughput.
    let running = Arc::new(AtomicBool::new(true));
    let clients = spawn_observers(&client, &base, "observe", args.clients, running.clone());
    let cpu = (
        cpu_seconds("self")?,
        cpu_seconds(&server.child.id().to_string())?,
    );
    let started = Instant::now();
    tokio::time::sleep(seconds).await;
    running.store(false, Ordering::Relaxed);
    let elapsed = started.elapsed().as_secs_f64();
    let cpu = (
        cpu_seconds("self")? - cpu.0,
        cpu_seconds(&server.child.id().to_string())? - cpu.1,
    );
    let mut observes = Latencies::default();
    for c in clients {
        observes.0.extend(c.await??.into_iter().map(|(_, d)| d));
    }
    println!(
        "{}",
        observes.row(
            "`POST /observe` (durable, group commit)",
            args.clients,
            Some(elapsed)
        )
    );

    let per = |seconds: f64| seconds * 1e6 / observes.0.len().max(1) as f64;
    println!(
        "\nCPU time per observe: server {:.0} µs, load generator {:.0} µs ({:.0} % of {} cores busy).\n",
        per(cpu.1),
        per(cpu.0),
        100.0 * (cpu.0 + cpu.1) / elapsed / cores() as f64,
        cores()
    );

    // 3. Suggest at n observations, under concurrent observes to another study.
    for i in 0..args.suggest_n {
        let theta = [(i * 37 % 101) as f64 / 100.0, (i * 59 % 103) as f64 / 102.0];
        let tau = [10, 30, 100][i % 3];
        let y = (theta[0] - 0.3).powi(2) + (theta[1] - 0.6).powi(2) + 5.0 / tau as f64;
        post(
            &client,
            &base,
            "/observe",
            &json!({"study": "heavy", "theta": theta, "tau": tau, "y": y}),
        )
        .await?;
    }
    let running = Arc::new(AtomicBool::new(true));
    let clients = spawn_observers(&client, &base, "beside", args.clients, running.clone());
    let epoch = Instant::now();
    let mut windows = Vec::new();
    let mut suggests = Latencies::default();
    for i in 0..args.suggests {
        let start = epoch.elapsed().as_secs_f64();
        let answer = post(
            &client,
            &base,
            "/suggest",
            &json!({"study": "heavy", "worker": format!("w{i}")}),
        )
        .await?;
        let end = epoch.elapsed().as_secs_f64();
        ensure!(
            answer["trials"][0]["phase"] == "model",
            "the suggestion is not from the model: {answer}"
        );
        suggests.0.push(end - start);
        windows.push((start, end));
    }
    running.store(false, Ordering::Relaxed);
    let mut during = Latencies::default();
    let mut beside = 0;
    for c in clients {
        for (begun, took) in c.await?? {
            beside += 1;
            let begun = begun.duration_since(epoch).as_secs_f64();
            if windows
                .iter()
                .any(|&(s, e)| s <= begun && begun + took <= e)
            {
                during.0.push(took);
            }
        }
    }
    let first = suggests.0[0] * 1e3;
    println!(
        "{}",
        suggests.row(
            &format!(
                "`POST /suggest`, n = {} (the first, {first:.0} ms, fits the model)",
                args.suggest_n
            ),
            1,
            None
        )
    );
    println!(
        "{}",
        during.row(
            "`POST /observe` while a suggest computes",
            args.clients,
            None
        )
    );
    println!(
        "\n{beside} observes ran beside the {} suggestions; {} of them entirely inside one.",
        args.suggests,
        during.0.len()
    );

    server.stop()
}

/// `besd serve` as a child process on a free loopback port.
pub(super) struct Server {
    child: Child,
    pub(super) base: String,
}

impl Server {
    pub(super) async fn start(scratch: &Path, engine_threads: usize) -> anyhow::Result<Server> {
        // A port the system just handed out and nobody else is bound to.
        let port = std::net::TcpListener::bind("127.0.0.1:0")?
            .local_addr()?
            .port();
        let log = std::fs::File::create(scratch.join("serve.log"))?;
        let child = Command::new(std::env::current_exe()?)
            .arg("serve")
            .arg("--addr")
            .arg(format!("127.0.0.1:{port}"))
            .arg("--db")
            .arg(scratch.join("besd.db"))
            .arg("--engine-threads")
            .arg(engine_threads.to_string())
            .env_remove("BESD_TOKEN")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(log)
            .spawn()
            .context("cannot start besd serve")?;
        let mut server = Server {
            child,
            base: format!("http://127.0.0.1:{port}"),
        };
        let healthz = format!("{}/healthz", server.base);
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            if let Some(status) = server.child.try_wait()? {
                bail!(
                    "besd serve exited ({status}); see {}",
                    scratch.join("serve.log").display()
                );
            }
            if reqwest::get(&healthz)
                .await
                .is_ok_and(|r| r.status().is_success())
            {
                return Ok(server);
            }
            ensure!(
                Instant::now() < deadline,
                "besd serve did not answer within 30 s"
            );
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }

    /// SIGTERM, then waits for the graceful shutdown.
    pub(super) fn stop(mut self) -> anyhow::Result<()> {
        #[cfg(unix)]
        #[allow(unsafe_code)]
        // SAFETY: kill only reads its integer arguments; the pid is our own child's.
        unsafe {
            libc::kill(self.child.id() as libc::pid_t, libc::SIGTERM);
        }
        #[cfg(not(unix))]
        self.child.kill()?;
        let status = self.child.wait()?;
        ensure!(
            status.success() || cfg!(not(unix)),
            "besd serve ended with {status}"
        );
        Ok(())
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        // On an early error: never leave the server running.
        if matches!(self.child.try_wait(), Ok(None)) {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// User plus system CPU time of a process so far, from /proc/<pid>/stat (Linux); 0 elsewhere.
fn cpu_seconds(pid: &str) -> anyhow::Result<f64> {
    let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else {
        return Ok(0.0);
    };
    // The command name (field 2) may hold spaces; the fields after its ")" do not.
    let fields: Vec<&str> = stat
        .rsplit_once(')')
        .ok_or_else(|| anyhow!("unreadable /proc/{pid}/stat"))?
        .1
        .split_whitespace()
        .collect();
    let ticks: f64 = fields[11].parse::<f64>()? + fields[12].parse::<f64>()?;
    #[cfg(unix)]
    #[allow(unsafe_code)]
    // SAFETY: sysconf only reads its argument.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
    #[cfg(not(unix))]
    let hz = 100.0;
    Ok(ticks / hz)
}

fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Initial design of the studies: suggestions come from the model after this many.
const INITIAL_DESIGN: usize = 5;

async fn create_study(client: &reqwest::Client, base: &str, name: &str) -> anyhow::Result<()> {
    let spec = json!({
        "name": name,
        "space": [{"name": "a", "low": 0.0, "high": 1.0}, {"name": "b", "low": 0.0, "high": 1.0}],
        "budgets": [10, 30, 100],
        "goal": "minimize",
        "initial_design": INITIAL_DESIGN,
    });
    post(client, base, "/studies", &spec).await.map(|_| ())
}

async fn post(
    client: &reqwest::Client,
    base: &str,
    path: &str,
    body: &Value,
) -> anyhow::Result<Value> {
    let response = client
        .post(format!("{base}{path}"))
        .json(body)
        .send()
        .await?;
    let status = response.status();
    let text = response.text().await?;
    ensure!(status.is_success(), "{path}: {status} {text}");
    Ok(serde_json::from_str(&text)?)
}

type Timings = Vec<(Instant, f64)>;

/// Clients posting imports to `study` until `running` clears; each returns when every
/// request of it began and how long it took.
fn spawn_observers(
    client: &reqwest::Client,
    base: &str,
    study: &str,
    clients: usize,
    running: Arc<AtomicBool>,
) -> Vec<tokio::task::JoinHandle<anyhow::Result<Timings>>> {
    let next = Arc::new(Mutex::new(0u64));
    (0..clients)
        .map(|_| {
            let (client, base, study) = (client.clone(), base.to_string(), study.to_string());
            let (running, next) = (running.clone(), next.clone());
            tokio::spawn(async move {
                let mut timings = Vec::new();
                while running.load(Ordering::Relaxed) {
                    let i = {
                        let mut next = next.lock().expect("poisoned");
                        *next += 1;
                        *next
                    };
                    let theta = [(i % 1000) as f64 / 999.0, (i / 1000 % 1000) as f64 / 999.0];
                    let body = json!({"study": study, "theta": theta, "tau": 10, "y": i as f64});
                    let begun = Instant::now();
                    post(&client, &base, "/observe", &body).await?;
                    timings.push((begun, begun.elapsed().as_secs_f64()));
                }
                Ok(timings)
            })
        })
        .collect()
}

/// One connection, one INSERT per transaction, WAL with synchronous=FULL: what the service
/// would manage without group commit. It drives SQLite directly (rusqlite, as the server's
/// writer does), so the figure is SQLite's and the file system's, not a driver's.
fn single_row_baseline(path: &Path, seconds: Duration) -> anyhow::Result<Latencies> {
    let mut conn = rusqlite::Connection::open(path)?;
    conn.pragma_update_and_check(None, "journal_mode", "WAL", |_| Ok(()))?;
    conn.pragma_update(None, "synchronous", "FULL")?;
    conn.execute_batch(
        "CREATE TABLE observations (id INTEGER PRIMARY KEY, study_id INTEGER NOT NULL,
         theta TEXT NOT NULL, tau INTEGER NOT NULL, y REAL NOT NULL, created_at INTEGER NOT NULL)",
    )?;
    let mut latencies = Latencies::default();
    let started = Instant::now();
    let mut i = 0u64;
    while started.elapsed() < seconds {
        i += 1;
        let begun = Instant::now();
        let tx = conn.transaction()?;
        tx.prepare_cached(
            "INSERT INTO observations (study_id, theta, tau, y, created_at) VALUES (1, ?, 10, ?, ?)",
        )?
        .execute(rusqlite::params![format!("[{}, 0.5]", i % 1000), i as f64, i as i64])?;
        tx.commit()?;
        latencies.0.push(begun.elapsed().as_secs_f64());
    }
    Ok(latencies)
}
