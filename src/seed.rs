//! Seeded random streams: every random number in besd comes from a xoshiro256++ generator whose
//! seed is a SplitMix64 hash of a few integers (the study's seed, n, a trial index, …) and of a
//! named [`Purpose`]. Hashing the parts, rather than adding them, makes nearby seeds and indices
//! give unrelated streams, and naming the purpose keeps, say, the fit's stream apart from the
//! suggestion's at the same n.
//!
//! The streams are part of the restart contract: a restarted server recomputes handed-out points
//! and fits from them, and the experiment's CSVs are reproduced from them byte for byte, so the
//! hashes below must never change (the tests pin their values).

use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

/// 2⁶⁴ / φ, SplitMix64's increment (and the engine's starting hash).
pub(crate) const GOLDEN: u64 = 0x9E37_79B9_7F4A_7C15;

/// What a stream is for; its code enters the hash, so each purpose gets its own stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Purpose {
    /// The random starts of a MAP fit of the hyperparameters.
    Fit,
    /// The candidates and Θ′ of a model-based suggestion.
    Suggest,
    /// The search for the recommended θ*.
    Recommend,
    /// The best gain per cost now: the value of one more experiment.
    Gain,
    /// Θ′ of an acquisition picture.
    Acquisition,
    /// The budget-stratified subsamples of the history: a fit's points, the thinned part of
    /// the modelled subset beyond the cap.
    Subsample,
    /// An RL agent's training episodes.
    Train,
    /// An RL agent's evaluation episodes.
    Evaluate,
}

impl Purpose {
    /// The number hashed in; fixed forever (see the module docs).
    const fn code(self) -> u64 {
        match self {
            Purpose::Fit => 0xF17,
            Purpose::Suggest => 0x5E6,
            Purpose::Recommend => 0x4EC,
            Purpose::Gain => 0x6A1,
            Purpose::Acquisition => 0xAC9,
            Purpose::Subsample => 0x5B5,
            Purpose::Train => 1,
            Purpose::Evaluate => 2,
        }
    }
}

/// SplitMix64's output function: a bijective mix of 64 bits.
pub(crate) fn finalise(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// One SplitMix64 step: the increment, then the output function.
pub(crate) fn splitmix(z: u64) -> u64 {
    finalise(z.wrapping_add(GOLDEN))
}

/// The hash chain h ← splitmix(h ⊕ part) over `parts`, from `start`.
pub(crate) fn chain(start: u64, parts: &[u64]) -> u64 {
    parts.iter().fold(start, |h, &p| splitmix(h ^ p))
}

/// The generator seeded by `hash`.
pub(crate) fn generator(hash: u64) -> Xoshiro256PlusPlus {
    Xoshiro256PlusPlus::seed_from_u64(hash)
}

/// The engine's stream for `purpose` at `parts` (study seed, n, …): the chain from [`GOLDEN`]
/// over the parts, then the purpose.
pub(crate) fn engine_stream(purpose: Purpose, parts: &[u64]) -> Xoshiro256PlusPlus {
    generator(splitmix(chain(GOLDEN, parts) ^ purpose.code()))
}

/// The stream of an RL run: (seed, replication, purpose, detail) chained from 0.
pub(crate) fn rl_stream(seed: u64, rep: u64, purpose: Purpose, detail: u64) -> Xoshiro256PlusPlus {
    generator(chain(0, &[seed, rep, purpose.code(), detail]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngCore;

    /// The first outputs of each stream, as computed by the five separate SplitMix64 copies
    /// this module replaced (engine, design, rl/evaluate, worker, experiment/runner), before
    /// the change: `engine::seeded(&[7, 26, 12, 0x5E6])`, `engine::seeded(&[7, 10, 0xF17])`,
    /// `engine::seeded(&[3])`, `design::seeded(7, 3)`, `rl::evaluate::stream(11, 2, 1, 5)`,
    /// `stream(11, 2, 2, 0)`, `worker::trial_seed(42, 9)`, and the runner's below. Any
    /// difference breaks restarts and the committed experiment CSVs.
    #[test]
    fn streams_are_the_ones_before_the_merge() {
        let first = |mut r: Xoshiro256PlusPlus| [r.next_u64(), r.next_u64()];
        assert_eq!(
            first(engine_stream(Purpose::Suggest, &[7, 26, 12])),
            PINNED_ENGINE_SUGGEST
        );
        assert_eq!(
            first(engine_stream(Purpose::Fit, &[7, 10])),
            PINNED_ENGINE_FIT
        );
        assert_eq!(first(generator(chain(GOLDEN, &[3]))), PINNED_ENGINE_PLAIN);
        assert_eq!(first(generator(chain(0, &[7, 3]))), PINNED_DESIGN);
        assert_eq!(first(rl_stream(11, 2, Purpose::Train, 5)), PINNED_RL_TRAIN);
        assert_eq!(
            first(rl_stream(11, 2, Purpose::Evaluate, 0)),
            PINNED_RL_EVAL
        );
        assert_eq!(finalise(42 ^ 9u64.wrapping_mul(GOLDEN)), PINNED_WORKER);
        assert_eq!(
            chain(0x5EED ^ 2u64.wrapping_mul(0xA24B_AED4_963E_E407), &[3, 17]),
            PINNED_RUNNER
        );
    }

    const PINNED_ENGINE_SUGGEST: [u64; 2] = [9194520389615574522, 14804592400788819720];
    const PINNED_ENGINE_FIT: [u64; 2] = [16008001423816860044, 697479476590283269];
    const PINNED_ENGINE_PLAIN: [u64; 2] = [1470647015177171756, 2855546102573020498];
    const PINNED_DESIGN: [u64; 2] = [10076371451302012847, 11721755629401973580];
    const PINNED_RL_TRAIN: [u64; 2] = [14832475046045404257, 9847691333477727386];
    const PINNED_RL_EVAL: [u64; 2] = [11498785739420771299, 11575616020243078435];
    const PINNED_WORKER: u64 = 14737624668983934838;
    /// `experiment::runner::trial_seed(Task::Key, 3, 17)` (Task::Key is 2).
    const PINNED_RUNNER: u64 = 14661475308338270320;
}
