//! The pool that runs model work (fits and acquisition, which use rayon inside), apart from
//! the async runtime and from rayon's global pool.
//!
//! Its threads run at a lower scheduling priority (nice 10) on Linux. A suggestion can keep
//! every core busy for hundreds of milliseconds; at equal priority the runtime's threads,
//! which serve HTTP and the group-commit writer, get only their fair share of the CPU meanwhile,
//! and observes wait tens of milliseconds for it. At nice 10 the scheduler gives a runnable
//! runtime thread about ten times the weight of a pool thread, so request handling preempts
//! model work, while model work still has every idle cycle. That is also why the pool may use
//! every core by default: the priority, not the size, keeps the service responsive, and a
//! smaller pool would only make suggestions slower on an idle machine.
//!
//! The engine's parallel loops collect in order and reduce sequentially, so its results do
//! not depend on the pool's size (checked below).

use std::panic::AssertUnwindSafe;
use std::sync::OnceLock;

use tokio::sync::oneshot;

static POOL: OnceLock<rayon::ThreadPool> = OnceLock::new();

/// How much nicer the pool's threads are than the process that starts them.
const NICE: i32 = 10;

/// Sizes the pool (0: one thread per core). Only the first call before the pool is used
/// counts; returns false when it came too late.
pub(crate) fn configure(threads: usize) -> bool {
    let mut fresh = false;
    POOL.get_or_init(|| {
        fresh = true;
        build(threads)
    });
    fresh
}

fn build(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("besd-model-{i}"))
        .start_handler(|_| lower_priority())
        .build()
        .expect("cannot start the model threads")
}

fn lower_priority() {
    // On Linux the nice value belongs to the thread: `who = 0` with PRIO_PROCESS names the
    // calling thread only, not the whole process. Raising one's own nice value needs no
    // privilege; should it fail anyway, the work merely competes at normal priority.
    #[cfg(target_os = "linux")]
    #[allow(unsafe_code)]
    // SAFETY: getpriority and setpriority only read their integer arguments.
    unsafe {
        let own = libc::getpriority(libc::PRIO_PROCESS, 0);
        libc::setpriority(libc::PRIO_PROCESS, 0, (own + NICE).min(19));
    }
}

/// The work panicked; its message, if it had one.
#[derive(Debug)]
pub(crate) struct Panicked(pub(crate) String);

impl std::fmt::Display for Panicked {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "it panicked: {}", self.0)
    }
}

/// Runs `work` on the model pool (where its rayon loops run too) and waits for it without
/// blocking the runtime. A panic comes back as an error, never aborts the process.
pub(crate) async fn run<R, F>(work: F) -> Result<R, Panicked>
where
    R: Send + 'static,
    F: FnOnce() -> R + Send + 'static,
{
    let (tx, rx) = oneshot::channel();
    POOL.get_or_init(|| build(0)).spawn(move || {
        let outcome = std::panic::catch_unwind(AssertUnwindSafe(work)).map_err(|panic| {
            let message = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned());
            Panicked(message.unwrap_or_else(|| "no message".into()))
        });
        let _ = tx.send(outcome);
    });
    rx.await
        .unwrap_or_else(|_| Err(Panicked("the model thread ended without an answer".into())))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn runs_work_at_lower_priority_and_returns_panics() {
        assert_eq!(run(|| 2 + 2).await.unwrap(), 4);
        #[cfg(target_os = "linux")]
        #[allow(unsafe_code)]
        {
            // SAFETY: getpriority only reads its integer arguments.
            let nice = run(|| unsafe { libc::getpriority(libc::PRIO_PROCESS, 0) })
                .await
                .unwrap();
            // SAFETY: as above; this is the test's own thread.
            let own = unsafe { libc::getpriority(libc::PRIO_PROCESS, 0) };
            assert!(
                nice == (own + NICE).min(19) && nice > own,
                "a model thread runs at nice {nice}, the caller at {own}"
            );
        }
        let error = run(|| -> u8 { panic!("a bug") }).await.unwrap_err();
        assert!(error.0.contains("a bug"), "{error}");
        assert_eq!(run(|| "still alive").await.unwrap(), "still alive");
    }

    /// The same suggestion, bit for bit, on pools of 1 and 3 threads: the pool's size is a
    /// matter of speed only, so a restarted server with another `--engine-threads` answers
    /// as the old one did.
    #[test]
    fn the_pool_size_does_not_change_the_answer() {
        use crate::engine::{Engine, Observation};
        use crate::space::{Goal, Param, Space, Strategy, StudySpec};

        let params = ["a", "b"].map(|name| Param::float(name, 0.0, 1.0)).to_vec();
        let space = Space::new(params, vec![10, 30, 100], None).unwrap();
        let spec = StudySpec::new(space, Goal::Minimize, Strategy::Besd, 4, 3, false).unwrap();
        let answer = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let mut engine = Engine::new(spec.clone());
                for i in 0..12u32 {
                    let theta = vec![f64::from(i * 7 % 12) / 11.0, f64::from(i * 5 % 12) / 11.0];
                    let tau = [10, 30, 100][i as usize % 3];
                    let y = (theta[0] - 0.3).powi(2) + (theta[1] - 0.7).powi(2) + 1.0 / tau as f64;
                    engine
                        .observe(Observation {
                            theta,
                            tau,
                            y,
                            y_var: None,
                            tag: None,
                        })
                        .unwrap();
                }
                let s = engine.suggest(1, &[]).unwrap().remove(0);
                let bits: Vec<u64> = s.theta.iter().map(|x| x.to_bits()).collect();
                (bits, s.tau, s.acquisition.map(f64::to_bits))
            })
        };
        let one = answer(1);
        assert!(one.2.is_some(), "the suggestion comes from the model");
        assert_eq!(one, answer(3));
    }
}
