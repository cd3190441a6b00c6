//! Parameter types end to end: the spec's rules as 422s, θ in both wire forms through every
//! route that takes or gives it, through a restart, and a database written before parameter
//! types existed.

use std::sync::Arc;

use reqwest::{Method, StatusCode};
use serde_json::{json, Value};
use tempfile::TempDir;

use crate::helpers::{db_path, spawn_app, spawn_in, TestApp};

fn mixed_spec(name: &str) -> Value {
    json!({
        "name": name,
        "space": [
            {"name": "metal", "type": "categorical", "choices": ["Fe", "Co", "Ni"]},
            {"name": "cycles", "type": "int", "low": 1, "high": 12},
            {"name": "pressure", "type": "float", "low": 1e-4, "high": 1.0, "scale": "log"},
            {"name": "temperature", "low": 0.0, "high": 1.0},
        ],
        "budgets": [10, 30, 100],
        "goal": "minimize",
        "initial_design": 3,
        "checkpoints": true,
    })
}

/// The mixed problem's score, read from the user's values.
fn score(params: &Value, tau: u64) -> f64 {
    let metal = match params["metal"].as_str().unwrap() {
        "Fe" => 0.6,
        "Co" => 0.0,
        "Ni" => 0.35,
        other => panic!("{other}"),
    };
    let cycles = params["cycles"].as_i64().unwrap() as f64;
    let pressure = params["pressure"].as_f64().unwrap();
    let t = params["temperature"].as_f64().unwrap();
    metal
        + 0.02 * (cycles - 7.0).powi(2)
        + 0.15 * (pressure.log10() + 2.0).powi(2)
        + (t - 0.3).powi(2)
        + 1.0 / tau as f64
}

/// θ as an answer gives it is valid: a choice, a whole number in range, a value in range; and
/// `params` holds the same values.
fn assert_valid(thing: &Value) {
    let theta = thing["theta"].as_array().unwrap();
    assert!(
        ["Fe", "Co", "Ni"].contains(&theta[0].as_str().unwrap()),
        "{thing}"
    );
    let cycles = theta[1].as_i64().expect("an int is an integer on the wire");
    assert!((1..=12).contains(&cycles), "{thing}");
    let p = theta[2].as_f64().unwrap();
    assert!((1e-4..=1.0).contains(&p), "{thing}");
    let t = theta[3].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&t), "{thing}");
    let params = &thing["params"];
    for (name, v) in ["metal", "cycles", "pressure", "temperature"]
        .iter()
        .zip(theta)
    {
        assert_eq!(&params[name], v, "{thing}");
    }
}

async fn run_trials(app: &TestApp, study: &str, rounds: usize) {
    for _ in 0..rounds {
        let t = app
            .suggest(json!({"study": study, "worker": "w"}))
            .await
            .remove(0);
        assert_valid(&t);
        let tau = t["tau"].as_u64().unwrap();
        let results: Vec<Value> = [10, 30, 100]
            .iter()
            .filter(|&&b| b <= tau)
            .map(|&b| json!({"tau": b, "y": score(&t["params"], b)}))
            .collect();
        app.observe(json!({"study": study, "trial": t["trial"], "results": results}))
            .await;
    }
}

#[tokio::test]
async fn each_rule_of_the_types_is_a_clear_422() {
    let app = spawn_app().await;
    let cases = [
        (
            json!({"name": "p", "low": 0.0, "high": 1.0, "scale": "log"}),
            "log scale",
        ),
        (
            json!({"name": "p", "low": -1.0, "high": 1.0, "scale": "log"}),
            "log scale",
        ),
        (
            json!({"name": "n", "type": "int", "low": 0.5, "high": 3}),
            "integer bounds",
        ),
        (
            json!({"name": "n", "type": "int", "low": 0, "high": 1e17}),
            "integer bounds",
        ),
        (
            json!({"name": "n", "type": "int", "low": 0}),
            "needs low and high",
        ),
        (
            json!({"name": "c", "type": "categorical", "choices": []}),
            "1 to 64",
        ),
        (
            json!({"name": "c", "type": "categorical", "choices": vec!["x"; 65]}),
            "1 to 64",
        ),
        (
            json!({"name": "c", "type": "categorical", "choices": ["a", ""]}),
            "characters",
        ),
        (
            json!({"name": "c", "type": "categorical", "choices": ["a", "a"]}),
            "twice",
        ),
        (json!({"name": "c", "type": "categorical"}), "needs choices"),
        (
            json!({"name": "c", "type": "categorical", "choices": ["a"], "low": 0}),
            "not low",
        ),
        (
            json!({"name": "c", "low": 0, "high": 1, "choices": ["a"]}),
            "only a categorical",
        ),
        (json!({"name": "x", "low": 1.0, "high": 1.0}), "low < high"),
    ];
    for (param, why) in cases {
        let body = json!({"name": "bad", "space": [param], "budgets": [1], "goal": "minimize"});
        let (status, answer) = app.post("/studies", body).await;
        assert_eq!(
            status,
            StatusCode::UNPROCESSABLE_ENTITY,
            "{param}: {answer}"
        );
        assert_eq!(answer["error"]["code"], "invalid_spec", "{param}: {answer}");
        let message = answer["error"]["message"].as_str().unwrap();
        assert!(message.contains(why), "{param}: {message}");
    }
    // Not even the right shape: a type or a scale that does not exist.
    for param in [
        json!({"name": "x", "type": "text", "low": 0, "high": 1}),
        json!({"name": "x", "low": 0, "high": 1, "scale": "ln"}),
        json!({"name": "c", "type": "categorical", "choices": [1, 2]}),
    ] {
        let body = json!({"name": "bad", "space": [param], "budgets": [1], "goal": "minimize"});
        let (status, answer) = app.post("/studies", body).await;
        assert_eq!(
            status,
            StatusCode::UNPROCESSABLE_ENTITY,
            "{param}: {answer}"
        );
    }
    assert_eq!(app.get("/studies/bad").await.0, StatusCode::NOT_FOUND);
    app.stop().await;
}

#[tokio::test]
async fn values_must_fit_their_parameters() {
    let app = spawn_app().await;
    app.post("/studies", mixed_spec("m")).await;
    let import = |theta: Value| json!({"study": "m", "theta": theta, "tau": 10, "y": 1.0});
    // 3.0 is the integer 3.
    let (status, answer) = app
        .post("/observe", import(json!(["Co", 3.0, 0.01, 0.5])))
        .await;
    assert_eq!(status, StatusCode::OK, "{answer}");
    let refused = [
        (import(json!(["Co", 3.5, 0.01, 0.5])), "must be an integer"),
        (import(json!(["Cu", 3, 0.01, 0.5])), r#"["Fe", "Co", "Ni"]"#),
        (import(json!([1, 3, 0.01, 0.5])), "its choices"),
        (import(json!(["Co", "3", 0.01, 0.5])), "a number"),
        (import(json!(["Co", 13, 0.01, 0.5])), "outside"),
        (import(json!(["Co", 3, 0.0, 0.5])), "outside"),
        (import(json!(["Co", 3, 0.01])), "has 3 coordinates"),
        (
            json!({"study": "m", "params": {"metal": "Co", "cycles": 3, "pressure": 0.01},
                   "tau": 10, "y": 1.0}),
            "lacks parameter \"temperature\"",
        ),
        (
            json!({"study": "m", "params": {"metal": "Co", "cycles": 3, "pressure": 0.01,
                   "temperature": 0.5, "extra": 1}, "tau": 10, "y": 1.0}),
            "no parameter \"extra\"",
        ),
        (
            json!({"study": "m", "theta": ["Co", 3, 0.01, 0.5],
                   "params": {"metal": "Co", "cycles": 3, "pressure": 0.01, "temperature": 0.5},
                   "tau": 10, "y": 1.0}),
            "not both",
        ),
    ];
    for (body, why) in refused {
        for path in ["/observe", "/trials"] {
            let mut body = body.clone();
            if path == "/trials" {
                body.as_object_mut().unwrap().remove("y");
            }
            let (status, answer) = app.post(path, body.clone()).await;
            assert_eq!(
                status,
                StatusCode::UNPROCESSABLE_ENTITY,
                "{path} {body}: {answer}"
            );
            assert_eq!(
                answer["error"]["code"], "invalid_theta",
                "{path} {body}: {answer}"
            );
            let message = answer["error"]["message"].as_str().unwrap();
            assert!(message.contains(why), "{path} {body}: {message}");
        }
    }
    let (_, history) = app.get("/studies/m/observations").await;
    assert_eq!(history["observations"].as_array().unwrap().len(), 1);
    app.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn both_forms_travel_through_every_route_and_a_restart() {
    let app = spawn_app().await;
    let (status, created) = app.post("/studies", mixed_spec("m")).await;
    assert_eq!(status, StatusCode::CREATED, "{created}");
    // Stored and answered in canonical form: bounds as numbers, `float` and `linear` left out.
    let canonical = json!([
        {"name": "metal", "type": "categorical", "choices": ["Fe", "Co", "Ni"]},
        {"name": "cycles", "type": "int", "low": 1.0, "high": 12.0},
        {"name": "pressure", "low": 1e-4, "high": 1.0, "scale": "log"},
        {"name": "temperature", "low": 0.0, "high": 1.0},
    ]);
    assert_eq!(created["space"], canonical);
    // An identical create, with the defaults spelt out, finds the same study.
    let mut spelt = mixed_spec("m");
    spelt["space"][3]["type"] = json!("float");
    spelt["space"][3]["scale"] = json!("linear");
    assert_eq!(app.post("/studies", spelt).await.0, StatusCode::OK);

    // Imports in both forms.
    let named = json!({"metal": "Ni", "cycles": 4, "pressure": 0.5, "temperature": 0.9});
    app.observe(json!({"study": "m", "params": named, "tau": 30, "y": score(&named, 30)}))
        .await;
    let listed = json!(["Fe", 10, 0.001, 0.1]);
    let as_params = json!({"metal": "Fe", "cycles": 10, "pressure": 0.001, "temperature": 0.1});
    app.observe(json!({"study": "m", "theta": listed, "tau": 10, "y": score(&as_params, 10)}))
        .await;
    let (_, history) = app.get("/studies/m/observations").await;
    let obs = history["observations"].as_array().unwrap();
    assert_eq!(obs[0]["params"], named);
    assert_eq!(obs[1]["theta"], listed);
    assert_eq!(obs[1]["params"], as_params);
    obs.iter().for_each(assert_valid);
    let csv = app.get_text("/studies/m/observations?format=csv").await;
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(
        lines[0],
        "id,trial,metal,cycles,pressure,temperature,tau,y,y_var,created_at"
    );
    assert!(lines[1].starts_with("1,,Ni,4,0.5,0.9,30,"), "{csv}");
    assert!(lines[2].starts_with("2,,Fe,10,0.001,0.1,10,"), "{csv}");

    // A trial the user chose, by name; it comes back first, in both forms.
    let (status, queued) = app
        .post(
            "/trials",
            json!({"study": "m", "params": as_params, "tau": 100}),
        )
        .await;
    assert_eq!(status, StatusCode::CREATED, "{queued}");
    assert_eq!(queued["theta"], listed);
    let first = app
        .suggest(json!({"study": "m", "worker": "w"}))
        .await
        .remove(0);
    assert_eq!((&first["theta"], &first["params"]), (&listed, &as_params));
    let (_, beat) = app
        .post(&format!("/trials/{}/heartbeat", first["trial"]), json!({}))
        .await;
    assert_eq!(beat["params"], as_params);
    app.observe(json!({"study": "m", "trial": first["trial"], "y": score(&as_params, 100)}))
        .await;
    run_trials(&app, "m", 10).await;
    let (_, trials) = app.get("/studies/m/trials").await;
    trials["trials"]
        .as_array()
        .unwrap()
        .iter()
        .for_each(assert_valid);

    let (status, rec) = app.get("/recommendation?study=m").await;
    assert_eq!(status, StatusCode::OK, "{rec}");
    assert_valid(&rec);
    assert_valid(&rec["best_observed"]);

    // /predict and /acquisition give the same answers for either form.
    let probe = |form: &str| {
        let point = if form == "theta" {
            json!({"theta": ["Co", 7, 0.01, 0.3], "tau": 100})
        } else {
            json!({"params": {"metal": "Co", "cycles": 7, "pressure": 0.01, "temperature": 0.3},
                   "tau": 100})
        };
        json!({"study": "m", "points": [point, {"theta": ["Ni", 1, 1.0, 1.0], "tau": 10}]})
    };
    let (status, predicted) = app.post("/predict", probe("theta")).await;
    assert_eq!(status, StatusCode::OK, "{predicted}");
    assert_eq!(app.post("/predict", probe("params")).await.1, predicted);
    let mut acq = probe("params");
    acq["discretization"] = json!([["Co", 7, 0.01, 0.3],
        {"metal": "Fe", "cycles": 2, "pressure": 0.1, "temperature": 0.5}]);
    let (status, gain) = app.post("/acquisition", acq.clone()).await;
    assert_eq!(status, StatusCode::OK, "{gain}");
    acq["discretization"][1] = json!(["Fe", 2, 0.1, 0.5]);
    acq["points"][0] = json!({"theta": ["Co", 7, 0.01, 0.3], "tau": 100});
    assert_eq!(app.post("/acquisition", acq.clone()).await.1, gain);
    acq["discretization"][1] = json!(["Fe", 2.5, 0.1, 0.5]);
    assert_eq!(
        app.post("/acquisition", acq).await.0,
        StatusCode::UNPROCESSABLE_ENTITY
    );

    let (_, study) = app.get("/studies/m").await;
    let dir = app.stop().await;
    let app = spawn_in(dir, None).await;
    assert_eq!(app.get("/studies/m").await.1, study);
    assert_eq!(
        app.get("/studies/m/observations").await.1["observations"][1],
        obs[1]
    );
    assert_eq!(app.get("/recommendation?study=m").await.1, rec);
    assert_eq!(app.post("/predict", probe("params")).await.1, predicted);
    assert_eq!(app.get("/studies/m/trials").await.1, trials);
    app.stop().await;
}

/// `tests/fixtures/pre_types/besd.db` was written by the server of the commit before parameter
/// types (a study of two floats, eight imports and a handed-out trial), and
/// `recommendation.json` is what that server answered for it.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_database_from_before_parameter_types_gives_the_same_recommendation() {
    let fixtures =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/pre_types");
    let dir = Arc::new(TempDir::new().unwrap());
    std::fs::copy(fixtures.join("besd.db"), db_path(&dir)).unwrap();
    let before: Value = serde_json::from_str(
        &std::fs::read_to_string(fixtures.join("recommendation.json")).unwrap(),
    )
    .unwrap();
    let app = spawn_in(dir, None).await;
    let (status, mut rec) = app.get("/recommendation?study=old").await;
    assert_eq!(status, StatusCode::OK, "{rec}");
    // The answer gained `params` beside θ, and `rule`.
    assert_eq!(
        rec["params"],
        json!({"x": rec["theta"][0], "y": rec["theta"][1]})
    );
    for field in ["params", "rule"] {
        rec.as_object_mut().unwrap().remove(field);
    }
    rec["best_observed"]
        .as_object_mut()
        .unwrap()
        .remove("params");
    // The engine changed since the fixture was written (issue 13: the maximiser refines in the
    // screen's frame), so the model's answers move in their last digits; the history's are
    // unchanged exactly.
    for field in ["tau", "n", "cumulative_cost", "best_observed"] {
        assert_eq!(rec[field], before[field], "{field}");
    }
    for (now, then) in [
        (&rec["theta"][0], &before["theta"][0]),
        (&rec["theta"][1], &before["theta"][1]),
    ] {
        assert!(
            (now.as_f64().unwrap() - then.as_f64().unwrap()).abs() < 1e-6,
            "{rec} {before}"
        );
    }
    for field in ["mean", "std"] {
        let (now, then) = (
            rec[field].as_f64().unwrap(),
            before[field].as_f64().unwrap(),
        );
        assert!(
            (now - then).abs() < 1e-6 * then.abs(),
            "{field}: {now} against {then}"
        );
    }
    // The study reads as it was written, and the same create still finds it.
    let (_, study) = app.get("/studies/old").await;
    assert_eq!(
        study["space"],
        json!([{"name": "x", "low": 0.0, "high": 1.0}, {"name": "y", "low": -2.0, "high": 2.0}])
    );
    let create = json!({"name": "old", "space": study["space"], "budgets": [10, 30, 100],
                        "goal": "minimize", "initial_design": 3, "seed": 5});
    assert_eq!(app.post("/studies", create.clone()).await.0, StatusCode::OK);
    // Left out, a setting whose default changed since (the initial design, the kernel) means
    // the study's own.
    let mut bare = create;
    bare.as_object_mut().unwrap().remove("initial_design");
    assert_eq!(app.post("/studies", bare).await.0, StatusCode::OK);
    let (_, trials) = app.get("/studies/old/trials").await;
    let t = &trials["trials"][0];
    assert_eq!(t["params"]["x"], t["theta"][0]);
    let (status, _) = app
        .send(app.request(Method::GET, "/studies/old/observations?format=csv"))
        .await;
    assert_eq!(status, StatusCode::OK);
    app.stop().await;
}
