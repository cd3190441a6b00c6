//! Optional bearer-token auth: each route needs the role `access::RULES` gives it, and a token
//! limited to a study-name prefix reaches only the studies it names. Browsers, which cannot
//! send the header, may read (GET) with the dashboard's session cookie instead, whatever the
//! role of the token they signed in with. Handlers find the caller's `Access` in the
//! request's extensions.

use crate::error_code::ErrorCode;
use axum::body::Body;
use axum::extract::{MatchedPath, Request, State};
use axum::http::{header, Method, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};

use super::access::{self, Rule, Scope};
use super::error::AppError;
use super::extract::MAX_BODY;
use super::tokens::Access;
use super::{dashboard, App};

fn bearer(request: &Request) -> Option<&str> {
    request
        .headers()
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.split_once(' '))
        // The scheme is case-insensitive (RFC 9110 §11.1); the token is not.
        .and_then(|(scheme, token)| scheme.eq_ignore_ascii_case("bearer").then_some(token))
}

fn forbidden(message: String) -> Response {
    AppError::new(StatusCode::FORBIDDEN, ErrorCode::Forbidden, message).into_response()
}

pub(crate) async fn require_token(
    State(app): State<App>,
    mut request: Request,
    next: Next,
) -> Response {
    let route = request
        .extensions()
        .get::<MatchedPath>()
        .map(|p| p.as_str().to_string());
    let rule = access::rule_for(request.method(), route.as_deref());
    let Some(tokens) = &app.tokens else {
        request.extensions_mut().insert(Access::anyone());
        return next.run(request).await;
    };
    let Some(needed) = rule.role else {
        return next.run(request).await;
    };
    let reads = matches!(*request.method(), Method::GET | Method::HEAD);
    let caller = match bearer(&request) {
        Some(presented) => tokens.identify(presented).map(|t| t.access().clone()),
        None if reads => tokens
            .by_cookie(request.headers())
            .map(|t| t.access().clone().read_only()),
        None => None,
    };
    let Some(caller) = caller else {
        let path = request.uri().path();
        if reads && dashboard::is_page(path) {
            let here = request.uri().path_and_query().map_or(path, |p| p.as_str());
            return dashboard::login_page(here, StatusCode::UNAUTHORIZED, None);
        }
        return AppError::new(
            StatusCode::UNAUTHORIZED,
            ErrorCode::Unauthorized,
            "this server needs Authorization: Bearer <token>",
        )
        .into_response();
    };
    if caller.role < needed {
        return forbidden(format!(
            "token {:?} has the role {}: {} {} needs {}",
            caller.name,
            caller.role.as_str(),
            request.method(),
            route.as_deref().unwrap_or(request.uri().path()),
            needed.as_str()
        ));
    }
    if let Some(prefix) = caller.prefix.clone() {
        let (checked, study) = match study_named(&app, &rule, request).await {
            Ok(found) => found,
            Err(response) => return response,
        };
        request = checked;
        match study {
            Some(name) if name.starts_with(&prefix) => {}
            Some(name) => {
                return forbidden(format!(
                    "token {:?} may reach only studies named {prefix}…, not {name:?}",
                    caller.name
                ))
            }
            None if matches!(rule.scope, Scope::Server | Scope::Listing) => {}
            None => {
                return forbidden(format!(
                    "token {:?} is limited to studies named {prefix}…: this request names none",
                    caller.name
                ))
            }
        }
    }
    request.extensions_mut().insert(caller);
    next.run(request).await
}

/// The study a request names where its rule says (the request comes back whole, its body
/// read into memory when the name is in it).
async fn study_named(
    app: &App,
    rule: &Rule,
    request: Request,
) -> Result<(Request, Option<String>), Response> {
    let path = request.uri().path();
    let name = match rule.scope {
        Scope::Server | Scope::Listing | Scope::AllStudies => None,
        Scope::PathName => access::path_param(rule.route, path, "name").map(str::to_string),
        Scope::PathTrial => {
            let id = access::path_param(rule.route, path, "id").and_then(|id| id.parse().ok());
            // An unknown trial names no study: refused like one outside the prefix, so a
            // limited token cannot probe which trials exist.
            match id {
                Some(id) => app
                    .service
                    .study_of_trial(id)
                    .await
                    .map_err(|e| AppError::from(e).into_response())?,
                None => None,
            }
        }
        Scope::Query(param) => access::query_param(request.uri(), param),
        Scope::QueryOrBody(name) if access::query_param(request.uri(), name).is_some() => {
            access::query_param(request.uri(), name)
        }
        Scope::Body(field) | Scope::QueryOrBody(field) => {
            let (parts, body) = request.into_parts();
            let bytes = match axum::body::to_bytes(body, MAX_BODY).await {
                Ok(bytes) => bytes,
                Err(_) => {
                    return Err(AppError::new(
                        StatusCode::PAYLOAD_TOO_LARGE,
                        ErrorCode::PayloadTooLarge,
                        format!("the body is over {MAX_BODY} bytes"),
                    )
                    .into_response())
                }
            };
            let name = serde_json::from_slice::<serde_json::Value>(&bytes)
                .ok()
                .and_then(|v| v.get(field)?.as_str().map(str::to_string));
            return Ok((Request::from_parts(parts, Body::from(bytes)), name));
        }
    };
    Ok((request, name))
}
