//! Table 1's learning curves for one task: the ratio of each algorithm's final recommendation
//! to the plain agent against training interactions, mean ± 1 standard error over seeds, the
//! plain agent's level 1 dashed, and the paper's column (BESD) as black crosses.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::plot::{axes, band, colour, dashed_level, label, legend, Axes, Draw};
use super::table1_curve::{paper_column, CheckpointRow};
use crate::rl::Task;

#[derive(Debug, Clone, PartialEq)]
pub struct Table1Figure {
    pub task: Task,
    /// The task's rows, in checkpoint order per algorithm.
    pub rows: Vec<CheckpointRow>,
}

impl Table1Figure {
    pub fn new(task: Task, rows: &[CheckpointRow]) -> Self {
        Table1Figure {
            task,
            rows: rows.iter().filter(|r| r.task == task).cloned().collect(),
        }
    }

    fn y_range(&self) -> (f64, f64) {
        let mut hi: f64 = 1.0;
        let mut lo: f64 = 1.0;
        for r in &self.rows {
            hi = hi.max(r.ratio_mean + r.ratio_se);
            lo = lo.min(r.ratio_mean - r.ratio_se);
        }
        for p in paper_column(self.task).into_iter().flatten() {
            hi = hi.max(p);
            lo = lo.min(p);
        }
        let pad = (hi - lo) * 0.08 + 0.02;
        ((lo - pad).max(0.0), hi + 4.0 * pad)
    }
}

impl Draw for Table1Figure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let tau_max = self.task.tau_max() as f64;
        let (y0, y1) = self.y_range();
        let x_end = tau_max * 1.03;
        let mut chart = axes(
            root,
            Axes {
                caption: format!(
                    "{}: Table 1, final recommendation / no subgoals",
                    self.task.name().to_uppercase()
                ),
                x: 0.0..x_end,
                y: y0..y1,
                x_desc: "training interactions of the evaluated agent",
                y_desc: "ratio of mean test-set steps (± 1 s.e.)",
                y_decimals: 2,
            },
        )?;
        let mut algorithms: Vec<_> = self.rows.iter().map(|r| r.algorithm).collect();
        algorithms.dedup();
        for algorithm in algorithms {
            let points: Vec<(f64, f64, f64)> = self
                .rows
                .iter()
                .filter(|r| r.algorithm == algorithm)
                .map(|r| (r.tau as f64, r.ratio_mean, r.ratio_se))
                .collect();
            band(&mut chart, &points, colour(algorithm), label(algorithm))?;
        }
        let grey = RGBColor(60, 60, 60);
        dashed_level(&mut chart, 1.0, x_end, grey, "QL (no subgoals) = 1")?;
        if let Some(paper) = paper_column(self.task) {
            let step = tau_max / paper.len() as f64;
            chart
                .draw_series(paper.iter().enumerate().map(|(k, &p)| {
                    Cross::new((step * (k + 1) as f64, p), 5, BLACK.stroke_width(2))
                }))
                .map_err(|e| e.to_string())?
                .label("paper, BESD (Table 1)")
                .legend(|(x, y)| Cross::new((x + 10, y), 5, BLACK.stroke_width(2)));
        }
        legend(&mut chart)
    }
}
