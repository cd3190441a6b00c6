//! What the pages and pictures show: a study's history with the cost spent after each
//! observation, its recorded recommendations, and the model's posterior mean over a plane.

use crate::error_code::ErrorCode;
use std::sync::Arc;

use super::super::error::AppError;
use super::super::studies::StudyView;
use super::super::App;
use crate::engine::Recommendation;
use crate::pictures::{
    self, Axis, BeliefPoint, HeatMap, ObservationDot, ObservationsChart, PathChart,
};
use crate::service::{Study, StudyHistory};
use crate::space::{Goal, Param};

/// Cells of the posterior heat map along each axis.
const CELLS: usize = 40;

/// Everything one study's page needs, read once.
pub(crate) struct Snapshot {
    pub(crate) view: StudyView,
    pub(crate) history: StudyHistory,
}

impl Snapshot {
    pub(crate) async fn read(app: &App, study: &Arc<Study>) -> Result<Snapshot, AppError> {
        let history = app.service.history(study).await?;
        Ok(Snapshot {
            view: StudyView::new(&history.summary),
            history,
        })
    }
}

/// The two dimensions a plane picture shows; a one-dimensional study is drawn over (θ, τ).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Plane {
    pub(crate) x: usize,
    /// `None`: the budget τ.
    pub(crate) y: Option<usize>,
}

impl Plane {
    pub(crate) fn choose(
        study: &Study,
        x: Option<usize>,
        y: Option<usize>,
    ) -> Result<Plane, AppError> {
        let d = study.config.space.len();
        if d == 1 {
            return match (x.unwrap_or(0), y) {
                (0, None) => Ok(Plane { x: 0, y: None }),
                _ => Err(AppError::invalid(
                    ErrorCode::InvalidDimension,
                    "a one-dimensional study is drawn over x = 0 and the budget; give no y",
                )),
            };
        }
        let (x, y) = (x.unwrap_or(0), y.unwrap_or(1));
        if x >= d || y >= d || x == y {
            return Err(AppError::invalid(
                ErrorCode::InvalidDimension,
                format!("x and y must be two different dimensions in 0..{d}, not {x} and {y}"),
            ));
        }
        Ok(Plane { x, y: Some(y) })
    }
}

/// The parameters as the pictures draw them: a log-scale one in log10 of its values, an int
/// or a category with half a step beyond its ends (a category's choices named on the axis).
fn axes(study: &Study) -> Vec<Axis> {
    study.config.space.iter().map(axis_of).collect()
}

fn axis_of(p: &Param) -> Axis {
    let half = if p.is_discrete() { 0.5 } else { 0.0 };
    let (low, high) = (p.lo() - half, p.hi() + half);
    if p.is_log() {
        Axis {
            name: format!("{} (log scale)", p.name),
            log: true,
            ..Axis::linear(&p.name, low.max(p.lo() / 2.0).log10(), high.log10())
        }
    } else {
        Axis {
            labels: p.choice_names().to_vec(),
            ..Axis::linear(&p.name, low, high)
        }
    }
}

/// A value of θ (numeric form) where its axis draws it.
fn drawn(p: &Param, x: f64) -> f64 {
    if p.is_log() {
        x.log10()
    } else {
        x
    }
}

/// The valid value of θ a drawn coordinate stands for (the model answers only those).
fn value_at(p: &Param, v: f64) -> f64 {
    let x = if p.is_log() { 10f64.powf(v) } else { v };
    let x = if p.is_discrete() { x.round() } else { x };
    x.clamp(p.lo(), p.hi())
}

fn maximize(study: &Study) -> bool {
    study.spec.goal == Goal::Maximize
}

pub(crate) fn observations_svg(study: &Study, snap: &Snapshot) -> String {
    let budgets = &study.config.budgets;
    let history = &snap.history;
    let dots: Vec<ObservationDot> = history
        .observations
        .iter()
        .zip(&history.cost_after[1..])
        .map(|(o, &cost)| ObservationDot {
            cost,
            y: o.y,
            budget: budgets.iter().position(|&b| b == o.tau).unwrap_or(0),
        })
        .collect();
    let belief: Vec<BeliefPoint> = history
        .recommendations
        .iter()
        .map(|r| BeliefPoint {
            cost: history.cost_at(r.n),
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

pub(crate) fn path_svg(study: &Study, snap: &Snapshot, plane: Plane) -> String {
    let path: Vec<Vec<f64>> = snap
        .history
        .recommendations
        .iter()
        .map(|r| {
            let params = &study.config.space;
            if study.config.task.is_some() {
                return r.theta.clone();
            }
            params
                .iter()
                .zip(&r.theta)
                .map(|(p, &x)| drawn(p, x))
                .collect()
        })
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
pub(crate) async fn posterior_svg(
    app: &App,
    study: &Arc<Study>,
    snap: &Snapshot,
    plane: Plane,
) -> Result<String, AppError> {
    let space = axes(study);
    let params = study.config.space.clone();
    let budgets = &study.config.budgets;
    let tau_max = *budgets.last().expect("a study has budgets");
    let x = &space[plane.x];
    let y = match plane.y {
        Some(j) => space[j].clone(),
        None => Axis::linear("budget τ", budgets[0] as f64, tau_max as f64),
    };
    let cells = pictures::cell_centres(x, &y, CELLS, CELLS);
    let observations = &snap.history.observations;
    let points: Vec<(f64, f64)> = observations
        .iter()
        .map(|o| {
            (
                drawn(&params[plane.x], o.theta[plane.x]),
                plane
                    .y
                    .map_or(o.tau as f64, |j| drawn(&params[j], o.theta[j])),
            )
        })
        .collect();
    let (mean, best) = if observations.is_empty() {
        (Vec::new(), None)
    } else {
        let grid = cells.clone();
        let budgets = budgets.clone();
        app.service
            .with_model(study, move |engine| {
                let design = engine.recommended_design()?;
                let at: Vec<(Vec<f64>, u64)> = grid
                    .iter()
                    .map(|&(a, b)| {
                        let mut theta = design.theta.clone();
                        theta[plane.x] = value_at(&params[plane.x], a);
                        match plane.y {
                            Some(j) => {
                                theta[j] = value_at(&params[j], b);
                                (theta, tau_max)
                            }
                            None => (theta, nearest(&budgets, b)),
                        }
                    })
                    .collect();
                let best = (
                    drawn(&params[plane.x], design.theta[plane.x]),
                    plane
                        .y
                        .map_or(tau_max as f64, |j| drawn(&params[j], design.theta[j])),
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

/// The study's live recommendation (recording nothing); `None` before its first observation.
pub(crate) async fn recommendation(
    app: &App,
    study: &Arc<Study>,
) -> Result<Option<Recommendation>, AppError> {
    Ok(app.service.current_recommendation(study).await?)
}
