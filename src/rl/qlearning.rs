//! Tabular Q-learning on the subgoal-augmented grid MDP (docs/tasks.md): ε-greedy with ε = 0.2,
//! ties among the best actions broken uniformly at random (in training and in the greedy
//! evaluation), Q = 0 at start, Boyan's learning rate α = α0·N0/(N0 + e^1.1) with e the
//! episodes finished so far. The update is for the chosen action even when the wind replaced
//! it; the episode cap truncates (the update there bootstraps), only a goal is terminal.
//!
//! Speed: the Q table is `f32` (an augmented state's four values fit one 16-byte row, and the
//! whole GW20 table, 1200 rows, stays in L1). Rewards are 0/1 plus shaping of at most 0.2 per
//! step, so Q values stay within a few units and f32's 24-bit mantissa resolves them far below
//! anything the ε-greedy policy can notice; exact ties, which matter, come from unvisited
//! zeros and are exact in f32 too. Each step uses one 64-bit random draw, split into fields
//! (see [`Draw`]), and chooses its action without branches through a table of set bits.

use rand::RngCore;

use super::gridworld::Dynamics;
use super::shaping::GridShaping;

/// ε of the ε-greedy training policy.
pub const EPSILON: f64 = 0.2;
/// Boyan learning-rate constants on the grids.
pub const ALPHA0: f64 = 0.11;
pub const N0: f64 = 100.0;

/// Boyan's learning rate after `episodes` finished episodes.
pub fn boyan_alpha(alpha0: f64, n0: f64, episodes: u64) -> f64 {
    alpha0 * n0 / (n0 + (episodes as f64).powf(1.1))
}

/// The fields of one 64-bit draw: bits 0–19 decide exploration (ε), bits 20–35 pick among the
/// candidate actions, bits 36–37 are the wind's action and bits 38–63 decide whether the wind
/// blows. Probabilities are therefore quantised to 2⁻²⁰ (ε) and 2⁻²⁶ (wind), and a three-way
/// tie is split with a relative bias below 2⁻¹⁵ — all far below what any statistic can see.
pub struct Draw;

impl Draw {
    pub const EPS_BITS: u32 = 20;
    pub const WIND_BITS: u32 = 26;

    pub fn epsilon_threshold(eps: f64) -> u64 {
        (eps * (1u64 << Self::EPS_BITS) as f64).round() as u64
    }

    pub fn wind_threshold(p: f64) -> u64 {
        (p * (1u64 << Self::WIND_BITS) as f64).round() as u64
    }

    #[inline(always)]
    pub fn explores(bits: u64, threshold: u64) -> bool {
        (bits & ((1 << Self::EPS_BITS) - 1)) < threshold
    }

    /// Index in 0..count from bits 20–35.
    #[inline(always)]
    pub fn pick(bits: u64, count: u32) -> usize {
        ((((bits >> 20) & 0xFFFF) * count as u64) >> 16) as usize
    }

    #[inline(always)]
    pub fn wind_action(bits: u64) -> usize {
        ((bits >> 36) & 3) as usize
    }

    #[inline(always)]
    pub fn blows(bits: u64, threshold: u64) -> bool {
        (bits >> 38) < threshold
    }
}

/// `NTH_SET[mask][k]` = the k-th set bit of a 4-bit mask.
const NTH_SET: [[u8; 4]; 16] = {
    let mut t = [[0u8; 4]; 16];
    let mut mask = 0;
    while mask < 16 {
        let (mut bit, mut k) = (0, 0);
        while bit < 4 {
            if mask & (1 << bit) != 0 {
                t[mask][k] = bit as u8;
                k += 1;
            }
            bit += 1;
        }
        mask += 1;
    }
    t
};

/// Q values are never NaN, so the plain comparison (one `maxss` each) is exact here.
#[inline(always)]
fn max2(a: f32, b: f32) -> f32 {
    if a > b {
        a
    } else {
        b
    }
}

#[inline(always)]
fn max4(q: &[f32; 4]) -> f32 {
    max2(max2(q[0], q[1]), max2(q[2], q[3]))
}

/// ε-greedy choice among 4 actions with uniform tie-breaking; `explore` forces a uniform
/// action.
#[inline(always)]
pub fn choose4(q: &[f32; 4], bits: u64, explore: bool) -> usize {
    let m = max4(q);
    let ties = usize::from(q[0] == m)
        | usize::from(q[1] == m) << 1
        | usize::from(q[2] == m) << 2
        | usize::from(q[3] == m) << 3;
    let mask = if explore { 15 } else { ties };
    // `& 3` and `& 15` are no-ops (pick < count ≤ 4) that spare the bounds checks.
    NTH_SET[mask & 15][Draw::pick(bits, (mask as u32).count_ones()) & 3] as usize
}

/// The fixed settings of one grid learner.
#[derive(Debug, Clone, Copy)]
pub struct GridParams {
    pub gamma: f32,
    pub wind: f64,
    pub episode_cap: u32,
    /// Boyan's α0 and N0 ([`ALPHA0`], [`N0`] on the paper's tasks).
    pub alpha0: f64,
    pub n0: f64,
}

/// A step of the augmented MDP, precompiled: the next augmented state (bit 31 set when it is
/// a goal) and the reward, extrinsic plus shaping.
#[derive(Debug, Clone, Copy, Default)]
struct Transition {
    next: u32,
    reward: f32,
}

const DONE: u32 = 1 << 31;

/// One Q-learning agent in one grid environment, part way through training.
///
/// Augmented states are s = i·n + e (i subgoals reached, extended cell e). Their transitions
/// are compiled once into one table (clone a fresh agent to start another replication), so a training step is one random draw, two Q-row loads,
/// one transition load and one store. Goal states are never left through an update, so their
/// Q rows stay 0 and bootstrapping from them needs no branch.
#[derive(Debug, Clone)]
pub struct GridAgent {
    start: u32,
    gamma: f32,
    cap: u32,
    alpha0: f64,
    n0: f64,
    eps_threshold: u64,
    wind_threshold: u64,
    /// `trans[4·s + a]`.
    trans: Vec<Transition>,
    /// `q[s]`: the action values of augmented state s.
    q: Vec<[f32; 4]>,
    state: u32,
    steps_in_episode: u32,
    episodes: u64,
    alpha: f32,
}

impl GridAgent {
    pub fn new(dynamics: &Dynamics, shaping: &GridShaping, params: GridParams) -> Self {
        assert_eq!(dynamics.n, shaping.n, "shaping built for another grid");
        let n = dynamics.n;
        let states = (shaping.k + 1) * n;
        assert!(states < DONE as usize, "too many augmented states");
        let gamma = params.gamma;
        let mut trans = vec![Transition::default(); 4 * states];
        for i in 0..=shaping.k {
            for e in 0..n {
                for a in 0..4 {
                    let e2 = dynamics.next[4 * e + a] as usize;
                    let (shaped, i2) = shaping.step(gamma, i, e, e2);
                    let done = dynamics.goal[e2];
                    trans[4 * (i * n + e) + a] = Transition {
                        next: (i2 * n + e2) as u32 | if done { DONE } else { 0 },
                        reward: f32::from(u8::from(done)) + shaped,
                    };
                }
            }
        }
        GridAgent {
            start: u32::from(dynamics.start),
            gamma,
            cap: params.episode_cap,
            alpha0: params.alpha0,
            n0: params.n0,
            eps_threshold: Draw::epsilon_threshold(EPSILON),
            wind_threshold: Draw::wind_threshold(params.wind),
            trans,
            q: vec![[0.0; 4]; states],
            state: u32::from(dynamics.start),
            steps_in_episode: 0,
            episodes: 0,
            alpha: boyan_alpha(params.alpha0, params.n0, 0) as f32,
        }
    }

    pub fn episodes(&self) -> u64 {
        self.episodes
    }

    /// `q()[i·n + e]`: the action values of extended cell e with i subgoals reached.
    pub fn q(&self) -> &[[f32; 4]] {
        &self.q
    }

    /// Trains for `steps` more interactions.
    pub fn train<R: RngCore>(&mut self, steps: u64, rng: &mut R) {
        for _ in 0..steps {
            self.step(rng);
        }
    }

    /// Trains several agents (each on its own stream) for `steps` interactions each, in
    /// lock-step: their steps are independent, so the processor overlaps them and hides the
    /// latency of each agent's chain of dependent loads. Every agent ends exactly as if it had
    /// been trained alone.
    pub fn train_together<R: RngCore>(agents: &mut [GridAgent], rngs: &mut [R], steps: u64) {
        assert_eq!(agents.len(), rngs.len(), "one stream per agent");
        for _ in 0..steps {
            for (agent, rng) in agents.iter_mut().zip(rngs.iter_mut()) {
                agent.step(rng);
            }
        }
    }

    #[inline(always)]
    fn step<R: RngCore>(&mut self, rng: &mut R) {
        let bits = rng.next_u64();
        let s = self.state as usize;
        debug_assert!(s < self.q.len() && 4 * self.q.len() == self.trans.len());
        // SAFETY: every state the agent can be in is the start or a `next` entry of `trans`,
        // all built in `new` below `q.len()`; `a` and `moved` are < 4, and `trans` holds
        // 4 entries per state. The hot loop is latency-bound, so the checks cost ~15 %.
        let qs = unsafe { *self.q.get_unchecked(s) };
        let a = choose4(&qs, bits, Draw::explores(bits, self.eps_threshold));
        let moved = if Draw::blows(bits, self.wind_threshold) {
            Draw::wind_action(bits)
        } else {
            a
        };
        let tr = unsafe { *self.trans.get_unchecked(4 * s + moved) };
        let s2 = tr.next & !DONE;
        let target = tr.reward + self.gamma * max4(unsafe { self.q.get_unchecked(s2 as usize) });
        let q = unsafe { self.q.get_unchecked_mut(s).get_unchecked_mut(a) };
        *q += self.alpha * (target - *q);
        self.steps_in_episode += 1;
        if tr.next & DONE != 0 || self.steps_in_episode == self.cap {
            self.episodes += 1;
            self.alpha = boyan_alpha(self.alpha0, self.n0, self.episodes) as f32;
            self.state = self.start;
            self.steps_in_episode = 0;
        } else {
            self.state = s2;
        }
    }

    /// Steps the greedy policy takes from the start to a goal (capped at the episode cap):
    /// the wind still blows, ties are still broken at random, the subgoal counter still
    /// advances; nothing is learned.
    pub fn greedy_steps<R: RngCore>(&self, rng: &mut R) -> u32 {
        let mut s = self.start as usize;
        for t in 1..=self.cap {
            let bits = rng.next_u64();
            let a = choose4(&self.q[s], bits, false);
            let moved = if Draw::blows(bits, self.wind_threshold) {
                Draw::wind_action(bits)
            } else {
                a
            };
            let tr = self.trans[4 * s + moved];
            if tr.next & DONE != 0 {
                return t;
            }
            s = tr.next as usize;
        }
        self.cap
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rl::gridworld::{gw10_map, GridMap};
    use rand::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    #[test]
    fn choice_breaks_ties_uniformly_and_explores() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        let q = [0.5f32, 1.0, 1.0, 1.0];
        let mut counts = [0usize; 4];
        let n = 300_000;
        for _ in 0..n {
            counts[choose4(&q, rng.next_u64(), false)] += 1;
        }
        assert_eq!(counts[0], 0);
        for &c in &counts[1..] {
            // 3-way split: sd of a count ≈ sqrt(n·(1/3)(2/3)) ≈ 258.
            assert!((c as f64 - n as f64 / 3.0).abs() < 1300.0, "{counts:?}");
        }
        let mut explored = [0usize; 4];
        for _ in 0..n {
            explored[choose4(&q, rng.next_u64(), true)] += 1;
        }
        for &c in &explored {
            assert!((c as f64 - n as f64 / 4.0).abs() < 1300.0, "{explored:?}");
        }
    }

    #[test]
    fn draw_fields_have_their_probabilities() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(4);
        let (eps, wind) = (Draw::epsilon_threshold(0.2), Draw::wind_threshold(0.03));
        let n = 1_000_000;
        let (mut explore, mut blow) = (0usize, 0usize);
        for _ in 0..n {
            let b = rng.next_u64();
            explore += usize::from(Draw::explores(b, eps));
            blow += usize::from(Draw::blows(b, wind));
        }
        // sd(ε count) = sqrt(n·0.16) = 400; sd(wind count) = sqrt(n·0.0291) ≈ 171.
        assert!(
            (explore as f64 - 0.2 * n as f64).abs() < 2000.0,
            "{explore}"
        );
        assert!((blow as f64 - 0.03 * n as f64).abs() < 900.0, "{blow}");
        assert_eq!(Draw::wind_threshold(1.0), 1 << 26);
        assert!((0..1000).all(|_| !Draw::blows(rng.next_u64(), Draw::wind_threshold(0.0))));
        assert!((0..1000).all(|_| Draw::blows(rng.next_u64(), Draw::wind_threshold(1.0))));
    }

    /// The wind replaces the chosen action by a uniform one at rate p. On the two-cell
    /// corridor "start, goal" a greedy agent that always goes right reaches the goal in a
    /// step with probability q = 1 − 3p/4 (the other three moves bump into edges), so its
    /// episode length is geometric with mean 1/q.
    #[test]
    fn wind_rate_matches_p() {
        let d = Dynamics::new(&GridMap::parse("2 3\n").unwrap());
        let s = GridShaping::new(&[], d.n, |e| (0, e));
        let p = 0.4;
        let params = GridParams {
            gamma: 1.0,
            wind: p,
            episode_cap: 10_000,
            alpha0: ALPHA0,
            n0: N0,
        };
        let mut agent = GridAgent::new(&d, &s, params);
        agent.q[0] = [0.0, 0.0, 0.0, 1.0];
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
        let n = 100_000;
        let mean = (0..n)
            .map(|_| agent.greedy_steps(&mut rng) as f64)
            .sum::<f64>()
            / n as f64;
        let q = 1.0 - 0.75 * p;
        let sd = ((1.0 - q) / (q * q) / n as f64).sqrt();
        assert!((mean - 1.0 / q).abs() < 4.0 * sd, "{mean} vs {}", 1.0 / q);
    }

    #[test]
    fn one_training_step_matches_the_update_rule() {
        let d = Dynamics::new(&gw10_map(0));
        let theta = [0.0, 3.0, 5.0, 5.0];
        let s = GridShaping::new(&theta, d.n, |e| {
            let (r, c, _) = d.position(e);
            (r, c)
        });
        let params = GridParams {
            gamma: 1.0,
            wind: 0.0,
            episode_cap: 500,
            alpha0: ALPHA0,
            n0: N0,
        };
        let mut agent = GridAgent::new(&d, &s, params);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(9);
        let mut copy = rng.clone();
        agent.train(1, &mut rng);
        let b = copy.next_u64();
        let a = choose4(&[0.0; 4], b, Draw::explores(b, agent.eps_threshold));
        let e2 = d.next[a] as usize;
        let (r, c, _) = d.position(e2);
        let shaping = crate::rl::shaping::grid_potential([0.0, 3.0], r, c)
            - crate::rl::shaping::grid_potential([0.0, 3.0], 0, 0);
        let want = 0.11 * shaping;
        let got = agent.q()[0][a];
        assert!((got as f64 - want).abs() < 1e-7, "{got} vs {want}");
        assert!(
            (boyan_alpha(0.11, 100.0, 10) - 0.11 * 100.0 / (100.0 + 10f64.powf(1.1))).abs() < 1e-15
        );
    }
}

#[cfg(test)]
mod learning_tests {
    use super::*;
    use crate::rl::gridworld::GridMap;
    use rand::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    /// With γ < 1 a shorter path is worth more (with γ = 1 and no step cost every path to the
    /// goal is worth the same), so after enough training the greedy policy on an open 3×6
    /// room with no wind takes the optimal 2 + 5 = 7 steps from corner to corner. Boyan's
    /// schedule has a finite sum of step sizes (exponent 1.1), which can freeze Q short of
    /// convergence, so this test of the update rule uses a large N0 (α ≈ α0 throughout).
    #[test]
    fn trained_greedy_policy_is_optimal_on_a_small_room() {
        let map = GridMap::parse("2 0 0 0 0 0\n0 0 0 0 0 0\n0 0 0 0 0 3\n").unwrap();
        let d = Dynamics::new(&map);
        let s = GridShaping::new(&[], d.n, |e| (e / 6, e % 6));
        let params = GridParams {
            gamma: 0.9,
            wind: 0.0,
            episode_cap: 100,
            alpha0: ALPHA0,
            n0: 1e12,
        };
        for seed in 0..10 {
            let mut agent = GridAgent::new(&d, &s, params);
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
            agent.train(100_000, &mut rng);
            for _ in 0..20 {
                assert_eq!(agent.greedy_steps(&mut rng), 7, "seed {seed}");
            }
        }
    }
}

/// The compiled agent against a direct transcription of docs/tasks.md that works on the map
/// itself (walls, door, key, goal, potentials and regions evaluated on the fly).
#[cfg(test)]
mod reference_tests {
    use super::*;
    use crate::rl::gridworld::{key_map, DOOR, GOAL, KEY, WALL};
    use crate::rl::shaping::{grid_potential, grid_reached};
    use rand::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    #[test]
    fn compiled_agent_matches_a_direct_transcription() {
        let map = key_map(1);
        let theta = [3.0, 1.0, 6.0, 4.0];
        let (gamma, wind, cap, steps) = (0.999f32, 0.3, 60, 30_000);
        let d = Dynamics::new(&map);
        let s = GridShaping::new(&theta, d.n, |e| {
            let (r, c, _) = d.position(e);
            (r, c)
        });
        let params = GridParams {
            gamma,
            wind,
            episode_cap: cap,
            alpha0: ALPHA0,
            n0: N0,
        };
        let mut agent = GridAgent::new(&d, &s, params);
        agent.train(steps, &mut Xoshiro256PlusPlus::seed_from_u64(21));

        // The reference.
        let (rows, cols) = (map.rows, map.cols);
        let n = 2 * rows * cols;
        let index = |i: usize, key: bool, r: usize, c: usize| {
            i * n + usize::from(key) * rows * cols + r * cols + c
        };
        let phi = |i: usize, r: usize, c: usize| -> f32 {
            if i < 2 {
                grid_potential([theta[2 * i], theta[2 * i + 1]], r, c) as f32
            } else {
                0.0
            }
        };
        let moves = [(-1i32, 0i32), (1, 0), (0, -1), (0, 1)];
        let mut q = vec![[0f32; 4]; 3 * n];
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(21);
        let (eps, blow) = (Draw::epsilon_threshold(EPSILON), Draw::wind_threshold(wind));
        let (mut r, mut c, mut key, mut i, mut t, mut episodes) = (0, 0, false, 0, 0, 0u64);
        let mut alpha = boyan_alpha(ALPHA0, N0, 0) as f32;
        for _ in 0..steps {
            let bits = rng.next_u64();
            let st = index(i, key, r, c);
            let a = choose4(&q[st], bits, Draw::explores(bits, eps));
            let m = if Draw::blows(bits, blow) {
                Draw::wind_action(bits)
            } else {
                a
            };
            let (nr, nc) = (r as i32 + moves[m].0, c as i32 + moves[m].1);
            let (mut r2, mut c2) = (r, c);
            if nr >= 0 && nc >= 0 && (nr as usize) < rows && (nc as usize) < cols {
                let cell = map.at(nr as usize, nc as usize);
                if cell != WALL && (cell != DOOR || key) {
                    (r2, c2) = (nr as usize, nc as usize);
                }
            }
            let key2 = key || map.at(r2, c2) == KEY;
            let done = map.at(r2, c2) == GOAL;
            let shaped = gamma * phi(i, r2, c2) - phi(i, r, c);
            let i2 = if i < 2 && grid_reached([theta[2 * i], theta[2 * i + 1]], r2, c2) {
                i + 1
            } else {
                i
            };
            let next = q[index(i2, key2, r2, c2)];
            let best = next.iter().fold(f32::NEG_INFINITY, |m, &v| m.max(v));
            let future = if done { 0.0 } else { gamma * best };
            let target = (if done { 1.0 } else { 0.0 } + shaped) + future;
            q[st][a] += alpha * (target - q[st][a]);
            t += 1;
            if done || t == cap {
                episodes += 1;
                alpha = boyan_alpha(ALPHA0, N0, episodes) as f32;
                (r, c, key, i, t) = (0, 0, false, 0, 0);
            } else {
                (r, c, key, i) = (r2, c2, key2, i2);
            }
        }
        assert!(episodes > 100, "the run covers many episodes: {episodes}");
        let with_key = (0..rows * cols).any(|cell| q[n / 2 + cell] != [0.0; 4]);
        assert!(with_key, "the run picks the key up");
        assert_eq!(agent.episodes(), episodes);
        for (k, (got, want)) in agent.q().iter().zip(&q).enumerate() {
            for l in 0..4 {
                assert!(
                    (got[l] - want[l]).abs() <= 1e-6,
                    "state {k} action {l}: {} vs {}",
                    got[l],
                    want[l]
                );
            }
        }
        let layers_visited = (0..3)
            .filter(|&l| q[l * n..(l + 1) * n].iter().any(|row| row != &[0.0; 4]))
            .count();
        assert_eq!(layers_visited, 3, "the run reaches both subgoals");
    }
}
