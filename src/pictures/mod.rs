//! The dashboard's pictures: plain data in, an SVG document out (plotters' SVG backend).
//!
//! Pure and synchronous like the rest of the core: nothing here knows of HTTP, SQL or the
//! store; the server gathers the data and embeds the strings. Every picture is 640×420, starts
//! with `<svg` (no XML declaration, so it can be inlined in HTML), and follows one counting
//! rule that the browser test relies on: each plotted data point is exactly one `<circle>`, and
//! nothing else is drawn as a circle (legends, markers and map cells are rects, crosses, lines
//! or text). Bad numbers never panic: each picture's doc says how it skips or clamps them, and
//! a picture that cannot be drawn at all still comes back as a small SVG with the reason.

pub(crate) mod colour;
pub mod font;
mod legend;
pub mod observations;
pub mod path;
pub mod posterior;

pub use font::font_ready;
pub use observations::{observations_svg, BeliefPoint, ObservationDot, ObservationsChart};
pub use path::{path_svg, PathChart};
pub use posterior::{cell_centres, posterior_svg, HeatMap};

use std::ops::Range;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// One parameter axis, in the coordinates it is drawn in: a log-scale parameter in log10 of
/// its values (`log`), a categorical one at its choices' indices (`labels` names them).
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    pub name: String,
    pub low: f64,
    pub high: f64,
    pub log: bool,
    pub labels: Vec<String>,
}

impl Axis {
    /// A linear axis of numbers.
    pub fn linear(name: &str, low: f64, high: f64) -> Axis {
        Axis {
            name: name.into(),
            low,
            high,
            log: false,
            labels: Vec::new(),
        }
    }

    /// A tick's text at drawn coordinate v: the choice's name at a whole index (nothing
    /// between two), 10^v on a log axis, v otherwise.
    pub fn tick(&self, v: f64) -> String {
        if !self.labels.is_empty() {
            let k = v.round();
            return match self.labels.get(k as usize) {
                Some(name) if (v - k).abs() < 1e-6 && k >= 0.0 => name.clone(),
                _ => String::new(),
            };
        }
        if !self.log {
            return short(v);
        }
        let x = 10f64.powf(v);
        if x.abs() < 0.01 {
            format!("{x:.1e}")
        } else {
            short(x)
        }
    }

    /// The axis's bounds when they are finite and ordered.
    fn bounds(&self) -> Option<(f64, f64)> {
        (self.low.is_finite() && self.high.is_finite() && self.low < self.high)
            .then_some((self.low, self.high))
    }
}

/// Width and height of every picture, in pixels.
pub const SIZE: (u32, u32) = (640, 420);

type Root<'a> = DrawingArea<SVGBackend<'a>, Shift>;

/// Draws on a fresh white picture and returns its SVG; if drawing fails, an SVG that says why.
fn render(draw: impl FnOnce(&Root) -> Result<(), String>) -> String {
    let mut svg = String::new();
    let drawn = font_ready().and_then(|()| {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(fail)?;
        draw(&root)?;
        root.present().map_err(fail)
    });
    match drawn {
        Ok(()) => svg,
        Err(reason) => failure_svg(&reason),
    }
}

/// A picture holding only a message, written by hand so it cannot fail itself.
fn failure_svg(reason: &str) -> String {
    let mut text = String::new();
    for c in reason.chars() {
        match c {
            '<' => text.push_str("&lt;"),
            '>' => text.push_str("&gt;"),
            '&' => text.push_str("&amp;"),
            _ => text.push(c),
        }
    }
    let (w, h) = SIZE;
    format!(
        "<svg width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" xmlns=\"http://www.w3.org/2000/svg\">\n\
         <text x=\"20\" y=\"40\" font-family=\"sans-serif\" font-size=\"14\">picture failed: {text}</text>\n</svg>\n"
    )
}

fn fail<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> String {
    e.to_string()
}

/// A drawable range covering the finite `values`, widened by `pad` of its width on each side;
/// a single value gets a range around it and no values give (0, 1), because plotters needs a
/// finite, non-empty range. Values are first clamped to ±1e300 so widths cannot overflow.
fn span(values: impl IntoIterator<Item = f64>, pad: f64) -> (f64, f64) {
    let (lo, hi) = values
        .into_iter()
        .filter(|v| v.is_finite())
        .map(|v| v.clamp(-HUGE, HUGE))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo > hi {
        return (0.0, 1.0);
    }
    let width = hi - lo;
    if width <= f64::EPSILON * lo.abs().max(1.0) {
        let half = (lo.abs() * 0.1).max(0.5);
        return (lo - half, lo + half);
    }
    (lo - pad * width, hi + pad * width)
}

const HUGE: f64 = 1e300;

/// A short grey note centred in a chart's plotting area (pixel ranges), such as "no
/// observations yet".
fn note(root: &Root, (x, y): (Range<i32>, Range<i32>), text: &str) -> Result<(), String> {
    let style = (font::FAMILY, 16)
        .into_font()
        .color(&RGBColor(110, 110, 110))
        .pos(Pos::new(HPos::Center, VPos::Center));
    let centre = ((x.start + x.end) / 2, (y.start + y.end) / 2);
    root.draw(&Text::new(text.to_string(), centre, style))
        .map_err(fail)
}

/// A left-aligned line of legend text at a pixel position.
fn label(root: &Root, at: (i32, i32), text: &str, size: u32) -> Result<(), String> {
    let style = (font::FAMILY, size)
        .into_font()
        .color(&BLACK)
        .pos(Pos::new(HPos::Left, VPos::Center));
    root.draw(&Text::new(text.to_string(), at, style))
        .map_err(fail)
}

/// "n points not drawn" for a legend, or nothing when every point was drawn.
fn skipped(n: usize, what: &str) -> Option<String> {
    (n > 0).then(|| format!("{n} {what} not drawn"))
}

/// Tick labels that stay short: 2500000 → "2.5M", 40000 → "40k", 0.25 → "0.25".
pub(crate) fn short(x: f64) -> String {
    let a = x.abs();
    let (v, unit) = if a >= 1e6 {
        (x / 1e6, "M")
    } else if a >= 1e3 {
        (x / 1e3, "k")
    } else {
        (x, "")
    };
    let text = if unit.is_empty() {
        format!("{v:.3}")
    } else {
        format!("{v:.1}")
    };
    let text = text.trim_end_matches('0').trim_end_matches('.');
    match text {
        "-0" => "0".to_string(),
        _ => format!("{text}{unit}"),
    }
}

/// Reading pictures back in tests: XML parsing, circles and rects with their fill colours.
#[cfg(test)]
pub(crate) mod testing {
    use plotters::style::RGBColor;

    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct Dot {
        pub cx: f64,
        pub cy: f64,
        pub fill: RGBColor,
    }

    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct Cell {
        pub x: f64,
        pub y: f64,
        pub w: f64,
        pub h: f64,
        pub fill: RGBColor,
    }

    impl Cell {
        pub fn contains(&self, d: &Dot) -> bool {
            d.cx >= self.x && d.cx <= self.x + self.w && d.cy >= self.y && d.cy <= self.y + self.h
        }
    }

    /// A parsed picture: checks it is well-formed XML whose root is a 640×420 `<svg>`.
    pub struct Picture {
        pub circles: Vec<Dot>,
        pub rects: Vec<Cell>,
        pub texts: Vec<String>,
    }

    pub fn parse(svg: &str) -> Picture {
        assert!(svg.starts_with("<svg"), "{}", &svg[..svg.len().min(80)]);
        let doc = roxmltree::Document::parse(svg).expect("well-formed XML");
        let root = doc.root_element();
        assert_eq!(root.tag_name().name(), "svg");
        assert_eq!(root.attribute("width"), Some("640"));
        assert_eq!(root.attribute("height"), Some("420"));
        let num = |n: roxmltree::Node, a: &str| -> f64 {
            n.attribute(a)
                .unwrap_or_else(|| panic!("{a} missing"))
                .parse()
                .unwrap()
        };
        let mut p = Picture {
            circles: vec![],
            rects: vec![],
            texts: vec![],
        };
        for n in doc.descendants().filter(|n| n.is_element()) {
            match n.tag_name().name() {
                "circle" => p.circles.push(Dot {
                    cx: num(n, "cx"),
                    cy: num(n, "cy"),
                    fill: hex(n.attribute("fill").unwrap()),
                }),
                "rect" => p.rects.push(Cell {
                    x: num(n, "x"),
                    y: num(n, "y"),
                    w: num(n, "width"),
                    h: num(n, "height"),
                    fill: hex(n.attribute("fill").unwrap_or("none")),
                }),
                "text" => p.texts.push(n.text().unwrap_or("").to_string()),
                _ => {}
            }
        }
        p
    }

    impl Picture {
        pub fn says(&self, needle: &str) -> bool {
            self.texts.iter().any(|t| t.contains(needle))
        }

        /// The smallest rect containing a dot's centre.
        pub fn cell_under(&self, d: &Dot) -> (usize, Cell) {
            self.rects
                .iter()
                .copied()
                .enumerate()
                .filter(|(_, r)| r.contains(d))
                .min_by(|a, b| (a.1.w * a.1.h).total_cmp(&(b.1.w * b.1.h)))
                .expect("some rect holds the dot")
        }
    }

    /// "#1F77B4" → its colour; "none" (stroked shapes) → white.
    pub fn hex(s: &str) -> RGBColor {
        if s == "none" {
            return RGBColor(255, 255, 255);
        }
        let s = s.trim_start_matches('#');
        let c = |i: usize| u8::from_str_radix(&s[i..i + 2], 16).unwrap();
        RGBColor(c(0), c(2), c(4))
    }

    /// Relative luminance (sRGB, Rec. 709 weights on linearised channels).
    pub fn luminance(c: RGBColor) -> f64 {
        let lin = |v: u8| {
            let v = f64::from(v) / 255.0;
            if v <= 0.04045 {
                v / 12.92
            } else {
                ((v + 0.055) / 1.055).powf(2.4)
            }
        };
        0.2126 * lin(c.0) + 0.7152 * lin(c.1) + 0.0722 * lin(c.2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rl::Task;
    use proptest::prelude::*;

    /// Any number at all: NaN, ±inf, ±MAX, subnormals, and ordinary values.
    fn wild() -> impl Strategy<Value = f64> {
        prop_oneof![prop::num::f64::ANY, -1e3..1e3f64, Just(0.0)]
    }

    fn wild_axis() -> impl Strategy<Value = Axis> {
        (wild(), wild()).prop_map(|(low, high)| Axis::linear("a", low, high))
    }

    fn finite(v: &[f64]) -> bool {
        v.iter().all(|x| x.is_finite())
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// Whatever the numbers, every picture is well-formed and draws one circle per
        /// drawable point: the ones with finite coordinates (and a known budget).
        #[test]
        fn any_numbers_give_a_picture_with_the_drawable_circles(
            dots in prop::collection::vec((wild(), wild(), 0usize..4), 0..30),
            belief in prop::collection::vec((wild(), wild(), prop::option::of(wild())), 0..10),
            path in prop::collection::vec(prop::collection::vec(wild(), 0..6), 0..20),
            axes in (wild_axis(), wild_axis()),
            mean in prop::collection::vec(wild(), 0..10),
            points in prop::collection::vec((wild(), wild()), 0..20),
            maximize: bool,
        ) {
            let budgets = [10, 20, 30];
            let dots: Vec<ObservationDot> =
                dots.iter().map(|&(cost, y, budget)| ObservationDot { cost, y, budget }).collect();
            let belief: Vec<BeliefPoint> =
                belief.iter().map(|&(cost, mean, std)| BeliefPoint { cost, mean, std }).collect();
            let p = testing::parse(&observations_svg(&ObservationsChart {
                budgets: &budgets, dots: &dots, belief: &belief, maximize,
            }));
            let want = dots.iter().filter(|d| finite(&[d.cost, d.y]) && d.budget < 3).count();
            prop_assert_eq!(p.circles.len(), want);

            let space = [axes.0.clone(), axes.1.clone()];
            let chart = |task| PathChart { path: &path, space: &space, task, x: 0, y: 1 };
            let drawable = |k: usize| path.iter().filter(|t| t.len() >= k && finite(&t[..k])).count();
            prop_assert_eq!(testing::parse(&path_svg(&chart(None))).circles.len(), drawable(2));
            prop_assert_eq!(testing::parse(&path_svg(&chart(Some(Task::Mc)))).circles.len(), 2 * drawable(2));
            prop_assert_eq!(testing::parse(&path_svg(&chart(Some(Task::Key)))).circles.len(), 2 * drawable(4));

            let side = (mean.len() as f64).sqrt() as usize;
            let p = testing::parse(&posterior_svg(&HeatMap {
                x: &axes.0, y: &axes.1, nx: side, ny: side, mean: &mean, points: &points,
                best: points.first().copied(), maximize,
            }));
            prop_assert_eq!(p.circles.len(), points.iter().filter(|q| finite(&[q.0, q.1])).count());
        }
    }

    #[test]
    fn spans_cover_finite_values_only() {
        assert_eq!(span([1.0, 3.0, f64::NAN, f64::INFINITY], 0.0), (1.0, 3.0));
        assert_eq!(span([1.0, 3.0], 0.5), (0.0, 4.0));
        assert_eq!(span([], 0.1), (0.0, 1.0));
        assert_eq!(span([f64::NAN], 0.1), (0.0, 1.0));
        let (lo, hi) = span([7.0, 7.0], 0.1);
        assert!(lo < 7.0 && hi > 7.0);
        let (lo, hi) = span([-f64::MAX, f64::MAX], 0.1);
        assert!(lo.is_finite() && hi.is_finite() && lo < hi);
    }

    #[test]
    fn a_failure_is_still_a_picture() {
        let p = testing::parse(&failure_svg("bad <font> & more"));
        assert!(p.says("bad <font> & more"));
        assert!(p.circles.is_empty());
    }

    #[test]
    fn ticks_name_categories_and_undo_log_scales() {
        let c = Axis {
            labels: vec!["Fe".into(), "Co".into()],
            ..Axis::linear("metal", -0.5, 1.5)
        };
        assert_eq!(
            (c.tick(0.0), c.tick(1.0), c.tick(0.5), c.tick(2.0)),
            ("Fe".into(), "Co".into(), String::new(), String::new())
        );
        let l = Axis {
            log: true,
            ..Axis::linear("p", -4.0, 0.0)
        };
        assert_eq!(
            (l.tick(-3.5), l.tick(-1.0), l.tick(0.0)),
            ("3.2e-4".into(), short(0.1), "1".into())
        );
    }

    #[test]
    fn short_labels() {
        assert_eq!(short(2_500_000.0), "2.5M");
        assert_eq!(short(40_000.0), "40k");
        assert_eq!(short(0.0), "0");
        assert_eq!(short(100.0), "100");
        assert_eq!(short(0.25), "0.25");
        assert_eq!(short(-1e-9), "0");
        assert_eq!(short(-1500.0), "-1.5k");
    }
}
