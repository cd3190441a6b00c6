//! Box-constrained minimisation: L-BFGS-B (the `rcompat-lbfgsb` crate, a pure-Rust port of R's
//! `optim(method = "L-BFGS-B")`) from several starts, keeping the best point ever evaluated.
//!
//! The objective returns its value and gradient together (they share most of their work); the
//! crate asks for them separately, so the last evaluation is cached. A non-finite value is
//! reported to the solver as a large one, so a bad region repels it instead of aborting the run.

use std::cell::RefCell;

use rcompat_lbfgsb::{optim_lbfgsb_with_gradient, Bounds, OptimControl};

/// What a minimisation found: the best point evaluated and its value.
#[derive(Debug, Clone, PartialEq)]
pub struct Minimum {
    pub x: Vec<f64>,
    pub value: f64,
    /// Objective evaluations spent.
    pub evaluations: usize,
}

/// Settings of one L-BFGS-B run.
#[derive(Debug, Clone, Copy)]
pub struct Settings {
    pub max_iterations: usize,
    /// Relative reduction tolerance, in units of machine epsilon (R's `factr`).
    pub factr: f64,
    pub pgtol: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            max_iterations: 100,
            factr: 1e7,
            pgtol: 1e-8,
        }
    }
}

const PENALTY: f64 = 1e6;

/// Minimises `f` (value and gradient) over the box [lo, hi] from each start (projected into the
/// box), returning the best point evaluated by any run. `None` only when there is no start.
pub fn minimize<F>(
    f: F,
    starts: &[Vec<f64>],
    lo: &[f64],
    hi: &[f64],
    settings: Settings,
) -> Option<Minimum>
where
    F: FnMut(&[f64]) -> (f64, Vec<f64>),
{
    let d = lo.len();
    let mut best: Option<Minimum> = None;
    let mut evaluations = 0;
    let f = RefCell::new(f);
    for start in starts {
        let x0: Vec<f64> = (0..d).map(|j| start[j].clamp(lo[j], hi[j])).collect();
        let state = RefCell::new(Cache {
            x: Vec::new(),
            value: 0.0,
            grad: Vec::new(),
            best: None,
            evaluations: 0,
        });
        let eval = |x: &[f64]| {
            let mut s = state.borrow_mut();
            if s.x != x {
                // The solver may step out of the box by an ulp; the objective only ever sees it.
                let xc: Vec<f64> = (0..d).map(|j| x[j].clamp(lo[j], hi[j])).collect();
                let (v, g) = (f.borrow_mut())(&xc);
                s.evaluations += 1;
                let ok = v.is_finite() && g.iter().all(|g| g.is_finite());
                if v.is_finite() && s.best.as_ref().is_none_or(|(_, b)| v < *b) {
                    s.best = Some((xc.clone(), v));
                }
                s.x = x.to_vec();
                // Far above anything seen, yet small enough for the line search's interpolation.
                let penalty = s
                    .best
                    .as_ref()
                    .map_or(PENALTY, |(_, b)| b.abs() * 1e3 + PENALTY);
                s.value = if ok { v } else { penalty };
                s.grad = if ok { g } else { vec![0.0; d] };
            }
        };
        let bounds = match Bounds::new(lo.to_vec(), hi.to_vec()) {
            Ok(b) => b,
            Err(_) => return None,
        };
        let mut control = OptimControl::default_for_dimension(d);
        control.maxit = settings.max_iterations;
        control.factr = settings.factr;
        control.pgtol = settings.pgtol;
        // Errors (a failed line search, say) end this run; its best point still counts.
        let _ = optim_lbfgsb_with_gradient(
            x0,
            bounds,
            |x| {
                eval(x);
                state.borrow().value
            },
            |x| {
                eval(x);
                state.borrow().grad.clone()
            },
            control,
        );
        let s = state.into_inner();
        evaluations += s.evaluations;
        if let Some((x, value)) = s.best {
            if best.as_ref().is_none_or(|b| value < b.value) {
                best = Some(Minimum {
                    x,
                    value,
                    evaluations: 0,
                });
            }
        }
    }
    best.map(|b| Minimum { evaluations, ..b })
}

/// The frame a maximisation is refined in: values relative to `reference`, in units of
/// `scale`. L-BFGS-B stops when a step gains less than factr·ε·max(|f|, 1), so on the raw
/// objective a criterion of size 10⁻⁶ (a gain per cost in the thousands) stops after one step
/// and one offset by 10⁵ (a mean) stops early too; in this frame the test means the same
/// fraction of the screen's spread at every scale and offset.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    pub reference: f64,
    pub scale: f64,
}

impl Frame {
    /// From screened values: the best of them as reference, their spread (max − min) as
    /// scale; |best| when they are all equal, 1 when that is 0 too. Non-finite values are
    /// ignored; `None` when there is no finite one.
    pub fn of_screen(values: impl IntoIterator<Item = f64>) -> Option<Frame> {
        let (lo, hi) = values.into_iter().filter(|v| v.is_finite()).fold(
            None,
            |acc: Option<(f64, f64)>, v| match acc {
                None => Some((v, v)),
                Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
            },
        )?;
        let spread = hi - lo;
        let scale = if spread > 0.0 && spread.is_finite() {
            spread
        } else if hi != 0.0 {
            hi.abs()
        } else {
            1.0
        };
        Some(Frame {
            reference: hi,
            scale,
        })
    }
}

/// Maximises `value_grad` over the box by L-BFGS-B from each start, refined in `frame`.
/// Returns the best point evaluated and its value as `value_grad` gave it.
pub fn maximize<F>(
    mut value_grad: F,
    starts: &[Vec<f64>],
    lo: &[f64],
    hi: &[f64],
    settings: Settings,
    frame: Frame,
) -> Option<(Vec<f64>, f64)>
where
    F: FnMut(&[f64]) -> (f64, Vec<f64>),
{
    let mut best: Option<(Vec<f64>, f64)> = None;
    minimize(
        |x| {
            let (v, g) = value_grad(x);
            if v.is_finite() && best.as_ref().is_none_or(|(_, b)| v > *b) {
                best = Some((x.to_vec(), v));
            }
            (
                -(v - frame.reference) / frame.scale,
                g.into_iter().map(|g| -g / frame.scale).collect(),
            )
        },
        starts,
        lo,
        hi,
        settings,
    )?;
    best
}

/// Maximises `value_grad` over the box: scores every candidate with the cheaper `value`, then
/// refines the best `starts` of them by L-BFGS-B in the screen's [`Frame`]. Returns the best
/// point and its value.
pub fn maximize_screened<V, G>(
    value: V,
    value_grad: G,
    candidates: &[Vec<f64>],
    starts: usize,
    lo: &[f64],
    hi: &[f64],
    settings: Settings,
) -> Option<(Vec<f64>, f64)>
where
    V: Fn(&[f64]) -> f64,
    G: FnMut(&[f64]) -> (f64, Vec<f64>),
{
    let mut scored: Vec<(f64, usize)> = candidates
        .iter()
        .enumerate()
        .map(|(i, c)| (value(c), i))
        .filter(|(v, _)| v.is_finite())
        .collect();
    // Best first; ties keep candidate order, so the answer is deterministic.
    scored.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    let (screen_best, i_best) = *scored.first()?;
    let frame = Frame::of_screen(scored.iter().map(|s| s.0))?;
    let chosen: Vec<Vec<f64>> = scored
        .iter()
        .take(starts)
        .map(|&(_, i)| candidates[i].clone())
        .collect();
    match maximize(value_grad, &chosen, lo, hi, settings, frame) {
        Some((x, v)) if v > screen_best => Some((x, v)),
        _ => Some((candidates[i_best].clone(), screen_best)),
    }
}

struct Cache {
    x: Vec<f64>,
    value: f64,
    grad: Vec<f64>,
    best: Option<(Vec<f64>, f64)>,
    evaluations: usize,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rosenbrock(x: &[f64]) -> (f64, Vec<f64>) {
        let (a, b) = (x[0], x[1]);
        let v = (1.0 - a).powi(2) + 100.0 * (b - a * a).powi(2);
        let g = vec![
            -2.0 * (1.0 - a) - 400.0 * a * (b - a * a),
            200.0 * (b - a * a),
        ];
        (v, g)
    }

    #[test]
    fn reaches_the_interior_optimum_of_rosenbrock() {
        let m = minimize(
            rosenbrock,
            &[vec![-1.2, 1.0]],
            &[-2.0, -2.0],
            &[2.0, 2.0],
            Settings::default(),
        )
        .unwrap();
        assert!(
            (m.x[0] - 1.0).abs() < 1e-4 && (m.x[1] - 1.0).abs() < 1e-4,
            "{m:?}"
        );
    }

    #[test]
    fn reaches_the_constrained_optimum_of_rosenbrock() {
        // With a ≤ 0.5 the minimum is on the face a = 0.5 at b = 0.25 (value 0.25).
        let m = minimize(
            rosenbrock,
            &[vec![-1.0, 2.0]],
            &[-2.0, -2.0],
            &[0.5, 2.0],
            Settings::default(),
        )
        .unwrap();
        assert!(
            (m.x[0] - 0.5).abs() < 1e-6 && (m.x[1] - 0.25).abs() < 1e-4,
            "{m:?}"
        );
        assert!((m.value - 0.25).abs() < 1e-8);
    }

    #[test]
    fn a_quadratic_pulled_outside_stops_at_the_corner() {
        // min Σ (x_j − c_j)² with every c_j outside [0, 1]: the optimum is the nearest corner.
        let c = [-3.0, 2.0, 5.0, -0.5];
        let f = |x: &[f64]| {
            let v = x.iter().zip(&c).map(|(x, c)| (x - c).powi(2)).sum();
            let g = x.iter().zip(&c).map(|(x, c)| 2.0 * (x - c)).collect();
            (v, g)
        };
        let m = minimize(
            f,
            &[vec![0.5; 4]],
            &[0.0; 4],
            &[1.0; 4],
            Settings::default(),
        )
        .unwrap();
        assert_eq!(m.x, vec![0.0, 1.0, 1.0, 0.0]);
    }

    #[test]
    fn no_iterate_leaves_the_box_and_multistart_finds_the_global_minimum() {
        // Styblinski–Tang in 2-D on [−5, 5]²: global minimum at (−2.9035, −2.9035), local ones
        // elsewhere; a steep pull towards the walls tempts the solver out of the box.
        let lo = [-5.0, -5.0];
        let hi = [5.0, 5.0];
        let mut seen = Vec::new();
        let f = |x: &[f64]| {
            seen.push(x.to_vec());
            let v = x
                .iter()
                .map(|x| x.powi(4) - 16.0 * x * x + 5.0 * x)
                .sum::<f64>()
                / 2.0;
            let g = x
                .iter()
                .map(|x| (4.0 * x.powi(3) - 32.0 * x + 5.0) / 2.0)
                .collect();
            (v, g)
        };
        let starts = vec![
            vec![4.9, 4.9],
            vec![-0.1, 4.0],
            vec![6.0, -7.0],
            vec![0.0, 0.0],
        ];
        let m = minimize(f, &starts, &lo, &hi, Settings::default()).unwrap();
        assert!(!seen.is_empty());
        for x in &seen {
            assert!(
                x.iter()
                    .zip(lo.iter().zip(&hi))
                    .all(|(x, (l, h))| x >= l && x <= h),
                "{x:?}"
            );
        }
        for x in &m.x {
            assert!((x + 2.903534).abs() < 1e-4, "{m:?}");
        }
    }

    #[test]
    fn a_non_finite_region_is_avoided() {
        let f = |x: &[f64]| {
            if x[0] > 0.7 {
                (f64::NAN, vec![f64::NAN])
            } else {
                ((x[0] - 0.6).powi(2), vec![2.0 * (x[0] - 0.6)])
            }
        };
        let m = minimize(f, &[vec![0.0]], &[0.0], &[1.0], Settings::default()).unwrap();
        assert!((m.x[0] - 0.6).abs() < 1e-6, "{m:?}");
    }

    /// A mean far from 0 whose spread is tiny (a recommendation on y ≈ 10⁵): the screen on a
    /// coarse grid misses the peak, and refinement must still reach it.
    #[test]
    fn screened_maximisation_refines_at_a_large_offset_and_small_spread() {
        let peak = [0.2718, 0.8146];
        for (offset, scale) in [(0.0, 1.0), (0.0, 1e-6), (1e5, 0.1), (-3e4, 1e-2)] {
            let f = |x: &[f64]| {
                let r2: f64 = x.iter().zip(peak).map(|(x, c)| (x - c).powi(2)).sum();
                let e = scale * (-r2 / 0.2).exp();
                let g = x.iter().zip(peak).map(|(x, c)| -e * 2.0 * (x - c) / 0.2);
                (offset + e, g.collect::<Vec<f64>>())
            };
            let grid: Vec<Vec<f64>> = (0..16)
                .map(|k| vec![(k % 4) as f64 / 3.0, (k / 4) as f64 / 3.0])
                .collect();
            let (x, _) = maximize_screened(
                |x| f(x).0,
                f,
                &grid,
                3,
                &[0.0; 2],
                &[1.0; 2],
                Settings::default(),
            )
            .unwrap();
            for (x, c) in x.iter().zip(peak) {
                assert!(
                    (x - c).abs() < 1e-4,
                    "offset {offset} scale {scale}: {x} vs {c}"
                );
            }
        }
    }
}
