//! What the pages and pictures show: a study's history with the cost spent after each
//! observation, its recorded recommendations, and the model's posterior mean over a plane.

use std::collections::HashMap;
use std::sync::Arc;

use super::super::error::AppError;
use super::super::studies::{Study, StudyView};
use super::super::App;
use crate::engine::Recommendation;
use crate::pictures::{
    self, Axis, BeliefPoint, HeatMap, ObservationDot, ObservationsChart, PathChart,
};
use crate::space::Goal;
use crate::store::{ObservationRow, RecommendationRow};

/// Observations are read in pages of this many.
const PAGE: i64 = 10_000;
/// Cells of the posterior heat map along each axis.
const CELLS: usize = 40;

/// Everything one study's page needs from the store, read once.
pub struct Snapshot {
    pub view: StudyView,
    pub observations: Vec<ObservationRow>,
    /// `cost_after[k]`: the cost spent by the first k observations.
    pub cost_after: Vec<f64>,
    pub recommendations: Vec<RecommendationRow>,
}

impl Snapshot {
    pub async fn read(app: &App, study: &Study) -> Result<Snapshot, AppError> {
        let n_observations = app
            .store
            .study(&study.name)
            .await?
            .map_or(0, |row| row.n_observations);
        let stats = app.store.study_stats(study.id).await?;
        let mut observations = Vec::new();
        loop {
            let after = observations.last().map(|o: &ObservationRow| o.id);
            let page = app.store.observations(study.id, after, PAGE).await?;
            let full = page.len() as i64 == PAGE;
            observations.extend(page);
            if !full {
                break;
            }
        }
        let trial_tau: HashMap<i64, u64> = app
            .store
            .all_trials(study.id)
            .await?
            .into_iter()
            .map(|t| (t.id, t.tau))
            .collect();
        let cost_after = cumulative_costs(study, &observations, &trial_tau);
        Ok(Snapshot {
            view: StudyView::new(study, n_observations, &stats),
            observations,
            cost_after,
            recommendations: app.store.recommendations(study.id).await?,
        })
    }

    /// The cost spent once the model held `n` observations.
    fn cost_at(&self, n: usize) -> f64 {
        self.cost_after[n.min(self.cost_after.len() - 1)]
    }
}

/// The cost after each prefix of the history, as the study counts it: an import costs its
/// budget; a trial costs its budget once, when the result at its own budget arrives.
fn cumulative_costs(
    study: &Study,
    observations: &[ObservationRow],
    trial_tau: &HashMap<i64, u64>,
) -> Vec<f64> {
    let mut out = Vec::with_capacity(observations.len() + 1);
    let mut total = 0.0;
    out.push(total);
    for o in observations {
        let charged = match o.trial_id {
            None => true,
            Some(trial) => trial_tau.get(&trial) == Some(&o.tau),
        };
        if charged {
            total += study.cost_of(o.tau);
        }
        out.push(total);
    }
    out
}

/// The two dimensions a plane picture shows; a one-dimensional study is drawn over (θ, τ).
#[derive(Debug, Clone, Copy)]
pub struct Plane {
    pub x: usize,
    /// `None`: the budget τ.
    pub y: Option<usize>,
}

impl Plane {
    pub fn choose(study: &Study, x: Option<usize>, y: Option<usize>) -> Result<Plane, AppError> {
        let d = study.config.space.len();
        if d == 1 {
            return match (x.unwrap_or(0), y) {
                (0, None) => Ok(Plane { x: 0, y: None }),
                _ => Err(AppError::invalid(
                    "invalid_dimension",
                    "a one-dimensional study is drawn over x = 0 and the budget; give no y",
                )),
            };
        }
        let (x, y) = (x.unwrap_or(0), y.unwrap_or(1));
        if x >= d || y >= d || x == y {
            return Err(AppError::invalid(
                "invalid_dimension",
                format!("x and y must be two different dimensions in 0..{d}, not {x} and {y}"),
            ));
        }
        Ok(Plane { x, y: Some(y) })
    }
}

fn axes(study: &Study) -> Vec<Axis> {
    study
        .config
        .space
        .iter()
        .map(|p| Axis {
            name: p.name.clone(),
            low: p.low,
            high: p.high,
        })
        .collect()
}

fn maximize(study: &Study) -> bool {
    study.spec.goal == Goal::Maximize
}

pub fn observations_svg(study: &Study, snap: &Snapshot) -> String {
    let budgets = &study.config.budgets;
    let dots: Vec<ObservationDot> = snap
        .observations
        .iter()
        .zip(&snap.cost_after[1..])
        .map(|(o, &cost)| ObservationDot {
            cost,
            y: o.y,
            budget: budgets.iter().position(|&b| b == o.tau).unwrap_or(0),
        })
        .collect();
    let belief: Vec<BeliefPoint> = snap
        .recommendations
        .iter()
        .map(|r| BeliefPoint {
            cost: snap.cost_at(r.n),
            mean: r.mean,
            std: r.std,
        })
        .collect();
    pictures::observations_svg(&ObservationsChart {
        budgets,
        dots: &dots,
        belief: &belief,
        maximize: maximize(study),
    })
}

pub fn path_svg(study: &Study, snap: &Snapshot, plane: Plane) -> String {
    let path: Vec<Vec<f64>> = snap
        .recommendations
        .iter()
        .map(|r| r.theta.clone())
        .collect();
    pictures::path_svg(&PathChart {
        path: &path,
        space: &axes(study),
        task: study.config.task,
        x: plane.x,
        y: plane.y.unwrap_or(plane.x),
    })
}

/// The posterior mean at τ_max over the plane, the other coordinates held at θ*.
pub async fn posterior_svg(
    app: &App,
    study: &Arc<Study>,
    snap: &Snapshot,
    plane: Plane,
) -> Result<String, AppError> {
    let space = axes(study);
    let budgets = &study.config.budgets;
    let tau_max = *budgets.last().expect("a study has budgets");
    let x = &space[plane.x];
    let y = match plane.y {
        Some(j) => Axis {
            name: space[j].name.clone(),
            low: space[j].low,
            high: space[j].high,
        },
        None => Axis {
            name: "budget τ".into(),
            low: budgets[0] as f64,
            high: tau_max as f64,
        },
    };
    let cells = pictures::cell_centres(x, &y, CELLS, CELLS);
    let points: Vec<(f64, f64)> = snap
        .observations
        .iter()
        .map(|o| {
            (
                o.theta[plane.x],
                plane.y.map_or(o.tau as f64, |j| o.theta[j]),
            )
        })
        .collect();
    let (mean, best) = if snap.observations.is_empty() {
        (Vec::new(), None)
    } else {
        let grid = cells.clone();
        let budgets = budgets.clone();
        app.engines
            .lock(study, &app.store)
            .await
            .run(move |engine| {
                let design = engine.recommended_design()?;
                let at: Vec<(Vec<f64>, u64)> = grid
                    .iter()
                    .map(|&(a, b)| {
                        let mut theta = design.theta.clone();
                        theta[plane.x] = a;
                        match plane.y {
                            Some(j) => {
                                theta[j] = b;
                                (theta, tau_max)
                            }
                            None => (theta, nearest(&budgets, b)),
                        }
                    })
                    .collect();
                let best = (
                    design.theta[plane.x],
                    plane.y.map_or(tau_max as f64, |j| design.theta[j]),
                );
                Ok((engine.predict_mean(&at)?, Some(best)))
            })
            .await?
    };
    Ok(pictures::posterior_svg(&HeatMap {
        x,
        y: &y,
        nx: CELLS,
        ny: CELLS,
        mean: &mean,
        points: &points,
        best,
        maximize: maximize(study),
    }))
}

/// The budget nearest to τ: the model answers at budgets only, so a (θ, τ) plane is drawn
/// in bands.
fn nearest(budgets: &[u64], tau: f64) -> u64 {
    *budgets
        .iter()
        .min_by(|a, b| {
            (**a as f64 - tau)
                .abs()
                .total_cmp(&(**b as f64 - tau).abs())
        })
        .expect("a study has budgets")
}

/// The study's live recommendation; `None` before its first observation.
pub async fn recommendation(
    app: &App,
    study: &Arc<Study>,
) -> Result<Option<Recommendation>, AppError> {
    match app
        .engines
        .lock(study, &app.store)
        .await
        .run(|engine| engine.recommend())
        .await
    {
        Ok(rec) => Ok(Some(rec)),
        Err(error) if error.code == "model_not_ready" => Ok(None),
        Err(error) => Err(error),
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
        let costs = cumulative_costs(&study(), &history, &trial_tau);
        assert_eq!(costs, [0.0, 0.0, 2.5, 2.5, 2.5, 9.5, 10.5]);
    }
}
