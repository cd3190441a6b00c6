//! Moving a study between servers: its export document, and the checks that let an import
//! either recreate it whole or refuse it (422) without writing anything.

use std::collections::HashSet;

use serde_json::Value;

use super::{Service, ServiceError, ServiceResult, StudyConfig};
use crate::engine::Fit;
use crate::error_code::ErrorCode;
use crate::store::{StoreError, StudyExport, EXPORT_FORMAT, EXPORT_VERSION};
use crate::trial::{TrialPhase, TrialStatus};

fn refused(message: String) -> ServiceError {
    StoreError::Invalid {
        code: ErrorCode::InvalidExport,
        message,
    }
    .into()
}

/// The document, read from JSON: a foreign format or version is refused before its contents.
pub(crate) fn read_export(doc: &Value) -> ServiceResult<StudyExport> {
    let (format, version) = (&doc["format"], &doc["version"]);
    if format.as_str() != Some(EXPORT_FORMAT) || version.as_u64() != Some(EXPORT_VERSION) {
        return Err(StoreError::Invalid {
            code: ErrorCode::UnsupportedExport,
            message: format!(
                "this server reads format {EXPORT_FORMAT:?} version {EXPORT_VERSION}, \
                 not format {format} version {version}"
            ),
        }
        .into());
    }
    serde_path_to_error::deserialize(doc).map_err(|e| {
        refused(format!(
            "the export document at {}: {}",
            e.path(),
            e.inner()
        ))
    })
}

/// The stored spec text of the document's study renamed `name`, after checking every row
/// against it.
fn check(doc: &StudyExport, name: &str) -> ServiceResult<String> {
    let mut config: StudyConfig = serde_json::from_value(doc.spec.clone())
        .map_err(|e| refused(format!("the export's spec: {e}")))?;
    config.name = name.to_string();
    let spec = config
        .spec()
        .map_err(|e| refused(format!("the export's spec: {e}")))?;
    let theta = |value: &Value, what: String| -> ServiceResult<()> {
        let theta: Vec<f64> =
            serde_json::from_value(value.clone()).map_err(|e| refused(format!("{what}: {e}")))?;
        spec.space
            .check_theta(&theta)
            .map_err(|e| refused(format!("{what}: {e}")))
    };
    let tau = |tau: u64, what: String| -> ServiceResult<()> {
        spec.space
            .budget_index(tau)
            .map(drop)
            .map_err(|e| refused(format!("{what}: {e}")))
    };
    let mut trials = HashSet::new();
    for t in &doc.trials {
        let what = format!("trial {}", t.id);
        if !trials.insert(t.id) {
            return Err(refused(format!("{what} appears twice")));
        }
        let state = TrialStatus::at(&t.state, None, 0).filter(|s| *s != TrialStatus::Expired);
        if state.is_none() || TrialPhase::parse(&t.phase).is_none() {
            return Err(refused(format!(
                "{what}: state {:?} or phase {:?} is not one",
                t.state, t.phase
            )));
        }
        if t.lease_seconds < 1 {
            return Err(refused(format!("{what}: lease_seconds must be positive")));
        }
        theta(&t.theta, format!("{what}'s theta"))?;
        tau(t.tau, format!("{what}'s tau"))?;
    }
    let mut by_trial = HashSet::new();
    for (i, o) in doc.observations.iter().enumerate() {
        let what = format!("observation {}", o.id);
        if i > 0 && o.id <= doc.observations[i - 1].id {
            return Err(refused(format!("{what} is out of id order")));
        }
        if o.seq != i as i64 + 1 {
            return Err(refused(format!(
                "{what}: seq {} should be {}",
                o.seq,
                i + 1
            )));
        }
        if let Some(trial) = o.trial {
            if !trials.contains(&trial) || !by_trial.insert((trial, o.tau)) {
                return Err(refused(format!(
                    "{what}: trial {trial} is not in the export, or has two results at tau {}",
                    o.tau
                )));
            }
        }
        if !o.y.is_finite() || o.y_var.is_some_and(|v| !(v.is_finite() && v >= 0.0)) {
            return Err(refused(format!(
                "{what}: y and y_var must be finite, y_var >= 0"
            )));
        }
        theta(&o.theta, format!("{what}'s theta"))?;
        tau(o.tau, format!("{what}'s tau"))?;
    }
    for (i, f) in doc.fits.iter().enumerate() {
        serde_json::from_value::<Fit>(f.fit.clone())
            .map_err(|e| e.to_string())
            .and_then(|fit| fit.check())
            .map_err(|e| refused(format!("fit {i}: {e}")))?;
    }
    for (i, r) in doc.recommendations.iter().enumerate() {
        let n_ok = (1..=doc.observations.len() as i64).contains(&r.n);
        if !n_ok || !r.mean.is_finite() {
            return Err(refused(format!(
                "recommendation {i}: n must count stored observations, mean be finite"
            )));
        }
        theta(&r.theta, format!("recommendation {i}'s theta"))?;
    }
    Ok(serde_json::to_string(&config).expect("configs serialise"))
}

impl Service {
    /// The study as one document: its rows as stored.
    pub(crate) async fn export(&self, name: &str) -> ServiceResult<StudyExport> {
        self.store
            .export_study(name)
            .await?
            .ok_or_else(|| ServiceError::StudyNotFound(name.to_string()))
    }

    /// Recreates an exported study as `name` (the document's own name by default); the
    /// history, trials, fits and recommendations come back as they were, so the study answers
    /// as it did. Returns the name it now has.
    pub(crate) async fn import(
        &self,
        doc: StudyExport,
        name: Option<String>,
    ) -> ServiceResult<String> {
        let name = name.unwrap_or_else(|| doc.name.clone());
        let spec = check(&doc, &name)?;
        self.store.import_study(name.clone(), spec, doc).await?;
        Ok(name)
    }
}
