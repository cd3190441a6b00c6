//! The fixed test set on which every recommendation is scored, and the θ → score cache.
//!
//! The set is a grid, the same for every algorithm and seed: on the grids every map × 6 wind
//! levels spread over the task's wind range (KEY has no wind, so its levels coincide and act
//! as repeats) × repeats; on mountain car a grid of start positions × noise levels × repeats.
//! Each environment trains one agent for τ_max on streams of its own position in the list
//! (`rl::test_set_performance`), and a design's score is the mean over the set, so two
//! designs are compared on exactly the same environments and random streams.

use std::collections::HashMap;
use std::sync::Mutex;

use super::table1_curve;
use crate::rl::{self, Env, RlError, Task, TestPerformance};

/// The seed of the test set's agents; fixed, so scores are comparable across runs.
pub const TEST_SEED: u64 = 0x07E5_75E7;

const WIND_LEVELS: usize = 6;

/// `n` evenly spaced values from `lo` to `hi` inclusive (`lo` alone when n = 1).
fn levels(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if n == 1 {
        return vec![lo];
    }
    (0..n)
        .map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
        .collect()
}

/// The test environments of `task` (a reduced grid with `quick`).
pub fn test_set(task: Task, quick: bool) -> Vec<Env> {
    let mut envs = Vec::new();
    match task {
        Task::Mc => {
            let (starts, noises, repeats) = if quick { (3, 2, 1) } else { (6, 4, 5) };
            for _ in 0..repeats {
                for &start_x in &levels(-0.6, -0.4, starts) {
                    for &noise in &levels(0.0, 0.01, noises) {
                        envs.push(Env::MountainCar { start_x, noise });
                    }
                }
            }
        }
        _ => {
            let (winds, repeats) = match (task, quick) {
                (_, true) => (2, 1),
                (Task::Gw10, false) => (WIND_LEVELS, 4),
                (Task::Key, false) => (WIND_LEVELS, 10),
                _ => (WIND_LEVELS, 1),
            };
            let (lo, hi) = task.wind_range();
            for _ in 0..repeats {
                for map in 0..task.map_count() {
                    for &wind in &levels(lo, hi, winds) {
                        envs.push(Env::Grid { map, wind });
                    }
                }
            }
        }
    }
    envs
}

/// A design's identity in the cache: its exact bits (`None`: the plain agent).
pub fn key(theta: &[f64]) -> Vec<u64> {
    theta.iter().map(|x| x.to_bits()).collect()
}

type Cache<T> = Mutex<HashMap<Option<Vec<u64>>, T>>;

/// Scores designs of one task on its test set, each distinct design once.
#[derive(Debug)]
pub struct Evaluator {
    task: Task,
    envs: Vec<Env>,
    cache: Cache<TestPerformance>,
    curves: Cache<Vec<TestPerformance>>,
}

impl Evaluator {
    pub fn new(task: Task, envs: Vec<Env>) -> Self {
        Evaluator {
            task,
            envs,
            cache: Mutex::default(),
            curves: Mutex::default(),
        }
    }

    pub fn task(&self) -> Task {
        self.task
    }

    pub fn envs(&self) -> &[Env] {
        &self.envs
    }

    /// The test-set performance of θ (`None`: no subgoals), computed on first request.
    pub fn score(&self, theta: Option<&[f64]>) -> Result<TestPerformance, RlError> {
        let k = theta.map(key);
        if let Some(p) = self.cache.lock().expect("cache lock").get(&k) {
            return Ok(*p);
        }
        // Computed outside the lock: scores are deterministic, so a race only wastes time.
        let p = rl::test_set_performance(self.task, theta, &self.envs, TEST_SEED)?;
        self.cache.lock().expect("cache lock").insert(k, p);
        Ok(p)
    }

    /// The test-set performance of θ at each of Table 1's checkpoints
    /// ([`table1_curve::checkpoints`]), computed on first request; its last point is
    /// [`Evaluator::score`] exactly.
    pub fn curve(&self, theta: Option<&[f64]>) -> Result<Vec<TestPerformance>, RlError> {
        let k = theta.map(key);
        if let Some(c) = self.curves.lock().expect("cache lock").get(&k) {
            return Ok(c.clone());
        }
        let budgets = table1_curve::checkpoints(self.task);
        let c = rl::test_set_curve(self.task, theta, &self.envs, &budgets, TEST_SEED)?;
        self.curves.lock().expect("cache lock").insert(k, c.clone());
        Ok(c)
    }

    /// Distinct designs scored so far.
    pub fn scored(&self) -> usize {
        self.cache.lock().expect("cache lock").len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grids_cover_every_map_and_wind_level() {
        let envs = test_set(Task::Gw20, false);
        assert_eq!(envs.len(), 18 * 6);
        for map in 0..18 {
            let winds: Vec<f64> = envs
                .iter()
                .filter_map(|e| match *e {
                    Env::Grid { map: m, wind } if m == map => Some(wind),
                    _ => None,
                })
                .collect();
            assert_eq!(winds.len(), 6);
            assert!((winds[0] - 0.02).abs() < 1e-15 && (winds[5] - 0.04).abs() < 1e-15);
        }
        assert_eq!(test_set(Task::Gw10, false).len(), 5 * 6 * 4);
        assert_eq!(test_set(Task::Key, false).len(), 2 * 6 * 10);
        assert_eq!(test_set(Task::Gw10, true).len(), 5 * 2);
        for task in Task::ALL {
            for quick in [false, true] {
                for e in test_set(task, quick) {
                    task.check_env(&e).unwrap();
                }
            }
        }
    }

    #[test]
    fn mountain_car_grid_spans_starts_and_noise() {
        let envs = test_set(Task::Mc, false);
        assert_eq!(envs.len(), 6 * 4 * 5);
        let starts: Vec<f64> = envs
            .iter()
            .map(|e| match e {
                Env::MountainCar { start_x, .. } => *start_x,
                _ => unreachable!(),
            })
            .collect();
        let lo = starts.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = starts.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        assert_eq!((lo, hi), (-0.6, -0.4));
    }

    #[test]
    fn scores_are_cached_by_exact_theta_and_match_a_direct_computation() {
        let envs = test_set(Task::Gw10, true);
        let ev = Evaluator::new(Task::Gw10, envs.clone());
        let theta = [8.0, 7.0, 8.0, 1.0];
        let a = ev.score(Some(&theta)).unwrap();
        let direct = rl::test_set_performance(Task::Gw10, Some(&theta), &envs, TEST_SEED).unwrap();
        assert_eq!(a, direct);
        assert_eq!(ev.score(Some(&theta)).unwrap(), a);
        assert_eq!(ev.scored(), 1);
        ev.score(None).unwrap();
        ev.score(Some(&[8.0, 7.0, 8.0, 1.0 + 1e-9])).unwrap();
        assert_eq!(ev.scored(), 3);
        assert!(ev.score(Some(&[1.0])).is_err());
    }

    #[test]
    fn curves_end_at_the_score_and_are_cached() {
        let ev = Evaluator::new(Task::Gw10, test_set(Task::Gw10, true));
        let theta = [8.0, 7.0, 8.0, 1.0];
        let c = ev.curve(Some(&theta)).unwrap();
        assert_eq!(c.len(), 10);
        assert_eq!(c[9], ev.score(Some(&theta)).unwrap());
        assert_eq!(ev.curve(Some(&theta)).unwrap(), c);
        assert_eq!(ev.curve(None).unwrap()[9], ev.score(None).unwrap());
    }
}
