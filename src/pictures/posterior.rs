//! The posterior mean at τ_max over two dimensions as a heat map, with the observed points.

use plotters::prelude::*;

use super::colour::scale;
use super::legend::Legend;
use super::{fail, font, note, render, short, skipped, span, Axis, Root};

#[derive(Debug, Clone, Copy)]
pub struct HeatMap<'a> {
    pub x: &'a Axis,
    pub y: &'a Axis,
    pub nx: usize,
    pub ny: usize,
    /// The mean at each cell, in the order of [`cell_centres`].
    pub mean: &'a [f64],
    /// Observed points, projected on (x, y).
    pub points: &'a [(f64, f64)],
    /// The recommendation, drawn as a cross.
    pub best: Option<(f64, f64)>,
    pub maximize: bool,
}

/// The centres of an `nx` × `ny` grid of equal cells over the box `x` × `y`, with x varying
/// fastest: cell `j·nx + i` is column i (from `x.low`), row j (from `y.low`).
pub fn cell_centres(x: &Axis, y: &Axis, nx: usize, ny: usize) -> Vec<(f64, f64)> {
    let centre =
        |a: &Axis, n: usize, k: usize| a.low + (k as f64 + 0.5) * (a.high - a.low) / n as f64;
    (0..ny)
        .flat_map(|j| (0..nx).map(move |i| (centre(x, nx, i), centre(y, ny, j))))
        .collect()
}

/// The cells coloured on a viridis-like scale whose bright end is the better mean (the
/// largest when maximising, the smallest when minimising), a colour bar beside it, one
/// `<circle>` per drawable point and a cross at `best`.
///
/// Never a panic: a mean whose length is not `nx·ny`, or axes that are not finite with
/// low < high, draw no cells (and say so); a non-finite mean leaves its cell grey; points
/// with a non-finite coordinate are skipped (the legend counts them) and points outside the
/// box are clamped to its edge.
pub fn posterior_svg(h: &HeatMap) -> String {
    render(|root| draw(h, root))
}

const NO_VALUE: RGBColor = RGBColor(225, 225, 225);
const POINT: RGBColor = RGBColor(230, 30, 60);

/// Maps a mean to the scale: bright for better.
struct Shade {
    lo: f64,
    hi: f64,
    maximize: bool,
}

impl Shade {
    fn new(mean: &[f64], maximize: bool) -> Option<Shade> {
        let finite = mean.iter().filter(|m| m.is_finite());
        let lo = finite.clone().copied().fold(f64::INFINITY, f64::min);
        let hi = finite.copied().fold(f64::NEG_INFINITY, f64::max);
        (lo <= hi).then_some(Shade { lo, hi, maximize })
    }

    fn colour(&self, m: f64) -> RGBColor {
        if !m.is_finite() {
            return NO_VALUE;
        }
        let t = if self.hi > self.lo {
            (m - self.lo) / (self.hi - self.lo)
        } else {
            0.5
        };
        scale(if self.maximize { t } else { 1.0 - t })
    }
}

fn draw(h: &HeatMap, root: &Root) -> Result<(), String> {
    let cells =
        h.nx.checked_mul(h.ny)
            .filter(|&n| n > 0 && n == h.mean.len());
    let boxed = h.x.bounds().zip(h.y.bounds());
    let heat = cells.and(boxed).and(Shade::new(h.mean, h.maximize));

    let points: Vec<(f64, f64)> = h
        .points
        .iter()
        .copied()
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .collect();
    let best = h.best.filter(|(x, y)| x.is_finite() && y.is_finite());
    let (x0, x1) =
        h.x.bounds()
            .unwrap_or_else(|| span(points.iter().map(|p| p.0), 0.05));
    let (y0, y1) =
        h.y.bounds()
            .unwrap_or_else(|| span(points.iter().map(|p| p.1), 0.05));

    let (plot, side) = root.split_horizontally(500);
    let mut chart = ChartBuilder::on(&plot)
        .caption("posterior mean at τ_max", (font::FAMILY, 17))
        .margin(10)
        .x_label_area_size(36)
        .y_label_area_size(52)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(fail)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(h.x.name.as_str())
        .y_desc(h.y.name.as_str())
        .x_label_formatter(&|v| h.x.tick(*v))
        .y_label_formatter(&|v| h.y.tick(*v))
        .label_style((font::FAMILY, 12))
        .axis_desc_style((font::FAMILY, 13))
        .draw()
        .map_err(fail)?;

    if let Some(shade) = &heat {
        let (dx, dy) = ((x1 - x0) / h.nx as f64, (y1 - y0) / h.ny as f64);
        let centres = cell_centres(h.x, h.y, h.nx, h.ny);
        chart
            .draw_series(centres.iter().zip(h.mean).map(|(&(cx, cy), &m)| {
                Rectangle::new(
                    [
                        (cx - dx / 2.0, cy - dy / 2.0),
                        (cx + dx / 2.0, cy + dy / 2.0),
                    ],
                    shade.colour(m).filled(),
                )
            }))
            .map_err(fail)?;
    }
    let clamp = |(x, y): (f64, f64)| (x.clamp(x0, x1), y.clamp(y0, y1));
    let radius = if points.len() > 2000 { 2 } else { 3 };
    chart
        .draw_series(
            points
                .iter()
                .map(|&p| Circle::new(clamp(p), radius, POINT.mix(0.85).filled())),
        )
        .map_err(fail)?;
    if let Some(b) = best {
        // A white cross under a black one reads on every colour of the scale.
        chart
            .draw_series([
                Cross::new(clamp(b), 7, WHITE.stroke_width(4)),
                Cross::new(clamp(b), 6, BLACK.stroke_width(2)),
            ])
            .map_err(fail)?;
    }
    let area = chart.plotting_area().get_pixel_range();
    match (&heat, points.is_empty()) {
        (None, true) => note(root, area, "no posterior yet")?,
        (None, false) => note(root, area, "no posterior mean to draw")?,
        _ => {}
    }

    let (bar, rest) = side.split_vertically(270);
    if let Some(shade) = &heat {
        colour_bar(&bar, shade)?;
    }
    let mut legend = Legend::new(&rest);
    legend.swatch(POINT, "observed θ")?;
    if best.is_some() {
        legend.line(BLACK.stroke_width(2), "recommended θ*")?;
    }
    legend.text(&format!("{} observations", h.points.len()))?;
    if let Some(text) = skipped(h.points.len() - points.len(), "points") {
        legend.text(&text)?;
    }
    Ok(())
}

/// The scale from the smallest to the largest mean, bottom to top, bright end labelled.
fn colour_bar(area: &Root, shade: &Shade) -> Result<(), String> {
    const STEPS: usize = 48;
    let (lo, hi) = if shade.hi > shade.lo {
        (shade.lo, shade.hi)
    } else {
        span([shade.lo], 0.0)
    };
    let mut bar = ChartBuilder::on(area)
        .caption(
            if shade.maximize {
                "mean (bright: higher)"
            } else {
                "mean (bright: lower)"
            },
            (font::FAMILY, 11),
        )
        .margin_top(30)
        .margin_bottom(8)
        .margin_right(60)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..1.0, lo..hi)
        .map_err(fail)?;
    bar.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_labels(6)
        .y_label_formatter(&|v| short(*v))
        .label_style((font::FAMILY, 11))
        .draw()
        .map_err(fail)?;
    let step = (hi - lo) / STEPS as f64;
    bar.draw_series((0..STEPS).map(|k| {
        let from = lo + k as f64 * step;
        Rectangle::new(
            [(0.0, from), (1.0, from + step)],
            shade.colour(from + step / 2.0).filled(),
        )
    }))
    .map_err(fail)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pictures::testing::parse;

    fn axis(name: &str, low: f64, high: f64) -> Axis {
        Axis::linear(name, low, high)
    }

    #[test]
    fn centres_are_row_major_with_x_fastest() {
        let (x, y) = (axis("a", 0.0, 3.0), axis("b", 10.0, 20.0));
        let c = cell_centres(&x, &y, 3, 2);
        assert_eq!(
            c,
            vec![
                (0.5, 12.5),
                (1.5, 12.5),
                (2.5, 12.5),
                (0.5, 17.5),
                (1.5, 17.5),
                (2.5, 17.5)
            ]
        );
        assert_eq!(cell_centres(&x, &y, 7, 5).len(), 35);
        assert!(cell_centres(&x, &y, 0, 5).is_empty());
    }

    /// A bowl with its top at the cell nearest (0.7, 0.2).
    fn bowl(centres: &[(f64, f64)]) -> Vec<f64> {
        centres
            .iter()
            .map(|(x, y)| -((x - 0.7).powi(2) + (y - 0.2).powi(2)))
            .collect()
    }

    #[test]
    fn the_better_mean_gets_the_bright_end() {
        let (x, y) = (axis("lr", 0.0, 1.0), axis("gamma", 0.0, 1.0));
        let (nx, ny) = (20, 16);
        let centres = cell_centres(&x, &y, nx, ny);
        let mean = bowl(&centres);
        let top = (0..mean.len())
            .max_by(|&a, &b| mean[a].total_cmp(&mean[b]))
            .unwrap();
        let bottom = (0..mean.len())
            .min_by(|&a, &b| mean[a].total_cmp(&mean[b]))
            .unwrap();
        // One point on the largest mean's cell, one on the smallest's.
        let points = [centres[top], centres[bottom]];
        for maximize in [true, false] {
            let svg = posterior_svg(&HeatMap {
                x: &x,
                y: &y,
                nx,
                ny,
                mean: &mean,
                points: &points,
                best: Some(centres[top]),
                maximize,
            });
            let p = parse(&svg);
            assert_eq!(p.circles.len(), 2);
            let (_, at_top) = p.cell_under(&p.circles[0]);
            let (_, at_bottom) = p.cell_under(&p.circles[1]);
            let (bright, dark) = (scale(1.0), scale(0.0));
            if maximize {
                assert_eq!((at_top.fill, at_bottom.fill), (bright, dark));
            } else {
                assert_eq!((at_top.fill, at_bottom.fill), (dark, bright));
            }
            // y grows upwards: the bowl's top (y ≈ 0.2) is below the far corner (y ≈ 1).
            assert!(centres[bottom].1 > 0.9 && p.circles[0].cy > p.circles[1].cy);
        }
    }

    #[test]
    fn positions_follow_the_axes() {
        let (x, y) = (axis("a", -5.0, 5.0), axis("b", 100.0, 200.0));
        let centres = cell_centres(&x, &y, 4, 4);
        let mean: Vec<f64> = (0..16).map(f64::from).collect();
        let pts: Vec<(f64, f64)> = vec![(-4.0, 110.0), (0.0, 150.0), (4.0, 190.0)];
        let p = parse(&posterior_svg(&HeatMap {
            x: &x,
            y: &y,
            nx: 4,
            ny: 4,
            mean: &mean,
            points: &pts,
            best: None,
            maximize: true,
        }));
        let c = &p.circles;
        assert!(c[0].cx < c[1].cx && c[1].cx < c[2].cx);
        assert!(c[0].cy > c[1].cy && c[1].cy > c[2].cy);
        // Each point sits on the cell whose centre is nearest, coloured by that cell's mean
        // (largest mean = last cell = top right = bright when maximising).
        let (_, last) = p.cell_under(&c[2]);
        assert_eq!(last.fill, scale(1.0));
        assert_eq!(centres.len(), 16);
    }

    #[test]
    fn counts_and_empty_or_bad_maps() {
        let (x, y) = (axis("a", 0.0, 1.0), axis("b", 0.0, 1.0));
        let many: Vec<(f64, f64)> = (0..400)
            .map(|i| ((i % 20) as f64 / 20.0, (i / 20) as f64 / 20.0))
            .collect();
        let map = |nx, ny, mean: &[f64], points: &[(f64, f64)]| {
            parse(&posterior_svg(&HeatMap {
                x: &x,
                y: &y,
                nx,
                ny,
                mean,
                points,
                best: Some((0.5, 0.5)),
                maximize: false,
            }))
        };
        let mean = vec![1.0; 9];
        assert_eq!(map(3, 3, &mean, &[]).circles.len(), 0);
        assert_eq!(map(3, 3, &mean, &many[..1]).circles.len(), 1);
        assert_eq!(map(3, 3, &mean, &many).circles.len(), 400);
        let empty = map(0, 0, &[], &[]);
        assert!(empty.circles.is_empty() && empty.says("no posterior yet"));
        let wrong = map(4, 4, &mean, &many[..3]);
        assert_eq!(wrong.circles.len(), 3);
        assert!(wrong.says("no posterior mean to draw"));
        let bad_points = [(f64::NAN, 0.5), (0.5, f64::INFINITY), (9.0, -9.0)];
        let nan_mean = [f64::NAN, 1.0, 2.0, f64::NEG_INFINITY];
        let p = map(2, 2, &nan_mean, &bad_points);
        assert_eq!(p.circles.len(), 1, "the clamped point");
        assert!(p.says("2 points not drawn"));
        assert!(p.rects.iter().any(|r| r.fill == NO_VALUE));
        let all_nan = map(2, 2, &[f64::NAN; 4], &[]);
        assert!(all_nan.says("no posterior yet"));
        let flat_axis = axis("c", 1.0, 1.0);
        let p = parse(&posterior_svg(&HeatMap {
            x: &flat_axis,
            y: &y,
            nx: 3,
            ny: 3,
            mean: &mean,
            points: &many[..5],
            best: Some((f64::NAN, 0.0)),
            maximize: true,
        }));
        assert_eq!(p.circles.len(), 5);
    }
}
