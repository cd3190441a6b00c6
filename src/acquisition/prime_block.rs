//! The covariance block between BESD's Θ′ and the distinct observed θs, M[i][u] = κ(θ′_i, θ_u)
//! for a symmetric κ (σ² M52), stored in as little memory as its structure allows. Θ′ begins
//! with the observed θs themselves (in the same first-seen order), so its leading p₀ × p₀
//! block is symmetric and kept as a packed lower triangle: at n = 5,000 checkpointed
//! observations (1,667 distinct θs, L = 1,868 lines) 14 MB instead of 25 MB. The rest is kept
//! whole: the leading rows' columns beyond p₀, and every later row.

/// M as three parts: `sym` (rows and columns < p₀, packed lower triangle), `right` (rows < p₀,
/// columns ≥ p₀, row-major) and `below` (rows ≥ p₀, all columns, row-major).
#[derive(Debug, Clone)]
pub struct PrimeBlock {
    p0: usize,
    cols: usize,
    lines: usize,
    sym: Vec<f64>,
    right: Vec<f64>,
    below: Vec<f64>,
}

impl PrimeBlock {
    /// M for `prime` (the lines) against `distinct` (the columns), κ symmetric.
    pub fn new(
        prime: &[Vec<f64>],
        distinct: &[&[f64]],
        kappa: impl Fn(&[f64], &[f64]) -> f64,
    ) -> PrimeBlock {
        let p0 = prime
            .iter()
            .zip(distinct)
            .take_while(|(a, b)| a.as_slice() == **b)
            .count();
        let cols = distinct.len();
        let mut sym = Vec::with_capacity(p0 * (p0 + 1) / 2);
        let mut right = Vec::with_capacity(p0 * (cols - p0));
        for (i, t) in prime[..p0].iter().enumerate() {
            sym.extend(distinct[..=i].iter().map(|d| kappa(t, d)));
            right.extend(distinct[p0..].iter().map(|d| kappa(t, d)));
        }
        let mut below = Vec::with_capacity((prime.len() - p0) * cols);
        for t in &prime[p0..] {
            below.extend(distinct.iter().map(|d| kappa(t, d)));
        }
        PrimeBlock {
            p0,
            cols,
            lines: prime.len(),
            sym,
            right,
            below,
        }
    }

    /// M c for each c of `cs` (each of length U), in one pass over the stored parts.
    pub fn times_many(&self, cs: &[Vec<f64>]) -> Vec<Vec<f64>> {
        let (p0, cols) = (self.p0, self.cols);
        let mut out = vec![vec![0.0; self.lines]; cs.len()];
        for i in 0..p0 {
            let row = &self.sym[i * (i + 1) / 2..][..=i];
            let right = &self.right[i * (cols - p0)..][..cols - p0];
            for (o, c) in out.iter_mut().zip(cs) {
                o[i] += dot(row, &c[..=i]) + dot(right, &c[p0..]);
                let ci = c[i];
                for (ou, m) in o[..i].iter_mut().zip(row) {
                    *ou += m * ci;
                }
            }
        }
        if cols > 0 {
            for (r, row) in self.below.chunks_exact(cols).enumerate() {
                for (o, c) in out.iter_mut().zip(cs) {
                    o[p0 + r] = dot(row, c);
                }
            }
        }
        out
    }

    /// Mᵀ g (g of length L, the result of length U).
    pub fn transpose_times(&self, g: &[f64]) -> Vec<f64> {
        let (p0, cols) = (self.p0, self.cols);
        let mut out = vec![0.0; cols];
        for i in 0..p0 {
            let row = &self.sym[i * (i + 1) / 2..][..=i];
            let right = &self.right[i * (cols - p0)..][..cols - p0];
            let gi = g[i];
            out[i] += dot(row, &g[..=i]);
            for (ou, m) in out[..i].iter_mut().zip(row) {
                *ou += m * gi;
            }
            if gi != 0.0 {
                for (ou, m) in out[p0..].iter_mut().zip(right) {
                    *ou += m * gi;
                }
            }
        }
        if cols > 0 {
            for (row, gi) in self.below.chunks_exact(cols).zip(&g[p0..]) {
                if *gi != 0.0 {
                    for (ou, m) in out.iter_mut().zip(row) {
                        *ou += m * gi;
                    }
                }
            }
        }
        out
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    crate::gp::posterior::dot(a, b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_xoshiro::Xoshiro256PlusPlus;

    /// Both products against the dense matrix, for a Θ′ that starts with all of the distinct
    /// θs, with some of them, and with none.
    #[test]
    fn products_match_the_dense_block() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(4);
        let distinct: Vec<Vec<f64>> = (0..9).map(|_| vec![rng.random(), rng.random()]).collect();
        let extra: Vec<Vec<f64>> = (0..5).map(|_| vec![rng.random(), rng.random()]).collect();
        let kappa =
            |a: &[f64], b: &[f64]| (-(a[0] - b[0]).powi(2) - 2.0 * (a[1] - b[1]).powi(2)).exp();
        let cols: Vec<&[f64]> = distinct.iter().map(Vec::as_slice).collect();
        for lead in [9, 4, 0] {
            let mut prime: Vec<Vec<f64>> = distinct[..lead].to_vec();
            prime.extend(extra.iter().cloned());
            let block = PrimeBlock::new(&prime, &cols, kappa);
            assert_eq!(block.p0, lead);
            let cs: Vec<Vec<f64>> = (0..3)
                .map(|_| (0..9).map(|_| rng.random::<f64>() - 0.5).collect())
                .collect();
            let got = block.times_many(&cs);
            for (c, o) in cs.iter().zip(&got) {
                for (i, t) in prime.iter().enumerate() {
                    let want: f64 = cols.iter().zip(c).map(|(d, c)| kappa(t, d) * c).sum();
                    assert!((o[i] - want).abs() < 1e-14, "lead {lead} row {i}");
                }
            }
            let g: Vec<f64> = (0..prime.len())
                .map(|_| rng.random::<f64>() - 0.5)
                .collect();
            let got = block.transpose_times(&g);
            for (u, d) in cols.iter().enumerate() {
                let want: f64 = prime.iter().zip(&g).map(|(t, g)| kappa(t, d) * g).sum();
                assert!((got[u] - want).abs() < 1e-14, "lead {lead} column {u}");
            }
        }
    }
}
