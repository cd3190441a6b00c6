use std::path::PathBuf;
use std::time::Duration;

use reqwest::StatusCode;

use crate::driver::{self, Browser};
use crate::helpers::{spawn_app, TestApp};
use crate::study::{self, Expected};

const FIGURES: [&str; 3] = ["observations", "path", "posterior"];

fn screenshot_paths() -> Vec<PathBuf> {
    let mut paths =
        vec![PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/browser/dashboard.png")];
    if let Some(extra) = std::env::var_os("BESD_SCREENSHOT") {
        paths.push(PathBuf::from(extra));
    }
    paths
}

fn count_of(expected: &Expected, figure: &str) -> usize {
    match figure {
        "observations" => expected.observations,
        "path" => expected.path,
        _ => expected.posterior,
    }
}

/// `/` lists the study in its table, with a link that leads to the dashboard.
pub async fn follow_the_index(browser: &Browser, app: &TestApp, name: &str) {
    browser.visit_cleanly(&format!("{}/", app.base)).await;
    let row = format!("#studies tr[data-study=\"{name}\"]");
    assert_eq!(browser.count(&row).await, 1, "one row for {name}");
    let link = format!("{row} a[href=\"/studies/{name}/dashboard\"]");
    let a = browser
        .client
        .find(fantoccini::Locator::Css(&link))
        .await
        .unwrap_or_else(|_| panic!("{link} on the index"));
    a.click().await.unwrap();
    let dashboard = url::Url::parse(&format!("{}/studies/{name}/dashboard", app.base)).unwrap();
    browser
        .client
        .wait()
        .at_most(Duration::from_secs(10))
        .for_url(&dashboard)
        .await
        .expect("the link leads to the dashboard");
    browser.assert_clean("the dashboard").await;
}

/// The dashboard (already loaded) shows each figure with its points and a link to its picture.
pub async fn check_dashboard(browser: &Browser, app: &TestApp, name: &str, expected: &Expected) {
    assert!(
        browser.has("meta[http-equiv=\"refresh\"]").await,
        "the dashboard refreshes itself"
    );
    for figure in FIGURES {
        let svg = format!("figure#{figure} svg");
        assert_eq!(browser.count(&svg).await, 1, "one inline svg in {figure}");
        check_picture(browser, &svg, count_of(expected, figure)).await;
        // Resolved by the browser, so relative and absolute links both count.
        let own = format!("{}/studies/{name}/{figure}.svg", app.base);
        let links = browser
            .client
            .execute(
                "return [...document.querySelectorAll(arguments[0])].map(a => a.href);",
                vec![serde_json::json!(format!("figure#{figure} a"))],
            )
            .await
            .unwrap();
        assert!(
            links
                .as_array()
                .unwrap()
                .iter()
                .any(|h| h.as_str().is_some_and(|h| h.starts_with(&own))),
            "{figure} links to {own}: {links}"
        );
    }
}

/// Each picture at its own URL: SVG by content type, the same points, no console errors.
pub async fn check_pictures(browser: &Browser, app: &TestApp, name: &str, expected: &Expected) {
    for figure in FIGURES {
        let url = format!("{}/studies/{name}/{figure}.svg", app.base);
        let response = app.client.get(&url).send().await.unwrap();
        assert_eq!(response.status(), StatusCode::OK, "{url}");
        let kind = response.headers()[reqwest::header::CONTENT_TYPE]
            .to_str()
            .unwrap()
            .to_string();
        assert!(kind.starts_with("image/svg+xml"), "{url}: {kind}");
        // The browser parses it as XML: a malformed picture shows no circles.
        browser.visit_cleanly(&url).await;
        check_picture(browser, "svg", count_of(expected, figure)).await;
    }
    let url = format!("{}/studies/{name}/posterior.svg?x=1&y=0", app.base);
    browser.visit_cleanly(&url).await;
    check_picture(browser, "svg", expected.posterior).await;
}

/// One point per datum, each inside the picture, and a labelled chart around them.
async fn check_picture(browser: &Browser, selector: &str, points: usize) {
    let drawn = browser.picture(selector).await;
    let url = browser.client.current_url().await.unwrap();
    assert_eq!(drawn.circles, points, "points of {selector} on {url}");
    assert_eq!(drawn.outside, 0, "points outside {selector} on {url}");
    assert!(drawn.labels > 0, "no labels in {selector} on {url}");
}

/// A GW10 study after a few rounds of the loop, seen from the index to each picture.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_real_study_in_pictures() {
    let Some(browser) = driver::open().await else {
        return;
    };
    let app = spawn_app().await;
    study::create(&app, "gw", true).await;
    let rounds = 3;
    study::run(&app, "gw", rounds).await;

    follow_the_index(&browser, &app, "gw").await;
    let expected = study::expected(&app, "gw", true).await;
    assert_eq!(
        expected.path,
        2 * rounds,
        "one recommendation recorded per round that saw new data, none by the page"
    );
    assert!(expected.observations >= 2 * rounds, "{expected:?}");
    check_dashboard(&browser, &app, "gw", &expected).await;
    let text = browser
        .client
        .find(fantoccini::Locator::Css("body"))
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    for shown in ["besd", "±", "row1", "col2"] {
        assert!(
            text.contains(shown),
            "the dashboard shows {shown:?}:\n{text}"
        );
    }
    browser.screenshot(&screenshot_paths()).await;

    check_pictures(&browser, &app, "gw", &expected).await;

    browser.assert_clean("the last page").await;
    browser.close().await;
    app.stop().await;
}

/// No observation yet: every page and picture loads, with nothing drawn.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_empty_study_loads_with_no_points() {
    let Some(browser) = driver::open().await else {
        return;
    };
    let app = spawn_app().await;
    study::create(&app, "empty", false).await;
    follow_the_index(&browser, &app, "empty").await;
    let expected = study::expected(&app, "empty", false).await;
    assert_eq!(
        expected,
        Expected {
            observations: 0,
            path: 0,
            posterior: 0
        }
    );
    check_dashboard(&browser, &app, "empty", &expected).await;
    check_pictures(&browser, &app, "empty", &expected).await;
    browser.assert_clean("the last page").await;
    browser.close().await;
    app.stop().await;
}
