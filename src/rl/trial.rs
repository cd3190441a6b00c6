//! One trial as a simulated worker runs it, wherever it runs: `besd worker` over HTTP or the
//! experiment runner in process.

use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use super::{score, Checkpoint, RlError, Task};

/// An environment ξ drawn afresh from `seed`, the task's r replications with subgoals θ,
/// scored at each of `report` (increasing budgets).
pub fn simulate_trial(
    task: Task,
    theta: &[f64],
    report: &[u64],
    seed: u64,
) -> Result<Vec<Checkpoint>, RlError> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let env = task.sample_env(&mut rng);
    score(
        task,
        &env,
        Some(theta),
        report,
        task.replications(),
        rng.random(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_trial_reports_every_budget_it_passes_as_a_stopped_run_would() {
        let task = Task::Gw10;
        let theta = [8.0, 7.0, 8.0, 1.0];
        let all = simulate_trial(task, &theta, &[200, 600, 1000], 11).unwrap();
        assert_eq!(
            all.iter().map(|c| c.tau).collect::<Vec<_>>(),
            [200, 600, 1000]
        );
        let stopped = simulate_trial(task, &theta, &[200, 600], 11).unwrap();
        assert_eq!(&all[..2], &stopped[..]);
        // Another seed, another environment and other agents.
        assert_ne!(
            simulate_trial(task, &theta, &[1000], 12).unwrap()[0],
            all[2]
        );
        for c in &all {
            assert!(c.y.is_finite() && c.y >= 0.0 && c.y <= (500f64).ln() + 1e-12);
            assert!(c.y_var >= 0.0);
        }
    }

    #[test]
    fn a_theta_outside_the_task_is_an_error_not_a_panic() {
        assert!(simulate_trial(Task::Gw10, &[1.0, 2.0], &[200], 1).is_err());
        assert!(simulate_trial(Task::Gw10, &[1.0, 2.0, 3.0, 30.0], &[200], 1).is_err());
    }
}
