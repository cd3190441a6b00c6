//! Optional bearer-token auth on every route but /healthz, /login and /favicon.ico. Tokens
//! are compared as SHA-256 digests in constant time, so neither their content nor their
//! length leaks through timing. Browsers, which cannot send the header, may read (GET) with
//! the dashboard's session cookie instead.

use crate::error_code::ErrorCode;
use axum::extract::{Request, State};
use axum::http::{header, Method, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};

use super::credentials::{session_cookie_ok, token_matches};
use super::error::AppError;
use super::{dashboard, App};

pub async fn require_token(State(app): State<App>, request: Request, next: Next) -> Response {
    let Some(expected) = app.token else {
        return next.run(request).await;
    };
    let path = request.uri().path();
    if matches!(path, "/healthz" | "/login" | "/favicon.ico") {
        return next.run(request).await;
    }
    let presented = request
        .headers()
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.split_once(' '))
        // The scheme is case-insensitive (RFC 9110 §11.1); the token is not.
        .and_then(|(scheme, token)| scheme.eq_ignore_ascii_case("bearer").then_some(token));
    let ok = presented.is_some_and(|token| token_matches(token, &expected));
    let reads = matches!(*request.method(), Method::GET | Method::HEAD);
    if ok || (reads && session_cookie_ok(&expected, request.headers())) {
        next.run(request).await
    } else if reads && dashboard::is_page(path) {
        let here = request.uri().path_and_query().map_or(path, |p| p.as_str());
        dashboard::login_page(here, StatusCode::UNAUTHORIZED, None)
    } else {
        AppError::new(
            StatusCode::UNAUTHORIZED,
            ErrorCode::Unauthorized,
            "this server needs Authorization: Bearer <token>",
        )
        .into_response()
    }
}
