//! The OpenAPI document, generated from the handlers and their types, and its route. The
//! committed openapi.yaml must equal `besd openapi` (a test checks it).

use axum::http::header;
use axum::http::Method;
use axum::response::IntoResponse;
use axum::routing::get;
use axum::Router;
use utoipa::openapi::security::{HttpAuthScheme, HttpBuilder, SecurityRequirement, SecurityScheme};
use utoipa::openapi::{Content, Ref, ResponseBuilder};
use utoipa::{Modify, OpenApi};

use super::dashboard::{self, login};
use super::error::ErrorBody;
use super::App;
use super::{access, admin, export};
use super::{error, health, metrics, model, observations, observe, studies, suggest, trials};

pub(crate) fn router() -> Router<App> {
    Router::new().route("/openapi.yaml", get(spec))
}

struct BearerScheme;

const ROLES: &str = "A token from --token is admin. Tokens from --tokens each have a role: \
    `read` (GET routes, the dashboard, predict and acquisition), `write` (also suggest, observe, \
    trial operations, creating studies) or `admin` (also deleting studies, backups, imports), \
    and may be limited to studies whose name starts with a prefix. Each operation's bearer \
    requirement names the role it needs. A missing or unknown token is 401 `unauthorized`, a \
    token without the role or the prefix 403 `forbidden`. The dashboard's session cookie, from \
    signing in with any token, only reads.";

impl Modify for BearerScheme {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        let components = openapi.components.get_or_insert_with(Default::default);
        components.add_security_scheme(
            "bearer",
            SecurityScheme::Http(
                HttpBuilder::new()
                    .scheme(HttpAuthScheme::Bearer)
                    .description(Some(ROLES))
                    .build(),
            ),
        );
        // The role of each operation comes from the one access table the server enforces.
        for (route, item) in openapi.paths.paths.iter_mut() {
            let operations = [
                (Method::GET, &mut item.get),
                (Method::POST, &mut item.post),
                (Method::DELETE, &mut item.delete),
            ];
            for (method, operation) in operations {
                let Some(operation) = operation else { continue };
                let Some(role) = access::rule_for(&method, Some(route)).role else {
                    continue;
                };
                // `{}` first: with no token configured the server is open.
                operation.security = Some(vec![
                    SecurityRequirement::default(),
                    SecurityRequirement::new("bearer", [role.as_str()]),
                ]);
                operation.responses.responses.insert(
                    "403".into(),
                    ResponseBuilder::new()
                        .description("the token lacks the role or the study prefix")
                        .content(
                            "application/json",
                            Content::new(Some(Ref::from_schema_name("ErrorBody"))),
                        )
                        .build()
                        .into(),
                );
            }
        }
    }
}

#[derive(OpenApi)]
#[openapi(
    info(
        title = "besd",
        description = "Cost-aware multi-fidelity Bayesian optimisation as a service (BESD). \
            Every error is `{\"error\": {\"code\", \"message\"}}`. A bearer token is needed only \
            when the server runs with --token or --tokens; the bearer scheme says which role \
            each operation needs.",
    ),
    modifiers(&BearerScheme),
    paths(
        studies::create, studies::list, studies::show, studies::delete,
        export::export, export::import,
        suggest::suggest, observe::observe,
        trials::enqueue, trials::heartbeat, trials::abandon, trials::fail, trials::list,
        observations::list,
        model::recommendation, model::predict, model::acquisition, model::model,
        health::healthz, metrics::metrics, spec, admin::backup,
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
pub(crate) struct ApiDoc;

/// The document as YAML, exactly as served at /openapi.yaml.
pub(crate) fn yaml() -> String {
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
pub(crate) async fn spec() -> impl IntoResponse {
    ([(header::CONTENT_TYPE, "application/yaml")], yaml())
}
