//! The four task families of docs/tasks.md and their environment distributions ξ.

use std::fmt;
use std::str::FromStr;

use rand::Rng;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use super::gridworld::{gw10_map, gw20_map, key_map, GridMap};
use super::RlError;
use crate::space::{Param, Space};

/// A task family: everything fixed about it (the table in docs/tasks.md). A study names one for
/// `besd worker` and the pictures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum Task {
    Gw10,
    Gw20,
    Key,
    Mc,
}

/// One environment ξ of a task: a grid map with a wind probability, or a mountain car with
/// its start position and velocity-noise level. Plain data, so test sets can be stored.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Env {
    Grid { map: usize, wind: f64 },
    MountainCar { start_x: f64, noise: f64 },
}

impl Task {
    pub const ALL: [Task; 4] = [Task::Gw10, Task::Gw20, Task::Key, Task::Mc];

    pub fn name(self) -> &'static str {
        match self {
            Task::Gw10 => "gw10",
            Task::Gw20 => "gw20",
            Task::Key => "key",
            Task::Mc => "mc",
        }
    }

    /// The budgets τ₁ < τ₂ < τ_max (training interactions).
    pub fn budgets(self) -> &'static [u64] {
        match self {
            Task::Gw10 => &[200, 600, 1000],
            Task::Gw20 => &[4000, 7000, 10000],
            Task::Key => &[400, 700, 1000],
            Task::Mc => &[4000, 7000, 10000],
        }
    }

    pub fn tau_max(self) -> u64 {
        *self.budgets().last().expect("budgets are non-empty")
    }

    /// Steps after which an episode is truncated (and a greedy evaluation capped).
    pub fn episode_cap(self) -> u32 {
        match self {
            Task::Gw10 | Task::Key => 500,
            Task::Gw20 => 1000,
            Task::Mc => 200,
        }
    }

    /// Replications r per observation (the authors' code; the paper's text says 20).
    pub fn replications(self) -> usize {
        match self {
            Task::Gw10 | Task::Key => 20,
            Task::Gw20 => 10,
            Task::Mc => 50,
        }
    }

    pub fn gamma(self) -> f64 {
        match self {
            Task::Key => 0.999,
            _ => 1.0,
        }
    }

    /// Θ with the task's budgets (costs = budgets): two (row, col) subgoals on the grids,
    /// two x-positions on MC.
    pub fn space(self) -> Space {
        let p = Param::float;
        let params = match self {
            Task::Gw10 | Task::Key => ["row1", "col1", "row2", "col2"]
                .iter()
                .map(|n| p(n, 0.0, 9.0))
                .collect(),
            Task::Gw20 => ["row1", "col1", "row2", "col2"]
                .iter()
                .map(|n| p(n, 0.0, 19.0))
                .collect(),
            Task::Mc => vec![p("x1", -1.2, 0.6), p("x2", -1.2, 0.6)],
        };
        Space::new(params, self.budgets().to_vec(), None).expect("the task tables are valid")
    }

    /// Number of maps (0 for MC).
    pub fn map_count(self) -> usize {
        match self {
            Task::Gw10 => 5,
            Task::Gw20 => 18,
            Task::Key => 2,
            Task::Mc => 0,
        }
    }

    /// Map `index` of a grid task.
    pub fn map(self, index: usize) -> Result<GridMap, RlError> {
        self.check_map(index)?;
        Ok(match self {
            Task::Gw10 => gw10_map(index),
            Task::Gw20 => gw20_map(index),
            Task::Key => key_map(index),
            Task::Mc => unreachable!("check_map refuses MC"),
        })
    }

    fn check_map(self, index: usize) -> Result<(), RlError> {
        if self == Task::Mc {
            return Err(RlError::NotAGrid(self.name()));
        }
        if index >= self.map_count() {
            return Err(RlError::BadMap {
                task: self.name(),
                index,
                count: self.map_count(),
            });
        }
        Ok(())
    }

    /// The range the wind probability p is drawn from (KEY has none).
    pub fn wind_range(self) -> (f64, f64) {
        match self {
            Task::Gw10 => (0.0, 0.02),
            Task::Gw20 => (0.02, 0.04),
            Task::Key | Task::Mc => (0.0, 0.0),
        }
    }

    /// Draws ξ from the task's distribution: a uniform map and p ~ U(wind range) on the
    /// grids; start x ~ U[−0.6, −0.4] and noise ~ U[0, 0.01] on MC.
    pub fn sample_env<R: Rng + ?Sized>(self, rng: &mut R) -> Env {
        match self {
            Task::Mc => Env::MountainCar {
                start_x: rng.random_range(-0.6..=-0.4),
                noise: rng.random_range(0.0..=0.01),
            },
            _ => {
                let map = rng.random_range(0..self.map_count());
                let (lo, hi) = self.wind_range();
                Env::Grid {
                    map,
                    wind: lo + (hi - lo) * rng.random::<f64>(),
                }
            }
        }
    }

    /// A pinned grid environment (for tests, `besd simulate --map/--wind` and test sets).
    pub fn grid_env(self, map: usize, wind: f64) -> Result<Env, RlError> {
        self.check_map(map)?;
        if !(0.0..=1.0).contains(&wind) {
            return Err(RlError::BadWind(wind));
        }
        Ok(Env::Grid { map, wind })
    }

    /// Checks that `env` is one of this task's environments.
    pub fn check_env(self, env: &Env) -> Result<(), RlError> {
        let wrong = || RlError::WrongEnv {
            task: self.name(),
            env: *env,
        };
        match (*env, self) {
            (Env::MountainCar { start_x, noise }, Task::Mc) => {
                if (-1.2..=0.6).contains(&start_x) && (0.0..=1.0).contains(&noise) {
                    Ok(())
                } else {
                    Err(wrong())
                }
            }
            (Env::Grid { map, wind }, t) if t != Task::Mc => t.grid_env(map, wind).map(|_| ()),
            _ => Err(wrong()),
        }
    }
}

impl fmt::Display for Task {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Task {
    type Err = RlError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Task::ALL
            .into_iter()
            .find(|t| t.name() == s)
            .ok_or_else(|| RlError::UnknownTask(s.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    fn fixture(task: &str, index: usize) -> GridMap {
        let path = format!(
            "{}/tests/fixtures/maps/{task}/map{index}.txt",
            env!("CARGO_MANIFEST_DIR")
        );
        GridMap::parse(&std::fs::read_to_string(&path).unwrap()).unwrap()
    }

    #[test]
    fn generated_maps_equal_the_authors_files() {
        for (task, dir) in [
            (Task::Gw10, "gw10"),
            (Task::Gw20, "gw20"),
            (Task::Key, "key"),
        ] {
            for i in 0..task.map_count() {
                assert_eq!(task.map(i).unwrap(), fixture(dir, i), "{dir} map {i}");
            }
            let files = std::fs::read_dir(format!(
                "{}/tests/fixtures/maps/{dir}",
                env!("CARGO_MANIFEST_DIR")
            ))
            .unwrap()
            .count();
            assert_eq!(files, task.map_count(), "{dir}: one file per map");
        }
    }

    #[test]
    fn names_round_trip_and_unknown_is_refused() {
        for t in Task::ALL {
            assert_eq!(t.name().parse::<Task>().unwrap(), t);
        }
        assert!(matches!(
            "gw30".parse::<Task>(),
            Err(RlError::UnknownTask(_))
        ));
    }

    #[test]
    fn spaces_match_the_table() {
        let s = Task::Gw20.space();
        assert_eq!(s.dim(), 4);
        assert_eq!(s.highs(), vec![19.0; 4]);
        assert_eq!(s.costs(), &[4000.0, 7000.0, 10000.0]);
        assert_eq!(Task::Mc.space().lows(), vec![-1.2, -1.2]);
    }

    #[test]
    fn sampled_envs_cover_the_distribution() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let mut seen = [0usize; 18];
        for _ in 0..2000 {
            match Task::Gw20.sample_env(&mut rng) {
                Env::Grid { map, wind } => {
                    seen[map] += 1;
                    assert!((0.02..=0.04).contains(&wind));
                }
                e => panic!("{e:?}"),
            }
        }
        assert!(seen.iter().all(|&n| n > 60), "{seen:?}");
        match Task::Mc.sample_env(&mut rng) {
            Env::MountainCar { start_x, noise } => {
                assert!((-0.6..=-0.4).contains(&start_x) && (0.0..=0.01).contains(&noise))
            }
            e => panic!("{e:?}"),
        }
        assert!(matches!(
            Task::Key.sample_env(&mut rng),
            Env::Grid { wind, .. } if wind == 0.0
        ));
    }

    #[test]
    fn pinned_envs_are_checked() {
        assert!(Task::Gw10.grid_env(4, 0.5).is_ok());
        assert!(matches!(
            Task::Gw10.grid_env(5, 0.0),
            Err(RlError::BadMap { .. })
        ));
        assert!(matches!(
            Task::Key.grid_env(0, 1.5),
            Err(RlError::BadWind(_))
        ));
        assert!(Task::Gw10.grid_env(0, f64::NAN).is_err());
        assert!(matches!(
            Task::Mc.grid_env(0, 0.0),
            Err(RlError::NotAGrid(_))
        ));
        assert!(Task::Mc
            .check_env(&Env::Grid { map: 0, wind: 0.0 })
            .is_err());
        assert!(Task::Gw10
            .check_env(&Env::MountainCar {
                start_x: -0.5,
                noise: 0.0
            })
            .is_err());
    }
}
