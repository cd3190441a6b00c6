//! Mountain car (docs/tasks.md) and its Q-learning agent with a linear function approximator.
//!
//! Dynamics: v ← clip(v + 0.001·a − 0.0025·cos 3x + 0.001·noise·U(−1, 1), ±0.07), then
//! x ← clip(x + v, [−1.2, 0.6]) with v zeroed at the left wall; the goal is x > 0.5. Reward −1
//! per step, 0 on the step that reaches the goal, γ = 1, episodes capped at 200 steps.
//!
//! Approximator (chosen by measurement, see [`McConfig::default`] and README "Simulation"):
//! tile coding with asymmetrically offset tilings over (x, v), one approximator for every
//! subgoal count i with the count as an input (as the authors' RBFs take it): some tilings
//! also split by the count, the others are shared by all counts, so what is learnt with one
//! count carries over to the others. Q(λ) with eligibility traces λ = 0.2 as the authors used, truncated after
//! [`TRACE_LEN`] steps ((γλ)^TRACE_LEN < 1 %). Traces are not cut after exploratory actions
//! ("naive" Q(λ)), accumulate, and restart with every episode.

use rand::RngCore;

use super::qlearning::{boyan_alpha, Draw, EPSILON};
use super::shaping::McShaping;

pub const X_MIN: f64 = -1.2;
pub const X_MAX: f64 = 0.6;
pub const V_MAX: f64 = 0.07;
pub const X_GOAL: f64 = 0.5;

/// Tilings of the tile coder (fixed at compile time so the per-tiling loops unroll; 8 and
/// 12 were measured worse, see README "Simulation").
pub const TILINGS: usize = 16;
pub const TRACE_LEN: usize = 3;
/// Ring capacity for the trace (a power of two, so indexing is a mask).
const TRACE_RING: usize = 4;

/// The approximator's settings; `Default` is the measured choice.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct McConfig {
    /// Tiles per dimension of each tiling.
    pub tiles: usize,
    pub lambda: f64,
    /// Step size α0 of the whole approximator (each tiling gets α0 / tilings).
    pub alpha0: f64,
    /// How many of the [`TILINGS`] tilings also split by the subgoal count (a divisor of
    /// TILINGS, spread evenly over the offsets); the rest are shared by every count. All of
    /// them: a separate weight set per count; none: the count is not seen at all.
    pub count_tilings: usize,
}

impl Default for McConfig {
    /// Measured on 300 plain agents at τ = 10 000 (README "Simulation"): 16 tilings of 5×5
    /// with α0 = 2 and λ = 0.2 learn among the fastest (mean greedy episode 137 steps, 3 %
    /// at the cap); finer grids, fewer tilings or smaller steps learn less in 50 episodes,
    /// and α0 ≥ 3 diverges. One tiling split by the count (`examples/mc_landscape.rs` on
    /// the experiment's test set): a do-nothing design near the start costs 3 % over the
    /// plain agent, against 18 % with all 16 split (a weight set per count), 7 % with 4.
    fn default() -> Self {
        McConfig {
            tiles: 5,
            lambda: 0.2,
            alpha0: 2.0,
            count_tilings: 1,
        }
    }
}

/// Greedy runs averaged into one replication's steps.
pub const GREEDY_RUNS: usize = 10;

/// Boyan's N0 for MC: 0.11·round((τ/200 + τ/130)/2)/0.9 with τ = the task's τ_max.
pub fn n0(tau_max: u64) -> f64 {
    let t = tau_max as f64;
    0.11 * ((t / 200.0 + t / 130.0) / 2.0).round() / 0.9
}

/// One step of the car: action index 0, 1, 2 = push left, none, right; `u` ∈ [−1, 1].
pub fn step(x: f64, v: f64, action: usize, noise: f64, u: f64) -> (f64, f64) {
    let a = action as f64 - 1.0;
    let v = (v + 0.001 * a - 0.0025 * (3.0 * x).cos() + 0.001 * noise * u).clamp(-V_MAX, V_MAX);
    let x2 = x + v;
    if x2 <= X_MIN {
        (X_MIN, 0.0)
    } else {
        (x2.min(X_MAX), v)
    }
}

/// The uniform U(−1, 1) of the velocity noise, from the 28 bits the action choice leaves.
#[inline(always)]
fn noise_uniform(bits: u64) -> f64 {
    ((bits >> 36) as f64 + 0.5) * (2.0 / (1u64 << 28) as f64) - 1.0
}

/// Active tiles of each tiling at a point, as weight-row indices.
type Tiles = [u32; TILINGS];

/// The tile coder: [`TILINGS`] grids of (tiles + 1)² tiles (one extra row and column so every
/// offset grid still covers the box), with asymmetric offsets (1, 3)·t/T of a tile as Sutton
/// & Barto recommend. Tiling t's column is ⌊x̂ + t/T⌋ = ⌊(⌊T·x̂⌋ + t) / T⌋ for x̂ ≥ 0 (x̂ the
/// position in tile units), so one conversion per coordinate serves every tiling and the rest
/// is integer shifts. A tiling that splits by the subgoal count has one grid per count.
#[derive(Debug, Clone, Copy)]
struct Coder {
    tiles: usize,
    /// Row of tiling t's first tile (at count 0).
    base: [u32; TILINGS],
    /// Rows between one count's grid and the next in tiling t (0 if it ignores the count).
    stride: [u32; TILINGS],
    rows: usize,
}

/// log2(TILINGS): the division by T in the column formula.
const TILING_SHIFT: u32 = TILINGS.trailing_zeros();
const _: () = assert!(TILINGS.is_power_of_two());

impl Coder {
    /// `counts` = subgoals + 1 values of the count.
    fn new(tiles: usize, counts: usize, count_tilings: usize) -> Self {
        assert!(
            count_tilings <= TILINGS && (count_tilings == 0 || TILINGS % count_tilings == 0),
            "count_tilings {count_tilings} must divide {TILINGS}"
        );
        let area = ((tiles + 1) * (tiles + 1)) as u32;
        let (mut base, mut stride, mut next) = ([0; TILINGS], [0; TILINGS], 0);
        for t in 0..TILINGS {
            let split = count_tilings > 0 && t % (TILINGS / count_tilings) == 0;
            base[t] = next;
            stride[t] = if split { area } else { 0 };
            next += if split { area * counts as u32 } else { area };
        }
        Coder {
            tiles,
            base,
            stride,
            rows: next as usize,
        }
    }

    fn side(&self) -> usize {
        self.tiles + 1
    }

    #[inline(always)]
    fn tiles(&self, x: f64, v: f64, count: usize) -> Tiles {
        let scale = (self.tiles * TILINGS) as f64;
        // Both in [0, tiles·T]; the clamp keeps the bounds themselves inside.
        let xs = ((x - X_MIN) / (X_MAX - X_MIN) * scale).clamp(0.0, scale) as u32;
        let vs = ((v + V_MAX) / (2.0 * V_MAX) * scale).clamp(0.0, scale) as u32;
        let side = self.side() as u32;
        let top = self.tiles as u32;
        let count = count as u32;
        let mut out = [0u32; TILINGS];
        for (t, o) in (0u32..).zip(out.iter_mut()) {
            let ix = ((xs + t) >> TILING_SHIFT).min(top);
            let iv = ((vs + (3 * t) % TILINGS as u32) >> TILING_SHIFT).min(top);
            let grid = self.base[t as usize] + count * self.stride[t as usize];
            *o = grid + ix * side + iv;
        }
        out
    }
}

/// `NTH3[mask][k]` = the k-th set bit of a 3-bit mask.
const NTH3: [[u8; 3]; 8] = [
    [0, 0, 0],
    [0, 0, 0],
    [1, 0, 0],
    [0, 1, 0],
    [2, 0, 0],
    [0, 2, 0],
    [1, 2, 0],
    [0, 1, 2],
];

#[inline(always)]
fn choose3(q: [f32; 3], bits: u64, explore: bool) -> usize {
    let m = q[0].max(q[1]).max(q[2]);
    let ties = usize::from(q[0] == m) | usize::from(q[1] == m) << 1 | usize::from(q[2] == m) << 2;
    let mask = if explore { 7 } else { ties };
    NTH3[mask][Draw::pick(bits, (mask as u32).count_ones())] as usize
}

/// The environment ξ and fixed settings of one MC learner.
#[derive(Debug, Clone, Copy)]
pub struct McParams {
    pub start_x: f64,
    pub noise: f64,
    pub episode_cap: u32,
    /// The task's τ_max (fixes Boyan's N0 for every budget).
    pub tau_max: u64,
    pub config: McConfig,
}

/// One Q(λ) agent in one mountain car, part way through training.
#[derive(Debug, Clone)]
pub struct McAgent<'a> {
    subgoals: &'a [f64],
    params: McParams,
    coder: Coder,
    eps_threshold: u64,
    n0: f64,
    /// `w[tile][a]`, a = 0..3 (the fourth lane pads the row to 16 bytes).
    w: Vec<[f32; 4]>,
    x: f64,
    v: f64,
    /// The tiles of (x, v, subgoals reached), kept from the step that arrived there.
    here: Tiles,
    shaping: McShaping,
    steps_in_episode: u32,
    episodes: u64,
    alpha: f32,
    /// The last TRACE_LEN (tiles, action), newest at `head`.
    trace: [(Tiles, u8); TRACE_RING],
    trace_len: usize,
    head: usize,
}

impl<'a> McAgent<'a> {
    pub fn new(subgoals: &'a [f64], params: McParams) -> Self {
        let c = params.config;
        assert!(c.tiles >= 1, "bad tile coder {c:?}");
        let coder = Coder::new(c.tiles, subgoals.len() + 1, c.count_tilings);
        let n0 = n0(params.tau_max);
        let mut agent = McAgent {
            subgoals,
            params,
            coder,
            eps_threshold: Draw::epsilon_threshold(EPSILON),
            n0,
            w: vec![[0.0; 4]; coder.rows],
            x: params.start_x,
            v: 0.0,
            here: coder.tiles(params.start_x, 0.0, 0),
            shaping: McShaping::default(),
            steps_in_episode: 0,
            episodes: 0,
            alpha: 0.0,
            trace: [([0; TILINGS], 0); TRACE_RING],
            trace_len: 0,
            head: 0,
        };
        agent.alpha = agent.step_size();
        agent
    }

    /// Boyan's rate for the episodes so far, shared among the tilings.
    fn step_size(&self) -> f32 {
        let c = self.params.config;
        (boyan_alpha(c.alpha0, self.n0, self.episodes) / TILINGS as f64) as f32
    }

    pub fn episodes(&self) -> u64 {
        self.episodes
    }

    /// The shaping state: this episode's subgoals reached and the run-wide switch-off counter.
    pub fn shaping(&self) -> McShaping {
        self.shaping
    }

    #[inline(always)]
    fn values(&self, t: &Tiles) -> [f32; 3] {
        debug_assert!(t.iter().all(|&i| (i as usize) < self.w.len()));
        // Whole 4-lane rows (the pad lane is always 0), summed in four independent partial
        // sums so the additions do not form one long chain of dependent latencies.
        let mut part = [[0f32; 4]; 4];
        for (k, &i) in t.iter().enumerate() {
            // SAFETY: tile indices are < `coder.rows` = `w.len()` by construction of
            // `Coder::tiles` (clamped to the grid, counts ≤ subgoals).
            let row = unsafe { self.w.get_unchecked(i as usize) };
            for (acc, w) in part[k % 4].iter_mut().zip(row) {
                *acc += w;
            }
        }
        let q = |a: usize| (part[0][a] + part[1][a]) + (part[2][a] + part[3][a]);
        [q(0), q(1), q(2)]
    }

    /// Trains for `steps` more interactions.
    pub fn train<R: RngCore>(&mut self, steps: u64, rng: &mut R) {
        for _ in 0..steps {
            self.step(rng);
        }
    }

    /// Trains several agents (each on its own stream) for `steps` interactions each, in
    /// lock-step so the processor overlaps their independent work; every agent ends exactly
    /// as if trained alone.
    pub fn train_together<R: RngCore>(agents: &mut [McAgent<'_>], rngs: &mut [R], steps: u64) {
        assert_eq!(agents.len(), rngs.len(), "one stream per agent");
        for _ in 0..steps {
            for (agent, rng) in agents.iter_mut().zip(rngs.iter_mut()) {
                agent.step(rng);
            }
        }
    }

    #[inline(always)]
    fn step<R: RngCore>(&mut self, rng: &mut R) {
        let decay = self.params.config.lambda as f32; // γ = 1
        let bits = rng.next_u64();
        let t = self.here;
        let q = self.values(&t);
        let a = choose3(q, bits, Draw::explores(bits, self.eps_threshold));
        let (x2, v2) = step(self.x, self.v, a, self.params.noise, noise_uniform(bits));
        let shaping = self.shaping.step(self.subgoals, self.x, x2) as f32;
        let done = x2 > X_GOAL;
        let t2 = self.coder.tiles(x2, v2, self.shaping.reached);
        let future = if done {
            0.0
        } else {
            let q2 = self.values(&t2);
            q2[0].max(q2[1]).max(q2[2])
        };
        let reward = if done { 0.0 } else { -1.0 };
        let delta = reward + shaping + future - q[a];

        self.head = (self.head + 1) % TRACE_RING;
        self.trace[self.head] = (t, a as u8);
        self.trace_len = (self.trace_len + 1).min(TRACE_LEN);
        let mut coef = self.alpha * delta;
        for h in 0..self.trace_len {
            let (ref ts, ta) = self.trace[(self.head + TRACE_RING - h) % TRACE_RING];
            for &i in ts {
                // SAFETY: as in `values`; actions are < 3.
                unsafe {
                    *self
                        .w
                        .get_unchecked_mut(i as usize)
                        .get_unchecked_mut(ta as usize) += coef;
                }
            }
            coef *= decay;
        }

        self.steps_in_episode += 1;
        if done || self.steps_in_episode == self.params.episode_cap {
            self.episodes += 1;
            self.alpha = self.step_size();
            self.x = self.params.start_x;
            self.v = 0.0;
            self.shaping.new_episode();
            self.here = self.coder.tiles(self.x, 0.0, 0);
            self.steps_in_episode = 0;
            self.trace_len = 0;
        } else {
            (self.x, self.v, self.here) = (x2, v2, t2);
        }
    }

    /// Mean steps of [`GREEDY_RUNS`] greedy runs from the start (capped): no exploration, no
    /// learning, the subgoal counter still advancing.
    pub fn greedy_steps<R: RngCore>(&self, rng: &mut R) -> f64 {
        let mut total = 0u64;
        for _ in 0..GREEDY_RUNS {
            let (mut x, mut v) = (self.params.start_x, 0.0);
            // Only its count is used: the greedy run is not shaped.
            let mut progress = McShaping::default();
            let mut steps = self.params.episode_cap;
            for t in 1..=self.params.episode_cap {
                let bits = rng.next_u64();
                let q = self.values(&self.coder.tiles(x, v, progress.reached));
                let a = choose3(q, bits, false);
                let (x2, v2) = step(x, v, a, self.params.noise, noise_uniform(bits));
                progress.step(self.subgoals, x, x2);
                if x2 > X_GOAL {
                    steps = t;
                    break;
                }
                (x, v) = (x2, v2);
            }
            total += u64::from(steps);
        }
        total as f64 / GREEDY_RUNS as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rl::shaping::MC_SWITCH_OFF;

    #[test]
    fn steps_match_hand_computed_values() {
        // From rest at the bottom region, pushing right, no noise.
        let (x, v) = step(-0.5, 0.0, 2, 0.0, 0.0);
        let v_want = 0.001 - 0.0025 * (-1.5f64).cos();
        assert!((v - v_want).abs() < 1e-15);
        assert!((x - (-0.5 + v_want)).abs() < 1e-15);
        // Noise enters as 0.001·noise·u.
        let (_, vn) = step(-0.5, 0.0, 1, 0.01, -1.0);
        assert!((vn - (-0.0025 * (-1.5f64).cos() - 0.00001)).abs() < 1e-15);
        // Velocity is clipped to ±0.07.
        let (_, v) = step(-0.5, 0.0695, 2, 0.0, 0.0);
        assert_eq!(v, V_MAX);
        let (_, v) = step(-0.3, -0.0699, 0, 0.0, 0.0);
        assert_eq!(v, -V_MAX);
        // The left wall stops the car.
        assert_eq!(step(-1.19, -0.05, 0, 0.0, 0.0), (X_MIN, 0.0));
        // The right bound clips the position but keeps the velocity.
        let (x, v) = step(0.59, 0.05, 2, 0.0, 0.0);
        assert_eq!(x, X_MAX);
        assert!(v > 0.05);
    }

    #[test]
    fn boyan_n0_follows_the_authors_formula() {
        // (10000/200 + 10000/130)/2 = 63.46 → 63.
        assert!((n0(10_000) - 0.11 * 63.0 / 0.9).abs() < 1e-12);
    }

    #[test]
    fn noise_uniform_spans_minus_one_to_one() {
        assert!(noise_uniform(0) > -1.0 && noise_uniform(0) < -0.99999);
        assert!(noise_uniform(u64::MAX) < 1.0 && noise_uniform(u64::MAX) > 0.99999);
    }

    #[test]
    fn tiles_stay_in_range() {
        let c = Coder::new(5, 1, TILINGS);
        let area = c.side() * c.side();
        assert_eq!(c.rows, TILINGS * area);
        for &(x, v) in &[(X_MIN, -V_MAX), (X_MAX, V_MAX), (0.0, 0.0)] {
            for (t, &i) in c.tiles(x, v, 0).iter().enumerate() {
                let i = i as usize;
                assert!(i >= t * area && i < (t + 1) * area);
            }
        }
    }

    /// Tilings that split by the count give each count its own tiles; the others give every
    /// count the same tile; and every row of the weights belongs to exactly one (tiling,
    /// count, tile).
    #[test]
    fn count_tilings_split_only_their_own_tiles() {
        let counts = 3;
        for count_tilings in [0, 1, 4, 8, TILINGS] {
            let c = Coder::new(4, counts, count_tilings);
            let area = c.side() * c.side();
            let split = TILINGS * area * counts;
            let shared = TILINGS * area;
            let want = shared + (split - shared) / TILINGS * count_tilings;
            assert_eq!(c.rows, want, "{count_tilings}");
            let mut owner = vec![None; c.rows];
            let points = (0..=30).flat_map(|i| {
                (0..=30).map(move |j| {
                    (
                        X_MIN + (X_MAX - X_MIN) * i as f64 / 30.0,
                        -V_MAX + 2.0 * V_MAX * j as f64 / 30.0,
                    )
                })
            });
            let mut differ = 0;
            for (x, v) in points {
                let by_count: Vec<Tiles> = (0..counts).map(|n| c.tiles(x, v, n)).collect();
                for t in 0..TILINGS {
                    let ids: Vec<u32> = by_count.iter().map(|ts| ts[t]).collect();
                    if ids[0] != ids[1] {
                        differ += 1;
                        assert!(ids[0] != ids[2] && ids[1] != ids[2]);
                    }
                    for (n, &i) in ids.iter().enumerate() {
                        let tag = (t, if ids[0] == ids[1] { 0 } else { n });
                        let o = owner[i as usize].get_or_insert(tag);
                        assert_eq!(*o, tag, "row {i} is shared by two tilings or counts");
                    }
                }
            }
            assert_eq!(differ, 31 * 31 * count_tilings, "{count_tilings}");
        }
    }

    /// docs/tasks.md: the switch-off counter runs over the whole training run. Both subgoals at
    /// the start are reached on the first step and on the swing back (the car rolls left
    /// towards the valley's bottom first), so an episode capped at 60 steps spends fewer than
    /// 30 with both reached and the 30 are collected over several episodes.
    #[test]
    fn agent_switch_off_counter_spans_episodes() {
        use rand::SeedableRng;
        let subgoals = [-0.5, -0.5];
        let params = McParams {
            start_x: -0.5,
            noise: 0.005,
            episode_cap: 60,
            tau_max: 10_000,
            config: McConfig::default(),
        };
        let mut agent = McAgent::new(&subgoals, params);
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(2);
        let (mut carried, mut before) = (0, agent.shaping());
        for _ in 0..10_000 {
            agent.train(1, &mut rng);
            let now = agent.shaping();
            assert!(
                now.steps_all_reached >= before.steps_all_reached,
                "never reset"
            );
            assert!(
                now.steps_all_reached <= MC_SWITCH_OFF,
                "not counted once off"
            );
            let new_episode = now.reached == 0 && before.reached == 2;
            if new_episode && (1..MC_SWITCH_OFF).contains(&now.steps_all_reached) {
                carried += 1;
            }
            before = now;
        }
        assert!(carried >= 1, "no episode carried a partial count over");
        assert!(agent.shaping().is_off());
    }
}
