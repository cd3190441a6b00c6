//! Space-filling designs of experiments in a box: Latin hypercubes, and an unending sequence of
//! them for when more points are wanted than one design holds (docs/acquisition.md, initial design).
//!
//! Everything is a pure function of its seed. The generators draw only raw 64-bit words from
//! xoshiro256++ (a fixed, published algorithm) and turn them into shuffles and uniforms here, so
//! a design does not change with the version of `rand`: a restarted or upgraded server that
//! recomputes design point i gets the point it handed out before.

use rand::RngCore;
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::seed;

/// `n` points of a Latin hypercube in the box `[lows, highs]`: each coordinate's interval is cut
/// into `n` equal strata and each stratum holds exactly one point, placed uniformly inside it;
/// the strata are matched across coordinates by independent random permutations.
///
/// Panics if `lows` and `highs` differ in length (a caller bug; a `Space` is valid by
/// construction).
pub fn latin_hypercube<R: RngCore + ?Sized>(
    n: usize,
    lows: &[f64],
    highs: &[f64],
    rng: &mut R,
) -> Vec<Vec<f64>> {
    assert_eq!(
        lows.len(),
        highs.len(),
        "lows and highs must have one entry per coordinate"
    );
    let mut points = vec![Vec::with_capacity(lows.len()); n];
    let mut strata: Vec<usize> = (0..n).collect();
    for (&low, &high) in lows.iter().zip(highs) {
        shuffle(&mut strata, rng);
        for (point, &stratum) in points.iter_mut().zip(&strata) {
            let u = (stratum as f64 + unit(rng)) / n as f64;
            point.push((low + u * (high - low)).clamp(low, high));
        }
    }
    points
}

/// An unending space-filling sequence in a box: Latin hypercubes of `batch` points one after
/// another, hypercube k drawn from a generator seeded by (seed, k). So the first `batch` points
/// are one Latin hypercube, every later run of `batch` points aligned on a multiple of `batch`
/// is another, and point i is a pure function of (box, batch, seed, i).
#[derive(Debug, Clone, PartialEq)]
pub struct SpaceFilling {
    lows: Vec<f64>,
    highs: Vec<f64>,
    batch: usize,
    seed: u64,
}

impl SpaceFilling {
    /// Panics if `lows` and `highs` differ in length or `batch` is 0 (caller bugs).
    pub fn new(lows: &[f64], highs: &[f64], batch: usize, seed: u64) -> SpaceFilling {
        assert_eq!(
            lows.len(),
            highs.len(),
            "lows and highs must have one entry per coordinate"
        );
        assert!(batch > 0, "a space-filling batch holds at least one point");
        SpaceFilling {
            lows: lows.to_vec(),
            highs: highs.to_vec(),
            batch,
            seed,
        }
    }

    pub fn batch_size(&self) -> usize {
        self.batch
    }

    /// Latin hypercube number `k` of the sequence (points `k·batch .. (k+1)·batch`).
    pub fn batch(&self, k: u64) -> Vec<Vec<f64>> {
        latin_hypercube(
            self.batch,
            &self.lows,
            &self.highs,
            &mut seeded(self.seed, k),
        )
    }

    /// Points `start .. start + count` of the sequence.
    pub fn points(&self, start: usize, count: usize) -> Vec<Vec<f64>> {
        let mut out = Vec::with_capacity(count);
        let mut index = start;
        while out.len() < count {
            let k = index / self.batch;
            let batch = self.batch(k as u64);
            let from = index - k * self.batch;
            let take = (self.batch - from).min(count - out.len());
            out.extend(batch.into_iter().skip(from).take(take));
            index += take;
        }
        out
    }

    /// Point `index` of the sequence.
    pub fn point(&self, index: usize) -> Vec<f64> {
        self.points(index, 1).remove(0)
    }
}

/// A generator for stream `stream` of `seed`: both are hashed (see `crate::seed`) so that
/// nearby seeds and streams give unrelated sequences.
pub fn seeded(seed: u64, stream: u64) -> Xoshiro256PlusPlus {
    seed::generator(seed::chain(0, &[seed, stream]))
}

/// Uniform on [0, 1) with 53 random bits.
fn unit<R: RngCore + ?Sized>(rng: &mut R) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Fisher–Yates; the index comes from the high word of a 64×64-bit product (bias below 2⁻⁴⁰
/// for any slice that fits in memory).
fn shuffle<T, R: RngCore + ?Sized>(items: &mut [T], rng: &mut R) {
    for i in (1..items.len()).rev() {
        let j = ((u128::from(rng.next_u64()) * (i as u128 + 1)) >> 64) as usize;
        items.swap(i, j);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LOWS: [f64; 3] = [0.0, -1.2, 5.0];
    const HIGHS: [f64; 3] = [9.0, 0.6, 5.5];

    /// Panics unless every coordinate has exactly one point in each of the n strata.
    fn assert_latin(points: &[Vec<f64>]) {
        let n = points.len();
        for d in 0..LOWS.len() {
            let mut seen = vec![false; n];
            for p in points {
                let (low, high) = (LOWS[d], HIGHS[d]);
                assert!(
                    (low..=high).contains(&p[d]),
                    "{} outside [{low}, {high}]",
                    p[d]
                );
                let stratum = (((p[d] - low) / (high - low)) * n as f64).floor() as usize;
                let stratum = stratum.min(n - 1);
                assert!(!seen[stratum], "coordinate {d}: stratum {stratum} twice");
                seen[stratum] = true;
            }
        }
    }

    #[test]
    fn latin_hypercube_has_one_point_per_stratum() {
        for n in [1, 2, 7, 81, 500] {
            let points = latin_hypercube(n, &LOWS, &HIGHS, &mut seeded(3, n as u64));
            assert_eq!(points.len(), n);
            assert!(points.iter().all(|p| p.len() == LOWS.len()));
            assert_latin(&points);
        }
        assert!(latin_hypercube(0, &LOWS, &HIGHS, &mut seeded(0, 0)).is_empty());
    }

    #[test]
    fn points_fill_their_strata_uniformly() {
        // Position inside the stratum is uniform: its mean over many points is 1/2, its
        // variance 1/12 (standard errors 0.0029 and 0.00075 for 10,000 points; 4 of each allowed).
        let n = 10_000;
        let points = latin_hypercube(n, &[0.0], &[1.0], &mut seeded(5, 0));
        let offsets: Vec<f64> = points
            .iter()
            .map(|p| p[0] * n as f64 - (p[0] * n as f64).floor())
            .collect();
        let mean = offsets.iter().sum::<f64>() / n as f64;
        let var = offsets.iter().map(|o| (o - mean).powi(2)).sum::<f64>() / n as f64;
        assert!((mean - 0.5).abs() < 0.012, "mean offset {mean}");
        assert!((var - 1.0 / 12.0).abs() < 0.003, "offset variance {var}");
    }

    #[test]
    fn sequence_is_deterministic_and_batched() {
        let seq = SpaceFilling::new(&LOWS, &HIGHS, 10, 42);
        let first = seq.points(0, 35);
        assert_eq!(
            first,
            SpaceFilling::new(&LOWS, &HIGHS, 10, 42).points(0, 35)
        );
        for k in 0..3 {
            assert_latin(&first[k * 10..(k + 1) * 10]);
            assert_eq!(first[k * 10..(k + 1) * 10], seq.batch(k as u64)[..]);
        }
        // Any window is the same slice of the sequence.
        assert_eq!(seq.points(7, 20), first[7..27]);
        assert_eq!(seq.point(33), first[33]);
        // Different seeds, different batches, different points.
        assert_ne!(
            SpaceFilling::new(&LOWS, &HIGHS, 10, 43).points(0, 10),
            first[..10]
        );
        assert_ne!(first[..10], first[10..20]);
    }

    #[test]
    fn designs_do_not_depend_on_rand() {
        // Batch 3 of seed 7, from an independent Python transcription of the published
        // SplitMix64 and xoshiro256++ with the shuffle and uniforms above. A change here would
        // break restarts that recompute handed-out points.
        let want = [
            [0.266_006_596_990_403_63, 0.430_619_076_111_399_93],
            [7.973_885_442_351_026, -0.042_725_677_828_317_6],
            [5.138_733_199_560_916, -0.855_986_419_563_667_5],
        ];
        let got = SpaceFilling::new(&[0.0, -1.2], &[9.0, 0.6], 3, 7).batch(3);
        for (g, w) in got.iter().zip(want) {
            assert!(
                g.iter().zip(w).all(|(g, w)| (g - w).abs() < 1e-14),
                "{got:?}"
            );
        }
    }
}
