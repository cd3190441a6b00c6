//! The command of one trial as a child process: θ and τ handed over in its environment and
//! its arguments, its own process group so that a timeout or a shutdown reaches every process
//! it started, its stdout read line by line (bounded) and the tail of its stderr kept for
//! the reason of a failed trial. Both streams are passed through to the worker's own.

use std::io::{self, Write};
use std::process::{ExitStatus, Stdio};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use serde_json::{Map, Value};
use tokio::io::{AsyncBufReadExt, AsyncRead, BufReader};
use tokio::process::{Child, ChildStdout, Command};

/// What a trial's command is told.
#[derive(Debug, Clone)]
pub struct TrialInput<'a> {
    pub study: &'a str,
    pub trial: i64,
    pub tau: u64,
    /// The study's parameter names with this trial's values, in the study's order: numbers,
    /// or strings for categorical parameters.
    pub params: Vec<(&'a str, &'a Value)>,
}

/// Placeholders that are not parameters.
const RESERVED: [&str; 2] = ["tau", "trial"];

/// `BESD_PARAM_<NAME>`: the name upper-cased, anything but A-Z, 0-9 and _ as _.
pub fn env_name(param: &str) -> String {
    let name: String = param
        .chars()
        .map(|c| match c.to_ascii_uppercase() {
            u @ ('A'..='Z' | '0'..='9' | '_') => u,
            _ => '_',
        })
        .collect();
    format!("BESD_PARAM_{name}")
}

/// Refuses parameter names whose variables or placeholders would be ambiguous.
pub fn check_names(names: &[&str]) -> Result<(), String> {
    for (i, a) in names.iter().enumerate() {
        if RESERVED.contains(a) {
            return Err(format!(
                "parameter {a:?} would hide the {{{a}}} placeholder; rename it"
            ));
        }
        if let Some(b) = names[..i].iter().find(|b| env_name(b) == env_name(a)) {
            return Err(format!(
                "parameters {b:?} and {a:?} would both be {}; rename one",
                env_name(a)
            ));
        }
    }
    Ok(())
}

/// Replaces every `{name}` whose name is a key of `values`, in one pass so that a value is
/// never itself expanded; other braces (a shell's `${HOME}`) are left as they are.
pub fn substitute(arg: &str, values: &[(&str, String)]) -> String {
    let mut out = String::with_capacity(arg.len());
    let mut rest = arg;
    while let Some(open) = rest.find('{') {
        out.push_str(&rest[..open]);
        let after = &rest[open + 1..];
        let hit = after.find('}').and_then(|close| {
            let key = &after[..close];
            values
                .iter()
                .find(|(k, _)| *k == key)
                .map(|(_, v)| (v, close))
        });
        match hit {
            Some((value, close)) => {
                out.push_str(value);
                rest = &after[close + 1..];
            }
            None => {
                out.push('{');
                rest = after;
            }
        }
    }
    out.push_str(rest);
    out
}

/// How a value is written into arguments and variables: a string (a category) as it is, a
/// number in Rust's shortest round-trip form, never an exponent, so `3` stays `3` for an
/// integer-valued parameter.
fn text(x: &Value) -> String {
    match x {
        Value::String(s) => s.clone(),
        Value::Number(n) => n.as_i64().map_or_else(
            || format!("{}", n.as_f64().unwrap_or(f64::NAN)),
            |i| i.to_string(),
        ),
        other => other.to_string(),
    }
}

impl TrialInput<'_> {
    fn placeholders(&self) -> Vec<(&str, String)> {
        let mut values = vec![
            ("tau", self.tau.to_string()),
            ("trial", self.trial.to_string()),
        ];
        values.extend(self.params.iter().map(|&(name, x)| (name, text(x))));
        values
    }

    fn environment(&self) -> Vec<(String, String)> {
        let params: Map<String, Value> = self
            .params
            .iter()
            .map(|&(name, x)| (name.to_string(), x.clone()))
            .collect();
        let mut env = vec![
            ("BESD_STUDY".to_string(), self.study.to_string()),
            ("BESD_TRIAL".to_string(), self.trial.to_string()),
            ("BESD_TAU".to_string(), self.tau.to_string()),
            ("BESD_PARAMS".to_string(), Value::Object(params).to_string()),
        ];
        env.extend(
            self.params
                .iter()
                .map(|&(name, x)| (env_name(name), text(x))),
        );
        env
    }
}

/// How long a command has to exit after SIGTERM before its group gets SIGKILL.
const GRACE: Duration = Duration::from_secs(3);

/// How much of stderr a failed trial's reason quotes (the server keeps 2000 characters).
const TAIL_BYTES: usize = 1500;

/// A running trial command. Dropping it kills the whole group, so no path out of a trial,
/// an error included, leaves processes behind.
pub struct Running {
    child: Child,
    pgid: libc::pid_t,
    tail: Arc<Mutex<Vec<u8>>>,
    stderr: tokio::task::JoinHandle<()>,
    /// The group was killed after the leader was reaped: its id may be anyone's now.
    group_gone: bool,
}

impl Running {
    /// Starts `command` for the trial, in a process group of its own, without the worker's
    /// token in its environment; its stdout comes back as a line reader.
    pub fn spawn(
        command: &[String],
        input: &TrialInput,
    ) -> io::Result<(Running, Lines<ChildStdout>)> {
        let values = input.placeholders();
        let (program, args) = command
            .split_first()
            .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "no command"))?;
        let mut cmd = Command::new(substitute(program, &values));
        cmd.args(args.iter().map(|a| substitute(a, &values)))
            .env_remove("BESD_TOKEN")
            .envs(input.environment())
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .process_group(0)
            .kill_on_drop(true);
        die_with_parent(&mut cmd);
        let mut child = cmd.spawn()?;
        let pgid = child.id().expect("a child just spawned has a pid") as libc::pid_t;
        let stdout = child.stdout.take().expect("stdout is piped");
        let stderr = child.stderr.take().expect("stderr is piped");
        let tail = Arc::new(Mutex::new(Vec::new()));
        let stderr = tokio::spawn(keep_tail(stderr, tail.clone()));
        let running = Running {
            child,
            pgid,
            tail,
            stderr,
            group_gone: false,
        };
        Ok((running, Lines::new(stdout)))
    }

    pub fn pid(&self) -> libc::pid_t {
        self.pgid
    }

    /// Waits for the command itself to exit, then kills what it left running in its group.
    pub async fn wait(&mut self) -> io::Result<ExitStatus> {
        let status = self.child.wait().await?;
        self.kill_group_after_exit();
        Ok(status)
    }

    /// Stops the whole group: SIGTERM, then SIGKILL to what is left after the grace period.
    pub async fn stop(&mut self) {
        if self.group_gone {
            return;
        }
        signal_group(self.pgid, libc::SIGTERM);
        let _ = tokio::time::timeout(GRACE, self.child.wait()).await;
        signal_group(self.pgid, libc::SIGKILL);
        let _ = self.child.wait().await;
        self.group_gone = true;
    }

    /// The last bytes the command wrote on stderr, as text.
    pub fn stderr_tail(&self) -> String {
        let tail = self.tail.lock().expect("the tail's lock is never poisoned");
        String::from_utf8_lossy(&tail).trim().to_string()
    }

    fn kill_group_after_exit(&mut self) {
        if !self.group_gone {
            // The leader is reaped, but a live member keeps the group's id reserved, so the
            // signal reaches only stragglers of this run (or no one).
            signal_group(self.pgid, libc::SIGKILL);
            self.group_gone = true;
        }
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        if !self.group_gone {
            signal_group(self.pgid, libc::SIGKILL);
        }
        self.stderr.abort();
    }
}

#[allow(unsafe_code)]
fn signal_group(pgid: libc::pid_t, signal: libc::c_int) {
    // SAFETY: killpg only sends a signal; ESRCH (the group is gone) is the expected failure.
    unsafe {
        libc::killpg(pgid, signal);
    }
}

/// If the worker dies without a chance to clean up (SIGKILL, the OOM killer), the kernel
/// kills the command too. Its descendants are beyond this; a cgroup (Slurm, Kubernetes) is not.
#[cfg(target_os = "linux")]
#[allow(unsafe_code)]
fn die_with_parent(cmd: &mut Command) {
    let parent = std::process::id() as libc::pid_t;
    // SAFETY: between fork and exec only async-signal-safe calls (prctl, getppid) are made,
    // and nothing is allocated.
    unsafe {
        cmd.pre_exec(move || {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) == -1 {
                return Err(io::Error::last_os_error());
            }
            // The worker may have died before the prctl: then no signal will come.
            if libc::getppid() != parent {
                return Err(io::Error::from_raw_os_error(libc::ESRCH));
            }
            Ok(())
        });
    }
}

#[cfg(not(target_os = "linux"))]
fn die_with_parent(_: &mut Command) {}

/// Copies the command's stderr to the worker's, keeping its last `TAIL_BYTES`.
async fn keep_tail(stderr: tokio::process::ChildStderr, tail: Arc<Mutex<Vec<u8>>>) {
    let mut reader = BufReader::new(stderr);
    loop {
        let chunk = match reader.fill_buf().await {
            Ok([]) | Err(_) => return,
            Ok(chunk) => chunk.to_vec(),
        };
        reader.consume(chunk.len());
        let _ = io::stderr().write_all(&chunk);
        let mut tail = tail.lock().expect("the tail's lock is never poisoned");
        tail.extend_from_slice(&chunk);
        let excess = tail.len().saturating_sub(TAIL_BYTES);
        tail.drain(..excess);
    }
}

/// The longest stdout line read whole; a longer one is cut there (and cannot be protocol).
pub const MAX_LINE: usize = 64 * 1024;

/// Lines of a stream with a bound on their length, cancel-safe: a line is assembled in the
/// reader itself, so a `select!` that drops a pending read loses nothing.
pub struct Lines<R> {
    inner: BufReader<R>,
    line: Vec<u8>,
    cut: bool,
}

/// One line of output, without its newline.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Line {
    pub text: String,
    /// Longer than `MAX_LINE`: `text` is its beginning.
    pub cut: bool,
}

impl<R: AsyncRead + Unpin> Lines<R> {
    pub fn new(inner: R) -> Lines<R> {
        Lines {
            inner: BufReader::new(inner),
            line: Vec::new(),
            cut: false,
        }
    }

    /// The next line, or `None` at the end of the stream.
    pub async fn next(&mut self) -> io::Result<Option<Line>> {
        loop {
            let buf = self.inner.fill_buf().await?;
            if buf.is_empty() {
                if self.line.is_empty() && !self.cut {
                    return Ok(None);
                }
                return Ok(Some(self.take()));
            }
            let newline = buf.iter().position(|&b| b == b'\n');
            let chunk = &buf[..newline.unwrap_or(buf.len())];
            let room = MAX_LINE - self.line.len();
            if chunk.len() > room {
                self.cut = true;
            }
            self.line.extend_from_slice(&chunk[..chunk.len().min(room)]);
            let used = chunk.len() + usize::from(newline.is_some());
            self.inner.consume(used);
            if newline.is_some() {
                return Ok(Some(self.take()));
            }
        }
    }

    fn take(&mut self) -> Line {
        let mut bytes = std::mem::take(&mut self.line);
        if bytes.last() == Some(&b'\r') {
            bytes.pop();
        }
        Line {
            text: String::from_utf8_lossy(&bytes).into_owned(),
            cut: std::mem::take(&mut self.cut),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn placeholders_are_replaced_once_and_only_when_known() {
        let values = [("x", "0.5".to_string()), ("tau", "{x}".to_string())];
        assert_eq!(substitute("--x={x}", &values), "--x=0.5");
        assert_eq!(substitute("{x}{x}", &values), "0.50.5");
        // A value is not expanded again.
        assert_eq!(substitute("{tau}", &values), "{x}");
        assert_eq!(substitute("{y} {x", &values), "{y} {x");
        assert_eq!(substitute("{{x}}", &values), "{0.5}");
        assert_eq!(substitute("é{x}é", &values), "é0.5é");
    }

    #[test]
    fn variable_names_are_upper_case_identifiers() {
        assert_eq!(env_name("lr"), "BESD_PARAM_LR");
        assert_eq!(env_name("learning-rate"), "BESD_PARAM_LEARNING_RATE");
        assert_eq!(env_name("x_1.é"), "BESD_PARAM_X_1__");
        assert!(check_names(&["lr", "momentum"]).is_ok());
        let err = check_names(&["a-b", "x", "A_B"]).unwrap_err();
        assert!(err.contains("BESD_PARAM_A_B"), "{err}");
        assert!(check_names(&["tau"]).unwrap_err().contains("{tau}"));
    }

    #[test]
    fn a_mixed_trial_hands_over_the_users_values() {
        let (metal, n, lr) = (
            serde_json::json!("Ni"),
            serde_json::json!(3),
            serde_json::json!(0.001),
        );
        let input = TrialInput {
            study: "s",
            trial: 4,
            tau: 10,
            params: vec![("metal", &metal), ("n", &n), ("lr", &lr)],
        };
        let args = input.placeholders();
        assert_eq!(
            substitute("--m {metal} -n {n} --lr {lr}", &args),
            "--m Ni -n 3 --lr 0.001"
        );
        let env = input.environment();
        let get = |k: &str| env.iter().find(|(n, _)| n == k).unwrap().1.clone();
        assert_eq!(get("BESD_PARAM_METAL"), "Ni");
        assert_eq!(get("BESD_PARAM_N"), "3");
        let params: Value = serde_json::from_str(&get("BESD_PARAMS")).unwrap();
        assert_eq!(
            params,
            serde_json::json!({"metal": "Ni", "n": 3, "lr": 0.001})
        );
    }

    #[test]
    fn numbers_are_written_without_exponents() {
        assert_eq!(text(&serde_json::json!(3.0)), "3");
        assert_eq!(text(&serde_json::json!(3)), "3");
        assert_eq!(text(&serde_json::json!(0.1)), "0.1");
        assert_eq!(text(&serde_json::json!(1e-7)), "0.0000001");
        assert_eq!(text(&serde_json::json!(-2.5)), "-2.5");
        assert_eq!(text(&serde_json::json!("Ni")), "Ni");
    }

    #[tokio::test]
    async fn lines_are_bounded_and_survive_a_missing_newline() {
        let mut input = b"a\r\nb\n\n".to_vec();
        input.extend(std::iter::repeat_n(b'x', MAX_LINE + 10));
        input.extend(b"\nlast");
        let mut lines = Lines::new(&input[..]);
        let mut got = Vec::new();
        while let Some(line) = lines.next().await.unwrap() {
            got.push(line);
        }
        let text: Vec<(usize, bool)> = got.iter().map(|l| (l.text.len(), l.cut)).collect();
        assert_eq!(
            text,
            [
                (1, false),
                (1, false),
                (0, false),
                (MAX_LINE, true),
                (4, false)
            ]
        );
        assert_eq!(got[4].text, "last");
    }
}
