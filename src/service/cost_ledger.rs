//! The cost ledger: what a study has spent. One rule, whatever the history is read from: an
//! import costs its own budget; a trial costs its budget once, when its result at its own
//! budget arrives (the checkpoints it reports on the way are free, and a trial that dies
//! before its budget costs nothing).

use std::collections::HashMap;

use serde::Serialize;
use utoipa::ToSchema;

use super::Study;
use crate::store::{ObservationRow, StudyStats};

/// What one budget has cost so far.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub(crate) struct BudgetCost {
    pub(crate) tau: u64,
    pub(crate) unit_cost: f64,
    pub(crate) completed_trials: i64,
    pub(crate) imports: i64,
    pub(crate) cost: f64,
}

/// What is charged, and at which budget.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Charge {
    CompletedTrial(u64),
    Import(u64),
}

impl Charge {
    /// The charge an observation makes, if any; `trial_tau` maps a trial to its budget.
    fn of(o: &ObservationRow, trial_tau: &HashMap<i64, u64>) -> Option<Charge> {
        match o.trial_id {
            None => Some(Charge::Import(o.tau)),
            Some(trial) if trial_tau.get(&trial) == Some(&o.tau) => {
                Some(Charge::CompletedTrial(o.tau))
            }
            Some(_) => None,
        }
    }
}

/// The study's spending per budget.
#[derive(Debug, Clone)]
pub(crate) struct CostLedger {
    by_budget: Vec<BudgetCost>,
}

impl CostLedger {
    fn empty(study: &Study) -> CostLedger {
        let c = &study.config;
        CostLedger {
            by_budget: c
                .budgets
                .iter()
                .zip(&c.costs)
                .map(|(&tau, &unit)| BudgetCost {
                    tau,
                    unit_cost: unit,
                    completed_trials: 0,
                    imports: 0,
                    cost: 0.0,
                })
                .collect(),
        }
    }

    /// Charges `count` of one kind; returns the unit cost (0 for a τ that is not a budget).
    fn charge(&mut self, charge: Charge, count: i64) -> f64 {
        let tau = match charge {
            Charge::CompletedTrial(tau) | Charge::Import(tau) => tau,
        };
        let Some(b) = self.by_budget.iter_mut().find(|b| b.tau == tau) else {
            return 0.0;
        };
        match charge {
            Charge::CompletedTrial(_) => b.completed_trials += count,
            Charge::Import(_) => b.imports += count,
        }
        b.cost = b.unit_cost * (b.completed_trials + b.imports) as f64;
        b.unit_cost
    }

    /// The ledger of a study's summary counts.
    pub(crate) fn from_stats(study: &Study, stats: &StudyStats) -> CostLedger {
        let mut ledger = CostLedger::empty(study);
        for &(tau, n) in &stats.completed_by_tau {
            ledger.charge(Charge::CompletedTrial(tau), n);
        }
        for &(tau, n) in &stats.imports_by_tau {
            ledger.charge(Charge::Import(tau), n);
        }
        ledger
    }

    /// Total cost over every budget.
    pub(crate) fn total(&self) -> f64 {
        self.by_budget.iter().map(|b| b.cost).sum()
    }

    pub(crate) fn by_budget(&self) -> &[BudgetCost] {
        &self.by_budget
    }

    /// The cost after each prefix of the history (`out[k]`: spent by the first k
    /// observations); `trial_tau` maps each trial to its budget.
    pub(crate) fn after_each(
        study: &Study,
        observations: &[ObservationRow],
        trial_tau: &HashMap<i64, u64>,
    ) -> Vec<f64> {
        let mut ledger = CostLedger::empty(study);
        let mut out = Vec::with_capacity(observations.len() + 1);
        let mut total = 0.0;
        out.push(total);
        for o in observations {
            if let Some(charge) = Charge::of(o, trial_tau) {
                total += ledger.charge(charge, 1);
            }
            out.push(total);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::StudyRow;

    fn study() -> Study {
        let spec = serde_json::json!({
            "name": "s", "space": [{"name": "x", "low": 0.0, "high": 1.0}],
            "budgets": [10, 30, 100], "costs": [1.0, 2.5, 7.0], "goal": "minimize",
            "strategy": "besd", "initial_design": 3, "seed": 0, "lease_seconds": 60,
            "checkpoints": true, "task": null,
        });
        let row = StudyRow {
            id: 1,
            name: "s".into(),
            spec: spec.to_string(),
            n_observations: 0,
            created_at: 0,
        };
        Study::from_row(&row).unwrap()
    }

    fn obs(trial_id: Option<i64>, tau: u64) -> ObservationRow {
        ObservationRow {
            id: 0,
            trial_id,
            seq: 0,
            theta: vec![0.5],
            tau,
            y: 0.0,
            y_var: None,
            tag: None,
            created_at: 0,
        }
    }

    #[test]
    fn a_trial_costs_its_budget_once_and_an_import_its_own() {
        // Trial 7 runs to 100 reporting checkpoints 10 and 30; trial 8 (budget 30) died after
        // its checkpoint at 10; two imports at 30 and 10.
        let trial_tau = HashMap::from([(7, 100), (8, 30)]);
        let history = [
            obs(Some(7), 10),
            obs(None, 30),
            obs(Some(8), 10),
            obs(Some(7), 30),
            obs(Some(7), 100),
            obs(None, 10),
        ];
        let costs = CostLedger::after_each(&study(), &history, &trial_tau);
        assert_eq!(costs, [0.0, 0.0, 2.5, 2.5, 2.5, 9.5, 10.5]);
    }

    /// Both readings of the ledger agree: the running cost of the history ends at the total
    /// of the summary counts of the same history.
    #[test]
    fn the_history_and_the_summary_counts_cost_the_same() {
        let trial_tau = HashMap::from([(7, 100), (8, 30)]);
        let history = [
            obs(Some(7), 10),
            obs(None, 30),
            obs(Some(8), 10),
            obs(Some(7), 100),
            obs(None, 10),
            obs(None, 10),
        ];
        let stats = StudyStats {
            trials: vec![],
            completed_by_tau: vec![(100, 1)],
            imports_by_tau: vec![(10, 2), (30, 1)],
        };
        let study = study();
        let ledger = CostLedger::from_stats(&study, &stats);
        let running = CostLedger::after_each(&study, &history, &trial_tau);
        assert_eq!(ledger.total(), 11.5);
        assert_eq!(*running.last().unwrap(), ledger.total());
        let per: Vec<(i64, i64, f64)> = ledger
            .by_budget()
            .iter()
            .map(|b| (b.completed_trials, b.imports, b.cost))
            .collect();
        assert_eq!(per, [(0, 2, 2.0), (0, 1, 2.5), (1, 0, 7.0)]);
    }
}
