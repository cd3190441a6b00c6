//! The subgoal-augmented MDP (paper §2.1, docs/tasks.md): subgoals are visited in order, the
//! augmented state carries i = the number reached so far, and a step s → s′ taken with i
//! subgoals reached earns the potential-based shaping γΦ_i(s′) − Φ_i(s) (0 once all are
//! reached). After the move, subgoal i counts as reached when s′ lies in its region; at most
//! one subgoal is reached per step.

/// Grid potential weights: Φ_j(s) = W1 · exp(−‖s − θ_j‖² / (2·W2)).
pub const GRID_W1: f64 = 0.2;
pub const GRID_W2: f64 = 10.0;

/// MC potential: Φ_j(x) = MC_W1 · exp(−(x − θ_j)² / MC_W2).
pub const MC_W1: f64 = 500.0;
pub const MC_W2: f64 = 4.0;
/// MC shaping is off for the rest of a training run once it has taken this many steps with
/// every subgoal reached.
pub const MC_SWITCH_OFF: u32 = 30;

/// Grid potential of a subgoal at (row, col) for a cell at (row, col).
pub fn grid_potential(subgoal: [f64; 2], row: usize, col: usize) -> f64 {
    let dr = row as f64 - subgoal[0];
    let dc = col as f64 - subgoal[1];
    GRID_W1 * (-(dr * dr + dc * dc) / (2.0 * GRID_W2)).exp()
}

/// A grid subgoal's region: the cells within half a cell of it in both coordinates
/// (inclusive, so a subgoal exactly between two cells is reached from either).
pub fn grid_reached(subgoal: [f64; 2], row: usize, col: usize) -> bool {
    (row as f64 - subgoal[0]).abs() <= 0.5 && (col as f64 - subgoal[1]).abs() <= 0.5
}

/// Per-(layer, extended cell) tables of the augmented grid MDP, so a training step needs two
/// loads for its shaping. Layer i ∈ 0..=k is "i subgoals reached"; layer k has Φ ≡ 0 and no
/// region, which makes the shaping vanish once every subgoal is reached.
#[derive(Debug, Clone)]
pub struct GridShaping {
    /// Number of subgoals k (0 for the plain agent).
    pub k: usize,
    /// Extended cells per layer.
    pub n: usize,
    /// `phi[i·n + e]` = Φ_i at extended cell e.
    pub phi: Vec<f32>,
    /// `reach[i·n + e]` = 1 when entering e with i subgoals reached completes subgoal i.
    pub reach: Vec<u8>,
}

impl GridShaping {
    /// `theta` = (row₁, col₁, row₂, col₂, ...); `cell_of(e)` gives the (row, col) of extended
    /// cell e.
    pub fn new(theta: &[f64], n: usize, cell_of: impl Fn(usize) -> (usize, usize)) -> Self {
        assert!(theta.len() % 2 == 0, "grid subgoals are (row, col) pairs");
        let k = theta.len() / 2;
        let mut phi = vec![0f32; (k + 1) * n];
        let mut reach = vec![0u8; (k + 1) * n];
        for i in 0..k {
            let sg = [theta[2 * i], theta[2 * i + 1]];
            for e in 0..n {
                let (r, c) = cell_of(e);
                phi[i * n + e] = grid_potential(sg, r, c) as f32;
                reach[i * n + e] = u8::from(grid_reached(sg, r, c));
            }
        }
        GridShaping { k, n, phi, reach }
    }

    /// The shaping reward and the new subgoal count for a step e → e2 taken with i reached.
    pub fn step(&self, gamma: f32, i: usize, e: usize, e2: usize) -> (f32, usize) {
        let base = i * self.n;
        let r = gamma * self.phi[base + e2] - self.phi[base + e];
        (r, i + usize::from(self.reach[base + e2]))
    }
}

/// MC potential of a subgoal at x-position `subgoal` for position x.
pub fn mc_potential(subgoal: f64, x: f64) -> f64 {
    let d = x - subgoal;
    MC_W1 * (-(d * d) / MC_W2).exp()
}

/// MC subgoal j is reached by a move from x to x2 when θ_j lies between them (inclusive).
pub fn mc_reached(subgoal: f64, x: f64, x2: f64) -> bool {
    x.min(x2) <= subgoal && subgoal <= x.max(x2)
}

/// The MC shaping state of one training run: the subgoals reached in this episode (part of
/// the agent's state) and the run-wide switch-off counter (docs/tasks.md, as the authors' code
/// does it): training steps taken while every subgoal was reached, summed over all episodes
/// and never reset, so once [`MC_SWITCH_OFF`] such steps have been taken the shaping is off
/// for the rest of the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct McShaping {
    pub reached: usize,
    pub steps_all_reached: u32,
}

impl McShaping {
    /// Shaping reward of the move x → x2 (γ = 1 on MC), advancing the state. While subgoals
    /// remain, subgoal i = `reached` shapes the step that reaches it; once all are reached the
    /// last one's potential keeps shaping until the run has taken [`MC_SWITCH_OFF`] steps
    /// with all reached. Subgoals still count as reached after the switch-off: the count is
    /// the agent's state, not only the shaping's.
    pub fn step(&mut self, subgoals: &[f64], x: f64, x2: f64) -> f64 {
        let k = subgoals.len();
        if self.reached < k {
            let sg = subgoals[self.reached];
            if mc_reached(sg, x, x2) {
                self.reached += 1;
            }
            if self.is_off() {
                return 0.0;
            }
            mc_potential(sg, x2) - mc_potential(sg, x)
        } else if k > 0 && !self.is_off() {
            self.steps_all_reached += 1;
            let sg = subgoals[k - 1];
            mc_potential(sg, x2) - mc_potential(sg, x)
        } else {
            0.0
        }
    }

    /// A new episode starts with no subgoal reached; the switch-off counter carries on.
    pub fn new_episode(&mut self) {
        self.reached = 0;
    }

    /// Whether the shaping is off for the rest of the run.
    pub fn is_off(&self) -> bool {
        self.steps_all_reached >= MC_SWITCH_OFF
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rl::gridworld::{gw20_map, Dynamics};

    fn shaping_for(theta: &[f64]) -> (Dynamics, GridShaping) {
        let d = Dynamics::new(&gw20_map(3));
        let s = GridShaping::new(theta, d.n, |e| {
            let (r, c, _) = d.position(e);
            (r, c)
        });
        (d, s)
    }

    /// Between subgoal switches the shaping telescopes: over a run of steps taken with the
    /// same count i, Σ γ^t F_t = γ^T Φ_i(s_T) − Φ_i(s_0) (and 0 once all are reached).
    #[test]
    fn shaping_telescopes_between_switches() {
        let theta = [6.0, 13.0, 15.5, 10.0];
        let (d, s) = shaping_for(&theta);
        let gamma = 0.9f64;
        // From the start: right 13, down 15 (through both doors of map 3), left 3, down 2.
        let path = [(3usize, 13), (1, 15), (2, 3), (1, 2)]
            .iter()
            .flat_map(|&(a, n)| std::iter::repeat_n(a, n));
        let mut steps = vec![]; // (i before, e, e2, reward)
        let (mut e, mut i) = (d.start as usize, 0);
        for a in path {
            let e2 = d.next[4 * e + a] as usize;
            let (r, i2) = s.step(gamma as f32, i, e, e2);
            assert!(i2 <= i + 1, "at most one subgoal per step");
            steps.push((i, e, e2, r as f64));
            (e, i) = (e2, i2);
        }
        assert_eq!(i, 2, "the walk reaches both subgoals");
        for layer in 0..=2 {
            let seg: Vec<_> = steps.iter().filter(|st| st.0 == layer).collect();
            assert!(!seg.is_empty());
            let sum: f64 = seg
                .iter()
                .enumerate()
                .map(|(t, st)| gamma.powi(t as i32) * st.3)
                .sum();
            let want = if layer < 2 {
                let sg = [theta[2 * layer], theta[2 * layer + 1]];
                let (r0, c0, _) = d.position(seg[0].1);
                let (r1, c1, _) = d.position(seg.last().unwrap().2);
                gamma.powi(seg.len() as i32) * grid_potential(sg, r1, c1)
                    - grid_potential(sg, r0, c0)
            } else {
                0.0
            };
            assert!((sum - want).abs() < 1e-5, "layer {layer}: {sum} vs {want}");
        }
    }

    #[test]
    fn subgoals_complete_only_in_order() {
        // Subgoal 2 lies on the path before subgoal 1: passing it first does nothing.
        let theta = [0.0, 5.0, 0.0, 2.0];
        let (d, s) = shaping_for(&theta);
        let mut e = d.start as usize;
        let mut i = 0;
        let mut reached_at = vec![];
        for t in 0..8 {
            // right 5 times, then left 3 times
            let a = if t < 5 { 3 } else { 2 };
            let e2 = d.next[4 * e + a] as usize;
            let (_, i2) = s.step(1.0, i, e, e2);
            if i2 != i {
                reached_at.push((t, d.position(e2)));
            }
            i = i2;
            e = e2;
        }
        assert_eq!(
            reached_at,
            vec![(4, (0, 5, false)), (7, (0, 2, false))],
            "(0,2) is passed at t=1 but only counts after (0,5)"
        );
    }

    #[test]
    fn two_subgoals_on_one_cell_take_two_steps() {
        let theta = [0.0, 1.0, 0.0, 1.0];
        let (d, s) = shaping_for(&theta);
        let e0 = d.start as usize;
        let e1 = d.next[4 * e0 + 3] as usize;
        let (_, i) = s.step(1.0, 0, e0, e1);
        assert_eq!(i, 1, "one per step");
        let (_, i) = s.step(1.0, i, e1, d.next[4 * e1 + 3] as usize);
        assert_eq!(i, 1, "moving off does not reach the second");
        let (_, i) = s.step(1.0, 1, e1, e1);
        assert_eq!(i, 2, "bumping into place on it again does");
    }

    #[test]
    fn region_is_half_a_cell_inclusive() {
        assert!(grid_reached([2.5, 3.0], 2, 3) && grid_reached([2.5, 3.0], 3, 3));
        assert!(!grid_reached([2.51, 3.0], 2, 3));
        assert!((grid_potential([0.0, 0.0], 3, 4) - 0.2 * (-25.0f64 / 20.0).exp()).abs() < 1e-15);
    }

    #[test]
    fn mc_shaping_switches_off_30_steps_after_the_last_subgoal() {
        let sg = [-0.5, -0.3];
        let mut p = McShaping::default();
        // Move from -0.6 to -0.45: passes -0.5 (subgoal 1), shaped by Φ_1.
        let r = p.step(&sg, -0.6, -0.45);
        assert!((r - (mc_potential(-0.5, -0.45) - mc_potential(-0.5, -0.6))).abs() < 1e-12);
        assert_eq!(p.reached, 1);
        // Passing -0.5 again does not count twice; -0.3 is reached exactly on it.
        p.step(&sg, -0.45, -0.55);
        assert_eq!(p.reached, 1);
        let r = p.step(&sg, -0.35, -0.3);
        assert_eq!(p.reached, 2);
        assert!((r - (mc_potential(-0.3, -0.3) - mc_potential(-0.3, -0.35))).abs() < 1e-12);
        let mut shaped = 0;
        for _ in 0..40 {
            if p.step(&sg, -0.3, -0.2) != 0.0 {
                shaped += 1;
            }
        }
        assert_eq!(shaped, 30);
        assert_eq!(McShaping::default().step(&[], -0.5, -0.4), 0.0);
    }

    /// The 30 steps are counted over the whole run: 20 in one episode and 10 in the next
    /// switch the shaping off, and later episodes are not shaped at all, before their
    /// subgoals either. (A counter reset with each episode would shape episodes 2 and 3.)
    #[test]
    fn mc_switch_off_is_run_wide() {
        let sg = [-0.5, -0.3];
        let reach_both = |p: &mut McShaping| -> Vec<f64> {
            vec![p.step(&sg, -0.6, -0.45), p.step(&sg, -0.45, -0.3)]
        };
        let tail = |p: &mut McShaping, n: usize| -> usize {
            (0..n).filter(|_| p.step(&sg, -0.3, -0.2) != 0.0).count()
        };
        let mut p = McShaping::default();
        assert!(reach_both(&mut p).iter().all(|&r| r != 0.0));
        assert_eq!(tail(&mut p, 20), 20);
        p.new_episode();
        assert_eq!(p.reached, 0);
        assert!(reach_both(&mut p).iter().all(|&r| r != 0.0));
        assert_eq!(p.reached, 2);
        assert_eq!(tail(&mut p, 25), 10, "the run has 10 shaped steps left");
        assert!(p.is_off());
        p.new_episode();
        assert_eq!(
            reach_both(&mut p),
            [0.0, 0.0],
            "off before the subgoals too"
        );
        assert_eq!(
            p.reached, 2,
            "the count still advances after the switch-off"
        );
        assert_eq!(tail(&mut p, 5), 0);
    }
}
