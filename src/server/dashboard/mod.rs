//! The dashboard: the server's own web pages and pictures of its studies, for people with a
//! browser. `GET /` lists the studies; each study's page refreshes itself; every picture is
//! also an `image/svg+xml` of its own, to embed or save.

mod data;
pub(crate) mod login;
mod pages;

use axum::extract::State;
use axum::http::header;
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::{Extension, Router};
use maud::Markup;
use serde::Deserialize;
use utoipa::IntoParams;

use super::error::{AppError, ErrorBody};
use super::extract::{Path, Query};
use super::tokens::Access;
use super::App;
use crate::service::Study;
use data::{Plane, Snapshot};
use pages::{IndexRow, Pictures};

pub(crate) use login::{is_page, login_page};

pub(crate) fn router() -> Router<App> {
    Router::new()
        .route("/", get(index))
        .route("/login", get(login::form).post(login::sign_in))
        .route("/favicon.ico", get(favicon))
        .route("/studies/{name}/dashboard", get(dashboard))
        .route("/studies/{name}/observations.svg", get(observations_svg))
        .route("/studies/{name}/path.svg", get(path_svg))
        .route("/studies/{name}/posterior.svg", get(posterior_svg))
}

/// Which two dimensions the plane pictures show (default the first two).
#[derive(Debug, Deserialize, IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub(crate) struct PlaneQuery {
    /// Index of the horizontal dimension (default 0).
    x: Option<usize>,
    /// Index of the vertical dimension (default 1; none for a one-dimensional study, whose
    /// plane is θ against the budget).
    y: Option<usize>,
}

impl PlaneQuery {
    fn plane(&self, study: &Study) -> Result<Plane, AppError> {
        Plane::choose(study, self.x, self.y)
    }
}

fn html(markup: Markup) -> Response {
    (
        [
            (header::CONTENT_TYPE, "text/html; charset=utf-8"),
            (header::CACHE_CONTROL, "no-store"),
        ],
        markup.into_string(),
    )
        .into_response()
}

fn svg(document: String) -> Response {
    (
        [
            (header::CONTENT_TYPE, "image/svg+xml"),
            (header::CACHE_CONTROL, "no-store"),
        ],
        document,
    )
        .into_response()
}

/// Browsers ask every page's server for an icon; "none" answers without a logged 404.
async fn favicon() -> Response {
    (
        axum::http::StatusCode::NO_CONTENT,
        [(header::CACHE_CONTROL, "max-age=86400")],
    )
        .into_response()
}

#[utoipa::path(get, operation_id = "dashboard_index", path = "/", tag = "dashboard",
    responses(
        (status = 200, description = "every study with its latest recommendation, as HTML", content_type = "text/html"),
        (status = 401, description = "missing or wrong credentials (pages answer with the sign-in form)", body = ErrorBody),
        (status = 503, description = "storage unavailable", body = ErrorBody),
    ),
    security((), ("bearer" = [])))]
pub(crate) async fn index(
    State(app): State<App>,
    Extension(caller): Extension<Access>,
) -> Result<Response, AppError> {
    let mut rows = Vec::new();
    let studies = app.service.studies().await?;
    for summary in studies
        .into_iter()
        .filter(|s| caller.may_see(&s.study.name))
    {
        rows.push(IndexRow {
            view: super::studies::StudyView::new(&summary),
            last: app.service.last_recommendation(&summary.study).await?,
        });
    }
    Ok(html(pages::index(&rows)))
}

#[utoipa::path(get, operation_id = "study_dashboard", path = "/studies/{name}/dashboard", tag = "dashboard",
    params(("name" = String, Path, description = "study name"), PlaneQuery),
    responses(
        (status = 200, description = "the study's page (HTML that reloads itself)", content_type = "text/html"),
        (status = 404, description = "no such study", body = ErrorBody),
        (status = 422, description = "invalid query: x and y must be two different dimensions", body = ErrorBody),
        (status = 500, description = "the model computation failed", body = ErrorBody),
        (status = 401, description = "missing or wrong credentials (pages answer with the sign-in form)", body = ErrorBody),
        (status = 503, description = "storage unavailable", body = ErrorBody),
    ),
    security((), ("bearer" = [])))]
pub(crate) async fn dashboard(
    State(app): State<App>,
    Path(name): Path<String>,
    Query(query): Query<PlaneQuery>,
) -> Result<Response, AppError> {
    let study = app.study_in_path(&name).await?;
    let plane = query.plane(&study)?;
    let rec = data::recommendation(&app, &study).await?;
    let snap = Snapshot::read(&app, &study).await?;
    let pictures = Pictures {
        observations: data::observations_svg(&study, &snap),
        path: data::path_svg(&study, &snap, plane),
        posterior: data::posterior_svg(&app, &study, &snap, plane).await?,
    };
    Ok(html(pages::dashboard(
        &snap.view,
        rec.as_ref(),
        plane,
        &pictures,
    )))
}

#[utoipa::path(get, operation_id = "observations_picture", path = "/studies/{name}/observations.svg", tag = "dashboard",
    params(("name" = String, Path, description = "study name")),
    responses(
        (status = 200, description = "observations against cumulative cost by budget, with the recommendation's predicted mean", content_type = "image/svg+xml"),
        (status = 404, description = "no such study", body = ErrorBody),
        (status = 401, description = "missing or wrong credentials (pages answer with the sign-in form)", body = ErrorBody),
        (status = 503, description = "storage unavailable", body = ErrorBody),
    ),
    security((), ("bearer" = [])))]
pub(crate) async fn observations_svg(
    State(app): State<App>,
    Path(name): Path<String>,
) -> Result<Response, AppError> {
    let study = app.study_in_path(&name).await?;
    let snap = Snapshot::read(&app, &study).await?;
    Ok(svg(data::observations_svg(&study, &snap)))
}

#[utoipa::path(get, operation_id = "path_picture", path = "/studies/{name}/path.svg", tag = "dashboard",
    params(("name" = String, Path, description = "study name"), PlaneQuery),
    responses(
        (status = 200, description = "the recommendation's path in θ, over the task's map when there is one", content_type = "image/svg+xml"),
        (status = 404, description = "no such study", body = ErrorBody),
        (status = 422, description = "invalid query: x and y must be two different dimensions", body = ErrorBody),
        (status = 401, description = "missing or wrong credentials (pages answer with the sign-in form)", body = ErrorBody),
        (status = 503, description = "storage unavailable", body = ErrorBody),
    ),
    security((), ("bearer" = [])))]
pub(crate) async fn path_svg(
    State(app): State<App>,
    Path(name): Path<String>,
    Query(query): Query<PlaneQuery>,
) -> Result<Response, AppError> {
    let study = app.study_in_path(&name).await?;
    let plane = query.plane(&study)?;
    let snap = Snapshot::read(&app, &study).await?;
    Ok(svg(data::path_svg(&study, &snap, plane)))
}

#[utoipa::path(get, operation_id = "posterior_picture", path = "/studies/{name}/posterior.svg", tag = "dashboard",
    params(("name" = String, Path, description = "study name"), PlaneQuery),
    responses(
        (status = 200, description = "the posterior mean at τ_max over two dimensions, with the observations", content_type = "image/svg+xml"),
        (status = 404, description = "no such study", body = ErrorBody),
        (status = 422, description = "invalid query: x and y must be two different dimensions", body = ErrorBody),
        (status = 500, description = "the model computation failed", body = ErrorBody),
        (status = 401, description = "missing or wrong credentials (pages answer with the sign-in form)", body = ErrorBody),
        (status = 503, description = "storage unavailable", body = ErrorBody),
    ),
    security((), ("bearer" = [])))]
pub(crate) async fn posterior_svg(
    State(app): State<App>,
    Path(name): Path<String>,
    Query(query): Query<PlaneQuery>,
) -> Result<Response, AppError> {
    let study = app.study_in_path(&name).await?;
    let plane = query.plane(&study)?;
    let snap = Snapshot::read(&app, &study).await?;
    Ok(svg(data::posterior_svg(&app, &study, &snap, plane).await?))
}
