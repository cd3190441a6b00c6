//! Seeded subsamples of the history stratified by budget: each budget keeps its share of the
//! points (largest remainders), and within a budget the points are a uniform random choice.
//! Evenly spaced picks would alias with the order of checkpointed runs (τ₁, τ₂, τ₃, τ₁, …:
//! every third point of 900 is at τ₁ alone); a stratified draw cannot.

use rand::Rng;

/// `k` of the indices `idx` (all of them if k ≥ len), each budget (`stratum(i)` < `strata`)
/// represented in proportion to its count, in the order of `idx`. A pure function of its
/// arguments and the generator's state.
pub(super) fn stratified(
    idx: &[usize],
    k: usize,
    strata: usize,
    stratum: impl Fn(usize) -> usize,
    rng: &mut impl Rng,
) -> Vec<usize> {
    if k >= idx.len() {
        return idx.to_vec();
    }
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); strata];
    for (pos, &i) in idx.iter().enumerate() {
        members[stratum(i)].push(pos);
    }
    let quotas = quotas(&members.iter().map(Vec::len).collect::<Vec<_>>(), k);
    let mut chosen: Vec<usize> = Vec::with_capacity(k);
    for (m, q) in members.iter_mut().zip(quotas) {
        // A partial Fisher–Yates shuffle: the first q of m are a uniform q-subset.
        for j in 0..q {
            let r = rng.random_range(j..m.len());
            m.swap(j, r);
        }
        chosen.extend_from_slice(&m[..q]);
    }
    chosen.sort_unstable();
    chosen.into_iter().map(|pos| idx[pos]).collect()
}

/// k split over strata of the given sizes in proportion, by largest remainder (ties to the
/// earlier stratum); no quota exceeds its stratum, and they sum to min(k, total).
fn quotas(sizes: &[usize], k: usize) -> Vec<usize> {
    let total: usize = sizes.iter().sum();
    let k = k.min(total);
    if total == 0 {
        return vec![0; sizes.len()];
    }
    let mut q: Vec<usize> = sizes.iter().map(|&s| s * k / total).collect();
    let mut rest: Vec<(usize, usize)> = sizes
        .iter()
        .enumerate()
        .map(|(b, &s)| (s * k % total, b))
        .collect();
    rest.sort_by(|x, y| y.0.cmp(&x.0).then(x.1.cmp(&y.1)));
    let short = k - q.iter().sum::<usize>();
    for &(_, b) in rest.iter().take(short) {
        q[b] += 1;
    }
    q
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    /// 900 checkpointed observations (τ₁, τ₂, τ₃ repeating) thinned to 300: 100 at each budget,
    /// where every third point would have been 300 at τ₁.
    #[test]
    fn every_budget_keeps_its_share() {
        let idx: Vec<usize> = (0..900).collect();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        let sub = stratified(&idx, 300, 3, |i| i % 3, &mut rng);
        assert_eq!(sub.len(), 300);
        let mut count = [0; 3];
        for i in &sub {
            count[i % 3] += 1;
        }
        assert_eq!(count, [100, 100, 100]);
        assert!(sub.windows(2).all(|w| w[0] < w[1]), "in history order");
        // Unequal shares stay in proportion: 600 / 200 / 100 → 200 / 67 / 33 of 300.
        let stratum = |i: usize| match i % 9 {
            0..=5 => 0,
            6 | 7 => 1,
            _ => 2,
        };
        let sub = stratified(&idx, 300, 3, stratum, &mut rng);
        let mut count = [0; 3];
        for &i in &sub {
            count[stratum(i)] += 1;
        }
        assert_eq!(count, [200, 67, 33]);
        // Spread over the history, not bunched: each third of it holds about a third.
        let thirds = [0, 1, 2].map(|t| sub.iter().filter(|&&i| i / 300 == t).count());
        assert!(
            thirds.iter().all(|&c| (70..=130).contains(&c)),
            "{thirds:?}"
        );
    }

    #[test]
    fn the_same_generator_gives_the_same_subsample() {
        let idx: Vec<usize> = (10..500).step_by(2).collect();
        let draw = || {
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(9);
            stratified(&idx, 40, 4, |i| i % 4, &mut rng)
        };
        assert_eq!(draw(), draw());
        assert_eq!(
            stratified(
                &idx,
                1000,
                4,
                |i| i % 4,
                &mut Xoshiro256PlusPlus::seed_from_u64(1)
            ),
            idx
        );
    }
}
