//! The Hyperband baseline (docs/acquisition.md): successive halving with η = 3 and R = 81, bracket after
//! bracket, as a pure function of the study's trials.
//!
//! # The schedule
//!
//! A bracket has one rung per budget, up to five (81 = 3⁴):
//!
//! | budgets B | rungs: designs @ budget index |
//! |---|---|
//! | 1 | 81 @ 0 |
//! | 2 | 81 @ 0 → 27 @ 1 |
//! | 3 | 81 @ 0 → 27 @ 1 → 9 @ 2 |
//! | 4 | 81 @ 0 → 27 @ 1 → 9 @ 2 → 3 @ 3 |
//! | 5 | 81 @ 0 → 27 @ 1 → 9 @ 2 → 3 @ 3 → 1 @ 4 |
//! | B > 5 | 81 → 27 → 9 → 3 → 1 at budget indices round(r (B − 1)/4), r = 0..4 (first and last included) |
//!
//! So the last rung always runs at τ_max, and R = 81 is the ratio of designs at the smallest
//! budget to designs at τ_max when there are five or more budgets.
//!
//! - Rung 0 of bracket k is the k-th Latin hypercube of 81 points of a [`SpaceFilling`]
//!   sequence seeded from the study's seed, handed out in design order.
//! - Rung r + 1 opens when every trial of rung r is finished (has a result or is dead): it holds
//!   the best third (81/3^(r+1) designs) of rung r by goal-signed score, best first, ties by
//!   design index. Dead trials and trials without a score are never promoted, so a rung can hold
//!   fewer designs; a bracket whose rung has no promotable trial ends there.
//! - To hand out a trial, brackets are visited oldest first and the first one with an unissued
//!   trial in its open rung gives it. A bracket whose open rung is all handed out but not all
//!   finished gives nothing, so the next bracket starts instead of waiting; a finished rung's
//!   promotions then jump ahead of the younger brackets.
//!
//! Each trial carries the tag `hb:<bracket>:<rung>:<design>` (design = its index in the
//! bracket's rung-0 hypercube), from which the whole state is rebuilt on every call: a restarted
//! server answers exactly as before. Promoted trials take the θ stored with their rung-r trial.
//! Trials with other tags (user-enqueued trials, imports) are ignored; if one tag appears on
//! several trials, the first scored one counts (the first one if none is scored).

use crate::design::SpaceFilling;
use std::collections::BTreeMap;

/// The successive-halving rate η.
pub const ETA: usize = 3;
/// Designs at the first rung of every bracket.
pub const R: usize = 81;
/// Rungs of a bracket when there are enough budgets: 81 → 27 → 9 → 3 → 1.
const MAX_RUNGS: usize = 5;
/// Separates Hyperband's designs from other space-filling sequences of the same study seed.
const SEED_STREAM: u64 = 0x4859_5045_5242_414E;
const TAG_PREFIX: &str = "hb";

/// What Hyperband needs to know of one trial of the study.
#[derive(Debug, Clone, Copy)]
pub struct HbTrial<'a> {
    pub tag: &'a str,
    pub theta: &'a [f64],
    /// y at the trial's budget, goal-signed so that larger is better; None without a result.
    pub score: Option<f64>,
    /// Has a result or is dead (abandoned, failed, expired); a scored trial is finished anyway.
    pub finished: bool,
}

/// One trial to hand out.
#[derive(Debug, Clone, PartialEq)]
pub struct HbSuggestion {
    pub theta: Vec<f64>,
    pub budget_index: usize,
    pub tag: String,
}

/// The schedule of one study.
#[derive(Debug, Clone, PartialEq)]
pub struct Hyperband {
    designs: SpaceFilling,
    rung_budgets: Vec<usize>,
}

impl Hyperband {
    /// Hyperband over the box `[lows, highs]` with `budgets` budgets (≥ 1). Panics on a caller
    /// bug (no budget, lows and highs of different lengths).
    pub fn new(lows: &[f64], highs: &[f64], budgets: usize, seed: u64) -> Hyperband {
        assert!(budgets > 0, "Hyperband needs at least one budget");
        let rung_budgets = if budgets <= MAX_RUNGS {
            (0..budgets).collect()
        } else {
            let last = MAX_RUNGS - 1;
            (0..MAX_RUNGS)
                .map(|r| (r * (budgets - 1) + last / 2) / last)
                .collect()
        };
        Hyperband {
            designs: SpaceFilling::new(lows, highs, R, seed ^ SEED_STREAM),
            rung_budgets,
        }
    }

    /// The budget index of each rung.
    pub fn rung_budgets(&self) -> &[usize] {
        &self.rung_budgets
    }

    /// Designs in rung `rung` of a bracket where nothing dies: 81, 27, 9, 3, 1.
    pub fn rung_size(rung: usize) -> usize {
        R / ETA.pow(rung as u32)
    }

    /// The next `count` trials to hand out, given every trial of the study so far.
    pub fn next(&self, trials: &[HbTrial], count: usize) -> Vec<HbSuggestion> {
        let brackets = self.parse(trials);
        let mut out = Vec::with_capacity(count);
        let mut bracket = 0;
        while out.len() < count {
            let issued = brackets.get(&bracket);
            let (rung, open) = self.open_rung(issued);
            let fresh: Vec<&Opening> = open
                .iter()
                .filter(|o| issued.is_none_or(|rungs| !rungs[rung].contains_key(&o.design)))
                .take(count - out.len())
                .collect();
            // Rung 0 draws its θs from the bracket's hypercube, later rungs carry theirs.
            let hypercube = if fresh.iter().any(|o| o.theta.is_none()) {
                self.designs.batch(bracket)
            } else {
                Vec::new()
            };
            for o in fresh {
                out.push(HbSuggestion {
                    theta: o
                        .theta
                        .map_or_else(|| hypercube[o.design].clone(), <[f64]>::to_vec),
                    budget_index: self.rung_budgets[rung],
                    tag: format!("{TAG_PREFIX}:{bracket}:{rung}:{}", o.design),
                });
            }
            bracket += 1;
        }
        out
    }

    /// The trials of each bracket and rung, by design index.
    fn parse<'a>(
        &self,
        trials: &[HbTrial<'a>],
    ) -> BTreeMap<u64, Vec<BTreeMap<usize, HbTrial<'a>>>> {
        let mut brackets: BTreeMap<u64, Vec<BTreeMap<usize, HbTrial<'a>>>> = BTreeMap::new();
        for trial in trials {
            let Some((bracket, rung, design)) = self.parse_tag(trial.tag) else {
                continue;
            };
            let rungs = brackets
                .entry(bracket)
                .or_insert_with(|| vec![BTreeMap::new(); self.rung_budgets.len()]);
            let kept = rungs[rung].entry(design).or_insert(*trial);
            if kept.score.is_none() && trial.score.is_some() {
                *kept = *trial;
            }
        }
        brackets
    }

    fn parse_tag(&self, tag: &str) -> Option<(u64, usize, usize)> {
        let mut parts = tag.split(':');
        if parts.next()? != TAG_PREFIX {
            return None;
        }
        let bracket = parts.next()?.parse().ok()?;
        let rung: usize = parts.next()?.parse().ok()?;
        let design: usize = parts.next()?.parse().ok()?;
        let valid = parts.next().is_none() && rung < self.rung_budgets.len() && design < R;
        valid.then_some((bracket, rung, design))
    }

    /// The rung of a bracket that can take trials now, and its designs in hand-out order
    /// (empty when the bracket is waiting for results or is over).
    fn open_rung<'a>(
        &self,
        issued: Option<&Vec<BTreeMap<usize, HbTrial<'a>>>>,
    ) -> (usize, Vec<Opening<'a>>) {
        let mut members: Vec<Opening> = (0..R)
            .map(|design| Opening {
                design,
                theta: None,
            })
            .collect();
        let Some(rungs) = issued else {
            return (0, members);
        };
        for (rung, trials) in rungs.iter().enumerate() {
            let all_issued = members.iter().all(|o| trials.contains_key(&o.design));
            if !all_issued {
                return (rung, members);
            }
            let finished = |t: &HbTrial| t.finished || t.score.is_some();
            if rung + 1 == rungs.len() || !members.iter().all(|o| finished(&trials[&o.design])) {
                break;
            }
            let mut scored: Vec<(f64, usize, &'a [f64])> = members
                .iter()
                .filter_map(|o| {
                    let t = &trials[&o.design];
                    t.score.map(|s| (s, o.design, t.theta))
                })
                .collect();
            scored.sort_by(|x, y| y.0.total_cmp(&x.0).then(x.1.cmp(&y.1)));
            scored.truncate(Hyperband::rung_size(rung + 1));
            members = scored
                .into_iter()
                .map(|(_, design, theta)| Opening {
                    design,
                    theta: Some(theta),
                })
                .collect();
        }
        (0, Vec::new())
    }
}

/// A design of an open rung: its index in the bracket's hypercube, and its θ once promoted.
struct Opening<'a> {
    design: usize,
    theta: Option<&'a [f64]>,
}

#[cfg(test)]
mod tests {
    use super::*;

    const LOWS: [f64; 2] = [0.0, -1.0];
    const HIGHS: [f64; 2] = [9.0, 1.0];

    /// A trial as the server would keep it.
    #[derive(Debug, Clone)]
    struct Kept {
        tag: String,
        theta: Vec<f64>,
        budget_index: usize,
        score: Option<f64>,
        dead: bool,
    }

    fn view(trials: &[Kept]) -> Vec<HbTrial<'_>> {
        trials
            .iter()
            .map(|t| HbTrial {
                tag: &t.tag,
                theta: &t.theta,
                score: t.score,
                finished: t.dead || t.score.is_some(),
            })
            .collect()
    }

    fn hand_out(hb: &Hyperband, trials: &mut Vec<Kept>, count: usize) -> Vec<HbSuggestion> {
        let next = hb.next(&view(trials), count);
        trials.extend(next.iter().map(|s| Kept {
            tag: s.tag.clone(),
            theta: s.theta.clone(),
            budget_index: s.budget_index,
            score: None,
            dead: false,
        }));
        next
    }

    /// A goal-signed score: larger near θ = (3, 0.5), slightly better at larger budgets.
    fn score(theta: &[f64], budget_index: usize) -> f64 {
        -((theta[0] - 3.0).powi(2) + (theta[1] - 0.5).powi(2)) + 0.01 * budget_index as f64
    }

    fn parts(tag: &str) -> (u64, usize, usize) {
        let v: Vec<&str> = tag.split(':').collect();
        (
            v[1].parse().unwrap(),
            v[2].parse().unwrap(),
            v[3].parse().unwrap(),
        )
    }

    #[test]
    fn rungs_map_onto_budgets() {
        let rungs = |b| Hyperband::new(&LOWS, &HIGHS, b, 0).rung_budgets().to_vec();
        assert_eq!(rungs(1), [0]);
        assert_eq!(rungs(3), [0, 1, 2]);
        assert_eq!(rungs(5), [0, 1, 2, 3, 4]);
        assert_eq!(rungs(6), [0, 1, 3, 4, 5]);
        assert_eq!(rungs(7), [0, 2, 3, 5, 6]);
        assert_eq!(rungs(21), [0, 5, 10, 15, 20]);
    }

    #[test]
    fn one_bracket_runs_81_27_9_and_promotes_the_best_third() {
        let hb = Hyperband::new(&LOWS, &HIGHS, 3, 11);
        let mut trials = Vec::new();
        for (rung, size) in [(0, 81), (1, 27), (2, 9)] {
            let got = hand_out(&hb, &mut trials, size);
            assert_eq!(got.len(), size);
            assert!(got
                .iter()
                .all(|s| parts(&s.tag).0 == 0 && parts(&s.tag).1 == rung));
            assert!(got.iter().all(|s| s.budget_index == rung));
            if rung > 0 {
                // The best third of the previous rung, by score, by brute force.
                let prev: Vec<&Kept> = trials
                    .iter()
                    .filter(|t| parts(&t.tag).1 == rung - 1)
                    .collect();
                let mut ranked: Vec<(f64, usize)> = prev
                    .iter()
                    .map(|t| (t.score.unwrap(), parts(&t.tag).2))
                    .collect();
                ranked.sort_by(|x, y| y.0.partial_cmp(&x.0).unwrap());
                let want: Vec<usize> = ranked.iter().take(size).map(|r| r.1).collect();
                let have: Vec<usize> = got.iter().map(|s| parts(&s.tag).2).collect();
                assert_eq!(have, want);
                for s in &got {
                    let origin = prev.iter().find(|t| parts(&t.tag).2 == parts(&s.tag).2);
                    assert_eq!(s.theta, origin.unwrap().theta);
                }
            }
            for t in trials.iter_mut().filter(|t| t.score.is_none()) {
                t.score = Some(score(&t.theta, t.budget_index));
            }
        }
        // Bracket 0 is over: the next trial opens bracket 1.
        assert_eq!(parts(&hand_out(&hb, &mut trials, 1)[0].tag), (1, 0, 0));
    }

    #[test]
    fn rung_zero_is_a_latin_hypercube_per_bracket() {
        let hb = Hyperband::new(&LOWS, &HIGHS, 3, 5);
        let first = hb.next(&[], 2 * R);
        let design = SpaceFilling::new(&LOWS, &HIGHS, R, 5 ^ SEED_STREAM);
        let thetas: Vec<Vec<f64>> = first.iter().map(|s| s.theta.clone()).collect();
        assert_eq!(thetas, design.points(0, 2 * R));
        assert_eq!(parts(&first[R].tag), (1, 0, 0));
        // Each coordinate has one design per stratum.
        for d in 0..2 {
            let mut strata: Vec<usize> = thetas[..R]
                .iter()
                .map(|t| ((t[d] - LOWS[d]) / (HIGHS[d] - LOWS[d]) * R as f64) as usize)
                .collect();
            strata.sort();
            assert_eq!(strata, (0..R).collect::<Vec<_>>());
        }
    }

    #[test]
    fn dead_and_unscored_trials_are_not_promoted() {
        let hb = Hyperband::new(&LOWS, &HIGHS, 3, 2);
        let mut trials = Vec::new();
        hand_out(&hb, &mut trials, R);
        let mut ranked: Vec<(f64, usize)> = Vec::new();
        for (i, t) in trials.iter_mut().enumerate() {
            if i % 4 == 0 {
                t.dead = true; // dead after being handed out
            } else {
                t.score = Some(score(&t.theta, 0));
                ranked.push((t.score.unwrap(), i));
            }
        }
        // While one trial is still running, bracket 0 waits and bracket 1 starts.
        let running = trials.iter().position(|t| t.score.is_some()).unwrap();
        let saved = trials[running].score.take();
        assert_eq!(parts(&hb.next(&view(&trials), 1)[0].tag), (1, 0, 0));
        trials[running].score = saved;
        ranked.sort_by(|x, y| y.0.partial_cmp(&x.0).unwrap());
        let got = hb.next(&view(&trials), 27);
        let promoted: Vec<usize> = got.iter().map(|s| parts(&s.tag).2).collect();
        assert_eq!(
            promoted,
            ranked[..27].iter().map(|r| r.1).collect::<Vec<_>>()
        );
        assert!(promoted.iter().all(|d| d % 4 != 0));

        // With only 5 scored trials in rung 0, rung 1 has 5 designs.
        let mut few = Vec::new();
        hand_out(&hb, &mut few, R);
        for (i, t) in few.iter_mut().enumerate() {
            t.dead = i >= 5;
            t.score = (i < 5).then(|| score(&t.theta, 0));
        }
        let got = hb.next(&view(&few), 27);
        assert_eq!(got.iter().filter(|s| parts(&s.tag).0 == 0).count(), 5);
        // With none, the bracket ends: everything comes from bracket 1.
        for t in &mut few {
            t.dead = true;
            t.score = None;
        }
        assert!(hb
            .next(&view(&few), 10)
            .iter()
            .all(|s| parts(&s.tag).0 == 1));
    }

    #[test]
    fn next_bracket_starts_when_the_rung_is_all_out() {
        let hb = Hyperband::new(&LOWS, &HIGHS, 3, 3);
        let mut trials = Vec::new();
        let first = hand_out(&hb, &mut trials, 50);
        assert!(first.iter().all(|s| parts(&s.tag).0 == 0));
        // 31 left in bracket 0, then bracket 1 starts within the same request.
        let second = hand_out(&hb, &mut trials, 40);
        assert_eq!(second.iter().filter(|s| parts(&s.tag).0 == 0).count(), 31);
        assert_eq!(parts(&second[31].tag), (1, 0, 0));
        // More than a bracket at once spans brackets 1 and 2.
        let third = hand_out(&hb, &mut trials, 100);
        assert_eq!(third.iter().filter(|s| parts(&s.tag).0 == 1).count(), 72);
        assert_eq!(third.iter().filter(|s| parts(&s.tag).0 == 2).count(), 28);
        // Once bracket 0's rung 0 is finished, its promotions come before younger brackets.
        for t in trials.iter_mut().filter(|t| parts(&t.tag).0 == 0) {
            t.score = Some(score(&t.theta, 0));
        }
        let fourth = hand_out(&hb, &mut trials, 30);
        assert!(fourth[..27].iter().all(|s| {
            let (b, r, _) = parts(&s.tag);
            (b, r) == (0, 1)
        }));
        assert!(fourth[27..].iter().all(|s| parts(&s.tag).0 == 2));
    }

    #[test]
    fn schedule_is_a_pure_function_of_the_trials() {
        let hb = Hyperband::new(&LOWS, &HIGHS, 4, 9);
        let mut trials = Vec::new();
        for round in 0..12 {
            hand_out(&hb, &mut trials, 17);
            for (i, t) in trials.iter_mut().enumerate() {
                if t.score.is_none() && !t.dead && (i + round) % 3 != 0 {
                    t.dead = i % 7 == 0;
                    t.score = (!t.dead).then(|| score(&t.theta, t.budget_index));
                }
            }
        }
        let next = Hyperband::new(&LOWS, &HIGHS, 4, 9).next(&view(&trials), 20);
        assert_eq!(next, hb.next(&view(&trials), 20));
        // Order of the history and foreign trials do not matter.
        let mut shuffled = trials.clone();
        shuffled.reverse();
        shuffled.push(Kept {
            tag: "init:3".into(),
            theta: vec![1.0, 0.0],
            budget_index: 0,
            score: Some(100.0),
            dead: false,
        });
        assert_eq!(hb.next(&view(&shuffled), 20), next);
        // Every rung holds at most its share, and rung r runs at its budget.
        for t in &trials {
            let (_, rung, _) = parts(&t.tag);
            assert_eq!(t.budget_index, rung);
        }
        let mut per_rung: BTreeMap<(u64, usize), usize> = BTreeMap::new();
        for t in &trials {
            let (b, r, _) = parts(&t.tag);
            *per_rung.entry((b, r)).or_default() += 1;
        }
        assert!(per_rung
            .iter()
            .all(|(&(_, r), &n)| n <= Hyperband::rung_size(r)));
        assert!(
            per_rung.keys().any(|&(_, r)| r == 3),
            "a bracket reached τ_max: {per_rung:?}"
        );
    }
}
