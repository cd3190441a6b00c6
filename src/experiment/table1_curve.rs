//! Table 1 as the paper computes it (docs/tasks.md): a learning curve. Each run's final
//! recommendation trains on the test set once more, reporting at every τ_max/10 interactions,
//! and at each checkpoint its mean test-set steps are divided by the plain agent's at the same
//! checkpoint; rows give the mean and standard error of that ratio over the seeds. The last
//! checkpoint is τ_max, where a seed's ratio is its `table1.csv` ratio exactly.

use super::testset::Evaluator;
use super::{Algorithm, ExperimentError, Run};
use crate::rl::Task;

/// Checkpoints per curve: the paper's rows No. 1–10.
pub const CHECKPOINTS: u64 = 10;

/// The training interactions at which a curve is read: k · τ_max / 10, k = 1..10.
pub fn checkpoints(task: Task) -> Vec<u64> {
    (1..=CHECKPOINTS)
        .map(|k| task.tau_max() * k / CHECKPOINTS)
        .collect()
}

/// One algorithm's final recommendations at one checkpoint, over its seeds.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckpointRow {
    pub task: Task,
    pub algorithm: Algorithm,
    /// Training interactions at the checkpoint.
    pub tau: u64,
    pub seeds: usize,
    /// Mean over seeds of the recommendation's mean test-set steps.
    pub steps_mean: f64,
    /// The plain agent's mean test-set steps at the checkpoint.
    pub plain_steps_mean: f64,
    /// Mean over seeds of steps / plain steps.
    pub ratio_mean: f64,
    /// Standard error of `ratio_mean` (n − 1 sample variance; 0 with a single seed).
    pub ratio_se: f64,
}

/// Mean and standard error of the mean (n − 1 sample variance; 0 for one value).
pub fn mean_se(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    if values.len() < 2 {
        return (mean, 0.0);
    }
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

/// The curve rows of one task's runs, per algorithm in [`Algorithm::ALL`] order (runs without
/// a recommendation are left out, as in `table1.csv`).
pub fn rows(
    task: Task,
    runs: &[&Run],
    ev: &Evaluator,
) -> Result<Vec<CheckpointRow>, ExperimentError> {
    let plain = ev.curve(None)?;
    let taus = checkpoints(task);
    let mut out = Vec::new();
    for algorithm in Algorithm::ALL {
        let curves = runs
            .iter()
            .filter(|r| r.algorithm == algorithm)
            .filter_map(|r| r.points.last())
            .map(|last| ev.curve(Some(&last.theta)))
            .collect::<Result<Vec<_>, _>>()?;
        if curves.is_empty() {
            continue;
        }
        for (k, &tau) in taus.iter().enumerate() {
            let steps: Vec<f64> = curves.iter().map(|c| c[k].steps_mean).collect();
            let ratios: Vec<f64> = steps.iter().map(|s| s / plain[k].steps_mean).collect();
            let (ratio_mean, ratio_se) = mean_se(&ratios);
            out.push(CheckpointRow {
                task,
                algorithm,
                tau,
                seeds: curves.len(),
                steps_mean: steps.iter().sum::<f64>() / steps.len() as f64,
                plain_steps_mean: plain[k].steps_mean,
                ratio_mean,
                ratio_se,
            });
        }
    }
    Ok(out)
}

/// The paper's Table 1 column (BESD, "one particular recommendation"), rows No. 1–10;
/// GW10 is not in it.
pub fn paper_column(task: Task) -> Option<[f64; 10]> {
    match task {
        Task::Gw20 => Some([
            0.779, 0.492, 0.234, 0.224, 0.108, 0.088, 0.068, 0.075, 0.059, 0.058,
        ]),
        Task::Key => Some([
            0.604, 0.643, 0.448, 0.471, 0.506, 0.498, 0.184, 0.260, 0.232, 0.332,
        ]),
        Task::Mc => Some([
            0.980, 1.048, 0.949, 0.896, 0.987, 0.878, 1.077, 0.877, 0.974, 0.869,
        ]),
        Task::Gw10 => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checkpoints_are_tenths_of_tau_max() {
        assert_eq!(
            checkpoints(Task::Gw10),
            vec![100, 200, 300, 400, 500, 600, 700, 800, 900, 1000]
        );
        let mc = checkpoints(Task::Mc);
        assert_eq!((mc[0], mc[9], mc.len()), (1000, 10_000, 10));
    }

    #[test]
    fn mean_and_standard_error() {
        // Sample variance of 1..4 is 5/3; SE = sqrt(5/3 / 4).
        let (m, se) = mean_se(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(m, 2.5);
        assert!((se - (5.0f64 / 12.0).sqrt()).abs() < 1e-15);
        assert_eq!(mean_se(&[7.0]), (7.0, 0.0));
    }

    #[test]
    fn rows_average_each_seeds_ratio_at_every_checkpoint() {
        use super::super::testset::test_set;
        use super::super::RunPoint;
        use std::time::Duration;
        let ev = Evaluator::new(Task::Gw10, test_set(Task::Gw10, true));
        let run = |seed: u64, theta: Vec<f64>| Run {
            task: Task::Gw10,
            algorithm: Algorithm::Besd,
            seed,
            points: vec![
                RunPoint {
                    grid: 0,
                    iteration: 10,
                    theta: vec![0.0; 4],
                },
                RunPoint {
                    grid: 1,
                    iteration: 11,
                    theta,
                },
            ],
            trials: 11,
            cost: 0.0,
            elapsed: Duration::ZERO,
        };
        let (a, b) = (vec![8.0, 7.0, 8.0, 1.0], vec![2.0, 3.0, 6.0, 2.0]);
        let runs = [run(0, a.clone()), run(1, b.clone())];
        let refs: Vec<&Run> = runs.iter().collect();
        let rows = rows(Task::Gw10, &refs, &ev).unwrap();
        assert_eq!(rows.len(), 10, "one algorithm, ten checkpoints");
        let (ca, cb, plain) = (
            ev.curve(Some(&a)).unwrap(),
            ev.curve(Some(&b)).unwrap(),
            ev.curve(None).unwrap(),
        );
        for (k, r) in rows.iter().enumerate() {
            assert_eq!(r.tau, 100 * (k as u64 + 1));
            assert_eq!(r.seeds, 2);
            let (ra, rb) = (
                ca[k].steps_mean / plain[k].steps_mean,
                cb[k].steps_mean / plain[k].steps_mean,
            );
            assert!((r.ratio_mean - (ra + rb) / 2.0).abs() < 1e-12);
            // Two values: SE = |a − b| / 2.
            assert!((r.ratio_se - (ra - rb).abs() / 2.0).abs() < 1e-12);
            assert_eq!(r.plain_steps_mean, plain[k].steps_mean);
        }
        assert_eq!(plain[9], ev.score(None).unwrap());
    }
}
