//! Who may call what: the role each route needs and where its study's name is, in one table
//! that the auth middleware enforces, the OpenAPI document publishes and the tests walk.
//! A route missing from the table needs `admin` and names no study, so a route added without
//! a rule is closed rather than open.

use axum::extract::Query;
use axum::http::{Method, Uri};
use serde::Deserialize;

/// What a token may do; each role may also do everything of the roles before it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Deserialize)]
#[serde(rename_all = "snake_case")]
pub(crate) enum Role {
    /// GET routes, the dashboard, and the model's read-only questions (predict, acquisition).
    Read,
    /// Also suggest, observe, trial operations and creating studies.
    Write,
    /// Also deleting studies, backups and imports.
    Admin,
}

impl Role {
    pub(crate) fn as_str(self) -> &'static str {
        match self {
            Role::Read => "read",
            Role::Write => "write",
            Role::Admin => "admin",
        }
    }
}

/// Where a request names the study it touches, for tokens limited to a name prefix.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Scope {
    /// No study: open to every token of the role, e.g. /openapi.yaml.
    Server,
    /// Every study at once (/metrics): only a token without a prefix.
    AllStudies,
    /// A listing of studies: the handler shows only those the token may see.
    Listing,
    /// The `{name}` segment of the path.
    PathName,
    /// The `{id}` of a trial in the path: its study.
    PathTrial,
    /// This query parameter.
    Query(&'static str),
    /// This top-level field of the JSON body.
    Body(&'static str),
    /// This query parameter when the request has it, else this field of the body.
    QueryOrBody(&'static str),
}

/// The access rule of one route.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rule {
    pub method: &'static str,
    pub route: &'static str,
    /// `None`: anyone, token or not.
    pub(crate) role: Option<Role>,
    pub(crate) scope: Scope,
}

const fn rule(method: &'static str, route: &'static str, role: Role, scope: Scope) -> Rule {
    Rule {
        method,
        route,
        role: Some(role),
        scope,
    }
}

const fn public(method: &'static str, route: &'static str) -> Rule {
    Rule {
        method,
        route,
        role: None,
        scope: Scope::Server,
    }
}

use Role::{Admin, Read, Write};
use Scope::{AllStudies, Body, Listing, PathName, PathTrial, Server};

/// Every route of the router, by method and matched template.
pub const RULES: &[Rule] = &[
    public("GET", "/healthz"),
    public("GET", "/login"),
    public("POST", "/login"),
    public("GET", "/favicon.ico"),
    rule("GET", "/", Read, Listing),
    rule("GET", "/openapi.yaml", Read, Server),
    rule("GET", "/metrics", Read, AllStudies),
    rule("GET", "/studies", Read, Listing),
    rule("POST", "/studies", Write, Body("name")),
    rule("GET", "/studies/{name}", Read, PathName),
    rule("DELETE", "/studies/{name}", Admin, PathName),
    rule("GET", "/studies/{name}/dashboard", Read, PathName),
    rule("GET", "/studies/{name}/observations.svg", Read, PathName),
    rule("GET", "/studies/{name}/path.svg", Read, PathName),
    rule("GET", "/studies/{name}/posterior.svg", Read, PathName),
    rule("GET", "/studies/{name}/model", Read, PathName),
    rule("GET", "/studies/{name}/observations", Read, PathName),
    rule("GET", "/studies/{name}/trials", Read, PathName),
    rule("GET", "/recommendation", Read, Scope::Query("study")),
    rule("POST", "/predict", Read, Body("study")),
    rule("POST", "/acquisition", Read, Body("study")),
    rule("POST", "/suggest", Write, Body("study")),
    rule("POST", "/observe", Write, Body("study")),
    rule("POST", "/trials", Write, Body("study")),
    rule("POST", "/trials/{id}/heartbeat", Write, PathTrial),
    rule("POST", "/trials/{id}/abandon", Write, PathTrial),
    rule("POST", "/trials/{id}/fail", Write, PathTrial),
    rule("GET", "/studies/{name}/export", Read, PathName),
    rule("POST", "/studies/import", Admin, Scope::QueryOrBody("name")),
    rule("POST", "/admin/backup", Admin, Server),
];

/// The rule for a request; HEAD follows GET. Unknown routes (and no route at all) need admin.
pub(crate) fn rule_for(method: &Method, route: Option<&str>) -> Rule {
    let method = if method == Method::HEAD {
        "GET"
    } else {
        method.as_str()
    };
    route
        .and_then(|route| {
            RULES
                .iter()
                .find(|r| r.method == method && r.route == route)
        })
        .copied()
        .unwrap_or(Rule {
            method: "",
            route: "",
            role: Some(Admin),
            scope: Server,
        })
}

/// The value of the segment that `{param}` stands for in `route`, read from `path`.
pub(crate) fn path_param<'a>(route: &str, path: &'a str, param: &str) -> Option<&'a str> {
    let wanted = format!("{{{param}}}");
    route
        .split('/')
        .zip(path.split('/'))
        .find(|(template, _)| *template == wanted)
        .map(|(_, value)| value)
}

/// The value of `name` in the query of `uri`, decoded as the handlers' `Query` decodes it.
pub(crate) fn query_param(uri: &Uri, name: &str) -> Option<String> {
    let Query(pairs) = Query::<Vec<(String, String)>>::try_from_uri(uri).ok()?;
    pairs.into_iter().find(|(k, _)| k == name).map(|(_, v)| v)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn uri(text: &str) -> Uri {
        text.parse().unwrap()
    }

    #[test]
    fn each_route_has_one_rule() {
        for (i, a) in RULES.iter().enumerate() {
            for b in &RULES[i + 1..] {
                assert!(
                    (a.method, a.route) != (b.method, b.route),
                    "{} {}",
                    a.method,
                    a.route
                );
            }
        }
    }

    #[test]
    fn unknown_routes_need_admin_and_head_follows_get() {
        assert_eq!(rule_for(&Method::GET, Some("/nope")).role, Some(Admin));
        assert_eq!(rule_for(&Method::GET, None).role, Some(Admin));
        assert_eq!(rule_for(&Method::HEAD, Some("/studies")).role, Some(Read));
        assert_eq!(rule_for(&Method::PUT, Some("/studies")).role, Some(Admin));
    }

    #[test]
    fn parameters_are_read_where_the_template_says() {
        let route = "/studies/{name}/trials";
        assert_eq!(
            path_param(route, "/studies/lab-a/trials", "name"),
            Some("lab-a")
        );
        assert_eq!(
            path_param("/trials/{id}/fail", "/trials/7/fail", "id"),
            Some("7")
        );
        assert_eq!(path_param(route, "/studies/a/trials", "id"), None);
        assert_eq!(
            query_param(&uri("/r?x=1&study=lab%2Db&study=other"), "study").as_deref(),
            Some("lab-b")
        );
        assert_eq!(query_param(&uri("/r"), "study"), None);
    }
}
