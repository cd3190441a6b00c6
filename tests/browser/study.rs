//! A real study to look at, and what its pictures must hold, counted from the store.

use besd::rl::Task;
use besd::worker::create_study_body;
use reqwest::StatusCode;
use serde_json::{json, Value};

use crate::helpers::{theta_of, TestApp};

/// What the pictures of a study must show: one point per observation, one per recorded
/// recommendation (two on a grid task: both subgoals).
#[derive(Debug, PartialEq)]
pub struct Expected {
    pub observations: usize,
    pub path: usize,
    pub posterior: usize,
}

/// A GW10 study, or a plain 2-d one with `task = false`.
pub async fn create(app: &TestApp, name: &str, task: bool) {
    let mut body = if task {
        create_study_body(name, Task::Gw10, "besd", 3)
    } else {
        json!({
            "name": name,
            "space": [{"name": "x", "low": 0.0, "high": 1.0}, {"name": "y", "low": -2.0, "high": 2.0}],
            "budgets": [10, 30, 100],
            "goal": "minimize",
            "checkpoints": true,
        })
    };
    body["initial_design"] = json!(4);
    let (status, answer) = app.post("/studies", body).await;
    assert_eq!(status, StatusCode::CREATED, "{answer}");
}

/// Steps to the goal, as a smooth stand-in for training an agent: best with the subgoals near
/// (2, 7) and (7, 2) on a grid, fewer with more training. The model only needs numbers.
fn steps(theta: &[f64], tau: u64) -> f64 {
    let target = [2.0, 7.0, 7.0, 2.0, 0.0];
    let miss: f64 = theta.iter().zip(target).map(|(t, c)| (t - c).powi(2)).sum();
    30.0 + miss + 2000.0 / tau as f64
}

/// `rounds` of (suggest two trials, observe each at every budget it passes, ask for the
/// recommendation): the last request sees every observation, so the dashboard adds no record.
pub async fn run(app: &TestApp, name: &str, rounds: usize) {
    let budgets = budgets(app, name).await;
    for _ in 0..rounds {
        let trials = app
            .suggest(json!({"study": name, "worker": "browser", "count": 2}))
            .await;
        for t in trials {
            let theta = theta_of(&t);
            let tau = t["tau"].as_u64().unwrap();
            let results: Vec<Value> = budgets
                .iter()
                .copied()
                .filter(|&b| b <= tau)
                .map(|b| json!({"tau": b, "y": steps(&theta, b), "y_var": 1.0}))
                .collect();
            app.observe(json!({"study": name, "trial": t["trial"], "results": results}))
                .await;
        }
        let (status, rec) = app.get(&format!("/recommendation?study={name}")).await;
        assert_eq!(status, StatusCode::OK, "{rec}");
    }
}

async fn budgets(app: &TestApp, name: &str) -> Vec<u64> {
    let (status, study) = app.get(&format!("/studies/{name}")).await;
    assert_eq!(status, StatusCode::OK, "{study}");
    study["budgets"]
        .as_array()
        .unwrap()
        .iter()
        .map(|b| b.as_u64().unwrap())
        .collect()
}

/// Counted from the database, not from the pages.
pub async fn expected(app: &TestApp, name: &str, task: bool) -> Expected {
    let row = app
        .store
        .study(name)
        .await
        .unwrap()
        .expect("the study exists");
    let observations = app
        .store
        .observations(row.id, None, i64::MAX)
        .await
        .unwrap()
        .len();
    let records = app.store.recommendations(row.id).await.unwrap().len();
    Expected {
        observations,
        path: if task { 2 * records } else { records },
        posterior: observations,
    }
}
