//! A one-node Slurm as plain processes, with Debian's slurm-wlm and munge: munged as the munge
//! user, slurmctld and slurmd as root in the foreground, one node of 2 CPUs, everything
//! (config, keys, sockets, state, logs) in a temporary directory and on free ports, so it
//! touches nothing of the machine's own and several can run at once.

use std::net::TcpListener;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use tempfile::TempDir;

const NODE: &str = "besd-node";
const PARTITION: &str = "besd";
const PROGRAMS: &[&str] = &[
    "munged",
    "mungekey",
    "runuser",
    "slurmctld",
    "slurmd",
    "sbatch",
    "squeue",
    "scontrol",
    "sinfo",
    "scancel",
];
const STARTUP: Duration = Duration::from_secs(60);

pub struct Cluster {
    pub dir: TempDir,
    conf: PathBuf,
    // Stopped in reverse order of start by Drop: slurmd, slurmctld, munged.
    daemons: Vec<Daemon>,
}

/// A daemon run in the foreground as our child: stopped with SIGTERM, then SIGKILL.
struct Daemon {
    name: &'static str,
    child: Child,
}

impl Drop for Daemon {
    #[allow(unsafe_code)]
    fn drop(&mut self) {
        let pid = self.child.id() as libc::pid_t;
        // SAFETY: a signal to our own child, which we have not reaped yet.
        unsafe { libc::kill(pid, libc::SIGTERM) };
        let deadline = Instant::now() + Duration::from_secs(10);
        while Instant::now() < deadline {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        eprintln!("{} ignored SIGTERM: killing it", self.name);
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn find(program: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH").unwrap_or_default();
    std::env::split_paths(&path)
        .chain(["/usr/sbin", "/sbin"].map(PathBuf::from))
        .map(|dir| dir.join(program))
        .find(|p| p.is_file())
}

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn run(program: &str, args: &[&str]) -> Result<Output, String> {
    run_with(program, args, &[])
}

/// Runs `program` with `args` and extra environment variables; its output if it succeeded,
/// else what it said.
fn run_with(program: &str, args: &[&str], env: &[(&str, &Path)]) -> Result<Output, String> {
    let output = Command::new(find(program).ok_or(format!("{program} is not installed"))?)
        .args(args)
        .envs(env.iter().copied())
        .stdin(Stdio::null())
        .output()
        .map_err(|e| format!("{program}: {e}"))?;
    if output.status.success() {
        Ok(output)
    } else {
        Err(format!(
            "{program} {args:?}: {}: {}",
            output.status,
            String::from_utf8_lossy(&output.stderr)
        ))
    }
}

fn wait_for(what: &str, mut ready: impl FnMut() -> bool, logs: &[&Path]) -> Result<(), String> {
    let deadline = Instant::now() + STARTUP;
    while Instant::now() < deadline {
        if ready() {
            return Ok(());
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    let tails: Vec<String> = logs
        .iter()
        .map(|p| {
            format!(
                "{}:\n{}",
                p.display(),
                std::fs::read_to_string(p).unwrap_or_default()
            )
        })
        .collect();
    Err(format!("{what} within {STARTUP:?}\n{}", tails.join("\n")))
}

impl Cluster {
    /// Why Slurm cannot run here, if it cannot: not root, or a program missing.
    #[allow(unsafe_code)]
    pub fn unavailable() -> Option<String> {
        // SAFETY: geteuid has no preconditions.
        if unsafe { libc::geteuid() } != 0 {
            return Some("slurmd and munged's user switch need root".into());
        }
        let missing: Vec<&str> = PROGRAMS
            .iter()
            .copied()
            .filter(|p| find(p).is_none())
            .collect();
        (!missing.is_empty()).then(|| format!("{} not installed", missing.join(", ")))
    }

    /// Brings the cluster up and waits until its node is idle.
    pub fn start() -> Result<Cluster, String> {
        let dir = TempDir::new().map_err(|e| e.to_string())?;
        // munged runs as the munge user and refuses sockets in directories others cannot enter.
        std::fs::set_permissions(dir.path(), std::fs::Permissions::from_mode(0o755))
            .map_err(|e| e.to_string())?;
        let path = |name: &str| dir.path().join(name);
        let munge = path("munge");
        for sub in ["munge", "state", "spool"] {
            std::fs::create_dir(path(sub)).map_err(|e| e.to_string())?;
        }
        let key = munge.join("munge.key");
        let socket = munge.join("munge.socket");
        run(
            "mungekey",
            &["--create", "--keyfile", key.to_str().unwrap()],
        )?;
        run("chown", &["-R", "munge:munge", munge.to_str().unwrap()])?;

        let mut cluster = Cluster {
            conf: path("slurm.conf"),
            daemons: Vec::new(),
            dir,
        };
        let munged_log = munge.join("munged.log");
        cluster.spawn(
            "munged",
            Command::new(find("runuser").unwrap()).args([
                "-u",
                "munge",
                "--",
                find("munged").unwrap().to_str().unwrap(),
                "--foreground",
                &format!("--key-file={}", key.display()),
                &format!("--socket={}", socket.display()),
                &format!("--pid-file={}", munge.join("munged.pid").display()),
                &format!("--log-file={}", munged_log.display()),
                &format!("--seed-file={}", munge.join("munged.seed").display()),
            ]),
        )?;
        wait_for(
            "munged did not open its socket",
            || socket.exists(),
            &[&munged_log],
        )?;

        let host = String::from_utf8_lossy(&run("hostname", &["-s"])?.stdout)
            .trim()
            .to_string();
        let ctld_log = cluster.dir.path().join("slurmctld.log");
        let slurmd_log = cluster.dir.path().join("slurmd.log");
        std::fs::write(
            &cluster.conf,
            cluster.config(&host, &socket, &ctld_log, &slurmd_log),
        )
        .map_err(|e| e.to_string())?;
        let conf = cluster.conf.to_str().unwrap().to_string();
        cluster.spawn(
            "slurmctld",
            Command::new(find("slurmctld").unwrap()).args(["-D", "-f", &conf]),
        )?;
        cluster.spawn(
            "slurmd",
            Command::new(find("slurmd").unwrap()).args(["-D", "-f", &conf, "-N", NODE]),
        )?;
        wait_for(
            "the node did not become idle",
            || {
                cluster
                    .command("sinfo", &["-h", "-n", NODE, "-o", "%t"])
                    .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "idle")
            },
            &[&ctld_log, &slurmd_log],
        )?;
        Ok(cluster)
    }

    fn config(&self, host: &str, socket: &Path, ctld_log: &Path, slurmd_log: &Path) -> String {
        let dir = self.dir.path().display();
        format!(
            "ClusterName=besdtest
SlurmctldHost={host}(127.0.0.1)
SlurmctldPort={ctld_port}
SlurmdPort={slurmd_port}
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket={socket}
CredType=cred/munge
StateSaveLocation={dir}/state
SlurmdSpoolDir={dir}/spool
SlurmctldPidFile={dir}/slurmctld.pid
SlurmdPidFile={dir}/slurmd.pid
SlurmctldLogFile={ctld_log}
SlurmdLogFile={slurmd_log}
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
MpiDefault=none
ReturnToService=2
JobCompType=jobcomp/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
NodeName={NODE} NodeHostname={host} NodeAddr=127.0.0.1 CPUs=2 State=UNKNOWN
PartitionName={PARTITION} Nodes={NODE} Default=YES MaxTime=INFINITE State=UP
",
            ctld_port = free_port(),
            slurmd_port = free_port(),
            socket = socket.display(),
            ctld_log = ctld_log.display(),
            slurmd_log = slurmd_log.display(),
        )
    }

    fn spawn(&mut self, name: &'static str, command: &mut Command) -> Result<(), String> {
        let child = command
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .map_err(|e| format!("{name}: {e}"))?;
        self.daemons.push(Daemon { name, child });
        Ok(())
    }

    /// A Slurm client command against this cluster.
    pub fn command(&self, program: &str, args: &[&str]) -> Result<Output, String> {
        run_with(program, args, &[("SLURM_CONF", &self.conf)])
    }

    /// `sbatch` with the given environment; the job id.
    pub fn sbatch(&self, args: &[&str], env: &[(&str, &str)]) -> Result<String, String> {
        let output = Command::new(find("sbatch").unwrap())
            .arg("--parsable")
            .args(args)
            .env("SLURM_CONF", &self.conf)
            .envs(env.iter().copied())
            .stdin(Stdio::null())
            .output()
            .map_err(|e| format!("sbatch: {e}"))?;
        if !output.status.success() {
            return Err(format!(
                "sbatch: {}",
                String::from_utf8_lossy(&output.stderr)
            ));
        }
        Ok(String::from_utf8_lossy(&output.stdout).trim().to_string())
    }

    /// Waits until no task of the job is queued or running.
    pub fn wait_for_job(&self, job: &str, limit: Duration) -> Result<(), String> {
        let deadline = Instant::now() + limit;
        loop {
            let queued = self.command("squeue", &["-h", "-j", job, "-o", "%i %t"])?;
            let queued = String::from_utf8_lossy(&queued.stdout).trim().to_string();
            if queued.is_empty() {
                return Ok(());
            }
            if Instant::now() > deadline {
                return Err(format!(
                    "job {job} still has tasks after {limit:?}:\n{queued}"
                ));
            }
            std::thread::sleep(Duration::from_millis(500));
        }
    }

    /// `scontrol show job` of every task of the job: one line of `Key=Value` fields each.
    pub fn job_records(&self, job: &str) -> Result<Vec<String>, String> {
        let output = self.command("scontrol", &["-o", "show", "job", job])?;
        Ok(String::from_utf8_lossy(&output.stdout)
            .lines()
            .map(str::to_string)
            .collect())
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        // Jobs first, so no worker outlives the test; then the daemons, newest first.
        let _ = self.command("scancel", &["--partition", PARTITION]);
        while let Some(daemon) = self.daemons.pop() {
            drop(daemon);
        }
    }
}
