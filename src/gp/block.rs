//! One block of rows of the packed Cholesky factor by dense level-3 kernels (faer): with rows
//! 0..s of L in place and k new rows, L21 = K21 L11⁻ᵀ is a blocked triangular solve over
//! panels of L11's rows, and L22 = chol(K22 − L21 L21ᵀ). Building n rows this way costs the
//! same n³/3 flops as n forward substitutions, but at matrix-multiply speed.
//!
//! Everything runs sequentially (`Par::Seq`, faer built without rayon): the engine already
//! spreads its work over the cores with rayon, and a sequential faer gives the same bits for
//! the same shapes on every run, which a restarted server relies on to answer as before.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{
    cholesky_in_place, cholesky_in_place_scratch, LltRegularization,
};
use faer::linalg::matmul::matmul;
use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
use faer::reborrow::{Reborrow, ReborrowMut};
use faer::{Accum, MatMut, MatRef, Par};

/// Rows per block, and the panel width of the triangular solve.
pub const BLOCK: usize = 128;

/// Appends rows s..s+k of L to the packed rows `chol` (which hold rows 0..s), given
/// `cross` = K21ᵀ (s × k, column-major: column r holds k(x_{s+r}, x_j) for j < s) and
/// `corner` = K22 with the noise on its diagonal (k × k, column-major, lower triangle read).
/// Both are overwritten. False on a non-positive or non-finite pivot, `chol` then unchanged.
pub fn factor_rows(chol: &mut Vec<f64>, s: usize, cross: &mut [f64], corner: &mut [f64]) -> bool {
    let k = corner.len().isqrt();
    debug_assert_eq!(corner.len(), k * k);
    debug_assert_eq!(cross.len(), s * k);
    debug_assert_eq!(chol.len(), s * (s + 1) / 2);
    let mut x = MatMut::from_column_major_slice_mut(cross, s, k);
    // L11 X = K21ᵀ, one panel of L11's rows at a time: the panel's rows (contiguous in the
    // packed layout) are copied into a dense row-major slab for faer.
    let mut slab = Vec::new();
    let mut j0 = 0;
    while j0 < s {
        let p = BLOCK.min(s - j0);
        let w = j0 + p;
        slab.clear();
        slab.resize(p * w, 0.0);
        for r in 0..p {
            let i = j0 + r;
            let start = i * (i + 1) / 2;
            slab[r * w..r * w + i + 1].copy_from_slice(&chol[start..start + i + 1]);
        }
        let l = MatRef::from_row_major_slice(&slab, p, w);
        let (done, rest) = x.rb_mut().split_at_row_mut(j0);
        let mut panel = rest.subrows_mut(0, p);
        if j0 > 0 {
            matmul(
                panel.rb_mut(),
                Accum::Add,
                l.subcols(0, j0),
                done.rb(),
                -1.0,
                Par::Seq,
            );
        }
        solve_lower_triangular_in_place(l.subcols(j0, p), panel, Par::Seq);
        j0 = w;
    }
    let mut c = MatMut::from_column_major_slice_mut(corner, k, k);
    if s > 0 {
        matmul(
            c.rb_mut(),
            Accum::Add,
            x.rb().transpose(),
            x.rb(),
            -1.0,
            Par::Seq,
        );
    }
    let mut mem = MemBuffer::new(cholesky_in_place_scratch::<f64>(
        k,
        Par::Seq,
        Default::default(),
    ));
    let ok = cholesky_in_place(
        c.rb_mut(),
        LltRegularization::default(),
        Par::Seq,
        MemStack::new(&mut mem),
        Default::default(),
    );
    if ok.is_err() {
        return false;
    }
    chol.reserve(k * s + k * (k + 1) / 2);
    for r in 0..k {
        chol.extend((0..s).map(|j| x[(j, r)]));
        chol.extend((0..=r).map(|q| c[(r, q)]));
    }
    true
}
