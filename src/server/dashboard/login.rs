//! Browsers cannot send a bearer header, so with `--token` the pages offer a form that
//! trades the token for an HttpOnly, SameSite=Strict session cookie. The cookie opens only
//! GET routes: anything that changes a study still needs the bearer header, so a cookie can
//! never be ridden by another site to write.

use crate::error_code::ErrorCode;
use axum::extract::rejection::FormRejection;
use axum::extract::State;
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Form;
use serde::Deserialize;
use utoipa::{IntoParams, ToSchema};

use super::super::credentials::{self, COOKIE};
use super::super::error::{AppError, ErrorBody};
use super::super::extract::Query;
use super::super::App;
use super::{html, pages};

/// The routes a browser opens by hand: without credentials they answer with the form.
pub(crate) fn is_page(path: &str) -> bool {
    path == "/" || (path.starts_with("/studies/") && path.ends_with("/dashboard"))
}

/// Only a path on this server: never `//host` or a scheme, so the form cannot redirect away.
fn safe_next(next: &str) -> &str {
    let local = next.starts_with('/')
        && !next.starts_with("//")
        && !next.starts_with("/\\")
        && !next.chars().any(char::is_control);
    if local {
        next
    } else {
        "/"
    }
}

pub(crate) fn login_page(next: &str, status: StatusCode, error: Option<&str>) -> Response {
    let mut response = html(pages::login(safe_next(next), error));
    *response.status_mut() = status;
    response
}

#[derive(Debug, Deserialize, IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub(crate) struct NextQuery {
    /// Where to go after signing in: a path on this server.
    next: Option<String>,
}

fn see_other(next: &str) -> Response {
    (StatusCode::SEE_OTHER, [(header::LOCATION, safe_next(next))]).into_response()
}

#[utoipa::path(get, operation_id = "sign_in_form", path = "/login", tag = "dashboard",
    params(NextQuery),
    responses(
        (status = 200, description = "the sign-in form (HTML)", content_type = "text/html"),
        (status = 303, description = "no token is needed: straight on to `next`"),
        (status = 422, description = "invalid query", body = ErrorBody),
    ),
    security(()))]
pub(crate) async fn form(State(app): State<App>, Query(query): Query<NextQuery>) -> Response {
    let next = query.next.as_deref().unwrap_or("/");
    match app.tokens {
        None => see_other(next),
        Some(_) => login_page(next, StatusCode::OK, None),
    }
}

#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub(crate) struct SignIn {
    token: String,
    next: Option<String>,
}

#[utoipa::path(post, operation_id = "sign_in", path = "/login", tag = "dashboard",
    request_body(content = SignIn, content_type = "application/x-www-form-urlencoded"),
    responses(
        (status = 303, description = "signed in: the session cookie is set, on to `next`"),
        (status = 401, description = "wrong token: the form again (HTML)", content_type = "text/html"),
        (status = 413, description = "body over 1 MiB", body = ErrorBody),
        (status = 415, description = "not a form", body = ErrorBody),
        (status = 422, description = "the form lacks the token or has unknown fields", body = ErrorBody),
    ),
    security(()))]
pub(crate) async fn sign_in(
    State(app): State<App>,
    form: Result<Form<SignIn>, FormRejection>,
) -> Result<Response, AppError> {
    let Form(form) = form.map_err(|e| {
        AppError::new(
            e.status(),
            ErrorCode::InvalidForm,
            format!("the sign-in form: {e}"),
        )
    })?;
    let next = form.next.as_deref().unwrap_or("/");
    let Some(tokens) = &app.tokens else {
        return Ok(see_other(next));
    };
    // Any token signs in; the cookie it gets only ever reads (see auth.rs).
    let Some(token) = tokens.identify(&form.token) else {
        return Ok(login_page(
            next,
            StatusCode::UNAUTHORIZED,
            Some("That is not this server's token."),
        ));
    };
    let cookie = format!(
        "{COOKIE}={}; Path=/; HttpOnly; SameSite=Strict",
        credentials::session_value(token.digest())
    );
    let mut response = see_other(next);
    response.headers_mut().insert(
        header::SET_COOKIE,
        cookie.parse().expect("hex and ASCII make a valid header"),
    );
    Ok(response)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_local_paths_are_followed() {
        assert_eq!(
            safe_next("/studies/a/dashboard?x=1"),
            "/studies/a/dashboard?x=1"
        );
        for bad in [
            "//evil.example",
            "https://evil.example",
            "/\\evil",
            "evil",
            "/a\nb",
            "",
        ] {
            assert_eq!(safe_next(bad), "/", "{bad:?}");
        }
    }
}
