//! The knowledge-gradient term
//!
//! ```text
//! h(a, b) = E[max_i (a_i + b_i Z)] − max_i a_i,   Z ~ N(0, 1),
//! ```
//!
//! computed exactly by the envelope algorithm of Frazier, Powell & Dayanik (2009), with its
//! gradient (docs/acquisition.md).
//!
//! The lines `a_i + b_i z` are sorted by slope; their upper envelope is a chain of lines
//! `j_1 .. j_k` with increasing slopes, line `j_i` being the maximum on `[c_{i−1}, c_i)`
//! (`c_0 = −∞`, `c_k = +∞`). Then
//!
//! ```text
//! h = Σ_{i<k} (b_{j_{i+1}} − b_{j_i}) f(−|c_i|),   f(z) = φ(z) + zΦ(z),
//! ∂h/∂a_{j_i} = Φ(c_i) − Φ(c_{i−1})  (− 1 for the line that is the maximum at Z = 0),
//! ∂h/∂b_{j_i} = φ(c_{i−1}) − φ(c_i),
//! ```
//!
//! and lines that never reach the envelope have zero gradient. The a-gradient is the
//! probability that each line is the maximum (less the derivative of `max_i a_i`), the
//! b-gradient is `E[Z; line j_i is the maximum]`; both are checked against finite differences.
//! Where `max_i a_i` is attained by several lines (a kink of h), the gradient is the one-sided
//! one of the envelope line that is the maximum just right of Z = 0.
//!
//! **Numerics.** The slopes are first scaled to max |b| = 1. Terms with |c| < 4 are summed
//! directly (they cannot underflow: f(−4) ≈ 7·10⁻⁶, and adjacent scaled slopes differ by more
//! than the parallel tolerance, ≥ 16ε); terms with larger |c| are kept as logs,
//! `ln Δb + ln f(−|c|)`, and all are combined by log-sum-exp. So h does not underflow to 0 while
//! it is representable, and [`Kg::log_value`] is finite even when h is not (it is −∞ only when
//! h is exactly 0). `f(−s)` is `φ(s) − sΦ(−s)` with `erfc` from `libm` for `s < 4` (where the
//! cancellation costs at most ~100 ulps) and, beyond, `φ(s)·K/(s + K)` from Laplace's continued
//! fraction of the Mills ratio `Φ(−s)/φ(s) = 1/(s + K)`, `K = 1/(s + 2/(s + 3/(s + …)))`, which
//! has no cancellation at all. The gradient's probabilities come from the tails Φ(−|c|), so
//! they keep their relative accuracy far out too.
//!
//! **Parallel lines.** Two lines whose slopes differ by at most
//! `16 ε (max a − min a + max|b|)` are treated as parallel (the one with the larger a is kept):
//! the inputs cannot resolve such a difference, and the rule keeps every breakpoint finite. It
//! uses the spread of a, not its size, because h(a + c, b) = h(a, b): a common offset of the
//! heights (the offset of y, in BESD) must not decide which lines count. So h = 0 exactly when
//! all slopes agree to that tolerance (all b equal, or all |b| tiny beside the spread of a),
//! when there is one line, and when there is none.
//!
//! Non-finite input is a caller bug (checked in debug builds only).

use std::f64::consts::FRAC_1_SQRT_2;

/// ln √(2π).
const LN_SQRT_2PI: f64 = 0.918_938_533_204_672_8;
/// 1/√(2π).
const INV_SQRT_2PI: f64 = 0.398_942_280_401_432_7;
/// Relative tolerance below which two slopes are parallel (see the module docs).
const PARALLEL: f64 = 16.0 * f64::EPSILON;
/// From this |c| on, f(−|c|) comes from the continued fraction.
const CF_FROM: f64 = 4.0;
/// Depth of the continued fraction: full precision from `CF_FROM` on (measured against 50-digit
/// values; the tests keep them).
const CF_DEPTH: u32 = 40;

/// The knowledge-gradient function h(a, b) = E[max_i (a_i + b_i Z)] − max_i a_i with its reusable
/// scratch: BESD's gain is h over Θ′. After warm-up with the largest number of lines,
/// evaluations allocate nothing, which matters because a suggestion makes thousands.
#[derive(Debug, Clone, Default)]
pub struct Kg {
    /// The lines as (key of b, key of a, index), sorted: keys order like the floats.
    sorted: Vec<(u64, u64, usize)>,
    /// The envelope's lines, by increasing slope.
    lines: Vec<(f64, f64, usize)>,
    /// `cuts[i]`: where `lines[i]` becomes the maximum (`cuts[0] = −∞`).
    cuts: Vec<f64>,
    /// φ(cuts[i]) and Φ(−|cuts[i]|), shared by the value and the gradient.
    pdfs: Vec<f64>,
    tails: Vec<f64>,
    /// The log-space terms of the sum.
    terms: Vec<f64>,
}

impl Kg {
    pub fn new() -> Kg {
        Kg::default()
    }

    /// Scratch sized for `lines` lines.
    pub fn with_capacity(lines: usize) -> Kg {
        Kg {
            sorted: Vec::with_capacity(lines),
            lines: Vec::with_capacity(lines),
            cuts: Vec::with_capacity(lines),
            pdfs: Vec::with_capacity(lines),
            tails: Vec::with_capacity(lines),
            terms: Vec::with_capacity(lines),
        }
    }

    /// h(a, b) ≥ 0. Panics if `a` and `b` differ in length.
    pub fn value(&mut self, a: &[f64], b: &[f64]) -> f64 {
        self.log_value(a, b).exp()
    }

    /// ln h(a, b): finite whenever h > 0, even where h itself underflows; −∞ when h = 0.
    pub fn log_value(&mut self, a: &[f64], b: &[f64]) -> f64 {
        self.envelope(a, b);
        let k = self.lines.len();
        self.pdfs.clear();
        self.tails.clear();
        self.pdfs.push(0.0);
        self.tails.push(0.0);
        if k < 2 {
            return f64::NEG_INFINITY;
        }
        // Scaling the slopes to at most 1 keeps the linear part of the sum far from underflow
        // (adjacent slopes differ by more than the parallel tolerance).
        let scale = self.lines.iter().fold(0.0_f64, |m, l| m.max(l.0.abs()));
        let mut linear = 0.0;
        self.terms.clear();
        for i in 1..k {
            let s = self.cuts[i].abs();
            let (pdf, tail) = (pdf(s), upper_tail(s));
            self.pdfs.push(pdf);
            self.tails.push(tail);
            let gap = (self.lines[i].0 - self.lines[i - 1].0) / scale;
            if s < CF_FROM {
                linear += gap * (pdf - s * tail);
            } else {
                self.terms.push(gap.ln() + ln_f_neg(s));
            }
        }
        if linear > 0.0 {
            self.terms.push(linear.ln());
        }
        scale.ln() + log_sum_exp(&self.terms)
    }

    /// h(a, b) and its gradient, written to `da` and `db` (same length as `a`; lines off the
    /// envelope get 0).
    pub fn value_and_grad(&mut self, a: &[f64], b: &[f64], da: &mut [f64], db: &mut [f64]) -> f64 {
        assert!(
            da.len() == a.len() && db.len() == a.len(),
            "gradient buffers must have one entry per line"
        );
        let h = self.value(a, b);
        da.fill(0.0);
        db.fill(0.0);
        let k = self.lines.len();
        if k < 2 {
            return h;
        }
        // Line i leads on [cuts[i], cuts[i + 1]); φ and the tail vanish at both infinities.
        for i in 0..k {
            let (lo, lo_pdf, lo_tail) = (self.cuts[i], self.pdfs[i], self.tails[i]);
            let (hi, hi_pdf, hi_tail) = if i + 1 < k {
                (self.cuts[i + 1], self.pdfs[i + 1], self.tails[i + 1])
            } else {
                (f64::INFINITY, 0.0, 0.0)
            };
            let j = self.lines[i].2;
            db[j] = lo_pdf - hi_pdf;
            // P(lo ≤ Z < hi) from the tails, which keep it accurate; the line that leads at
            // Z = 0 also loses the derivative of max a, 1.
            da[j] = if lo > 0.0 {
                lo_tail - hi_tail
            } else if hi <= 0.0 {
                hi_tail - lo_tail
            } else {
                -(lo_tail + hi_tail)
            };
        }
        h
    }

    /// Builds the upper envelope of the lines into `lines` and `cuts`.
    fn envelope(&mut self, a: &[f64], b: &[f64]) {
        assert_eq!(a.len(), b.len(), "a and b must have one entry per line");
        debug_assert!(
            a.iter().chain(b).all(|v| v.is_finite()),
            "h(a, b) needs finite a and b"
        );
        let max_abs = |v: &[f64]| v.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
        let spread = |v: &[f64]| {
            let (lo, hi) = v
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
                    (lo.min(*x), hi.max(*x))
                });
            if hi >= lo {
                hi - lo
            } else {
                0.0
            }
        };
        let tol = PARALLEL * (spread(a) + max_abs(b));

        self.sorted.clear();
        self.sorted.extend(
            b.iter()
                .zip(a)
                .enumerate()
                .map(|(i, (&b, &a))| (order_key(b), order_key(a), i)),
        );
        // Integer keys sort about 3× faster than floats compared with total_cmp (measured).
        self.sorted.sort_unstable();

        self.lines.clear();
        self.cuts.clear();
        for &(_, _, i) in &self.sorted {
            let (slope, height) = (b[i], a[i]);
            if let Some(&(top_b, top_a, _)) = self.lines.last() {
                if slope - top_b <= tol {
                    // Parallel to the last line: keep the higher one.
                    if height <= top_a {
                        continue;
                    }
                    self.lines.pop();
                    self.cuts.pop();
                }
            }
            // Pop the lines that this one overtakes before they ever lead.
            let mut cut = f64::NEG_INFINITY;
            while let Some(&(top_b, top_a, _)) = self.lines.last() {
                cut = (top_a - height) / (slope - top_b);
                if cut <= self.cuts[self.cuts.len() - 1] {
                    self.lines.pop();
                    self.cuts.pop();
                    cut = f64::NEG_INFINITY;
                } else {
                    break;
                }
            }
            self.lines.push((slope, height, i));
            self.cuts.push(cut);
        }
    }
}

/// A key that orders like `x` (for finite x; −0 before +0).
fn order_key(x: f64) -> u64 {
    let bits = x.to_bits();
    if bits >> 63 == 1 {
        !bits
    } else {
        bits | 1 << 63
    }
}

/// φ(z), the standard normal density (0 at ±∞).
fn pdf(z: f64) -> f64 {
    INV_SQRT_2PI * (-0.5 * z * z).exp()
}

/// 1 − Φ(z) = Φ(−z), accurate in relative terms for z ≥ 0.
fn upper_tail(z: f64) -> f64 {
    0.5 * libm::erfc(z * FRAC_1_SQRT_2)
}

/// ln f(−s) for s ≥ 0, f(z) = φ(z) + zΦ(z).
fn ln_f_neg(s: f64) -> f64 {
    if s < CF_FROM {
        return (pdf(s) - s * upper_tail(s)).ln();
    }
    // f(−s) = φ(s) (1 − s Φ(−s)/φ(s)) = φ(s) K/(s + K).
    let mut t = 0.0;
    for n in (2..=CF_DEPTH).rev() {
        t = f64::from(n) / (s + t);
    }
    let k = 1.0 / (s + t);
    -0.5 * s * s - LN_SQRT_2PI + (k / (s + k)).ln()
}

/// ln Σ exp(t_i), −∞ for no terms.
fn log_sum_exp(terms: &[f64]) -> f64 {
    let max = terms.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if max == f64::NEG_INFINITY {
        return max;
    }
    max + terms.iter().map(|t| (t - max).exp()).sum::<f64>().ln()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_xoshiro::Xoshiro256PlusPlus;

    /// Standard normals by Box–Muller, independent of anything in the module.
    fn normals(n: usize, seed: u64) -> Vec<f64> {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let mut out = Vec::with_capacity(n + 1);
        while out.len() < n {
            let u1: f64 = 1.0 - rng.random::<f64>(); // (0, 1]
            let u2: f64 = rng.random();
            let r = (-2.0 * u1.ln()).sqrt();
            let angle = std::f64::consts::TAU * u2;
            out.push(r * angle.cos());
            out.push(r * angle.sin());
        }
        out.truncate(n);
        out
    }

    /// Monte Carlo estimate of h and its standard error.
    fn monte_carlo(a: &[f64], b: &[f64], z: &[f64]) -> (f64, f64) {
        let max_a = a.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let (mut sum, mut sum_sq) = (0.0, 0.0);
        for &z in z {
            let best = a
                .iter()
                .zip(b)
                .map(|(a, b)| a + b * z)
                .fold(f64::NEG_INFINITY, f64::max);
            let g = best - max_a;
            sum += g;
            sum_sq += g * g;
        }
        let n = z.len() as f64;
        let mean = sum / n;
        let var = (sum_sq / n - mean * mean).max(0.0) * n / (n - 1.0);
        (mean, (var / n).sqrt())
    }

    fn h(a: &[f64], b: &[f64]) -> f64 {
        Kg::new().value(a, b)
    }

    /// Random cases of every shape the brief names.
    fn cases() -> Vec<(&'static str, Vec<f64>, Vec<f64>)> {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
        let mut cases = vec![
            ("two lines", vec![0.0, -0.3], vec![0.2, 1.0]),
            (
                "ties in b",
                vec![0.1, 0.5, -0.2, 0.0, 0.3],
                vec![1.0, 1.0, -0.5, -0.5, 0.2],
            ),
            ("negative b", vec![0.0, 0.4, -0.1], vec![-1.0, -0.2, -2.0]),
            ("dominated line", vec![0.0, 0.0, -5.0], vec![-1.0, 1.0, 0.0]),
            (
                "equal a",
                vec![1.0, 1.0, 1.0, 1.0],
                vec![-1.0, -0.3, 0.4, 2.0],
            ),
            ("far apart", vec![0.0, -3.0, -3.5], vec![0.0, 1.0, 1.2]),
        ];
        for size in [3, 8, 20, 60] {
            let a = (0..size).map(|_| rng.random_range(-1.0..1.0)).collect();
            let b = (0..size).map(|_| rng.random_range(-1.5..1.5)).collect();
            cases.push(("random", a, b));
        }
        // Random with repeated slopes.
        let a = (0..12).map(|_| rng.random_range(-1.0..1.0)).collect();
        let b = (0..12)
            .map(|_| f64::from(rng.random_range(-2..=2_i32)) * 0.5)
            .collect();
        cases.push(("random, repeated b", a, b));
        cases
    }

    #[test]
    fn matches_monte_carlo() {
        let z = normals(1_000_000, 11);
        for (name, a, b) in cases() {
            let exact = h(&a, &b);
            let (mc, se) = monte_carlo(&a, &b, &z);
            assert!(
                (exact - mc).abs() <= 4.5 * se + 1e-12,
                "{name}: exact {exact}, Monte Carlo {mc} ± {se}"
            );
            assert!(exact > 0.0, "{name}: h = {exact}");
        }
    }

    #[test]
    fn degenerate_cases_are_zero() {
        assert_eq!(h(&[], &[]), 0.0);
        assert_eq!(h(&[3.0], &[2.0]), 0.0);
        assert_eq!(h(&[0.0, 1.0, -2.0], &[0.7, 0.7, 0.7]), 0.0);
        assert_eq!(h(&[0.0, 1.0, -2.0], &[0.0, 0.0, 0.0]), 0.0);
        // Slopes that differ below the resolution of a and b.
        assert_eq!(h(&[1e3, 1e3 - 1.0], &[1.0, 1.0 + 1e-13]), 0.0);
        assert_eq!(h(&[1.0, 0.0], &[1.0, 1.0 + 1e-15]), 0.0);
        assert_eq!(Kg::new().log_value(&[1.0], &[1.0]), f64::NEG_INFINITY);
        let mut da = [9.0; 3];
        let mut db = [9.0; 3];
        let v = Kg::new().value_and_grad(&[0.0, 1.0, 2.0], &[0.5; 3], &mut da, &mut db);
        assert_eq!((v, da, db), (0.0, [0.0; 3], [0.0; 3]));
    }

    #[test]
    fn invariances() {
        for (name, a, b) in cases() {
            let base = h(&a, &b);
            let shifted: Vec<f64> = a.iter().map(|x| x + 3.7).collect();
            let flipped: Vec<f64> = b.iter().map(|x| -x).collect();
            let mut perm: Vec<usize> = (0..a.len()).collect();
            perm.reverse();
            perm.rotate_left(a.len() / 3);
            let pa: Vec<f64> = perm.iter().map(|&i| a[i]).collect();
            let pb: Vec<f64> = perm.iter().map(|&i| b[i]).collect();
            let scaled_a: Vec<f64> = a.iter().map(|x| x * 1e-3).collect();
            let scaled_b: Vec<f64> = b.iter().map(|x| x * 1e-3).collect();
            let close = |x: f64| (x - base).abs() <= 1e-12 * base.max(1e-300);
            assert!(close(h(&shifted, &b)), "{name}: shift");
            assert!(close(h(&a, &flipped)), "{name}: b → −b");
            assert!(close(h(&pa, &pb)), "{name}: permutation");
            assert!(close(h(&scaled_a, &scaled_b) * 1e3), "{name}: scale");
        }
    }

    /// The parallel tolerance follows the spread of a, not its offset: lines 2⁻¹³ apart in
    /// height and 10⁻⁵ in slope give the same h at heights near 0 and near 2³³ (whose ulp,
    /// 2⁻¹⁹, still resolves the gap exactly), where a tolerance of 16ε·max|a| ≈ 3·10⁻⁵ called
    /// them parallel and answered 0.
    #[test]
    fn the_parallel_tolerance_ignores_the_offset_of_a() {
        let gap = 2f64.powi(-13);
        let b = [1.0, 1.0 + 1e-5];
        let base = h(&[gap, 0.0], &b);
        assert!(base > 0.0);
        for shift in [1.0, 2f64.powi(20), 2f64.powi(33)] {
            let got = h(&[shift + gap, shift], &b);
            assert!(
                (got / base - 1.0).abs() < 1e-9,
                "shift {shift}: {got} vs {base}"
            );
        }
    }

    /// f(−s) by its asymptotic series φ(s)/s² Σ_n (−1)^n (2n+1)!!/s^{2n}, in logs.
    fn ln_f_neg_asymptotic(s: f64) -> f64 {
        let (mut sum, mut term) = (0.0, 1.0);
        for n in 1..30 {
            sum += term;
            term *= -f64::from(2 * n + 1) / (s * s);
        }
        -0.5 * s * s - LN_SQRT_2PI - 2.0 * s.ln() + sum.ln()
    }

    #[test]
    #[allow(clippy::excessive_precision)] // the reference values keep all their digits
    fn tail_formula_is_accurate() {
        // ln f(−s) to 20 digits from mpmath (50-digit arithmetic), on both sides of the switch.
        let reference = [
            (0.0, -0.918_938_533_204_672_741_78),
            (0.5, -1.620_516_264_387_319_919_3),
            (1.0, -2.485_121_025_712_641_336_8),
            (2.0, -4.768_783_523_917_114_156_9),
            (3.5, -9.746_810_037_765_386_736_9),
            (3.999, -11.844_629_552_292_603_298),
            (4.0, -11.849_061_577_550_663_111),
            (4.001, -11.853_494_519_785_876_3),
            (6.0, -22.578_879_392_169_797_367),
            (8.0, -37.122_364_261_692_633),
            (12.0, -77.909_100_545_007_348_277),
            (30.0, -457.724_653_760_598_004_05),
            (37.0, -692.642_960_163_270_405_74),
            (100.0, -5_010.129_578_800_249_792_3),
        ];
        for (s, want) in reference {
            let got = ln_f_neg(s);
            assert!(
                (got - want).abs() <= 4e-14 * want.abs(),
                "s = {s}: {got} vs {want}"
            );
        }
        // Far out, against the asymptotic series.
        for s in [50.0, 300.0, 1e6] {
            let want = ln_f_neg_asymptotic(s);
            assert!((ln_f_neg(s) - want).abs() <= 1e-14 * want.abs(), "s = {s}");
        }
        // Monotone in s, and never NaN.
        let mut last = f64::INFINITY;
        for i in 0..4000 {
            let v = ln_f_neg(f64::from(i) * 0.01);
            assert!(
                v < last,
                "ln f(−s) not decreasing at s = {}",
                f64::from(i) * 0.01
            );
            last = v;
        }
        assert_eq!(ln_f_neg(f64::INFINITY), f64::NEG_INFINITY);
    }

    #[test]
    fn huge_breakpoints_stay_exact() {
        // h(a, b) for two lines = Δb f(−|Δa|/Δb): a tiny but representable value must not
        // underflow, and ln h must be right far beyond the range of f64.
        for (gap, db) in [
            (37.0, 1.0),
            (1.0, 1.0 / 37.0),
            (3.0e-200, 1.0e-201),
            (500.0, 2.0),
        ] {
            let s: f64 = gap / db;
            let want_ln = db.ln() + ln_f_neg_asymptotic(s);
            let got_ln = Kg::new().log_value(&[0.0, -gap], &[0.0, db]);
            assert!(
                (got_ln - want_ln).abs() <= 1e-12 * want_ln.abs(),
                "gap {gap}, db {db}: {got_ln} vs {want_ln}"
            );
            if want_ln > f64::MIN_POSITIVE.ln() {
                let got = h(&[0.0, -gap], &[0.0, db]);
                assert!(got > 0.0 && (got / want_ln.exp() - 1.0).abs() < 1e-10);
            }
        }
        // h stays ≥ 0 and decreases as a line moves away.
        let mut last = f64::INFINITY;
        for i in 0..200 {
            let v = h(&[0.0, -f64::from(i) * 0.25, 1.0], &[0.0, 1.0, -3.0]);
            assert!(v >= 0.0 && v <= last, "step {i}: {v} after {last}");
            last = v;
        }
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let mut kg = Kg::new();
        for (name, a, b) in cases() {
            let n = a.len();
            let (mut da, mut db) = (vec![0.0; n], vec![0.0; n]);
            let value = kg.value_and_grad(&a, &b, &mut da, &mut db);
            assert_eq!(value, kg.value(&a, &b));
            let step = 1e-6;
            for i in 0..n {
                let central = |v: &[f64], kg: &mut Kg, is_a: bool| {
                    let mut plus = v.to_vec();
                    let mut minus = v.to_vec();
                    plus[i] += step;
                    minus[i] -= step;
                    let (hp, hm) = if is_a {
                        (kg.value(&plus, &b), kg.value(&minus, &b))
                    } else {
                        (kg.value(&a, &plus), kg.value(&a, &minus))
                    };
                    (hp - hm) / (2.0 * step)
                };
                let fd_a = central(&a, &mut kg, true);
                let fd_b = central(&b, &mut kg, false);
                // A tie in a (at the maximum) or in b is a kink: check where h is smooth.
                let tie = |v: &[f64]| (0..n).any(|j| j != i && v[j] == v[i]);
                if !tie(&a) {
                    assert!(
                        (da[i] - fd_a).abs() < 1e-6,
                        "{name} ∂a[{i}]: {} vs {fd_a}",
                        da[i]
                    );
                }
                if !tie(&b) {
                    assert!(
                        (db[i] - fd_b).abs() < 1e-6,
                        "{name} ∂b[{i}]: {} vs {fd_b}",
                        db[i]
                    );
                }
            }
            // Translation invariance: the a-gradient sums to 0.
            assert!(
                da.iter().sum::<f64>().abs() < 1e-12,
                "{name}: Σ ∂a = {}",
                da.iter().sum::<f64>()
            );
        }
    }

    #[test]
    fn dominated_lines_get_no_gradient() {
        let (mut da, mut db) = ([1.0; 4], [1.0; 4]);
        Kg::new().value_and_grad(
            &[0.0, 0.0, -5.0, -1.0],
            &[-1.0, 1.0, 0.0, 1.0],
            &mut da,
            &mut db,
        );
        assert_eq!((da[2], db[2], da[3], db[3]), (0.0, 0.0, 0.0, 0.0));
    }
}
