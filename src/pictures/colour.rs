//! The colours the pictures share: a categorical palette, light-to-dark ramps for "older to
//! newer", and a sequential scale for values with a "better" end.

use plotters::style::RGBColor;

/// Distinct hues for categories (budgets, subgoals), in order; repeats after ten.
pub fn category(i: usize) -> RGBColor {
    const PALETTE: [RGBColor; 10] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
    ];
    PALETTE[i % PALETTE.len()]
}

/// `base` from light (`t` = 0, oldest) to dark (`t` = 1, newest). Every channel falls
/// linearly in `t`, so the luminance does too, whatever the hue.
pub fn ramp(base: RGBColor, t: f64) -> RGBColor {
    let t = clamp01(t);
    let channel = |b: u8| {
        let b = f64::from(b);
        let light = b + (255.0 - b) * 0.7;
        let dark = b * 0.55;
        (light + (dark - light) * t).round() as u8
    };
    RGBColor(channel(base.0), channel(base.1), channel(base.2))
}

/// Where item `i` of `n` (oldest first) sits on a ramp: 0 for the oldest, 1 for the newest
/// (and for a lone item, which is the newest).
pub fn age(i: usize, n: usize) -> f64 {
    if n <= 1 {
        1.0
    } else {
        i as f64 / (n - 1) as f64
    }
}

/// A viridis-like sequential scale: dark purple at 0 ("worse"), bright yellow at 1
/// ("better"), linear between five anchors.
pub fn scale(t: f64) -> RGBColor {
    const ANCHORS: [(f64, f64, f64); 5] = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let x = clamp01(t) * (ANCHORS.len() - 1) as f64;
    let k = (x.floor() as usize).min(ANCHORS.len() - 2);
    let f = x - k as f64;
    let (a, b) = (ANCHORS[k], ANCHORS[k + 1]);
    let mix = |p: f64, q: f64| (p + (q - p) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// NaN counts as 0, so a bad fraction still yields a colour.
fn clamp01(t: f64) -> f64 {
    if t.is_nan() {
        0.0
    } else {
        t.clamp(0.0, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pictures::testing::luminance;

    #[test]
    fn ramps_darken_for_every_hue() {
        for i in 0..10 {
            let mut last = f64::INFINITY;
            for step in 0..=20 {
                let l = luminance(ramp(category(i), step as f64 / 20.0));
                assert!(l < last, "hue {i} step {step}");
                last = l;
            }
        }
        assert_eq!(ramp(category(0), f64::NAN), ramp(category(0), 0.0));
    }

    #[test]
    fn ages_run_oldest_to_newest() {
        assert_eq!(age(0, 1), 1.0);
        assert_eq!(age(0, 5), 0.0);
        assert_eq!(age(4, 5), 1.0);
        assert_eq!(age(1, 5), 0.25);
    }

    #[test]
    fn scale_ends_are_its_anchors_and_it_brightens() {
        assert_eq!(scale(0.0), RGBColor(68, 1, 84));
        assert_eq!(scale(1.0), RGBColor(253, 231, 37));
        assert_eq!(scale(2.0), scale(1.0));
        let mut last = -1.0;
        for step in 0..=40 {
            let l = luminance(scale(step as f64 / 40.0));
            assert!(l > last, "step {step}");
            last = l;
        }
    }
}
