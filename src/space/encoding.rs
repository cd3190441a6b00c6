//! The model's coordinates z of a design point: what the GP and the acquisition's search see.
//! Linear parameters enter as they are, log-scale ones as ln θ, an integer as its value (in ln
//! for a log-scale integer) and a categorical parameter as a one-hot block, one coordinate in
//! [0, 1] per choice. Every z the search meets is snapped (decoded to a valid θ and encoded
//! again) before the criterion sees it, and refinement moves only the continuous coordinates,
//! so the criterion is only ever evaluated where the GP's input is rounded — the effect of
//! rounding inside the kernel (Garrido-Merchán & Hernández-Lobato 2020) without changing the
//! kernel. A box of linear floats is its own encoding, bit for bit.

use super::{ParamType, Space};

/// Up to this many combinations of categories, a search screens each of them equally often.
pub const MAX_ENUMERATED: usize = 64;

impl Space {
    /// True when every parameter is a linear float: z = θ and nothing is ever snapped.
    pub fn is_continuous(&self) -> bool {
        self.params()
            .iter()
            .all(|p| p.kind == ParamType::Float && !p.is_log())
    }

    /// The number of model coordinates (a categorical parameter takes one per choice).
    pub fn model_dim(&self) -> usize {
        self.params()
            .iter()
            .map(|p| p.choices.as_ref().map_or(1, Vec::len))
            .sum()
    }

    /// The box of the model's coordinates. An integer's interval reaches half a step beyond
    /// its bounds, so that uniform z gives every integer the same share after rounding.
    pub fn model_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let mut lo = Vec::with_capacity(self.model_dim());
        let mut hi = Vec::with_capacity(self.model_dim());
        for p in self.params() {
            let half = if p.kind == ParamType::Int { 0.5 } else { 0.0 };
            match p.kind {
                ParamType::Categorical => {
                    lo.extend(p.choice_names().iter().map(|_| 0.0));
                    hi.extend(p.choice_names().iter().map(|_| 1.0));
                }
                _ if p.is_log() => {
                    lo.push((p.lo() - half).ln());
                    hi.push((p.hi() + half).ln());
                }
                _ => {
                    lo.push(p.lo() - half);
                    hi.push(p.hi() + half);
                }
            }
        }
        (lo, hi)
    }

    /// The widths of the model's box: they scale the length-scale priors, as the box's widths
    /// did when every parameter was a linear float.
    pub fn model_widths(&self) -> Vec<f64> {
        let (lo, hi) = self.model_bounds();
        lo.iter().zip(&hi).map(|(l, h)| h - l).collect()
    }

    /// Which model coordinates stay fixed while a search refines a point (ints, categories).
    pub fn model_discrete(&self) -> Vec<bool> {
        self.params()
            .iter()
            .flat_map(|p| {
                let n = p.choices.as_ref().map_or(1, Vec::len);
                std::iter::repeat_n(p.is_discrete(), n)
            })
            .collect()
    }

    /// z of a valid θ (in the engine's numeric form).
    pub fn encode(&self, theta: &[f64]) -> Vec<f64> {
        if self.is_continuous() {
            return theta.to_vec();
        }
        let mut z = Vec::with_capacity(self.model_dim());
        for (p, &x) in self.params().iter().zip(theta) {
            match p.kind {
                ParamType::Categorical => {
                    let k = x as usize;
                    z.extend((0..p.choice_names().len()).map(|i| f64::from(u8::from(i == k))));
                }
                _ if p.is_log() => z.push(x.ln()),
                _ => z.push(x),
            }
        }
        z
    }

    /// The valid θ nearest to any z of the model's box: log coordinates exponentiated,
    /// integers rounded, a category the largest of its block (the first on a tie), each
    /// clamped to its bounds.
    pub fn decode(&self, z: &[f64]) -> Vec<f64> {
        if self.is_continuous() {
            return self
                .params()
                .iter()
                .zip(z)
                .map(|(p, &x)| x.clamp(p.lo(), p.hi()))
                .collect();
        }
        let mut theta = Vec::with_capacity(self.dim());
        let mut at = 0;
        for p in self.params() {
            match p.kind {
                ParamType::Categorical => {
                    let k = p.choice_names().len();
                    let block = &z[at..at + k];
                    let best = (0..k).fold(0, |b, i| if block[i] > block[b] { i } else { b });
                    theta.push(best as f64);
                    at += k;
                }
                kind => {
                    let x = if p.is_log() { z[at].exp() } else { z[at] };
                    // + 0.0 turns a rounded -0 into 0, so equal integers have equal bits.
                    let x = if kind == ParamType::Int {
                        x.round() + 0.0
                    } else {
                        x
                    };
                    theta.push(x.clamp(p.lo(), p.hi()));
                    at += 1;
                }
            }
        }
        theta
    }

    /// z moved to the model coordinates of the nearest valid θ.
    pub fn snap(&self, z: &[f64]) -> Vec<f64> {
        if self.is_continuous() {
            return z.to_vec();
        }
        self.encode(&self.decode(z))
    }

    /// A search's candidates from space-filling points of the model's box: when the
    /// categories have at most `MAX_ENUMERATED` combinations, point i takes combination
    /// i mod their number (so each is screened equally often); then every point is snapped
    /// and only the first of each distinct result kept (the same valid θ is scored once).
    pub fn candidates(&self, zs: Vec<Vec<f64>>) -> Vec<Vec<f64>> {
        if self.is_continuous() {
            return zs;
        }
        let blocks: Vec<(usize, usize)> = self.category_blocks();
        let combinations: usize = blocks.iter().map(|&(_, k)| k).product();
        let enumerate = !blocks.is_empty() && combinations <= MAX_ENUMERATED;
        let mut seen = std::collections::HashSet::new();
        zs.into_iter()
            .enumerate()
            .map(|(i, mut z)| {
                if enumerate {
                    let mut rest = i % combinations;
                    for &(at, k) in &blocks {
                        for (j, c) in z[at..at + k].iter_mut().enumerate() {
                            *c = f64::from(u8::from(j == rest % k));
                        }
                        rest /= k;
                    }
                }
                self.snap(&z)
            })
            .filter(|z| seen.insert(z.iter().map(|v| v.to_bits()).collect::<Vec<u64>>()))
            .collect()
    }

    /// Where each categorical parameter's one-hot block starts, and its size.
    fn category_blocks(&self) -> Vec<(usize, usize)> {
        let mut at = 0;
        let mut out = Vec::new();
        for p in self.params() {
            let k = p.choices.as_ref().map_or(1, Vec::len);
            if p.kind == ParamType::Categorical {
                out.push((at, k));
            }
            at += k;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::super::Param;
    use super::*;

    fn mixed() -> Space {
        Space::new(
            vec![
                Param::categorical("metal", &["Fe", "Co", "Ni"]),
                Param::int("cycles", 1, 8),
                Param::float("pressure", 1e-3, 1.0).log(),
                Param::float("t", -1.0, 2.0),
                Param::int("batch", 16, 256).log(),
            ],
            vec![1, 3],
            None,
        )
        .unwrap()
    }

    #[test]
    fn encodes_each_type_in_its_own_coordinates() {
        let s = mixed();
        assert_eq!(s.model_dim(), 7);
        let z = s.encode(&[2.0, 5.0, 0.01, 0.5, 64.0]);
        assert_eq!(&z[..4], &[0.0, 0.0, 1.0, 5.0]);
        assert!((z[4] - 0.01f64.ln()).abs() < 1e-15);
        assert_eq!(z[5], 0.5);
        assert!((z[6] - 64f64.ln()).abs() < 1e-15);
        let (lo, hi) = s.model_bounds();
        assert_eq!(&lo[..4], &[0.0, 0.0, 0.0, 0.5]);
        assert_eq!(&hi[..4], &[1.0, 1.0, 1.0, 8.5]);
        assert!((hi[4] - lo[4] - 1000f64.ln()).abs() < 1e-12);
        assert_eq!(
            s.model_discrete(),
            vec![true, true, true, true, false, false, true]
        );
    }

    #[test]
    fn decoding_rounds_to_valid_values_and_inverts_encoding() {
        let s = mixed();
        for theta in [
            vec![0.0, 1.0, 1e-3, -1.0, 16.0],
            vec![1.0, 8.0, 1.0, 2.0, 256.0],
            vec![2.0, 4.0, 0.0316, 0.25, 100.0],
        ] {
            let back = s.decode(&s.encode(&theta));
            for (a, b) in back.iter().zip(&theta) {
                assert!((a - b).abs() <= 1e-12 * b.abs(), "{back:?} vs {theta:?}");
            }
            assert!(s.check_theta(&back).is_ok());
        }
        // Off-grid z: the largest of the block, rounded integers (in ln for batch), clamped.
        let z = [0.2, 0.9, 0.4, 8.49, -9.0, 7.0, 100f64.ln() + 0.001];
        assert_eq!(s.decode(&z), vec![1.0, 8.0, 1e-3, 2.0, 100.0]);
        let z = [0.5, 0.5, 0.5, 0.5, 0.0, -1.0, 0.0];
        assert_eq!(s.decode(&z), vec![0.0, 1.0, 1.0, -1.0, 16.0]);
    }

    #[test]
    fn uniform_model_points_give_every_integer_and_choice_its_share() {
        let s = Space::new(
            vec![
                Param::int("k", 0, 3),
                Param::categorical("c", &["a", "b", "c"]),
            ],
            vec![1],
            None,
        )
        .unwrap();
        let (lo, hi) = s.model_bounds();
        let mut counts = [[0usize; 3]; 4];
        let n = 12_000;
        let mut rng = crate::design::seeded(7, 0);
        for z in crate::design::latin_hypercube(n, &lo, &hi, &mut rng) {
            let t = s.decode(&z);
            counts[t[0] as usize][t[1] as usize] += 1;
        }
        for row in counts {
            for c in row {
                let share = c as f64 / n as f64;
                assert!((share - 1.0 / 12.0).abs() < 0.02, "{counts:?}");
            }
        }
    }

    #[test]
    fn a_box_of_linear_floats_is_its_own_encoding() {
        let s = Space::new(vec![Param::float("a", 0.0, 9.0)], vec![1], None).unwrap();
        assert!(s.is_continuous());
        let z = vec![vec![3.3], vec![3.3], vec![0.1]];
        assert_eq!(s.candidates(z.clone()), z);
        assert_eq!(s.encode(&[3.3]), vec![3.3]);
        assert_eq!(s.model_widths(), vec![9.0]);
    }

    #[test]
    fn candidates_cover_every_combination_of_categories_and_are_distinct() {
        let s = Space::new(
            vec![
                Param::categorical("a", &["x", "y", "z"]),
                Param::float("t", 0.0, 1.0),
                Param::categorical("b", &["u", "v"]),
                Param::int("n", 0, 1),
            ],
            vec![1],
            None,
        )
        .unwrap();
        let (lo, hi) = s.model_bounds();
        let mut rng = crate::design::seeded(3, 1);
        let zs = crate::design::latin_hypercube(60, &lo, &hi, &mut rng);
        let cands = s.candidates(zs);
        let mut per = std::collections::BTreeMap::new();
        for z in &cands {
            assert_eq!(&s.snap(z), z);
            let t = s.decode(z);
            *per.entry((t[0] as u8, t[2] as u8)).or_insert(0) += 1;
        }
        assert_eq!(per.len(), 6, "{per:?}");
        assert!(per.values().all(|&n| n == 10), "{per:?}");
        // Only an int and a category: 2 × 3 valid points, each kept once.
        let small = Space::new(
            vec![
                Param::int("n", 0, 1),
                Param::categorical("c", &["a", "b", "c"]),
            ],
            vec![1],
            None,
        )
        .unwrap();
        let (lo, hi) = small.model_bounds();
        let zs = crate::design::latin_hypercube(50, &lo, &hi, &mut rng);
        assert_eq!(small.candidates(zs).len(), 6);
    }
}
