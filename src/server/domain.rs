//! Values parsed once from requests: after construction they are valid, so handlers and the
//! store never check them again.

use crate::error_code::ErrorCode;
use time::format_description::well_known::Rfc3339;
use time::OffsetDateTime;

use super::error::AppError;
use super::theta::parse_either;
use crate::space::{ParamValue, Params, StudySpec};

/// `[A-Za-z0-9._-]{1,64}`, and neither `.` nor `..`.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub(crate) struct StudyName(String);

impl StudyName {
    pub(crate) fn parse(name: &str) -> Result<Self, AppError> {
        let allowed = |c: char| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-');
        if (1..=64).contains(&name.len())
            && name.chars().all(allowed)
            && name != "."
            && name != ".."
        {
            Ok(StudyName(name.to_string()))
        } else {
            Err(AppError::invalid(
                ErrorCode::InvalidName,
                format!("study name {name:?} must be 1 to 64 of A-Z a-z 0-9 . _ - and not . or .."),
            ))
        }
    }

    pub(crate) fn as_str(&self) -> &str {
        &self.0
    }
}

/// A design point of a study: θ valid for its space (numeric form), τ one of its budgets.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Point {
    pub(crate) theta: Vec<f64>,
    pub(crate) tau: u64,
}

impl Point {
    /// θ from `theta` or `params` (exactly one), and τ.
    pub(crate) fn parse(
        spec: &StudySpec,
        theta: Option<Vec<ParamValue>>,
        params: Option<Params>,
        tau: u64,
    ) -> Result<Self, AppError> {
        let theta = parse_either(&spec.space, theta, params)?;
        spec.space.budget_index(tau)?;
        Ok(Point { theta, tau })
    }
}

/// Scores are finite and |y| ≤ 1e12; variances finite and ≥ 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Score {
    pub(crate) y: f64,
    pub(crate) y_var: Option<f64>,
}

pub(crate) const MAX_ABS_Y: f64 = 1e12;

impl Score {
    pub(crate) fn parse(y: f64, y_var: Option<f64>) -> Result<Self, AppError> {
        if !(y.is_finite() && y.abs() <= MAX_ABS_Y) {
            return Err(AppError::invalid(
                ErrorCode::InvalidY,
                format!("y = {y} must be a finite number with |y| <= 1e12"),
            ));
        }
        if let Some(v) = y_var {
            if !(v.is_finite() && v >= 0.0) {
                return Err(AppError::invalid(
                    ErrorCode::InvalidYVar,
                    format!("y_var = {v} must be a finite number >= 0"),
                ));
            }
        }
        Ok(Score { y, y_var })
    }
}

/// Lease lengths in seconds: 1 s to a year.
pub(crate) fn parse_lease(seconds: u64) -> Result<i64, AppError> {
    if (1..=365 * 24 * 3600).contains(&seconds) {
        Ok(seconds as i64)
    } else {
        Err(AppError::invalid(
            ErrorCode::InvalidLease,
            format!("lease_seconds = {seconds} must be between 1 and 31536000"),
        ))
    }
}

/// A worker's name: 1 to 200 characters.
pub(crate) fn parse_worker(worker: Option<String>) -> Result<Option<String>, AppError> {
    match worker {
        Some(w) if w.is_empty() || w.chars().count() > 200 => Err(AppError::invalid(
            ErrorCode::InvalidWorker,
            "worker must be 1 to 200 characters",
        )),
        other => Ok(other),
    }
}

/// RFC 3339 (UTC) for a time stored as Unix milliseconds.
pub(crate) fn rfc3339(ms: i64) -> String {
    OffsetDateTime::from_unix_timestamp_nanos(ms as i128 * 1_000_000)
        .ok()
        .and_then(|t| t.format(&Rfc3339).ok())
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn study_names() {
        for good in ["a", "gw10-besd_1.2", &"x".repeat(64)] {
            assert!(StudyName::parse(good).is_ok(), "{good}");
        }
        for bad in ["", ".", "..", "a/b", "a b", "é", &"x".repeat(65)] {
            assert!(StudyName::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn scores() {
        assert!(Score::parse(1e12, Some(0.0)).is_ok());
        assert!(Score::parse(-1e12 - 1e3, None).is_err());
        assert!(Score::parse(1.0, Some(-1e-9)).is_err());
    }

    #[test]
    fn times_are_rfc3339() {
        assert_eq!(rfc3339(0), "1970-01-01T00:00:00Z");
        assert_eq!(rfc3339(1_500), "1970-01-01T00:00:01.5Z");
    }
}
