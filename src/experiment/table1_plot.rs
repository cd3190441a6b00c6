//! Table 1's learning curves for one task: the ratio of each algorithm's final recommendation
//! to the plain agent against training interactions, mean ± 1 standard error over seeds, the
//! plain agent's level 1 dashed, and the paper's column (BESD) as black crosses.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::plot::{colour, label, Draw};
use super::table1_curve::{paper_column, CheckpointRow};
use crate::pictures::short;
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
        let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        root.fill(&WHITE).map_err(err)?;
        let tau_max = self.task.tau_max() as f64;
        let (y0, y1) = self.y_range();
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!(
                    "{}: Table 1, final recommendation / no subgoals",
                    self.task.name().to_uppercase()
                ),
                ("sans-serif", 22),
            )
            .margin(16)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..tau_max * 1.03, y0..y1)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("training interactions of the evaluated agent")
            .y_desc("ratio of mean test-set steps (± 1 s.e.)")
            .x_label_formatter(&|x| short(*x))
            .y_label_formatter(&|y| format!("{y:.2}"))
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .light_line_style(WHITE.mix(0.0))
            .draw()
            .map_err(err)?;
        let mut algorithms: Vec<_> = self.rows.iter().map(|r| r.algorithm).collect();
        algorithms.dedup();
        for algorithm in algorithms {
            let color = colour(algorithm);
            let mine: Vec<&CheckpointRow> = self
                .rows
                .iter()
                .filter(|r| r.algorithm == algorithm)
                .collect();
            let mut outline: Vec<(f64, f64)> = mine
                .iter()
                .map(|r| (r.tau as f64, r.ratio_mean + r.ratio_se))
                .collect();
            outline.extend(
                mine.iter()
                    .rev()
                    .map(|r| (r.tau as f64, r.ratio_mean - r.ratio_se)),
            );
            chart
                .draw_series(std::iter::once(Polygon::new(outline, color.mix(0.15))))
                .map_err(err)?;
            chart
                .draw_series(LineSeries::new(
                    mine.iter().map(|r| (r.tau as f64, r.ratio_mean)),
                    color.stroke_width(2),
                ))
                .map_err(err)?
                .label(label(algorithm))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
        }
        let grey = RGBColor(60, 60, 60);
        chart
            .draw_series(DashedLineSeries::new(
                [(0.0, 1.0), (tau_max * 1.03, 1.0)],
                8,
                6,
                grey.stroke_width(2),
            ))
            .map_err(err)?
            .label("QL (no subgoals) = 1")
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], grey.stroke_width(2))
            });
        if let Some(paper) = paper_column(self.task) {
            let step = tau_max / paper.len() as f64;
            chart
                .draw_series(paper.iter().enumerate().map(|(k, &p)| {
                    Cross::new((step * (k + 1) as f64, p), 5, BLACK.stroke_width(2))
                }))
                .map_err(err)?
                .label("paper, BESD (Table 1)")
                .legend(|(x, y)| Cross::new((x + 10, y), 5, BLACK.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font(("sans-serif", 15))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.4))
            .draw()
            .map_err(err)?;
        Ok(())
    }
}
