//! Optional bearer-token auth on every route but /healthz. Tokens are compared as SHA-256
//! digests in constant time, so neither their content nor their length leaks through timing.

use axum::extract::{Request, State};
use axum::http::header;
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use sha2::{Digest, Sha256};
use subtle::ConstantTimeEq;

use super::error::AppError;
use super::App;

pub fn digest(token: &str) -> [u8; 32] {
    Sha256::digest(token.as_bytes()).into()
}

pub async fn require_token(State(app): State<App>, request: Request, next: Next) -> Response {
    let Some(expected) = app.token else {
        return next.run(request).await;
    };
    if request.uri().path() == "/healthz" {
        return next.run(request).await;
    }
    let presented = request
        .headers()
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.split_once(' '))
        // The scheme is case-insensitive (RFC 9110 §11.1); the token is not.
        .and_then(|(scheme, token)| scheme.eq_ignore_ascii_case("bearer").then_some(token));
    let ok = presented.is_some_and(|token| bool::from(digest(token).ct_eq(&expected)));
    if ok {
        next.run(request).await
    } else {
        AppError::new(
            axum::http::StatusCode::UNAUTHORIZED,
            "unauthorized",
            "this server needs Authorization: Bearer <token>",
        )
        .into_response()
    }
}
