//! Scoped tokens: every route of the served OpenAPI document, tried with every role and with
//! prefix-limited tokens, against the roles the issue gives (written out here, apart from the
//! server's own table); listings that show only what a token may see; a read-only cookie.

use std::collections::BTreeSet;

use besd::server::access::RULES;
use besd::server::tokens::{hash_hex, Tokens};
use besd::server::Options;
use reqwest::header;
use reqwest::{Method, StatusCode};
use serde_json::{json, Value};

use crate::helpers::{spawn_with_options, TestApp};

/// (name, role, prefix): each token's secret is `secret-<name>`.
const TOKENS: &[(&str, &str, Option<&str>)] = &[
    ("reader", "read", None),
    ("writer", "write", None),
    ("boss", "admin", None),
    ("lab-writer", "write", Some("lab-")),
    ("zz-boss", "admin", Some("zz-")),
];

fn secret(name: &str) -> String {
    format!("secret-{name}-7f3a9c")
}

fn tokens_file() -> String {
    TOKENS
        .iter()
        .map(|(name, role, prefix)| {
            let prefix = prefix.map_or(String::new(), |p| format!("prefix = \"{p}\"\n"));
            format!(
                "[[token]]\nname = \"{name}\"\nrole = \"{role}\"\nsha256 = \"{}\"\n{prefix}\n",
                hash_hex(&secret(name))
            )
        })
        .collect()
}

async fn spawn_scoped() -> TestApp {
    let tokens = Tokens::parse(&tokens_file()).unwrap();
    spawn_with_options(Options {
        tokens: Some(tokens),
        ..Options::default()
    })
    .await
}

/// The role the issue gives each route: reading (GET, and the model's questions), writing
/// (suggest, observe, trials, creating studies), administration (delete, backup, import).
fn role_needed(method: &str, route: &str) -> Option<&'static str> {
    match (method, route) {
        ("GET", "/healthz" | "/login" | "/favicon.ico") | ("POST", "/login") => None,
        ("GET", _) | ("POST", "/predict" | "/acquisition") => Some("read"),
        ("DELETE", _) => Some("admin"),
        ("POST", r) if r.starts_with("/admin/") || r == "/studies/import" => Some("admin"),
        ("POST", _) => Some("write"),
        other => panic!("no expectation for {other:?}"),
    }
}

fn rank(role: &str) -> u8 {
    match role {
        "read" => 0,
        "write" => 1,
        "admin" => 2,
        other => panic!("{other}"),
    }
}

/// Every (method, route) the served document lists, plus the favicon it leaves out.
async fn routes(app: &TestApp) -> BTreeSet<(String, String)> {
    let text = app
        .send(
            app.request(Method::GET, "/openapi.yaml")
                .bearer_auth(secret("reader")),
        )
        .await;
    let doc: Value = serde_norway::from_str(text.1.as_str().unwrap()).unwrap();
    let mut out = BTreeSet::new();
    for (route, item) in doc["paths"].as_object().unwrap() {
        for method in item.as_object().unwrap().keys() {
            out.insert((method.to_uppercase(), route.clone()));
        }
    }
    out.insert(("GET".into(), "/favicon.ico".into()));
    out
}

async fn as_admin(app: &TestApp, method: Method, path: &str, body: Value) -> (StatusCode, Value) {
    app.send(
        app.request(method, path)
            .bearer_auth(secret("boss"))
            .json(&body),
    )
    .await
}

fn spec(name: &str) -> Value {
    json!({
        "name": name,
        "space": [{"name": "x", "low": 0.0, "high": 1.0}],
        "budgets": [10, 100],
        "goal": "minimize",
        "initial_design": 2,
    })
}

#[tokio::test]
async fn every_route_needs_its_role_and_its_prefix() {
    let app = spawn_scoped().await;
    for name in ["lab-a", "lab-gone", "zz-x"] {
        let (status, body) = as_admin(&app, Method::POST, "/studies", spec(name)).await;
        assert_eq!(status, StatusCode::CREATED, "{body}");
    }
    let (status, suggested) =
        as_admin(&app, Method::POST, "/suggest", json!({"study": "lab-a"})).await;
    assert_eq!(status, StatusCode::OK, "{suggested}");
    let trial = suggested["trials"][0]["trial"].as_i64().unwrap();

    let routes = routes(&app).await;
    let table: BTreeSet<(String, String)> = RULES
        .iter()
        .map(|r| (r.method.to_string(), r.route.to_string()))
        .collect();
    assert_eq!(
        routes, table,
        "the access table names exactly the router's routes"
    );

    let mut checked = 0;
    for (method, route) in &routes {
        let study = if method == "DELETE" {
            "lab-gone"
        } else {
            "lab-a"
        };
        let mut path = route
            .replace("{name}", study)
            .replace("{id}", &trial.to_string());
        if method == "GET" && !route.contains('{') {
            path.push_str("?study=lab-a");
        }
        let body = match route.as_str() {
            "/admin/backup" => json!({}),
            _ => json!({"study": study, "name": study}),
        };
        let needed = role_needed(method, route);
        let send = |token: Option<String>| {
            let mut request = app.request(Method::from_bytes(method.as_bytes()).unwrap(), &path);
            if method != "GET" {
                request = request.json(&body);
            }
            if let Some(token) = token {
                request = request.bearer_auth(token);
            }
            app.send(request)
        };

        let anonymous = send(None).await;
        match needed {
            None => assert_ne!(anonymous.0, StatusCode::UNAUTHORIZED, "{method} {route}"),
            Some(_) => {
                assert_eq!(anonymous.0, StatusCode::UNAUTHORIZED, "{method} {route}");
                if !(method == "GET" && (route == "/" || route.ends_with("/dashboard"))) {
                    assert_eq!(anonymous.1["error"]["code"], "unauthorized");
                }
            }
        }
        let unknown = send(Some("secret-nobody".into())).await;
        if needed.is_some() {
            assert_eq!(unknown.0, StatusCode::UNAUTHORIZED, "{method} {route}");
        }

        for (name, role, prefix) in TOKENS {
            if method == "DELETE" {
                as_admin(&app, Method::POST, "/studies", spec("lab-gone")).await;
            }
            let answer = send(Some(secret(name))).await;
            let text = answer.1.to_string();
            assert!(
                !text.contains(&secret(name)),
                "{method} {route} echoes the token"
            );
            let Some(needed) = needed else {
                assert_ne!(
                    answer.0,
                    StatusCode::FORBIDDEN,
                    "{method} {route} as {name}"
                );
                continue;
            };
            let names_a_study = route.contains('{')
                || (method != "GET" && !route.starts_with("/admin/"))
                || route == "/recommendation";
            // /metrics names every study at once: no prefix covers it.
            let outside = prefix
                .is_some_and(|p| route == "/metrics" || (names_a_study && !study.starts_with(p)));
            if rank(role) < rank(needed) || outside {
                assert_eq!(
                    answer.0,
                    StatusCode::FORBIDDEN,
                    "{method} {route} as {name}: {text}"
                );
                assert_eq!(answer.1["error"]["code"], "forbidden", "{text}");
            } else {
                assert!(
                    ![StatusCode::UNAUTHORIZED, StatusCode::FORBIDDEN].contains(&answer.0),
                    "{method} {route} as {name}: {} {text}",
                    answer.0
                );
            }
            checked += 1;
        }
    }
    assert!(checked > 100, "{checked} route × token answers checked");
}

#[tokio::test]
async fn listings_show_only_what_a_token_may_see() {
    let app = spawn_scoped().await;
    for name in ["lab-a", "lab-b", "zz-x"] {
        as_admin(&app, Method::POST, "/studies", spec(name)).await;
    }
    let names = |body: &Value| -> Vec<String> {
        body["studies"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s["name"].as_str().unwrap().to_string())
            .collect()
    };
    for (token, seen) in [
        ("boss", vec!["lab-a", "lab-b", "zz-x"]),
        ("reader", vec!["lab-a", "lab-b", "zz-x"]),
        ("lab-writer", vec!["lab-a", "lab-b"]),
        ("zz-boss", vec!["zz-x"]),
    ] {
        let (status, body) = app
            .send(
                app.request(Method::GET, "/studies")
                    .bearer_auth(secret(token)),
            )
            .await;
        assert_eq!(status, StatusCode::OK);
        assert_eq!(names(&body), seen, "{token}");
        let index = app
            .send(app.request(Method::GET, "/").bearer_auth(secret(token)))
            .await;
        let page = index.1.as_str().unwrap();
        for name in ["lab-a", "lab-b", "zz-x"] {
            assert_eq!(
                page.contains(&format!("/studies/{name}/dashboard")),
                seen.contains(&name),
                "{token} on the index, {name}"
            );
        }
    }
    // A limited token creates only inside its prefix.
    let (status, _) = app
        .send(
            app.request(Method::POST, "/studies")
                .bearer_auth(secret("lab-writer"))
                .json(&spec("zz-mine")),
        )
        .await;
    assert_eq!(status, StatusCode::FORBIDDEN);
    let (status, _) = app
        .send(
            app.request(Method::POST, "/studies")
                .bearer_auth(secret("lab-writer"))
                .json(&spec("lab-mine")),
        )
        .await;
    assert_eq!(status, StatusCode::CREATED);
}

#[tokio::test]
async fn a_session_cookie_only_reads_whatever_token_signed_in() {
    let app = spawn_scoped().await;
    as_admin(&app, Method::POST, "/studies", spec("lab-a")).await;
    as_admin(&app, Method::POST, "/studies", spec("zz-x")).await;
    let browser = reqwest::Client::builder()
        .redirect(reqwest::redirect::Policy::none())
        .build()
        .unwrap();
    let url = |p: &str| format!("{}{p}", app.base);
    for (token, outside) in [("boss", None), ("lab-writer", Some("/studies/zz-x"))] {
        let signed = browser
            .post(url("/login"))
            .form(&[("token", secret(token).as_str()), ("next", "/")])
            .send()
            .await
            .unwrap();
        assert_eq!(signed.status(), StatusCode::SEE_OTHER, "{token}");
        let cookie = signed.headers()[header::SET_COOKIE].to_str().unwrap();
        assert!(!cookie.contains(&secret(token)));
        let pair = cookie.split(';').next().unwrap().to_string();
        let with_cookie = |method: Method, path: &str| {
            browser
                .request(method, url(path))
                .header(header::COOKIE, &pair)
        };
        let read = with_cookie(Method::GET, "/studies/lab-a")
            .send()
            .await
            .unwrap();
        assert_eq!(read.status(), StatusCode::OK, "{token}");
        for (method, path, body) in [
            (Method::POST, "/suggest", json!({"study": "lab-a"})),
            (Method::DELETE, "/studies/lab-a", json!(null)),
            (Method::POST, "/admin/backup", json!({})),
        ] {
            let write = with_cookie(method.clone(), path)
                .json(&body)
                .send()
                .await
                .unwrap();
            assert_eq!(
                write.status(),
                StatusCode::UNAUTHORIZED,
                "{token}: {method} {path}"
            );
        }
        if let Some(path) = outside {
            let denied = with_cookie(Method::GET, path).send().await.unwrap();
            assert_eq!(denied.status(), StatusCode::FORBIDDEN, "{token}: {path}");
        }
    }
    let (status, _) = app
        .send(
            app.request(Method::GET, "/studies/lab-a")
                .bearer_auth(secret("boss")),
        )
        .await;
    assert_eq!(status, StatusCode::OK, "lab-a is still there");
}

#[tokio::test]
async fn an_admin_backup_says_what_it_wrote_and_never_overwrites() {
    let app = spawn_scoped().await;
    as_admin(&app, Method::POST, "/studies", spec("lab-a")).await;
    as_admin(
        &app,
        Method::POST,
        "/observe",
        json!({"study": "lab-a", "theta": [0.5], "tau": 10, "y": 1.5}),
    )
    .await;
    let (status, report) = as_admin(
        &app,
        Method::POST,
        "/admin/backup",
        json!({"name": "first.db"}),
    )
    .await;
    assert_eq!(status, StatusCode::CREATED, "{report}");
    let path = app.dir.path().join("first.db");
    assert_eq!(report["path"], path.display().to_string());
    assert_eq!(report["integrity"], "ok");
    assert_eq!(
        (report["studies"].as_i64(), report["observations"].as_i64()),
        (Some(1), Some(1))
    );
    assert_eq!(
        report["bytes"].as_u64(),
        Some(std::fs::metadata(&path).unwrap().len())
    );

    let again = as_admin(
        &app,
        Method::POST,
        "/admin/backup",
        json!({"name": "first.db"}),
    )
    .await;
    crate::helpers::assert_error(&again, StatusCode::CONFLICT, "backup_exists");
    for bad in ["../escape.db", ".hidden", "a/b.db", ""] {
        let refused = as_admin(&app, Method::POST, "/admin/backup", json!({"name": bad})).await;
        crate::helpers::assert_error(&refused, StatusCode::UNPROCESSABLE_ENTITY, "invalid_name");
    }
    assert!(!app.dir.path().join("..").join("escape.db").exists());
    let (status, named) = as_admin(&app, Method::POST, "/admin/backup", json!({})).await;
    assert_eq!(status, StatusCode::CREATED, "{named}");
    let file = named["path"].as_str().unwrap();
    assert!(file.contains("besd-") && file.ends_with("Z.db"), "{file}");
}
