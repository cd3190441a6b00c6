//! Figure 2 for one task: the mean test-set steps of each algorithm's recommendation against
//! the cumulative cost, with a band of ± 2 standard errors of the mean over seeds, and the
//! plain agent as a dashed level. Written as SVG and as PNG; the PNG's text is drawn with
//! DejaVu Sans embedded in the binary (no system font lookup, no download).

use std::path::Path;

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::csv::CurveRow;
use super::plan::Plan;
use super::table1_curve::mean_se;
use super::{Algorithm, ExperimentError};
use crate::pictures::{font_ready, short};
use crate::rl::Task;

/// Mean and ± 2 standard errors over the seeds at one grid point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Band {
    pub cost: f64,
    pub mean: f64,
    /// Two standard errors of the mean (0 with a single seed).
    pub half_width: f64,
    pub seeds: usize,
}

/// Mean and 2·SE of a sample (SE from the n − 1 sample variance).
pub fn mean_band(values: &[f64]) -> (f64, f64) {
    let (mean, se) = mean_se(values);
    (mean, 2.0 * se)
}

#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    pub task: Task,
    pub budget: f64,
    pub series: Vec<(Algorithm, Vec<Band>)>,
    /// The plain agent's mean steps.
    pub level: Option<f64>,
}

impl Figure {
    /// Aggregates the task's rows: per algorithm and grid point, over the seeds. A grid point
    /// is drawn only when every seed of the algorithm has a recommendation there, so a mean
    /// never mixes different sets of seeds.
    pub fn from_rows(plan: &Plan, rows: &[CurveRow]) -> Figure {
        let rows: Vec<&CurveRow> = rows.iter().filter(|r| r.task == plan.task).collect();
        let mut series = Vec::new();
        let mut level = None;
        for algorithm in Algorithm::ALL {
            let mine: Vec<&&CurveRow> = rows.iter().filter(|r| r.algorithm == algorithm).collect();
            if mine.is_empty() {
                continue;
            }
            if algorithm == Algorithm::Ql {
                level = Some(mine[0].test_steps_mean);
                continue;
            }
            let mut seeds: Vec<u64> = mine.iter().map(|r| r.seed).collect();
            seeds.sort_unstable();
            seeds.dedup();
            let mut bands = Vec::new();
            for cost in plan.cost_grid() {
                let values: Vec<f64> = mine
                    .iter()
                    .filter(|r| r.cumulative_cost == cost)
                    .map(|r| r.test_steps_mean)
                    .collect();
                if values.len() == seeds.len() {
                    let (mean, half_width) = mean_band(&values);
                    bands.push(Band {
                        cost,
                        mean,
                        half_width,
                        seeds: values.len(),
                    });
                }
            }
            series.push((algorithm, bands));
        }
        Figure {
            task: plan.task,
            budget: plan.budget(),
            series,
            level,
        }
    }

    /// Writes the figure as SVG or PNG, by the path's extension.
    pub fn render(&self, path: &Path) -> Result<(), ExperimentError> {
        render(self, path)
    }

    fn y_range(&self) -> (f64, f64) {
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        for b in self.series.iter().flat_map(|s| &s.1) {
            lo = lo.min(b.mean - b.half_width);
            hi = hi.max(b.mean + b.half_width);
        }
        if let Some(l) = self.level {
            lo = lo.min(l);
            hi = hi.max(l);
        }
        if !lo.is_finite() {
            return (0.0, 1.0);
        }
        let pad = ((hi - lo) * 0.08).max(0.5);
        // Head room above the data for the legend.
        ((lo - pad).max(0.0), hi + 4.0 * pad)
    }
}

impl Draw for Figure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let (y0, y1) = self.y_range();
        let x_end = self.budget * 1.02;
        let mut chart = axes(
            root,
            Axes {
                caption: format!(
                    "{}: test-set steps of the recommended subgoals",
                    self.task.name().to_uppercase()
                ),
                x: 0.0..x_end,
                y: y0..y1,
                x_desc: "cumulative cost  Σ τ·r  (training interactions)",
                y_desc: "mean steps to the goal (± 2 s.e.)",
                y_decimals: 0,
            },
        )?;
        for (algorithm, bands) in &self.series {
            if bands.is_empty() {
                continue;
            }
            let points: Vec<(f64, f64, f64)> = bands
                .iter()
                .map(|b| (b.cost, b.mean, b.half_width))
                .collect();
            let color = colour(*algorithm);
            band(&mut chart, &points, color, label(*algorithm))?;
            chart
                .draw_series(
                    bands
                        .iter()
                        .map(|b| Circle::new((b.cost, b.mean), 3, color.filled())),
                )
                .map_err(|e| e.to_string())?;
        }
        if let Some(level) = self.level {
            let algorithm = Algorithm::Ql;
            dashed_level(
                &mut chart,
                level,
                x_end,
                colour(algorithm),
                label(algorithm),
            )?;
        }
        legend(&mut chart)
    }
}

/// The frame every experiment figure shares: white, captioned, linear axes with their labels.
pub struct Axes {
    pub caption: String,
    pub x: std::ops::Range<f64>,
    pub y: std::ops::Range<f64>,
    pub x_desc: &'static str,
    pub y_desc: &'static str,
    pub y_decimals: usize,
}

pub type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

pub fn axes<'a, DB: DrawingBackend>(
    root: &'a DrawingArea<DB, Shift>,
    spec: Axes,
) -> Result<Chart<'a, DB>, String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let mut chart = ChartBuilder::on(root)
        .caption(spec.caption, ("sans-serif", 22))
        .margin(16)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d(spec.x, spec.y)
        .map_err(|e| e.to_string())?;
    let decimals = spec.y_decimals;
    chart
        .configure_mesh()
        .x_desc(spec.x_desc)
        .y_desc(spec.y_desc)
        .x_label_formatter(&|x| short(*x))
        .y_label_formatter(&|y| format!("{y:.decimals$}"))
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(|e| e.to_string())?;
    Ok(chart)
}

/// A mean line with a shaded band of ± half-width around it, labelled for the legend.
pub fn band<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    points: &[(f64, f64, f64)],
    color: RGBColor,
    name: &str,
) -> Result<(), String> {
    let mut outline: Vec<(f64, f64)> = points.iter().map(|&(x, m, h)| (x, m + h)).collect();
    outline.extend(points.iter().rev().map(|&(x, m, h)| (x, m - h)));
    chart
        .draw_series(std::iter::once(Polygon::new(outline, color.mix(0.15))))
        .map_err(|e| e.to_string())?;
    chart
        .draw_series(LineSeries::new(
            points.iter().map(|&(x, m, _)| (x, m)),
            color.stroke_width(2),
        ))
        .map_err(|e| e.to_string())?
        .label(name)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
    Ok(())
}

/// A dashed horizontal reference level across the whole x range, labelled for the legend.
pub fn dashed_level<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    level: f64,
    x_end: f64,
    color: RGBColor,
    name: &str,
) -> Result<(), String> {
    chart
        .draw_series(DashedLineSeries::new(
            [(0.0, level), (x_end, level)],
            8,
            6,
            color.stroke_width(2),
        ))
        .map_err(|e| e.to_string())?
        .label(name)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
    Ok(())
}

/// The legend box, top right, over the data's head room.
pub fn legend<'a, DB: DrawingBackend + 'a>(chart: &mut Chart<'a, DB>) -> Result<(), String> {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font(("sans-serif", 15))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .draw()
        .map_err(|e| e.to_string())
}

/// A figure that draws itself on any plotters backend.
pub trait Draw {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>;
}

/// Writes `figure` as SVG or PNG, by the path's extension.
pub fn render(figure: &impl Draw, path: &Path) -> Result<(), ExperimentError> {
    let fail = |message: String| ExperimentError::Plot {
        path: path.to_path_buf(),
        message,
    };
    font_ready().map_err(fail)?;
    const SIZE: (u32, u32) = (900, 560);
    match path.extension().and_then(|e| e.to_str()) {
        Some("svg") => {
            let root = SVGBackend::new(path, SIZE).into_drawing_area();
            figure.draw(&root).map_err(fail)?;
            root.present().map_err(|e| fail(e.to_string()))
        }
        Some("png") => {
            let root = BitMapBackend::new(path, SIZE).into_drawing_area();
            figure.draw(&root).map_err(fail)?;
            root.present().map_err(|e| fail(e.to_string()))
        }
        _ => Err(fail("the file must end in .svg or .png".into())),
    }
}

pub fn label(a: Algorithm) -> &'static str {
    match a {
        Algorithm::Besd => "BESD",
        Algorithm::Ei => "EI",
        Algorithm::Lcb => "LCB",
        Algorithm::Hyperband => "Hyperband",
        Algorithm::Ql => "QL (no subgoals)",
    }
}

pub fn colour(a: Algorithm) -> RGBColor {
    match a {
        Algorithm::Besd => RGBColor(214, 39, 40),
        Algorithm::Ei => RGBColor(31, 119, 180),
        Algorithm::Lcb => RGBColor(44, 160, 44),
        Algorithm::Hyperband => RGBColor(255, 127, 14),
        Algorithm::Ql => RGBColor(60, 60, 60),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bands_are_mean_and_two_standard_errors() {
        // Sample variance of 1..4 is 5/3; SE = sqrt(5/3 / 4).
        let (m, h) = mean_band(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(m, 2.5);
        assert!((h - 2.0 * (5.0f64 / 12.0).sqrt()).abs() < 1e-12);
        assert_eq!(mean_band(&[7.0]), (7.0, 0.0));
    }

    fn row(algorithm: Algorithm, seed: u64, cost: f64, steps: f64) -> CurveRow {
        CurveRow {
            task: Task::Gw10,
            algorithm,
            seed,
            iteration: 0,
            cumulative_cost: cost,
            theta: None,
            test_steps_mean: steps,
            test_log_steps_mean: steps.ln(),
        }
    }

    fn sample(plan: &Plan) -> Vec<CurveRow> {
        let g = plan.cost_grid();
        let mut rows = vec![
            // Hyperband has all seeds from the first point, BESD only from the third.
            row(Algorithm::Hyperband, 0, g[0], 100.0),
            row(Algorithm::Hyperband, 1, g[0], 120.0),
            row(Algorithm::Besd, 0, g[1], 90.0),
        ];
        for (i, &c) in g.iter().enumerate().skip(2) {
            for seed in 0..2 {
                rows.push(row(Algorithm::Besd, seed, c, 80.0 - i as f64 + seed as f64));
                rows.push(row(Algorithm::Hyperband, seed, c, 95.0 - seed as f64));
            }
            rows.push(row(Algorithm::Ql, 0, c, 110.0));
        }
        rows
    }

    #[test]
    fn figures_average_only_complete_grid_points() {
        let plan = Plan::new(Task::Gw10, true);
        let fig = Figure::from_rows(&plan, &sample(&plan));
        assert_eq!(fig.level, Some(110.0));
        let besd = &fig
            .series
            .iter()
            .find(|s| s.0 == Algorithm::Besd)
            .unwrap()
            .1;
        let hb = &fig
            .series
            .iter()
            .find(|s| s.0 == Algorithm::Hyperband)
            .unwrap()
            .1;
        assert_eq!(besd.len(), plan.grid_points - 2);
        assert_eq!(hb.len(), plan.grid_points - 1);
        assert_eq!(hb[0].mean, 110.0);
        assert_eq!(besd[0].seeds, 2);
        assert!((besd[0].mean - 78.5).abs() < 1e-12);
    }

    #[test]
    fn renders_svg_and_png_with_text() {
        let dir = tempfile::tempdir().unwrap();
        let plan = Plan::new(Task::Gw10, true);
        let fig = Figure::from_rows(&plan, &sample(&plan));
        let svg = dir.path().join("gw10.svg");
        fig.render(&svg).unwrap();
        let text = std::fs::read_to_string(&svg).unwrap();
        assert!(text.starts_with("<svg"));
        for label in ["BESD", "Hyperband", "QL (no subgoals)", "cumulative cost"] {
            assert!(text.contains(label), "{label}");
        }
        let png = dir.path().join("gw10.png");
        fig.render(&png).unwrap();
        let bytes = std::fs::read(&png).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        assert!(fig.render(&dir.path().join("gw10.jpg")).is_err());
    }
}
