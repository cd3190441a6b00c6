//! The service driven without HTTP, on a real database file: the loop of suggestions and
//! observations, the explicit save step, and a restart answering the same.

use std::sync::Arc;

use tempfile::TempDir;

use super::*;
use crate::error_code::ErrorCode;
use crate::gp::fidelity::FidelityKernel;
use crate::space::{Goal, Param, RecommendFrom, Strategy};
use crate::store::{Import, ResultIn, StoreError, TrialRow, Written};

fn config() -> StudyConfig {
    StudyConfig {
        name: "s".into(),
        space: ["a", "b"].map(|name| Param::float(name, 0.0, 1.0)).to_vec(),
        budgets: vec![10, 100],
        costs: vec![1.0, 10.0],
        goal: Goal::Minimize,
        strategy: Strategy::Besd,
        initial_design: 3.into(),
        seed: 7,
        lease_seconds: 60,
        checkpoints: false,
        task: None,
        fidelity_kernel: FidelityKernel::Linear,
        recommend_from: RecommendFrom::Space,
    }
}

fn fresh<T: std::fmt::Debug>(written: Written<T>) -> T {
    match written {
        Written::Fresh(value) => value,
        other => panic!("expected a fresh effect, got {other:?}"),
    }
}

fn score(theta: &[f64], tau: u64) -> f64 {
    (theta[0] - 0.3).powi(2) + (theta[1] - 0.6).powi(2) + 1.0 / tau as f64
}

async fn open(dir: &TempDir) -> Service {
    Service::new(Store::open(&dir.path().join("besd.db")).await.unwrap())
}

/// Rows the model wrote: (fits, recommendations).
async fn saved(service: &Service, study: &Study) -> (usize, usize) {
    let store = service.store();
    (
        store.fits(study.id).await.unwrap().len(),
        store.recommendations(study.id).await.unwrap().len(),
    )
}

async fn suggest_one(service: &Service, study: &Arc<Study>) -> TrialRow {
    let suggested = service
        .suggest(study, Some("w".into()), 1, 60, None)
        .await
        .unwrap();
    fresh(suggested.trials).remove(0)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_study_runs_and_restarts_through_the_service_alone() {
    let dir = TempDir::new().unwrap();
    let service = open(&dir).await;
    fresh(service.create_study(&config(), None).await.unwrap());
    let study = service.study("s").await.unwrap();

    for _ in 0..6 {
        let trial = suggest_one(&service, &study).await;
        let above = ResultIn {
            tau: Some(1000),
            y: 0.0,
            y_var: None,
        };
        let refused = service
            .observe(
                &study,
                Observe::Trial {
                    trial: trial.id,
                    results: vec![above],
                },
                None,
            )
            .await
            .unwrap_err();
        assert!(
            matches!(refused, ServiceError::Store(StoreError::Invalid { code, .. }) if code == ErrorCode::TauAboveTrial),
            "{refused:?}"
        );
        let result = ResultIn {
            tau: None,
            y: score(&trial.theta, trial.tau),
            y_var: None,
        };
        let stored = fresh(
            service
                .observe(
                    &study,
                    Observe::Trial {
                        trial: trial.id,
                        results: vec![result],
                    },
                    None,
                )
                .await
                .unwrap(),
        );
        assert_eq!(stored.observations.len(), 1);
    }
    assert_eq!(service.summary(&study).await.unwrap().n_observations, 6);

    // Four imports take the model to the refit threshold n = 10: reading it then fits, and
    // still writes nothing.
    for k in 0..4 {
        let theta = vec![0.2 * k as f64, 0.9 - 0.2 * k as f64];
        let import = Import {
            y: score(&theta, 100),
            theta,
            tau: 100,
            y_var: None,
        };
        fresh(
            service
                .observe(&study, Observe::Import(import), None)
                .await
                .unwrap(),
        );
    }
    let before = saved(&service, &study).await;
    let points = vec![(vec![0.3, 0.6], 100), (vec![0.9, 0.1], 10)];
    let predicted = service.predict(&study, points.clone()).await.unwrap();
    service.model(&study).await.unwrap();
    assert_eq!(saved(&service, &study).await, before);

    // The recommendation is the save step: the fit at n = 10 and itself, once.
    let report = service.recommend(&study).await.unwrap();
    assert_eq!(report.recommendation.n, 10);
    let after = saved(&service, &study).await;
    assert_eq!(after, (before.0 + 1, before.1 + 1));
    service.recommend(&study).await.unwrap();
    assert_eq!(
        saved(&service, &study).await,
        after,
        "nothing new, nothing saved"
    );
    let spent = service.summary(&study).await.unwrap().ledger.total();
    assert_eq!(report.cumulative_cost, spent);
    assert!(
        spent >= 46.0,
        "six trials of cost 1 or 10 and four imports of 10: {spent}"
    );
    service.close().await;

    // A new service on the same file answers as the old one did.
    let service = open(&dir).await;
    let study = service.study("s").await.unwrap();
    let again = service.recommend(&study).await.unwrap();
    assert_eq!(again.recommendation, report.recommendation);
    assert_eq!(service.predict(&study, points).await.unwrap(), predicted);
    assert_eq!(saved(&service, &study).await, after);
    service.close().await;
}
