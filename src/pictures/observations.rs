//! Observations against cumulative cost, coloured by budget, with the recommendation's
//! predicted mean over time.

use plotters::prelude::*;

use super::colour::category;
use super::legend::Legend;
use super::{fail, font, note, render, short, skipped, span, Root};

/// One observation: the cumulative cost when it came in, its value, and its budget.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObservationDot {
    pub cost: f64,
    pub y: f64,
    /// Index into [`ObservationsChart::budgets`].
    pub budget: usize,
}

/// What the model predicted for its recommendation, from the cumulative cost `cost` on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeliefPoint {
    pub cost: f64,
    pub mean: f64,
    pub std: Option<f64>,
}

#[derive(Debug, Clone, Copy)]
pub struct ObservationsChart<'a> {
    pub budgets: &'a [u64],
    /// Oldest first: later dots are drawn on top.
    pub dots: &'a [ObservationDot],
    pub belief: &'a [BeliefPoint],
    pub maximize: bool,
}

/// One `<circle>` per drawable dot, coloured by its budget; y grows upwards whether the
/// study maximises or minimises (the axis title says which way is better). The belief is a
/// step line, each prediction holding until the next one (the last until the latest cost),
/// with a band of ± 2 std where the std is known.
///
/// Skipped, never a panic: dots with a non-finite cost or y, or a budget index outside
/// `budgets` (the legend counts them); belief points with a non-finite cost or mean. A
/// non-finite or negative std draws that step without a band.
pub fn observations_svg(chart: &ObservationsChart) -> String {
    render(|root| draw(chart, root))
}

fn draw(c: &ObservationsChart, root: &Root) -> Result<(), String> {
    let dots: Vec<&ObservationDot> = c
        .dots
        .iter()
        .filter(|d| d.cost.is_finite() && d.y.is_finite() && d.budget < c.budgets.len())
        .collect();
    let mut belief: Vec<&BeliefPoint> = c
        .belief
        .iter()
        .filter(|b| b.cost.is_finite() && b.mean.is_finite())
        .collect();
    belief.sort_by(|a, b| a.cost.total_cmp(&b.cost));
    let half_band = |b: &BeliefPoint| {
        b.std
            .filter(|s| s.is_finite() && *s >= 0.0)
            .map(|s| 2.0 * s)
    };

    let costs = dots
        .iter()
        .map(|d| d.cost)
        .chain(belief.iter().map(|b| b.cost));
    // Costs are cumulative, so the axis starts at 0 unless a cost says otherwise.
    let (x0, x1) = match costs.clone().next() {
        Some(_) => span(costs.clone().chain([0.0]), 0.03),
        None => (0.0, 1.0),
    };
    let now = costs.fold(f64::NEG_INFINITY, f64::max);
    let ys = dots.iter().map(|d| d.y).chain(belief.iter().flat_map(|b| {
        let h = half_band(b).unwrap_or(0.0);
        [b.mean - h, b.mean + h]
    }));
    let (y0, y1) = span(ys, 0.06);

    let (plot, side) = root.split_horizontally(490);
    let mut chart = ChartBuilder::on(&plot)
        .caption("observations against cumulative cost", (font::FAMILY, 17))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(56)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(fail)?;
    chart
        .configure_mesh()
        .x_desc("cumulative cost Σ τ")
        .y_desc(if c.maximize {
            "observed y (higher is better)"
        } else {
            "observed y (lower is better)"
        })
        .x_label_formatter(&|x| short(*x))
        .y_label_formatter(&|y| short(*y))
        .x_labels(6)
        .label_style((font::FAMILY, 12))
        .axis_desc_style((font::FAMILY, 13))
        .light_line_style(WHITE.mix(0.0))
        .bold_line_style(BLACK.mix(0.08))
        .draw()
        .map_err(fail)?;

    // The spans clamp huge values, so a point beyond them is drawn at the edge: plotters'
    // pixel arithmetic overflows on coordinates far outside its range.
    let inside = |(x, y): (f64, f64)| (x.clamp(x0, x1), y.clamp(y0, y1));
    let ink = RGBColor(30, 30, 30);
    // Each run of steps with a known std gets one band polygon.
    let steps: Vec<(f64, f64, &BeliefPoint)> = belief
        .iter()
        .enumerate()
        .map(|(i, b)| (b.cost, belief.get(i + 1).map_or(now, |n| n.cost), *b))
        .collect();
    for run in steps.split(|(_, _, b)| half_band(b).is_none()) {
        if run.is_empty() {
            continue;
        }
        let mut outline = Vec::with_capacity(4 * run.len());
        for &(from, to, b) in run {
            let top = b.mean + half_band(b).unwrap_or(0.0);
            outline.extend([inside((from, top)), inside((to, top))]);
        }
        for &(from, to, b) in run.iter().rev() {
            let bottom = b.mean - half_band(b).unwrap_or(0.0);
            outline.extend([inside((to, bottom)), inside((from, bottom))]);
        }
        chart
            .draw_series(std::iter::once(Polygon::new(outline, ink.mix(0.12))))
            .map_err(fail)?;
    }
    if !steps.is_empty() {
        let line = steps
            .iter()
            .flat_map(|&(from, to, b)| [inside((from, b.mean)), inside((to, b.mean))]);
        chart
            .draw_series(LineSeries::new(line, ink.stroke_width(2)))
            .map_err(fail)?;
    }

    let radius = if dots.len() > 2000 { 2 } else { 3 };
    chart
        .draw_series(dots.iter().map(|d| {
            Circle::new(
                inside((d.cost, d.y)),
                radius,
                category(d.budget).mix(0.75).filled(),
            )
        }))
        .map_err(fail)?;
    if dots.is_empty() {
        note(
            root,
            chart.plotting_area().get_pixel_range(),
            "no observations yet",
        )?;
    }

    let mut legend = Legend::new(&side);
    legend.heading("budget τ")?;
    for (i, b) in c.budgets.iter().enumerate() {
        legend.swatch(category(i), &format!("τ = {b}"))?;
    }
    legend.heading("recommendation")?;
    legend.line(ink.stroke_width(2), "predicted mean")?;
    legend.swatch(RGBColor(225, 225, 225), "± 2 std")?;
    if let Some(text) = skipped(c.dots.len() - dots.len(), "observations") {
        legend.heading(&text)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pictures::testing::{parse, Dot};

    const BUDGETS: [u64; 3] = [200, 600, 1000];

    #[test]
    fn values_beyond_the_clamped_span_are_drawn_at_its_edge() {
        // Found by the property test: a y past ±1e300 used to overflow plotters' pixels.
        for y in [-1.957_717_915_441_675_7e307, f64::MAX, -f64::MAX] {
            let dot = ObservationDot {
                cost: 0.0,
                y,
                budget: 0,
            };
            let belief = BeliefPoint {
                cost: 0.0,
                mean: y,
                std: Some(f64::MAX),
            };
            let p = parse(&svg(&[dot], &[belief], false));
            assert_eq!(p.circles.len(), 1, "{y}");
        }
    }

    fn svg(dots: &[ObservationDot], belief: &[BeliefPoint], maximize: bool) -> String {
        observations_svg(&ObservationsChart {
            budgets: &BUDGETS,
            dots,
            belief,
            maximize,
        })
    }

    fn dot(cost: f64, y: f64, budget: usize) -> ObservationDot {
        ObservationDot { cost, y, budget }
    }

    #[test]
    fn empty_is_a_picture_with_a_note() {
        let p = parse(&svg(&[], &[], true));
        assert!(p.circles.is_empty());
        assert!(p.says("no observations yet"));
        assert!(p.says("cumulative cost"));
    }

    #[test]
    fn one_circle_per_dot_and_none_for_the_belief() {
        let belief = [
            BeliefPoint {
                cost: 0.0,
                mean: 1.0,
                std: Some(0.5),
            },
            BeliefPoint {
                cost: 400.0,
                mean: 2.0,
                std: None,
            },
            BeliefPoint {
                cost: 900.0,
                mean: 1.5,
                std: Some(0.1),
            },
        ];
        let one = parse(&svg(&[dot(200.0, 3.0, 0)], &belief, true));
        assert_eq!(one.circles.len(), 1);
        assert!(!one.says("no observations yet"));
        let many: Vec<_> = (0..500)
            .map(|i| dot(200.0 * i as f64, (i as f64).sin(), i % 3))
            .collect();
        let p = parse(&svg(&many, &belief, false));
        assert_eq!(p.circles.len(), 500);
        // Colour follows the budget: one hue per budget, three budgets.
        let mut fills: Vec<_> = p.circles.iter().map(|c| c.fill).collect();
        fills.sort_by_key(|c| (c.0, c.1, c.2));
        fills.dedup();
        assert_eq!(fills.len(), 3);
        assert!(p.says("τ = 1000") && p.says("lower is better"));
    }

    #[test]
    fn positions_follow_the_data() {
        // Costs and ys both increasing: cx must increase and, y growing upwards in SVG's
        // downward pixel rows, cy must decrease; the same for minimising studies.
        let dots: Vec<_> = (0..20)
            .map(|i| dot(100.0 * i as f64, 5.0 + 3.0 * i as f64, 0))
            .collect();
        for maximize in [true, false] {
            let p = parse(&svg(&dots, &[], maximize));
            let c: &[Dot] = &p.circles;
            assert_eq!(c.len(), 20);
            for w in c.windows(2) {
                assert!(w[1].cx > w[0].cx, "{w:?}");
                assert!(w[1].cy < w[0].cy, "{w:?}");
            }
            // Cost 0 sits left of cost 1900 by most of the plot's width.
            assert!(c[19].cx - c[0].cx > 300.0);
        }
    }

    #[test]
    fn bad_numbers_are_skipped_and_counted() {
        let dots = [
            dot(1.0, 2.0, 0),
            dot(f64::NAN, 2.0, 0),
            dot(1.0, f64::INFINITY, 1),
            dot(3.0, 2.0, 7),
            dot(5.0, -1.0, 2),
        ];
        let belief = [
            BeliefPoint {
                cost: f64::NAN,
                mean: 1.0,
                std: None,
            },
            BeliefPoint {
                cost: 1.0,
                mean: f64::NEG_INFINITY,
                std: Some(1.0),
            },
            BeliefPoint {
                cost: 2.0,
                mean: 1.0,
                std: Some(f64::NAN),
            },
            BeliefPoint {
                cost: 3.0,
                mean: 1.0,
                std: Some(-2.0),
            },
        ];
        let p = parse(&svg(&dots, &belief, true));
        assert_eq!(p.circles.len(), 2);
        assert!(p.says("3 observations not drawn"));
        // All-bad input still draws axes.
        let p = parse(&svg(&dots[1..3], &belief[..2], true));
        assert!(p.circles.is_empty() && p.says("no observations yet"));
    }
}
