//! The `random` baseline (docs/acquisition.md): design points of an unending space-filling sequence
//! (Latin hypercubes one after another, [`SpaceFilling`]), all at τ_max, as a pure function of
//! the study's trials.
//!
//! Each trial carries the tag `rand:<i>`, i its index in the sequence; the next trials are those
//! after the largest index handed out, so a restarted server continues where it stopped and
//! never repeats a point. Trials with other tags are ignored.

use crate::design::SpaceFilling;

/// Separates these designs from other space-filling sequences of the same study seed.
const SEED_STREAM: u64 = 0x5241_4E44_4F4D_5345;
const TAG_PREFIX: &str = "rand:";

/// The random-search baseline of one study: its own space-filling sequence, read by the tags
/// of the trials already handed out (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct RandomSearch {
    designs: SpaceFilling,
}

impl RandomSearch {
    /// Random search over `[lows, highs]` in Latin hypercubes of `batch` points (≥ 1).
    pub fn new(lows: &[f64], highs: &[f64], batch: usize, seed: u64) -> RandomSearch {
        RandomSearch {
            designs: SpaceFilling::new(lows, highs, batch, seed ^ SEED_STREAM),
        }
    }

    /// The next `count` points and their tags, given the tags of every trial so far.
    pub fn next<'a>(
        &self,
        tags: impl IntoIterator<Item = &'a str>,
        count: usize,
    ) -> Vec<(Vec<f64>, String)> {
        let start = tags
            .into_iter()
            .filter_map(|tag| tag.strip_prefix(TAG_PREFIX)?.parse::<usize>().ok())
            .max()
            .map_or(0, |last| last + 1);
        self.designs
            .points(start, count)
            .into_iter()
            .zip(start..)
            .map(|(theta, i)| (theta, format!("{TAG_PREFIX}{i}")))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn continues_the_sequence_after_the_last_tag() {
        let random = RandomSearch::new(&[0.0, 0.0], &[1.0, 2.0], 8, 4);
        let first = random.next([], 5);
        let tags: Vec<&str> = first.iter().map(|(_, t)| t.as_str()).collect();
        assert_eq!(tags, ["rand:0", "rand:1", "rand:2", "rand:3", "rand:4"]);
        // Foreign tags are ignored; a gap (a lost trial) is not refilled.
        let more = random.next(["init:9", "rand:1", "hb:0:0:3", "rand:4"], 6);
        assert_eq!(more[0].1, "rand:5");
        assert_eq!(more[5].1, "rand:10");
        // The points are those of the sequence: the first 8 form one Latin hypercube.
        let all: Vec<Vec<f64>> = first.into_iter().chain(more).map(|(p, _)| p).collect();
        let sequence = SpaceFilling::new(&[0.0, 0.0], &[1.0, 2.0], 8, 4 ^ SEED_STREAM);
        assert_eq!(all, sequence.points(0, 11));
        let mut strata: Vec<usize> = all[..8]
            .iter()
            .map(|p| (p[1] / 2.0 * 8.0) as usize)
            .collect();
        strata.sort();
        assert_eq!(strata, (0..8).collect::<Vec<_>>());
    }
}
