//! The one error type of the HTTP layer. Every failure, axum's own rejections included,
//! leaves as `{"error": {"code", "message"}}` with its status.

use crate::error_code::ErrorCode;
use axum::extract::rejection::{PathRejection, QueryRejection};
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::Serialize;
use utoipa::ToSchema;

use super::request_id::RequestId;
use crate::engine::EngineError;
use crate::service::ServiceError;
use crate::space::SpecError;
use crate::store::StoreError;

#[derive(Debug, Clone)]
pub(crate) struct AppError {
    pub(crate) status: StatusCode,
    pub(crate) code: ErrorCode,
    pub(crate) message: String,
}

/// The body of every error answer.
#[derive(Debug, Serialize, ToSchema)]
pub(crate) struct ErrorBody {
    pub(crate) error: ErrorDetail,
}

#[derive(Debug, Serialize, ToSchema)]
pub(crate) struct ErrorDetail {
    /// A stable snake_case identifier, e.g. `invalid_theta`, `study_not_found`.
    pub(crate) code: String,
    /// What went wrong and why, for a person.
    pub(crate) message: String,
}

impl AppError {
    pub(crate) fn new(status: StatusCode, code: ErrorCode, message: impl Into<String>) -> Self {
        AppError {
            status,
            code,
            message: message.into(),
        }
    }

    pub(crate) fn bad_request(code: ErrorCode, message: impl Into<String>) -> Self {
        Self::new(StatusCode::BAD_REQUEST, code, message)
    }

    pub(crate) fn not_found(code: ErrorCode, message: impl Into<String>) -> Self {
        Self::new(StatusCode::NOT_FOUND, code, message)
    }

    pub(crate) fn conflict(code: ErrorCode, message: impl Into<String>) -> Self {
        Self::new(StatusCode::CONFLICT, code, message)
    }

    pub(crate) fn invalid(code: ErrorCode, message: impl Into<String>) -> Self {
        Self::new(StatusCode::UNPROCESSABLE_ENTITY, code, message)
    }

    pub(crate) fn internal(message: impl Into<String>) -> Self {
        Self::new(
            StatusCode::INTERNAL_SERVER_ERROR,
            ErrorCode::Internal,
            message,
        )
    }
}

impl From<StoreError> for AppError {
    fn from(error: StoreError) -> Self {
        match error {
            StoreError::NotFound { code, message } => AppError::not_found(code, message),
            StoreError::Conflict { code, message } => AppError::conflict(code, message),
            StoreError::Invalid { code, message } => AppError::invalid(code, message),
            StoreError::Unavailable(reason) => AppError::new(
                StatusCode::SERVICE_UNAVAILABLE,
                ErrorCode::StorageUnavailable,
                format!("the database cannot store or read right now ({reason}); retry later"),
            ),
        }
    }
}

impl From<ServiceError> for AppError {
    fn from(error: ServiceError) -> Self {
        match error {
            ServiceError::Store(error) => error.into(),
            ServiceError::Engine(error) => error.into(),
            ServiceError::Spec(error) => error.into(),
            ServiceError::StudyNotFound(name) => {
                AppError::not_found(ErrorCode::StudyNotFound, format!("no study named {name:?}"))
            }
            ServiceError::Internal(message) => AppError::internal(message),
        }
    }
}

impl From<SpecError> for AppError {
    fn from(error: SpecError) -> Self {
        let code = match error {
            SpecError::ThetaLength { .. }
            | SpecError::ThetaOutside { .. }
            | SpecError::ThetaNotInteger { .. }
            | SpecError::UnknownChoice { .. }
            | SpecError::ThetaType { .. }
            | SpecError::UnknownParam(_)
            | SpecError::MissingParam(_) => ErrorCode::InvalidTheta,
            SpecError::UnknownBudget(..) => ErrorCode::InvalidTau,
            _ => ErrorCode::InvalidSpec,
        };
        AppError::invalid(code, error.to_string())
    }
}

impl From<EngineError> for AppError {
    fn from(error: EngineError) -> Self {
        match error {
            EngineError::NotReady => AppError::conflict(
                ErrorCode::ModelNotReady,
                "the study has no observation yet: post one to /observe first",
            ),
            EngineError::Invalid(spec) => spec.into(),
            EngineError::BadValue(..) => {
                AppError::invalid(ErrorCode::InvalidValue, error.to_string())
            }
        }
    }
}

impl From<PathRejection> for AppError {
    fn from(rejection: PathRejection) -> Self {
        AppError::not_found(
            ErrorCode::NotFound,
            format!("no such resource: {}", rejection.body_text()),
        )
    }
}

impl From<QueryRejection> for AppError {
    fn from(rejection: QueryRejection) -> Self {
        AppError::invalid(ErrorCode::InvalidQuery, rejection.body_text())
    }
}

impl AppError {
    /// What the client sees. A server-side failure shows only its kind and the request id to
    /// quote: its details may name files, SQL or internals, so they go to the log, whose
    /// lines carry the same id.
    pub(crate) fn body(self) -> ErrorBody {
        let message = if self.status.is_server_error() {
            tracing::error!(code = self.code.as_str(), detail = %self.message, "request failed");
            public_message(self.code, &self.message)
        } else {
            self.message
        };
        ErrorBody {
            error: ErrorDetail {
                code: self.code.as_str().to_string(),
                message,
            },
        }
    }
}

/// "internal error" or "storage unavailable", with the request id when there is one. A
/// storage fault the operator must fix (read-only file, full disk, foreign lock) is named,
/// in SQLite's own words, so the client can tell it from a passing hiccup.
fn public_message(code: ErrorCode, detail: &str) -> String {
    let kind = if code == ErrorCode::StorageUnavailable {
        let cause = [
            ("readonly", " (the database is readonly)"),
            ("is full", " (the disk is full)"),
            ("locked", " (the database is locked)"),
        ]
        .into_iter()
        .find(|(sign, _)| detail.contains(sign))
        .map_or("", |(_, cause)| cause);
        format!("storage unavailable{cause}")
    } else {
        "internal error".to_string()
    };
    match RequestId::current() {
        Some(id) => format!("{kind}; request id {id}"),
        None => kind,
    }
}

impl IntoResponse for AppError {
    fn into_response(self) -> Response {
        let status = self.status;
        let mut response = (status, Json(self.body())).into_response();
        if status == StatusCode::UNAUTHORIZED {
            response
                .headers_mut()
                .insert(header::WWW_AUTHENTICATE, "Bearer".parse().expect("static"));
        }
        response
    }
}

/// Unknown route.
pub(crate) async fn no_route(method: axum::http::Method, uri: axum::http::Uri) -> AppError {
    AppError::not_found(
        ErrorCode::RouteNotFound,
        format!("no route {method} {}", uri.path()),
    )
}

/// Known route, wrong method (axum adds the Allow header).
pub(crate) async fn wrong_method(method: axum::http::Method, uri: axum::http::Uri) -> AppError {
    AppError::new(
        StatusCode::METHOD_NOT_ALLOWED,
        ErrorCode::MethodNotAllowed,
        format!("{} does not accept {method}", uri.path()),
    )
}
