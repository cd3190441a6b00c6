//! The one maximiser of the engine's acquisition criteria: score every candidate θ at every arm
//! (budget) of the criterion, then refine the best few (θ, arm) pairs by L-BFGS-B with the
//! criterion's analytic gradient, keeping the best point seen. Screening is cheap per θ and
//! batched (BESD's solves share passes over the factor); refinement is what finds the peak
//! between candidates. It runs in the screen's frame (`optimize::Frame`), so it moves as far
//! at a gain per cost of 10⁻⁶ as at one of 1.

use rayon::prelude::*;

use crate::optimize::{maximize, Frame, Settings as OptSettings};

/// θs screened together: their solves share passes over the Cholesky factor.
const SCREEN_BATCH: usize = 8;

/// A function of θ to maximise, at one of a few arms (BESD: the budgets; EI and LCB: τ_max
/// alone). Values are in the maximise frame; a non-finite value marks a θ as unusable.
pub(super) trait Criterion: Sync {
    /// Working memory one thread reuses across evaluations.
    type Scratch: Send;

    fn scratch(&self) -> Self::Scratch;

    /// The value of each θ of `batch` at every arm: `out[i][arm]`.
    fn screen(&self, batch: &[Vec<f64>], scratch: &mut Self::Scratch) -> Vec<Vec<f64>>;

    /// The value at one arm and its gradient in θ.
    fn value_grad(&self, theta: &[f64], arm: usize, scratch: &mut Self::Scratch)
        -> (f64, Vec<f64>);

    /// How long one refinement may run.
    fn refine_settings(&self) -> OptSettings {
        OptSettings::default()
    }
}

/// What the search found.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Best {
    pub theta: Vec<f64>,
    pub arm: usize,
    pub value: f64,
}

/// Maximises `criterion` over the box [lo, hi]: every candidate screened at every arm, the best
/// `starts` pairs refined, each from its own start (in parallel). Ties go to the earlier
/// candidate and arm, so the answer is a function of the inputs alone. With no usable candidate
/// it answers the first one at arm 0 with value 0. Coordinates marked `discrete` (integers,
/// categories: candidates come snapped) keep their start's value while a start is refined.
///
/// `taken` are (θ, arm) pairs already handed out and still to come: the answer is never one
/// of them exactly (unless every screened pair is). Their fantasies leave a repeat only the
/// gain of averaging noise, yet refinement that ends on the same bound (a corner, typically)
/// would hand the same trial to two workers.
pub(super) fn maximise<C: Criterion>(
    criterion: &C,
    candidates: &[Vec<f64>],
    starts: usize,
    lo: &[f64],
    hi: &[f64],
    discrete: &[bool],
    taken: &[(Vec<f64>, usize)],
) -> Best {
    let scores: Vec<Vec<f64>> = candidates
        .par_chunks(SCREEN_BATCH)
        .map_init(
            || criterion.scratch(),
            |s, chunk| criterion.screen(chunk, s),
        )
        .flatten()
        .collect();
    let mut pairs: Vec<(f64, usize, usize)> = scores
        .iter()
        .enumerate()
        .flat_map(|(i, s)| s.iter().enumerate().map(move |(arm, v)| (*v, i, arm)))
        .filter(|p| p.0.is_finite())
        .collect();
    pairs.sort_by(|a, b| b.0.total_cmp(&a.0).then((a.1, a.2).cmp(&(b.1, b.2))));
    let is_taken = |theta: &[f64], arm: usize| taken.iter().any(|(t, a)| *a == arm && t == theta);
    let first_free = pairs
        .iter()
        .find(|p| !is_taken(&candidates[p.1], p.2))
        .or(pairs.first());
    let Some(&(v0, i0, arm0)) = first_free else {
        return Best {
            theta: candidates[0].clone(),
            arm: 0,
            value: 0.0,
        };
    };
    let settings = criterion.refine_settings();
    let frame = Frame::of_screen(pairs.iter().map(|p| p.0)).expect("a finite pair");
    let refined: Vec<Best> = pairs
        .iter()
        .take(starts)
        .collect::<Vec<_>>()
        .par_iter()
        .filter_map(|&&(_, i, arm)| {
            let mut scratch = criterion.scratch();
            let (lo, hi) = pinned(&candidates[i], lo, hi, discrete);
            maximize(
                |x| criterion.value_grad(x, arm, &mut scratch),
                std::slice::from_ref(&candidates[i]),
                &lo,
                &hi,
                settings,
                frame,
            )
            .map(|(theta, value)| Best { theta, arm, value })
        })
        .collect();
    let mut best = Best {
        theta: candidates[i0].clone(),
        arm: arm0,
        value: v0,
    };
    for r in refined {
        if r.value > best.value && !is_taken(&r.theta, r.arm) {
            best = r;
        }
    }
    best
}

/// The box of one refinement: the discrete coordinates of `start` fixed, the rest free.
fn pinned(start: &[f64], lo: &[f64], hi: &[f64], discrete: &[bool]) -> (Vec<f64>, Vec<f64>) {
    let fix = |bound: &[f64]| -> Vec<f64> {
        (0..bound.len())
            .map(|j| if discrete[j] { start[j] } else { bound[j] })
            .collect()
    };
    (fix(lo), fix(hi))
}

#[cfg(test)]
mod tests {
    use super::*;

    const PEAK: [f64; 2] = [0.3712, 0.6183];

    /// offset + scale · exp(−|θ − PEAK|² / 0.1), at one arm.
    struct Bump {
        scale: f64,
        offset: f64,
    }

    impl Bump {
        fn at(&self, t: &[f64]) -> (f64, Vec<f64>) {
            let r2: f64 = t.iter().zip(PEAK).map(|(x, c)| (x - c).powi(2)).sum();
            let e = self.scale * (-r2 / 0.1).exp();
            let g = t.iter().zip(PEAK).map(|(x, c)| -e * 2.0 * (x - c) / 0.1);
            (self.offset + e, g.collect())
        }
    }

    impl Criterion for Bump {
        type Scratch = ();
        fn scratch(&self) {}
        fn screen(&self, batch: &[Vec<f64>], _: &mut ()) -> Vec<Vec<f64>> {
            batch.iter().map(|t| vec![self.at(t).0]).collect()
        }
        fn value_grad(&self, t: &[f64], _: usize, _: &mut ()) -> (f64, Vec<f64>) {
            self.at(t)
        }
    }

    /// A pair handed out already is not answered again, even where it is the maximum.
    #[test]
    fn a_taken_pair_is_not_answered_again() {
        let grid: Vec<Vec<f64>> = vec![PEAK.to_vec(), vec![0.9, 0.9], vec![0.1, 0.9]];
        let bump = Bump {
            scale: 1.0,
            offset: 0.0,
        };
        let (lo, hi) = ([0.0, 0.0], [1.0, 1.0]);
        let free = maximise(&bump, &grid, 2, &lo, &hi, &[false; 2], &[]);
        assert_eq!(free.theta, PEAK.to_vec());
        let again = maximise(
            &bump,
            &grid,
            1,
            &lo,
            &hi,
            &[false; 2],
            &[(PEAK.to_vec(), 0)],
        );
        assert_ne!(again.theta, PEAK.to_vec());
        assert!(again.value < free.value);
    }

    /// The screen (a 5 × 5 grid) misses the peak by about 0.13; refinement must find it to
    /// 10⁻⁴ whatever the criterion's scale and offset (on the raw objective, L-BFGS-B's
    /// test relative to max(|f|, 1) stopped it ~0.05 away at 10⁻⁶).
    #[test]
    fn refinement_reaches_the_peak_at_every_scale_and_offset() {
        let grid: Vec<Vec<f64>> = (0..25)
            .map(|k| vec![(k % 5) as f64 / 4.0, (k / 5) as f64 / 4.0])
            .collect();
        for scale in [1.0, 1e-3, 1e-6] {
            for offset in [0.0, 1e5 * scale] {
                let bump = Bump { scale, offset };
                let screened = grid.iter().map(|t| bump.at(t).0).fold(f64::MIN, f64::max);
                let best = maximise(&bump, &grid, 2, &[0.0, 0.0], &[1.0, 1.0], &[false; 2], &[]);
                let miss = best
                    .theta
                    .iter()
                    .zip(PEAK)
                    .map(|(x, c)| (x - c).abs())
                    .fold(0.0, f64::max);
                assert!(miss < 1e-4, "scale {scale} offset {offset}: {best:?}");
                assert!(
                    best.value > screened,
                    "scale {scale}: no gain over the screen"
                );
            }
        }
    }
}
