//! `curves.csv`, `table1.csv` and `table1_curve.csv`. No field can hold a comma or a quote (θ's coordinates are
//! joined by `;`, an absent θ is empty), so no quoting is ever needed. Numbers are written in
//! Rust's shortest round-trip form, so the files are exact and identical between runs.

use std::path::Path;

use super::table1_curve::CheckpointRow;
use super::{Algorithm, ExperimentError};
use crate::rl::Task;

pub const CURVES_HEADER: &str =
    "task,algorithm,seed,iteration,cumulative_cost,theta,test_steps_mean,test_log_steps_mean";
pub const TABLE_HEADER: &str = "task,algorithm,seed,theta,test_steps_mean,ratio";
pub const TABLE1_CURVE_HEADER: &str =
    "task,algorithm,tau,seeds,steps_mean,plain_steps_mean,ratio_mean,ratio_se";

/// One recommendation of one run at one point of the cost grid, scored on the test set.
#[derive(Debug, Clone, PartialEq)]
pub struct CurveRow {
    pub task: Task,
    pub algorithm: Algorithm,
    pub seed: u64,
    /// Runs made when the recommendation was taken.
    pub iteration: usize,
    /// The grid point: Σ τ·r allowed so far.
    pub cumulative_cost: f64,
    /// `None` for the plain agent.
    pub theta: Option<Vec<f64>>,
    pub test_steps_mean: f64,
    pub test_log_steps_mean: f64,
}

/// A run's final recommendation against the plain agent (Table 1).
#[derive(Debug, Clone, PartialEq)]
pub struct TableRow {
    pub task: Task,
    pub algorithm: Algorithm,
    pub seed: u64,
    pub theta: Option<Vec<f64>>,
    pub test_steps_mean: f64,
    /// test_steps_mean / the plain agent's.
    pub ratio: f64,
}

impl CurveRow {
    pub fn order_key(&self) -> (usize, Algorithm, u64, u64) {
        (
            task_index(self.task),
            self.algorithm,
            self.seed,
            self.cumulative_cost.to_bits(),
        )
    }
}

impl TableRow {
    pub fn order_key(&self) -> (usize, Algorithm, u64) {
        (task_index(self.task), self.algorithm, self.seed)
    }
}

fn task_index(task: Task) -> usize {
    Task::ALL
        .iter()
        .position(|&t| t == task)
        .expect("every task is in ALL")
}

pub fn format_theta(theta: Option<&[f64]>) -> String {
    theta
        .map(|t| {
            t.iter()
                .map(|x| x.to_string())
                .collect::<Vec<_>>()
                .join(";")
        })
        .unwrap_or_default()
}

pub fn write_curves(path: &Path, rows: &[CurveRow]) -> Result<(), ExperimentError> {
    write_rows(path, CURVES_HEADER, rows, |r| {
        vec![
            r.task.to_string(),
            r.algorithm.to_string(),
            r.seed.to_string(),
            r.iteration.to_string(),
            r.cumulative_cost.to_string(),
            format_theta(r.theta.as_deref()),
            r.test_steps_mean.to_string(),
            r.test_log_steps_mean.to_string(),
        ]
    })
}

/// Reads back a `curves.csv` written by [`write_curves`] (to redraw its figures).
pub fn read_curves(path: &Path) -> Result<Vec<CurveRow>, ExperimentError> {
    let text = std::fs::read_to_string(path).map_err(|e| ExperimentError::io(path, e))?;
    let bad = |line: usize, what: &str| ExperimentError::Io {
        path: path.to_path_buf(),
        source: std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("line {line}: {what}"),
        ),
    };
    let mut lines = text.lines().enumerate();
    match lines.next() {
        Some((_, h)) if h == CURVES_HEADER => {}
        _ => return Err(bad(1, "not the curves.csv header")),
    }
    let mut rows = Vec::new();
    for (i, line) in lines {
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != 8 {
            return Err(bad(i + 1, "expected 8 fields"));
        }
        let num = |k: usize| f[k].parse::<f64>().map_err(|_| bad(i + 1, "not a number"));
        let int = |k: usize| {
            f[k].parse::<u64>()
                .map_err(|_| bad(i + 1, "not an integer"))
        };
        let theta = if f[5].is_empty() {
            None
        } else {
            Some(
                f[5].split(';')
                    .map(|x| x.parse::<f64>().map_err(|_| bad(i + 1, "bad theta")))
                    .collect::<Result<Vec<f64>, _>>()?,
            )
        };
        rows.push(CurveRow {
            task: f[0].parse().map_err(|_| bad(i + 1, "unknown task"))?,
            algorithm: f[1].parse().map_err(|_| bad(i + 1, "unknown algorithm"))?,
            seed: int(2)?,
            iteration: int(3)? as usize,
            cumulative_cost: num(4)?,
            theta,
            test_steps_mean: num(6)?,
            test_log_steps_mean: num(7)?,
        });
    }
    Ok(rows)
}

pub fn write_table(path: &Path, rows: &[TableRow]) -> Result<(), ExperimentError> {
    write_rows(path, TABLE_HEADER, rows, |r| {
        vec![
            r.task.to_string(),
            r.algorithm.to_string(),
            r.seed.to_string(),
            format_theta(r.theta.as_deref()),
            r.test_steps_mean.to_string(),
            r.ratio.to_string(),
        ]
    })
}

pub fn write_table1_curve(path: &Path, rows: &[CheckpointRow]) -> Result<(), ExperimentError> {
    write_rows(path, TABLE1_CURVE_HEADER, rows, |r| {
        vec![
            r.task.to_string(),
            r.algorithm.to_string(),
            r.tau.to_string(),
            r.seeds.to_string(),
            r.steps_mean.to_string(),
            r.plain_steps_mean.to_string(),
            r.ratio_mean.to_string(),
            r.ratio_se.to_string(),
        ]
    })
}

/// Writes `header` and one line per row, its fields joined by commas.
fn write_rows<R>(
    path: &Path,
    header: &str,
    rows: &[R],
    fields: impl Fn(&R) -> Vec<String>,
) -> Result<(), ExperimentError> {
    let mut text = String::from(header);
    text.push('\n');
    for r in rows {
        text.push_str(&fields(r).join(","));
        text.push('\n');
    }
    std::fs::write(path, text).map_err(|e| ExperimentError::io(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_are_written_under_their_header_and_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("curves.csv");
        let rows = vec![
            CurveRow {
                task: Task::Mc,
                algorithm: Algorithm::Besd,
                seed: 3,
                iteration: 17,
                cumulative_cost: 2.5e6,
                theta: Some(vec![-0.5, 0.1 + 0.2]),
                test_steps_mean: 123.25,
                test_log_steps_mean: 4.8,
            },
            CurveRow {
                theta: None,
                algorithm: Algorithm::Ql,
                ..rows_one()
            },
        ];
        write_curves(&path, &rows).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], CURVES_HEADER);
        assert_eq!(
            lines[1],
            "mc,besd,3,17,2500000,-0.5;0.30000000000000004,123.25,4.8"
        );
        let fields: Vec<&str> = lines[2].split(',').collect();
        assert_eq!(fields.len(), 8);
        assert_eq!((fields[1], fields[5]), ("ql", ""));
        // The shortest round-trip form gives back the exact number.
        let theta: Vec<f64> = lines[1]
            .split(',')
            .nth(5)
            .unwrap()
            .split(';')
            .map(|x| x.parse().unwrap())
            .collect();
        assert_eq!(theta, vec![-0.5, 0.1 + 0.2]);
    }

    fn rows_one() -> CurveRow {
        CurveRow {
            task: Task::Gw10,
            algorithm: Algorithm::Ei,
            seed: 0,
            iteration: 0,
            cumulative_cost: 1.0,
            theta: Some(vec![1.0]),
            test_steps_mean: 2.0,
            test_log_steps_mean: 0.5,
        }
    }

    #[test]
    fn table_has_its_columns() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.csv");
        let row = TableRow {
            task: Task::Key,
            algorithm: Algorithm::Hyperband,
            seed: 1,
            theta: Some(vec![1.0, 2.0, 3.0, 4.5]),
            test_steps_mean: 30.0,
            ratio: 0.25,
        };
        write_table(&path, &[row]).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(
            text,
            format!("{TABLE_HEADER}\nkey,hyperband,1,1;2;3;4.5,30,0.25\n")
        );
        assert!(write_table(&dir.path().join("no/such/dir.csv"), &[]).is_err());
    }
}
