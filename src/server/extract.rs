//! Request extractors whose rejections are `AppError`s: a JSON body (kept also as parsed
//! JSON, which Idempotency-Key compares; duplicate keys are refused), and path and query
//! parameters.

use crate::error_code::ErrorCode;
use axum::extract::{FromRequest, FromRequestParts, OptionalFromRequest, Request};
use axum::http::header;
use serde::de::DeserializeOwned;
use serde_json::Value;

use super::error::AppError;

/// Request bodies above this are refused with 413.
pub(crate) const MAX_BODY: usize = 1 << 20;

/// A JSON body parsed into `T`, and the JSON value it came from.
pub(crate) struct JsonBody<T> {
    pub(crate) value: T,
    pub(crate) raw: Value,
}

fn is_json(content_type: &str) -> bool {
    let essence = content_type.split(';').next().unwrap_or("").trim();
    let essence = essence.to_ascii_lowercase();
    essence == "application/json"
        || (essence.starts_with("application/") && essence.ends_with("+json"))
}

impl<S: Send + Sync, T: DeserializeOwned> FromRequest<S> for JsonBody<T> {
    type Rejection = AppError;

    async fn from_request(req: Request, _state: &S) -> Result<Self, AppError> {
        let content_type = req
            .headers()
            .get(header::CONTENT_TYPE)
            .and_then(|v| v.to_str().ok())
            .unwrap_or("");
        if !is_json(content_type) {
            return Err(AppError::new(
                axum::http::StatusCode::UNSUPPORTED_MEDIA_TYPE,
                ErrorCode::UnsupportedMediaType,
                "the body must be JSON, sent with Content-Type: application/json",
            ));
        }
        let bytes = axum::body::to_bytes(req.into_body(), MAX_BODY)
            .await
            .map_err(|error| {
                let too_large = std::error::Error::source(&error)
                    .is_some_and(|e| e.is::<http_body_util::LengthLimitError>());
                if too_large {
                    AppError::new(
                        axum::http::StatusCode::PAYLOAD_TOO_LARGE,
                        ErrorCode::PayloadTooLarge,
                        format!("the body exceeds {MAX_BODY} bytes"),
                    )
                } else {
                    AppError::bad_request(
                        ErrorCode::UnreadableBody,
                        format!("cannot read the body: {error}"),
                    )
                }
            })?;
        let raw: Value = serde_json::from_slice(&bytes).map_err(|e| {
            AppError::bad_request(
                ErrorCode::MalformedJson,
                format!("the body is not valid JSON (NaN and Infinity are not JSON): {e}"),
            )
        })?;
        // Parsed again from the bytes, not from `raw`: a JSON object keeps only the last of
        // duplicate keys, while the typed parse refuses them, so no two readers of one body
        // (a proxy, a log, us) can disagree on what it says.
        let mut de = serde_json::Deserializer::from_slice(&bytes);
        let value = serde_path_to_error::deserialize(&mut de).map_err(|e| {
            let path = e.path().to_string();
            let inner = e.into_inner();
            if path == "." {
                AppError::invalid(ErrorCode::InvalidRequest, inner.to_string())
            } else {
                AppError::invalid(ErrorCode::InvalidRequest, format!("{path}: {inner}"))
            }
        })?;
        Ok(JsonBody { value, raw })
    }
}

/// A body that may be left out entirely: no Content-Type and no bytes.
impl<S: Send + Sync, T: DeserializeOwned> OptionalFromRequest<S> for JsonBody<T> {
    type Rejection = AppError;

    async fn from_request(req: Request, state: &S) -> Result<Option<Self>, AppError> {
        let headers = req.headers();
        let empty = headers
            .get(header::CONTENT_LENGTH)
            .is_none_or(|length| length.as_bytes() == b"0");
        if empty && !headers.contains_key(header::CONTENT_TYPE) {
            return Ok(None);
        }
        <Self as FromRequest<S>>::from_request(req, state)
            .await
            .map(Some)
    }
}

/// Path parameters; a value that does not parse names no resource (404).
#[derive(FromRequestParts)]
#[from_request(via(axum::extract::Path), rejection(AppError))]
pub(crate) struct Path<T>(pub(crate) T);

/// Query parameters; an unknown or ill-typed one is 422.
#[derive(FromRequestParts)]
#[from_request(via(axum::extract::Query), rejection(AppError))]
pub(crate) struct Query<T>(pub(crate) T);
