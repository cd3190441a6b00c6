//! The OpenAPI document, generated from the handlers and their types, and its route. The
//! committed openapi.yaml must equal `besd openapi` (a test checks it).

use axum::http::header;
use axum::response::IntoResponse;
use axum::routing::get;
use axum::Router;
use utoipa::openapi::security::{Http, HttpAuthScheme, SecurityScheme};
use utoipa::{Modify, OpenApi};

use super::dashboard::{self, login};
use super::error::ErrorBody;
use super::App;
use super::{error, health, metrics, model, observations, observe, studies, suggest, trials};

pub fn router() -> Router<App> {
    Router::new().route("/openapi.yaml", get(spec))
}

struct BearerScheme;

impl Modify for BearerScheme {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        let components = openapi.components.get_or_insert_with(Default::default);
        components.add_security_scheme(
            "bearer",
            SecurityScheme::Http(Http::new(HttpAuthScheme::Bearer)),
        );
    }
}

#[derive(OpenApi)]
#[openapi(
    info(
        title = "besd",
        description = "Cost-aware multi-fidelity Bayesian optimisation as a service (BESD). \
            Every error is `{\"error\": {\"code\", \"message\"}}`. The bearer token is needed only \
            when the server runs with --token.",
    ),
    modifiers(&BearerScheme),
    paths(
        studies::create, studies::list, studies::show, studies::delete,
        suggest::suggest, observe::observe,
        trials::enqueue, trials::heartbeat, trials::abandon, trials::fail, trials::list,
        observations::list,
        model::recommendation, model::predict, model::acquisition, model::model,
        health::healthz, metrics::metrics, spec,
        dashboard::index, dashboard::dashboard, dashboard::observations_svg, dashboard::path_svg,
        dashboard::posterior_svg, login::form, login::sign_in,
    ),
    components(schemas(error::ErrorBody, error::ErrorDetail)),
    tags(
        (name = "studies", description = "create, inspect and delete studies"),
        (name = "trials", description = "suggestions, leases and user-chosen trials"),
        (name = "observations", description = "results and the history"),
        (name = "model", description = "what the model believes"),
        (name = "service", description = "health, metrics, this document"),
        (name = "dashboard", description = "web pages and pictures for people"),
    )
)]
pub struct ApiDoc;

/// The document as YAML, exactly as served at /openapi.yaml.
pub fn yaml() -> String {
    ApiDoc::openapi()
        .to_yaml()
        .expect("the OpenAPI document serialises")
}

#[utoipa::path(get, operation_id = "get_openapi", path = "/openapi.yaml", tag = "service",
    responses(
        (status = 200, description = "this document", content_type = "application/yaml", body = Object),
        (status = 401, description = "missing or wrong bearer token", body = ErrorBody),
    ),
    security((), ("bearer" = [])))]
pub async fn spec() -> impl IntoResponse {
    ([(header::CONTENT_TYPE, "application/yaml")], yaml())
}
