//! The recommendation path in θ space, like the paper's Figure 1: where the recommended
//! subgoals sat over the iterations, light (oldest) to dark (newest), over the task's map.

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::colour::{age, category, ramp};
use super::legend::Legend;
use super::{fail, font, note, render, short, skipped, span, Axis, Root};
use crate::rl::gridworld::{GridMap, DOOR, GOAL, KEY, START, WALL};
use crate::rl::Task;

#[derive(Debug, Clone, Copy)]
pub struct PathChart<'a> {
    /// θ of each recommendation, oldest first.
    pub path: &'a [Vec<f64>],
    pub space: &'a [Axis],
    pub task: Option<Task>,
    /// The dimensions to draw when `task` is None.
    pub x: usize,
    pub y: usize,
}

/// One `<circle>` per subgoal per drawable recommendation: two on the tasks (θ = (row1, col1,
/// row2, col2) on the grids, drawn column across and row 0 at the top, over the cells shaded
/// by the share of the task's maps that give them each code; θ = (x1, x2) on mountain car,
/// drawn on the hill), one per recommendation over dims (x, y) of `space` otherwise. Each
/// subgoal has its own hue, light for the oldest recommendation and dark for the newest; a
/// recommendation's shade follows its place in `path`.
///
/// Never a panic: a recommendation too short for the coordinates drawn, or with a
/// non-finite one, is skipped (the legend counts it); coordinates outside the drawn area are
/// clamped to its edge; dims (x, y) outside `space` draw no points and say so.
pub fn path_svg(chart: &PathChart) -> String {
    render(|root| match chart.task {
        Some(Task::Mc) => draw_hill(chart.path, root),
        Some(task) => draw_grid(task, chart.path, root),
        None => draw_plain(chart, root),
    })
}

const PLOT_WIDTH: u32 = 430;

/// The coordinates to draw from each θ, keeping its index (for its shade).
fn drawable<'p, const N: usize>(
    path: &'p [Vec<f64>],
    dims: [usize; N],
) -> impl Iterator<Item = (usize, [f64; N])> + 'p {
    path.iter().enumerate().filter_map(move |(i, theta)| {
        let mut v = [0.0; N];
        for (slot, &d) in v.iter_mut().zip(&dims) {
            *slot = *theta.get(d)?;
        }
        v.iter().all(|c| c.is_finite()).then_some((i, v))
    })
}

type Plane<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// One circle per hue for each drawn recommendation (`drawn` from a path of `len`), at
/// `at(coordinates, hue's index)`, light for the oldest and dark for the newest.
fn draw_points<const N: usize, const K: usize>(
    chart: &mut Plane,
    len: usize,
    drawn: &[(usize, [f64; N])],
    hues: [RGBColor; K],
    at: impl Fn(&[f64; N], usize) -> (f64, f64),
) -> Result<(), String> {
    let radius = if drawn.len() > 1000 { 3 } else { 5 };
    let at = &at;
    let circles = drawn.iter().flat_map(|(i, v)| {
        (0..K).map(move |k| Circle::new(at(v, k), radius, ramp(hues[k], age(*i, len)).filled()))
    });
    chart.draw_series(circles).map_err(fail)?;
    Ok(())
}

/// The shared legend: one light-to-dark ramp per hue drawn, and the counts.
fn path_legend(
    legend: &mut Legend,
    hues: &[(RGBColor, &str)],
    path: &[Vec<f64>],
    drawn: usize,
) -> Result<(), String> {
    legend.heading("recommendations")?;
    for &(hue, text) in hues {
        let shades: Vec<RGBColor> = (0..5).map(|k| ramp(hue, age(k, 5))).collect();
        legend.ramp(&shades, text)?;
    }
    legend.text("oldest light, newest dark")?;
    legend.text(&format!("{} recommendations", path.len()))?;
    if let Some(text) = skipped(path.len() - drawn, "recommendations") {
        legend.text(&text)?;
    }
    Ok(())
}

/// A cell's colour: the mean over the maps of each map's colour for it.
fn cell_colour(maps: &[GridMap], row: usize, col: usize) -> RGBColor {
    let mut sum = [0.0; 3];
    for m in maps {
        let RGBColor(r, g, b) = code_colour(m.at(row, col));
        for (s, v) in sum.iter_mut().zip([r, g, b]) {
            *s += f64::from(v);
        }
    }
    let n = maps.len() as f64;
    let c = |s: f64| (s / n).round() as u8;
    RGBColor(c(sum[0]), c(sum[1]), c(sum[2]))
}

fn code_colour(code: u8) -> RGBColor {
    match code {
        WALL => RGBColor(70, 70, 70),
        START => RGBColor(170, 220, 170),
        GOAL => RGBColor(245, 185, 185),
        KEY => RGBColor(240, 215, 110),
        DOOR => RGBColor(200, 165, 125),
        _ => WHITE,
    }
}

fn code_letter(code: u8) -> Option<&'static str> {
    match code {
        START => Some("S"),
        GOAL => Some("G"),
        KEY => Some("K"),
        DOOR => Some("D"),
        _ => None,
    }
}

fn draw_grid(task: Task, path: &[Vec<f64>], root: &Root) -> Result<(), String> {
    let maps = (0..task.map_count())
        .map(|i| task.map(i))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| e.to_string())?;
    let Some(first) = maps.first() else {
        return Err(format!("{task} has no maps"));
    };
    let (rows, cols) = (first.rows, first.cols);
    let (right, bottom) = (cols as f64 - 0.5, rows as f64 - 0.5);

    let (plot, side) = root.split_horizontally(PLOT_WIDTH);
    let mut chart = ChartBuilder::on(&plot)
        .caption(
            format!("{}: recommended subgoals", task.name().to_uppercase()),
            (font::FAMILY, 17),
        )
        .margin(10)
        .x_label_area_size(36)
        .y_label_area_size(40)
        // Row 0 at the top: the row axis runs from the bottom edge up to -0.5.
        .build_cartesian_2d(-0.5..right, bottom..-0.5)
        .map_err(fail)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("column")
        .y_desc("row")
        .x_labels(cols.min(10))
        .y_labels(rows.min(10))
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| format!("{v:.0}"))
        .label_style((font::FAMILY, 12))
        .axis_desc_style((font::FAMILY, 13))
        .draw()
        .map_err(fail)?;

    // One rect per cell, row-major from (0, 0): the tests read the map back in this order.
    let cells = (0..rows).flat_map(|r| (0..cols).map(move |c| (r, c)));
    chart
        .draw_series(cells.clone().map(|(r, c)| {
            let (x, y) = (c as f64, r as f64);
            Rectangle::new(
                [(x - 0.5, y - 0.5), (x + 0.5, y + 0.5)],
                cell_colour(&maps, r, c).filled(),
            )
        }))
        .map_err(fail)?;
    let grid = RGBColor(200, 200, 200).stroke_width(1);
    let verticals = (0..=cols).map(|c| vec![(c as f64 - 0.5, -0.5), (c as f64 - 0.5, bottom)]);
    let horizontals = (0..=rows).map(|r| vec![(-0.5, r as f64 - 0.5), (right, r as f64 - 0.5)]);
    chart
        .draw_series(
            verticals
                .chain(horizontals)
                .map(|l| PathElement::new(l, grid)),
        )
        .map_err(fail)?;
    let (px, _) = chart.plotting_area().get_pixel_range();
    let cell_px = (px.end - px.start) as f64 / cols as f64;
    let letter = (font::FAMILY, (cell_px * 0.45).max(7.0))
        .into_font()
        .color(&RGBColor(60, 60, 60))
        .pos(Pos::new(HPos::Center, VPos::Center));
    chart
        .draw_series(cells.filter_map(|(r, c)| {
            let code = [START, GOAL, KEY, DOOR]
                .into_iter()
                .find(|&code| maps.iter().any(|m| m.at(r, c) == code))?;
            let text = code_letter(code)?;
            Some(Text::new(text, (c as f64, r as f64), letter.clone()))
        }))
        .map_err(fail)?;

    let hues = [category(0), category(1)];
    let drawn: Vec<(usize, [f64; 4])> = drawable(path, [0, 1, 2, 3]).collect();
    draw_points(&mut chart, path.len(), &drawn, hues, |theta, s| {
        let row = theta[2 * s].clamp(-0.5, bottom);
        let col = theta[2 * s + 1].clamp(-0.5, right);
        (col, row)
    })?;
    if path.is_empty() {
        note(
            root,
            chart.plotting_area().get_pixel_range(),
            "no recommendation yet",
        )?;
    }

    let mut legend = Legend::new(&side);
    path_legend(
        &mut legend,
        &[
            (hues[0], "subgoal 1 (row1, col1)"),
            (hues[1], "subgoal 2 (row2, col2)"),
        ],
        path,
        drawn.len(),
    )?;
    legend.heading(&format!("map ({} environments)", maps.len()))?;
    legend.swatch(code_colour(WALL), "wall (shade: share of maps)")?;
    for code in [START, GOAL, KEY, DOOR] {
        if maps.iter().any(|m| m.cells.contains(&code)) {
            let name = match code {
                START => "start (S)",
                GOAL => "goal (G)",
                KEY => "key (K)",
                _ => "door (D)",
            };
            legend.swatch(code_colour(code), name)?;
        }
    }
    Ok(())
}

/// Mountain car's hill: height sin 3x over the track, the goal beyond x = 0.5.
fn draw_hill(path: &[Vec<f64>], root: &Root) -> Result<(), String> {
    use crate::rl::mountain_car::X_GOAL;
    const LEFT: f64 = -1.2;
    const RIGHT: f64 = 0.6;
    let height = |x: f64| (3.0 * x).sin();

    let (plot, side) = root.split_horizontally(PLOT_WIDTH);
    let mut chart = ChartBuilder::on(&plot)
        .caption("MC: recommended subgoals on the hill", (font::FAMILY, 17))
        .margin(10)
        .x_label_area_size(36)
        .y_label_area_size(40)
        .build_cartesian_2d(LEFT - 0.05..RIGHT + 0.05, -1.3..1.3)
        .map_err(fail)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("position x")
        .y_desc("height sin 3x")
        .x_label_formatter(&|v| short(*v))
        .y_label_formatter(&|v| short(*v))
        .label_style((font::FAMILY, 12))
        .axis_desc_style((font::FAMILY, 13))
        .draw()
        .map_err(fail)?;
    let goal = RGBColor(200, 235, 200);
    chart
        .draw_series(std::iter::once(Rectangle::new(
            [(X_GOAL, -1.3), (RIGHT, 1.3)],
            goal.filled(),
        )))
        .map_err(fail)?;
    let track = (0..=180).map(|k| LEFT + (RIGHT - LEFT) * k as f64 / 180.0);
    chart
        .draw_series(LineSeries::new(
            track.map(|x| (x, height(x))),
            RGBColor(90, 90, 90).stroke_width(2),
        ))
        .map_err(fail)?;

    let hues = [category(0), category(1)];
    let drawn: Vec<(usize, [f64; 2])> = drawable(path, [0, 1]).collect();
    draw_points(&mut chart, path.len(), &drawn, hues, |theta, s| {
        let x = theta[s].clamp(LEFT, RIGHT);
        (x, height(x))
    })?;
    if path.is_empty() {
        note(
            root,
            chart.plotting_area().get_pixel_range(),
            "no recommendation yet",
        )?;
    }

    let mut legend = Legend::new(&side);
    path_legend(
        &mut legend,
        &[(hues[0], "subgoal 1 (x1)"), (hues[1], "subgoal 2 (x2)")],
        path,
        drawn.len(),
    )?;
    legend.heading("track")?;
    legend.line(RGBColor(90, 90, 90).stroke_width(2), "hill")?;
    legend.swatch(goal, "goal: x > 0.5")?;
    Ok(())
}

/// A study without a task: one point per recommendation over dims (x, y), joined in order.
fn draw_plain(c: &PathChart, root: &Root) -> Result<(), String> {
    let (ax, ay) = (c.space.get(c.x), c.space.get(c.y));
    let drawn: Vec<(usize, [f64; 2])> = match (ax, ay) {
        (Some(_), Some(_)) => drawable(c.path, [c.x, c.y]).collect(),
        _ => vec![],
    };
    let bounds = |axis: Option<&Axis>, k: usize| {
        axis.and_then(Axis::bounds)
            .unwrap_or_else(|| span(drawn.iter().map(|(_, v)| v[k]), 0.05))
    };
    let (x0, x1) = bounds(ax, 0);
    let (y0, y1) = bounds(ay, 1);
    let name = |axis: Option<&Axis>, d: usize| {
        axis.map_or_else(|| format!("dimension {d}"), |a| a.name.clone())
    };

    let (plot, side) = root.split_horizontally(PLOT_WIDTH + 40);
    let mut chart = ChartBuilder::on(&plot)
        .caption("recommendation path", (font::FAMILY, 17))
        .margin(10)
        .x_label_area_size(36)
        .y_label_area_size(52)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(fail)?;
    chart
        .configure_mesh()
        .x_desc(name(ax, c.x))
        .y_desc(name(ay, c.y))
        .x_label_formatter(&|v| ax.map_or_else(|| short(*v), |a| a.tick(*v)))
        .y_label_formatter(&|v| ay.map_or_else(|| short(*v), |a| a.tick(*v)))
        .label_style((font::FAMILY, 12))
        .axis_desc_style((font::FAMILY, 13))
        .light_line_style(WHITE.mix(0.0))
        .bold_line_style(BLACK.mix(0.08))
        .draw()
        .map_err(fail)?;
    let clamp = |v: [f64; 2]| (v[0].clamp(x0, x1), v[1].clamp(y0, y1));
    if drawn.len() > 1 {
        chart
            .draw_series(LineSeries::new(
                drawn.iter().map(|&(_, v)| clamp(v)),
                RGBColor(150, 150, 150).mix(0.6).stroke_width(1),
            ))
            .map_err(fail)?;
    }
    let hue = category(0);
    draw_points(&mut chart, c.path.len(), &drawn, [hue], |v, _| clamp(*v))?;
    let area = chart.plotting_area().get_pixel_range();
    if ax.is_none() || ay.is_none() {
        let dims = c.space.len();
        note(
            root,
            area,
            &format!(
                "dimensions ({}, {}) are not among the {dims} of the space",
                c.x, c.y
            ),
        )?;
    } else if c.path.is_empty() {
        note(root, area, "no recommendation yet")?;
    }

    let mut legend = Legend::new(&side);
    path_legend(&mut legend, &[(hue, "θ*")], c.path, drawn.len())?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pictures::testing::{luminance, parse, Dot};

    fn axes(n: usize) -> Vec<Axis> {
        (0..n)
            .map(|i| Axis::linear(&format!("p{i}"), 0.0, 10.0))
            .collect()
    }

    fn svg(path: &[Vec<f64>], task: Option<Task>, x: usize, y: usize) -> String {
        let space = axes(3);
        path_svg(&PathChart {
            path,
            space: &space,
            task,
            x,
            y,
        })
    }

    /// The hue a circle belongs to: subgoal 1 is blue-dominant, subgoal 2 red-dominant.
    fn subgoal(d: &Dot) -> usize {
        usize::from(d.fill.0 > d.fill.2)
    }

    fn assert_darkening(dots: &[&Dot]) {
        for w in dots.windows(2) {
            assert!(luminance(w[1].fill) < luminance(w[0].fill), "{w:?}");
        }
    }

    #[test]
    fn circle_counts_per_task() {
        let grid: Vec<Vec<f64>> = (0..30)
            .map(|i| vec![(i % 10) as f64, 3.0, 5.0, 7.0])
            .collect();
        let hill: Vec<Vec<f64>> = (0..30).map(|i| vec![-1.0 + 0.05 * i as f64, 0.4]).collect();
        for task in [Task::Gw10, Task::Gw20, Task::Key] {
            for n in [0, 1, 30] {
                let p = parse(&svg(&grid[..n], Some(task), 0, 1));
                assert_eq!(p.circles.len(), 2 * n, "{task} {n}");
                assert_eq!(p.says("no recommendation yet"), n == 0);
            }
        }
        for n in [0, 1, 30] {
            assert_eq!(
                parse(&svg(&hill[..n], Some(Task::Mc), 0, 1)).circles.len(),
                2 * n
            );
            assert_eq!(parse(&svg(&grid[..n], None, 0, 2)).circles.len(), n);
        }
    }

    #[test]
    fn shades_darken_with_iteration() {
        let grid: Vec<Vec<f64>> = (0..12)
            .map(|i| vec![1.0, i as f64 * 0.7, 8.0, 1.0])
            .collect();
        for task in [Some(Task::Gw10), Some(Task::Mc), None] {
            let path: Vec<Vec<f64>> = match task {
                Some(Task::Mc) => grid.iter().map(|t| vec![-1.0 + 0.1 * t[1], 0.3]).collect(),
                _ => grid.clone(),
            };
            let p = parse(&svg(&path, task, 0, 1));
            let hues = if task.is_some() { 2 } else { 1 };
            for s in 0..hues {
                let mine: Vec<&Dot> = p
                    .circles
                    .iter()
                    .filter(|d| task.is_none() || subgoal(d) == s)
                    .collect();
                assert_eq!(mine.len(), 12, "{task:?} subgoal {s}");
                assert_darkening(&mine);
            }
        }
    }

    #[test]
    fn gw10_subgoals_land_in_their_cells_with_row_zero_on_top() {
        let path = vec![
            vec![0.0, 9.0, 9.0, 0.0],
            vec![3.2, 4.9, 6.0, 2.0],
            vec![7.0, 7.0, 2.0, 5.0],
        ];
        let p = parse(&svg(&path, Some(Task::Gw10), 0, 1));
        // rects: the background, then the 100 cells row-major (see draw_grid).
        let cell = |r: usize, c: usize| p.rects[1 + r * 10 + c];
        let maps: Vec<GridMap> = (0..5).map(|i| Task::Gw10.map(i).unwrap()).collect();
        assert_eq!(cell(0, 0).fill, code_colour(START));
        assert_eq!(cell(9, 1).fill, code_colour(GOAL));
        assert_eq!(cell(3, 3).fill, cell_colour(&maps, 3, 3));
        assert!(cell(1, 0).y > cell(0, 0).y && cell(0, 1).x > cell(0, 0).x);
        for (k, theta) in path.iter().enumerate() {
            for s in 0..2 {
                let (row, col) = (
                    theta[2 * s].round() as usize,
                    theta[2 * s + 1].round() as usize,
                );
                let dot = &p.circles[2 * k + s];
                assert_eq!(subgoal(dot), s);
                let (index, _) = p.cell_under(dot);
                assert_eq!(index, 1 + row * 10 + col, "recommendation {k} subgoal {s}");
            }
        }
    }

    #[test]
    fn walls_are_shaded_by_their_share_of_maps() {
        let p = parse(&svg(&[], Some(Task::Gw20), 0, 1));
        let cell = |r: usize, c: usize| p.rects[1 + r * 20 + c].fill;
        // Counted by hand from the GW20 generator: row 5 holds wall 1 in 6 of 18 maps; its
        // cols 8–11 are wall only with door variant 0 (3 of 18); row 1 is never a wall.
        let share = |n: f64| {
            let c = |w: u8| (255.0 + (f64::from(w) - 255.0) * n / 18.0).round() as u8;
            let RGBColor(r, g, b) = code_colour(WALL);
            RGBColor(c(r), c(g), c(b))
        };
        assert_eq!(cell(5, 0), share(6.0));
        assert_eq!(cell(5, 9), share(3.0));
        assert_eq!(cell(1, 1), WHITE);
        assert!(luminance(cell(5, 0)) < luminance(cell(5, 9)));
        assert!(p.says("map (18 environments)"));
    }

    #[test]
    fn plain_paths_follow_the_chosen_dims_and_bad_input_does_not_panic() {
        let path = vec![vec![1.0, 100.0, 2.0], vec![9.0, -5.0, 8.0]];
        let p = parse(&svg(&path, None, 0, 2));
        let (a, b) = (p.circles[0], p.circles[1]);
        assert!(b.cx > a.cx && b.cy < a.cy, "{a:?} {b:?}");
        let bad = vec![
            vec![f64::NAN, 1.0, 1.0],
            vec![1.0],
            vec![50.0, 1.0, f64::INFINITY],
            vec![1.0, 1.0, 1.0],
        ];
        let p = parse(&svg(&bad, None, 0, 1));
        assert_eq!(p.circles.len(), 2, "the NaN and the short θ are skipped");
        assert!(p.says("2 recommendations not drawn"));
        let p = parse(&svg(&bad, Some(Task::Gw10), 0, 1));
        assert_eq!(p.circles.len(), 0, "no θ here has four finite coordinates");
        let p = parse(&svg(&path, None, 0, 3));
        assert!(p.circles.is_empty() && p.says("not among the 3"));
    }
}
