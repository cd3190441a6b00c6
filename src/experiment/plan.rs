//! What one optimisation run of a task may spend, and where along the way its recommendation
//! is scored.
//!
//! Cost is counted as the paper does: a run of τ interactions with r replications costs τ·r,
//! whatever checkpoints it reports. One run's budget is (10 + iterations) × τ_max × r with the
//! authors' iteration counts: what EI spends on its initial design and its iterations. The
//! recommendation is scored at the points k · budget / K (k = 1..K) of a grid shared by every
//! algorithm and seed, so curves can be averaged point by point.

use crate::rl::Task;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Plan {
    pub task: Task,
    /// Points of the initial design (runs to τ_max).
    pub initial: usize,
    /// Iterations after the initial design, in runs to τ_max.
    pub iterations: usize,
    /// Points K of the cost grid.
    pub grid_points: usize,
}

impl Plan {
    pub const INITIAL: usize = 10;

    /// The authors' iteration counts.
    pub fn paper_iterations(task: Task) -> usize {
        match task {
            Task::Gw10 => 100,
            Task::Gw20 => 120,
            Task::Key => 70,
            Task::Mc => 100,
        }
    }

    /// The paper's plan, or with `quick` a tenth of its iterations on a coarser grid (a smoke
    /// test that still passes through every phase: initial design, model, recommendation).
    pub fn new(task: Task, quick: bool) -> Plan {
        if quick {
            Plan {
                task,
                initial: Self::INITIAL,
                iterations: Self::paper_iterations(task) / 10,
                grid_points: 10,
            }
        } else {
            Plan {
                task,
                initial: Self::INITIAL,
                iterations: Self::paper_iterations(task),
                grid_points: 20,
            }
        }
    }

    pub fn reps(&self) -> usize {
        self.task.replications()
    }

    /// The cost of one run of τ interactions (r replications).
    pub fn trial_cost(&self, tau: u64) -> f64 {
        tau as f64 * self.reps() as f64
    }

    /// The cost of one run's whole allowance.
    pub fn budget(&self) -> f64 {
        (self.initial + self.iterations) as f64 * self.trial_cost(self.task.tau_max())
    }

    /// The costs at which recommendations are scored: k · budget / K, k = 1..K.
    pub fn cost_grid(&self) -> Vec<f64> {
        let k = self.grid_points as f64;
        (1..=self.grid_points)
            .map(|i| self.budget() * i as f64 / k)
            .collect()
    }
}

/// Records a run's recommendation at each grid point: the one made on the longest prefix of
/// its runs whose cumulative cost is at most that point.
#[derive(Debug, Clone)]
pub struct GridRecorder {
    grid: Vec<f64>,
    next: usize,
    points: Vec<(usize, usize, Vec<f64>)>,
}

impl GridRecorder {
    pub fn new(grid: Vec<f64>) -> Self {
        GridRecorder {
            grid,
            next: 0,
            points: Vec::new(),
        }
    }

    /// Called before a run of cost `cost` is added to `spent` (with `iteration` runs made so
    /// far): every grid point in [spent, spent + cost) gets the current recommendation
    /// (`recommend` is called at most once; `None`: nothing to recommend yet).
    pub fn before_run<E>(
        &mut self,
        spent: f64,
        cost: f64,
        iteration: usize,
        recommend: impl FnOnce() -> Result<Option<Vec<f64>>, E>,
    ) -> Result<(), E> {
        self.record_below(spent + cost, spent, iteration, recommend)
    }

    /// After the last run: every remaining grid point gets the final recommendation.
    pub fn finish<E>(
        &mut self,
        spent: f64,
        iteration: usize,
        recommend: impl FnOnce() -> Result<Option<Vec<f64>>, E>,
    ) -> Result<(), E> {
        self.record_below(f64::INFINITY, spent, iteration, recommend)
    }

    fn record_below<E>(
        &mut self,
        limit: f64,
        spent: f64,
        iteration: usize,
        recommend: impl FnOnce() -> Result<Option<Vec<f64>>, E>,
    ) -> Result<(), E> {
        // Grid points below `spent` were passed by an earlier call.
        debug_assert!(self.grid[self.next..].first().is_none_or(|&g| g >= spent));
        let first = self.next;
        while self.next < self.grid.len() && self.grid[self.next] < limit {
            self.next += 1;
        }
        if self.next > first {
            if let Some(theta) = recommend()? {
                for g in first..self.next {
                    self.points.push((g, iteration, theta.clone()));
                }
            }
        }
        Ok(())
    }

    /// Whether every grid point has been passed (later runs cannot change the curve).
    pub fn done(&self) -> bool {
        self.next == self.grid.len()
    }

    /// (grid index, runs made, θ) for each grid point that had a recommendation.
    pub fn into_points(self) -> Vec<(usize, usize, Vec<f64>)> {
        self.points
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_budget_is_the_papers() {
        let p = Plan::new(Task::Gw20, false);
        // (10 + 120) runs of 10000 interactions with 10 replications.
        assert_eq!(p.budget(), 130.0 * 10_000.0 * 10.0);
        assert_eq!(Plan::new(Task::Key, false).budget(), 80.0 * 1000.0 * 20.0);
        assert_eq!(Plan::new(Task::Mc, false).budget(), 110.0 * 10_000.0 * 50.0);
        assert_eq!(p.trial_cost(4000), 40_000.0);
    }

    #[test]
    fn the_grid_is_even_and_ends_at_the_budget() {
        for quick in [false, true] {
            let p = Plan::new(Task::Gw10, quick);
            let g = p.cost_grid();
            assert_eq!(g.len(), p.grid_points);
            assert!(g.len() <= 20);
            assert_eq!(*g.last().unwrap(), p.budget());
            let step = g[0];
            for (i, c) in g.iter().enumerate() {
                assert!((c - step * (i + 1) as f64).abs() < 1e-6 * p.budget());
            }
        }
    }

    /// The recorder against a brute force: at each grid point, replay the longest prefix of
    /// runs whose cumulative cost fits and take its recommendation.
    #[test]
    fn recorder_takes_the_longest_prefix_within_each_grid_point() {
        let grid: Vec<f64> = (1..=12).map(|k| k as f64 * 10.0).collect();
        let costs = [7.0, 3.0, 3.0, 30.0, 1.0, 1.0, 5.0, 10.0, 0.5, 25.0, 9.0];
        // The "recommendation" after i runs is [i], none before 2 runs.
        let rec = |i: usize| if i >= 2 { Some(vec![i as f64]) } else { None };
        let mut r = GridRecorder::new(grid.clone());
        let mut spent = 0.0;
        for (i, c) in costs.iter().enumerate() {
            r.before_run(spent, *c, i, || Ok::<_, ()>(rec(i))).unwrap();
            spent += c;
        }
        r.finish(spent, costs.len(), || Ok::<_, ()>(rec(costs.len())))
            .unwrap();
        assert!(r.done());
        let got = r.into_points();

        let mut want = Vec::new();
        for (g, &point) in grid.iter().enumerate() {
            let mut prefix = 0;
            let mut total = 0.0;
            while prefix < costs.len() && total + costs[prefix] <= point {
                total += costs[prefix];
                prefix += 1;
            }
            if let Some(theta) = rec(prefix) {
                want.push((g, prefix, theta));
            }
        }
        assert_eq!(got, want);
    }

    #[test]
    fn recommend_is_called_only_when_a_grid_point_is_passed() {
        let mut r = GridRecorder::new(vec![10.0, 20.0]);
        let mut calls = 0;
        let mut call = || -> Result<Option<Vec<f64>>, ()> {
            calls += 1;
            Ok(Some(vec![0.0]))
        };
        r.before_run(0.0, 4.0, 0, &mut call).unwrap();
        r.before_run(4.0, 4.0, 1, &mut call).unwrap();
        r.before_run(8.0, 4.0, 2, &mut call).unwrap();
        assert_eq!(calls, 1);
        assert!(!r.done());
    }
}
