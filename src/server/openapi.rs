//! The OpenAPI document, generated from the handlers and their types. The committed
//! openapi.yaml must equal `besd openapi` (a test checks it).

use utoipa::openapi::security::{Http, HttpAuthScheme, SecurityScheme};
use utoipa::{Modify, OpenApi};

use super::dashboard::{self, login};
use super::{error, health, metrics, model, observations, observe, studies, suggest, trials};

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
        health::healthz, metrics::metrics, health::spec,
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
