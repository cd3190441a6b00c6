//! The dashboard over HTTP: pages and pictures for empty, small and large studies, the
//! recommendation history behind the path picture, plane validation, escaping and the login
//! form that trades the token for a cookie. (The real-browser test is tests/browser.rs.)

use reqwest::{header, Method, StatusCode};
use serde_json::json;

use besd::store::Import;

use crate::helpers::{assert_error, score, spawn_app, spawn_in, spawn_with_token, TestApp};

async fn page(app: &TestApp, path: &str) -> (StatusCode, String, String) {
    let response = app.request(Method::GET, path).send().await.unwrap();
    let status = response.status();
    let kind = response.headers()[header::CONTENT_TYPE]
        .to_str()
        .unwrap()
        .to_string();
    (status, kind, response.text().await.unwrap())
}

fn circles(svg: &str) -> usize {
    svg.matches("<circle").count()
}

async fn import(app: &TestApp, study: &str, theta: [f64; 2], tau: u64) {
    app.observe(json!({"study": study, "theta": theta, "tau": tau, "y": score(&theta, tau)}))
        .await;
}

async fn recorded(app: &TestApp, study: &str) -> Vec<besd::store::RecommendationRow> {
    let id = app.store.study(study).await.unwrap().unwrap().id;
    app.store.recommendations(id).await.unwrap()
}

#[tokio::test]
async fn an_empty_study_has_a_dashboard_with_empty_pictures() {
    let app = spawn_app().await;
    app.create_study("a", json!({})).await;
    let (status, kind, body) = page(&app, "/studies/a/dashboard").await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(kind, "text/html; charset=utf-8");
    assert!(body.contains(r#"http-equiv="refresh""#));
    for figure in ["observations", "path", "posterior"] {
        assert!(
            body.contains(&format!(r#"<figure id="{figure}">"#)),
            "{figure}"
        );
        let (status, kind, svg) = page(&app, &format!("/studies/a/{figure}.svg")).await;
        assert_eq!((status, kind.as_str()), (StatusCode::OK, "image/svg+xml"));
        assert!(svg.trim_start().starts_with("<svg"), "{svg}");
        assert_eq!(circles(&svg), 0, "{figure}");
    }
    assert!(body.contains("No observations yet"));
    assert!(recorded(&app, "a").await.is_empty());
}

#[tokio::test]
async fn the_index_lists_every_study_with_a_link_to_its_dashboard() {
    let app = spawn_app().await;
    let (_, _, empty) = page(&app, "/").await;
    assert!(empty.contains("No studies yet"));
    app.create_study("a", json!({})).await;
    app.create_study("b", json!({"strategy": "random"})).await;
    import(&app, "b", [0.5, 0.5], 100).await;
    app.get("/recommendation?study=b").await;
    let (status, _, body) = page(&app, "/").await;
    assert_eq!(status, StatusCode::OK);
    for name in ["a", "b"] {
        assert!(
            body.contains(&format!(r#"<tr data-study="{name}">"#)),
            "{body}"
        );
        assert!(body.contains(&format!(r#"href="/studies/{name}/dashboard""#)));
    }
    // b's recorded recommendation, at the model size it was made.
    assert!(body.contains("(n = 1)"), "{body}");
}

#[tokio::test]
async fn a_recommendation_is_recorded_each_time_the_model_changes() {
    let app = spawn_app().await;
    app.create_study("a", json!({})).await;
    for (i, x) in [0.1, 0.5, 0.9].into_iter().enumerate() {
        import(&app, "a", [x, 0.2 * i as f64], 100).await;
    }
    let (_, rec) = app.get("/recommendation?study=a").await;
    let first = recorded(&app, "a").await;
    assert_eq!(first.len(), 1);
    assert_eq!(first[0].n, 3);
    assert_eq!(json!(first[0].theta), rec["theta"]);
    assert_eq!(json!(first[0].mean), rec["mean"]);
    assert_eq!(json!(first[0].std), rec["std"]);

    // Nothing new: nothing recorded, from any model route.
    app.get("/recommendation?study=a").await;
    page(&app, "/studies/a/dashboard").await;
    assert_eq!(recorded(&app, "a").await.len(), 1);

    // A new observation, then a suggestion: the model changed once more.
    import(&app, "a", [0.3, 0.5], 30).await;
    app.suggest(json!({"study": "a"})).await;
    let second = recorded(&app, "a").await;
    assert_eq!(second.iter().map(|r| r.n).collect::<Vec<_>>(), [3, 4]);

    // A restarted server knows what it recorded and does not record it again.
    let dir = app.stop().await;
    let app = spawn_in(dir, None).await;
    app.get("/recommendation?study=a").await;
    assert_eq!(recorded(&app, "a").await, second);
    let (_, _, path) = page(&app, "/studies/a/path.svg").await;
    assert_eq!(
        circles(&path),
        2,
        "one point per recommendation without a task"
    );
    let (_, _, observations) = page(&app, "/studies/a/observations.svg").await;
    assert_eq!(circles(&observations), 4);
}

#[tokio::test]
async fn only_suggestions_and_the_recommendation_record_the_model() {
    let app = spawn_app().await;
    app.create_study("a", json!({})).await;
    // Five: the first MAP fit is made at n = 5.
    for (i, x) in [0.1, 0.3, 0.5, 0.7, 0.9].into_iter().enumerate() {
        import(&app, "a", [x, 0.2 * i as f64], 100).await;
    }
    // The model route names the latest stored fit.
    let fitted_at = || async { app.get("/studies/a/model").await.1["fitted_at"].clone() };
    // Every reading route needs the fitted model; none of them stores it or θ*.
    let point = json!([{"theta": [0.4, 0.6], "tau": 100}]);
    for (status, body) in [
        app.post("/predict", json!({"study": "a", "points": point}))
            .await,
        app.post("/acquisition", json!({"study": "a", "points": point}))
            .await,
        app.get("/studies/a/model").await,
    ] {
        assert_eq!(status, StatusCode::OK, "{body}");
    }
    for path in ["dashboard", "path.svg", "posterior.svg", "observations.svg"] {
        assert_eq!(
            page(&app, &format!("/studies/a/{path}")).await.0,
            StatusCode::OK
        );
    }
    assert_eq!(fitted_at().await, json!(null));
    assert!(recorded(&app, "a").await.is_empty());
    // The recommendation records its answer and the fit behind it.
    app.get("/recommendation?study=a").await;
    assert!(
        fitted_at().await.is_string(),
        "the fit the recommendation used is stored"
    );
    assert_eq!(recorded(&app, "a").await.len(), 1);
}

#[tokio::test]
async fn a_task_study_draws_both_subgoals_of_each_recommendation() {
    let app = spawn_app().await;
    let spec = json!({
        "name": "grid", "task": "gw10", "goal": "minimize", "initial_design": 2,
        "space": [{"name": "row1", "low": 0.0, "high": 9.0}, {"name": "col1", "low": 0.0, "high": 9.0},
                  {"name": "row2", "low": 0.0, "high": 9.0}, {"name": "col2", "low": 0.0, "high": 9.0}],
        "budgets": [200, 600, 1000],
    });
    let (status, body) = app.post("/studies", spec).await;
    assert_eq!(status, StatusCode::CREATED, "{body}");
    for k in 0..3 {
        let theta = [1.0 + k as f64, 2.0, 5.0, 3.0 + k as f64];
        let y = 100.0 - 10.0 * k as f64;
        app.observe(json!({"study": "grid", "theta": theta, "tau": 1000, "y": y}))
            .await;
        app.get("/recommendation?study=grid").await;
    }
    assert_eq!(recorded(&app, "grid").await.len(), 3);
    let (_, _, path) = page(&app, "/studies/grid/path.svg").await;
    assert_eq!(circles(&path), 6);
    let (_, _, posterior) = page(&app, "/studies/grid/posterior.svg?x=1&y=0").await;
    assert_eq!(circles(&posterior), 3);
    let (status, _, body) = page(&app, "/studies/grid/dashboard?x=3&y=2").await;
    assert_eq!(status, StatusCode::OK);
    assert!(body.contains("over col2 and row2"), "{body}");
}

#[tokio::test]
async fn planes_must_be_two_different_dimensions_of_the_study() {
    let app = spawn_app().await;
    app.create_study("a", json!({})).await;
    for query in ["x=1&y=1", "x=2", "y=7", "x=-1", "x=a", "z=0"] {
        for route in ["dashboard", "posterior.svg", "path.svg"] {
            let answer = app.get(&format!("/studies/a/{route}?{query}")).await;
            assert_eq!(
                answer.0,
                StatusCode::UNPROCESSABLE_ENTITY,
                "{route}?{query}"
            );
            assert!(answer.1["error"]["code"].is_string(), "{}", answer.1);
        }
    }
    let one_d = json!({"name": "line", "space": [{"name": "x", "low": 0.0, "high": 1.0}],
                       "budgets": [10, 100], "goal": "maximize"});
    assert_eq!(app.post("/studies", one_d).await.0, StatusCode::CREATED);
    app.observe(json!({"study": "line", "theta": [0.4], "tau": 10, "y": 1.0}))
        .await;
    let (status, _, body) = page(&app, "/studies/line/dashboard").await;
    assert_eq!(status, StatusCode::OK);
    assert!(body.contains("over x and the budget τ"));
    let answer = app.get("/studies/line/posterior.svg?y=0").await;
    assert_error(
        &answer,
        StatusCode::UNPROCESSABLE_ENTITY,
        "invalid_dimension",
    );
    let answer = app.get("/studies/nope/dashboard").await;
    assert_error(&answer, StatusCode::NOT_FOUND, "study_not_found");
}

#[tokio::test]
async fn names_from_clients_are_escaped_in_pages_and_pictures() {
    let app = spawn_app().await;
    let evil = "<script>alert(1)</script>";
    let spec = json!({"name": "x", "goal": "minimize", "budgets": [10, 100],
                      "space": [{"name": evil, "low": 0.0, "high": 1.0},
                                {"name": "b\"&'", "low": 0.0, "high": 1.0}]});
    assert_eq!(app.post("/studies", spec).await.0, StatusCode::CREATED);
    import(&app, "x", [0.2, 0.4], 100).await;
    let (_, _, index) = page(&app, "/").await;
    let (_, _, body) = page(&app, "/studies/x/dashboard").await;
    for text in [&index, &body] {
        assert!(!text.contains("<script"), "{text}");
    }
    assert!(body.contains("&lt;script&gt;"));
}

#[tokio::test]
async fn ten_thousand_observations_are_all_drawn() {
    let app = spawn_app().await;
    app.create_study("big", json!({"strategy": "random"})).await;
    let id = app.store.study("big").await.unwrap().unwrap().id;
    // Through the store, concurrently, so group commit makes this quick.
    let writes = (0..10_000).map(|i| {
        let theta = vec![(i % 100) as f64 / 100.0, (i / 100) as f64 / 25.0 - 2.0];
        let y = score(&theta, 100);
        app.store.import(
            id,
            Import {
                theta,
                tau: 100,
                y,
                y_var: None,
            },
            None,
        )
    });
    for written in futures_util::future::join_all(writes).await {
        written.unwrap();
    }
    let (status, _, body) = page(&app, "/studies/big/dashboard").await;
    assert_eq!(status, StatusCode::OK);
    assert!(body.contains(r#"<td class="num" id="n">10000</td>"#));
    let (_, _, observations) = page(&app, "/studies/big/observations.svg").await;
    assert_eq!(circles(&observations), 10_000);
    let (_, _, posterior) = page(&app, "/studies/big/posterior.svg").await;
    assert_eq!(circles(&posterior), 10_000);
}

#[tokio::test]
async fn with_a_token_the_pages_trade_it_for_a_read_only_cookie() {
    let app = spawn_with_token("s3cret").await;
    app.create_study("a", json!({})).await;
    let browser = reqwest::Client::builder()
        .redirect(reqwest::redirect::Policy::none())
        .build()
        .unwrap();
    let url = |p: &str| format!("{}{p}", app.base);

    // A page without credentials is the form, pointing back at the page.
    let form = browser
        .get(url("/studies/a/dashboard?x=1&y=0"))
        .send()
        .await
        .unwrap();
    assert_eq!(form.status(), StatusCode::UNAUTHORIZED);
    let text = form.text().await.unwrap();
    assert!(text.contains(r#"<form id="login" method="post" action="/login">"#));
    assert!(
        text.contains(r#"value="/studies/a/dashboard?x=1&amp;y=0""#),
        "{text}"
    );
    // The JSON API still answers JSON.
    let api = browser.get(url("/studies/a")).send().await.unwrap();
    assert_eq!(api.status(), StatusCode::UNAUTHORIZED);
    assert_eq!(
        api.json::<serde_json::Value>().await.unwrap()["error"]["code"],
        "unauthorized"
    );

    let wrong = browser
        .post(url("/login"))
        .form(&[("token", "guess"), ("next", "/")])
        .send()
        .await
        .unwrap();
    assert_eq!(wrong.status(), StatusCode::UNAUTHORIZED);
    assert!(wrong.headers().get(header::SET_COOKIE).is_none());
    assert!(wrong.text().await.unwrap().contains("not this server"));

    let right = browser
        .post(url("/login"))
        .form(&[("token", "s3cret"), ("next", "/studies/a/dashboard")])
        .send()
        .await
        .unwrap();
    assert_eq!(right.status(), StatusCode::SEE_OTHER);
    assert_eq!(right.headers()[header::LOCATION], "/studies/a/dashboard");
    let cookie = right.headers()[header::SET_COOKIE]
        .to_str()
        .unwrap()
        .to_string();
    assert!(
        cookie.contains("HttpOnly") && cookie.contains("SameSite=Strict"),
        "{cookie}"
    );
    assert!(!cookie.contains("s3cret"));
    let pair = cookie.split(';').next().unwrap().to_string();

    for path in [
        "/",
        "/studies/a/dashboard",
        "/studies/a/path.svg",
        "/studies/a",
    ] {
        let ok = browser
            .get(url(path))
            .header(header::COOKIE, &pair)
            .send()
            .await
            .unwrap();
        assert_eq!(ok.status(), StatusCode::OK, "{path}");
    }
    // The cookie never writes: another site cannot ride it.
    let write = browser
        .post(url("/suggest"))
        .header(header::COOKIE, &pair)
        .json(&json!({"study": "a"}))
        .send()
        .await
        .unwrap();
    assert_eq!(write.status(), StatusCode::UNAUTHORIZED);

    // The form only sends people to this server's own pages.
    let away = browser
        .post(url("/login"))
        .form(&[("token", "s3cret"), ("next", "//evil.example/")])
        .send()
        .await
        .unwrap();
    assert_eq!(away.headers()[header::LOCATION], "/");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_mixed_study_shows_its_values_names_and_log_axes() {
    let app = spawn_app().await;
    let space = json!([
        {"name": "metal", "type": "categorical", "choices": ["Fe", "Co", "Ni"]},
        {"name": "cycles", "type": "int", "low": 1, "high": 12},
        {"name": "pressure", "low": 1e-4, "high": 1.0, "scale": "log"},
    ]);
    app.create_study("mix", json!({"space": space})).await;
    for (i, metal) in ["Fe", "Co", "Ni", "Co", "Fe", "Ni"].iter().enumerate() {
        let theta = json!([metal, 1 + 2 * i, 10f64.powi(-(i as i32 % 4))]);
        app.observe(json!({"study": "mix", "theta": theta, "tau": 100, "y": i as f64}))
            .await;
    }
    let (status, _, html) = page(&app, "/studies/mix/dashboard?x=0&y=2").await;
    assert_eq!(status, StatusCode::OK, "{html}");
    assert!(
        html.contains("Fe | Co | Ni"),
        "the space table lists the choices"
    );
    assert!(html.contains("integers in [1, 12]"));
    let (status, _, svg) = page(&app, "/studies/mix/posterior.svg?x=0&y=2").await;
    assert_eq!(status, StatusCode::OK, "{svg}");
    for label in [
        "\nFe\n",
        "\nCo\n",
        "\nNi\n",
        "\n1.0e-3\n",
        "pressure (log scale)",
    ] {
        assert!(
            svg.contains(label),
            "{label} missing from the posterior picture"
        );
    }
    assert_eq!(circles(&svg), 6);
    let (status, _, path) = page(&app, "/studies/mix/path.svg?x=1&y=2").await;
    assert_eq!(status, StatusCode::OK, "{path}");
    app.stop().await;
}
