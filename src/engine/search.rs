//! The one maximiser of the engine's acquisition criteria: score every candidate θ at every arm
//! (budget) of the criterion, then refine the best few (θ, arm) pairs by L-BFGS-B with the
//! criterion's analytic gradient, keeping the best point seen. Screening is cheap per θ and
//! batched (BESD's solves share passes over the factor); refinement is what finds the peak
//! between candidates.

use rayon::prelude::*;

use crate::optimize::{minimize, Settings as OptSettings};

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
pub(super) fn maximise<C: Criterion>(
    criterion: &C,
    candidates: &[Vec<f64>],
    starts: usize,
    lo: &[f64],
    hi: &[f64],
    discrete: &[bool],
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
    let Some(&(v0, i0, arm0)) = pairs.first() else {
        return Best {
            theta: candidates[0].clone(),
            arm: 0,
            value: 0.0,
        };
    };
    let settings = criterion.refine_settings();
    let refined: Vec<Best> = pairs
        .iter()
        .take(starts)
        .collect::<Vec<_>>()
        .par_iter()
        .filter_map(|&&(_, i, arm)| {
            let mut scratch = criterion.scratch();
            let (lo, hi) = pinned(&candidates[i], lo, hi, discrete);
            minimize(
                |x| {
                    let (v, g) = criterion.value_grad(x, arm, &mut scratch);
                    (-v, g.into_iter().map(|d| -d).collect())
                },
                std::slice::from_ref(&candidates[i]),
                &lo,
                &hi,
                settings,
            )
            .map(|m| Best {
                theta: m.x,
                arm,
                value: -m.value,
            })
        })
        .collect();
    let mut best = Best {
        theta: candidates[i0].clone(),
        arm: arm0,
        value: v0,
    };
    for r in refined {
        if r.value > best.value {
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
