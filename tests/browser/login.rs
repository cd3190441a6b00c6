use std::time::{Duration, Instant};

use fantoccini::key::Key;
use fantoccini::Locator;
use reqwest::header::{CONTENT_TYPE, COOKIE, LOCATION, SET_COOKIE};
use reqwest::{redirect, StatusCode};

use crate::driver::{self, Browser};
use crate::helpers::{spawn_with_token, TestApp};
use crate::pages::check_dashboard;
use crate::study;

const TOKEN: &str = "s3cret-token";

/// Types `token` into the login form like a person would, presses Enter, and waits for the
/// next page (a new document: the marker set on this one is gone).
async fn log_in(browser: &Browser, token: &str) {
    let field = browser
        .client
        .find(Locator::Css(
            "form#login input[name=\"token\"][type=\"password\"]",
        ))
        .await
        .expect("a password field in the login form");
    let js = |script: &'static str| browser.client.execute(script, vec![]);
    js("window.besdOldPage = true;").await.unwrap();
    field
        .send_keys(&format!("{token}{}", &*Key::Enter))
        .await
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let ready = js("return document.readyState === 'complete' && !window.besdOldPage;").await;
        if ready.is_ok_and(|r| r == true) {
            return;
        }
        assert!(
            Instant::now() < deadline,
            "the login form was not submitted"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

/// A plain HTTP client that shows redirects instead of following them.
fn http() -> reqwest::Client {
    reqwest::Client::builder()
        .redirect(redirect::Policy::none())
        .build()
        .unwrap()
}

async fn post_login(app: &TestApp, token: &str, next: &str) -> reqwest::Response {
    let body = format!("token={token}&next={}", next.replace('/', "%2F"));
    http()
        .post(format!("{}/login", app.base))
        .header(CONTENT_TYPE, "application/x-www-form-urlencoded")
        .body(body)
        .send()
        .await
        .unwrap()
}

/// The cookie's flags and reach, seen by a plain HTTP client.
async fn check_cookie_over_http(app: &TestApp, name: &str) {
    let next = format!("/studies/{name}/dashboard");
    let wrong = post_login(app, "not-the-token", &next).await;
    assert_eq!(wrong.status(), StatusCode::UNAUTHORIZED);
    assert!(wrong.headers().get(SET_COOKIE).is_none());
    assert!(
        wrong.text().await.unwrap().contains("id=\"login\""),
        "the form again"
    );

    let right = post_login(app, TOKEN, &next).await;
    assert_eq!(right.status(), StatusCode::SEE_OTHER);
    assert_eq!(right.headers()[LOCATION], next.as_str());
    let set_cookie = right.headers()[SET_COOKIE].to_str().unwrap().to_string();
    let attributes: Vec<String> = set_cookie
        .split(';')
        .map(|a| a.trim().to_ascii_lowercase())
        .collect();
    assert!(attributes.contains(&"httponly".into()), "{set_cookie}");
    assert!(
        attributes.contains(&"samesite=strict".into()),
        "{set_cookie}"
    );
    let cookie = set_cookie.split(';').next().unwrap().to_string();
    for away in ["//elsewhere.example/", "https://elsewhere.example/"] {
        let answer = post_login(app, TOKEN, away).await;
        let to = answer.headers()[LOCATION].to_str().unwrap().to_string();
        assert!(
            to.starts_with('/') && !to.starts_with("//"),
            "{away} led to {to}"
        );
    }

    let get = |path: String, cookie: Option<&str>| {
        let r = http().get(format!("{}{path}", app.base));
        match cookie {
            Some(c) => r.header(COOKIE, c),
            None => r,
        }
    };
    let page = get(next.clone(), Some(&cookie)).send().await.unwrap();
    assert_eq!(page.status(), StatusCode::OK);
    let picture = format!("/studies/{name}/observations.svg");
    let with = get(picture.clone(), Some(&cookie)).send().await.unwrap();
    assert_eq!(with.status(), StatusCode::OK);
    let without = get(picture, None).send().await.unwrap();
    assert_ne!(without.status(), StatusCode::OK, "pictures need the cookie");
    // The cookie reads (the pages link to the JSON and CSV history) but never writes.
    let read = get(format!("/studies/{name}"), Some(&cookie))
        .send()
        .await
        .unwrap();
    assert_eq!(read.status(), StatusCode::OK);
    let write = http()
        .post(format!("{}/suggest", app.base))
        .header(COOKIE, &cookie)
        .json(&serde_json::json!({"study": name}))
        .send()
        .await
        .unwrap();
    assert_eq!(write.status(), StatusCode::UNAUTHORIZED);
}

/// With `--token`, the browser logs in through the form, then sees the dashboard.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_token_server_lets_the_browser_log_in() {
    let Some(browser) = driver::open().await else {
        return;
    };
    let app = spawn_with_token(TOKEN).await;
    study::create(&app, "locked", true).await;
    study::run(&app, "locked", 1).await;
    check_cookie_over_http(&app, "locked").await;

    let dashboard = format!("{}/studies/locked/dashboard", app.base);
    browser.client.goto(&dashboard).await.unwrap();
    assert!(
        browser
            .has("form#login[method=\"post\"][action=\"/login\"]")
            .await
    );
    assert!(
        browser
            .has("form#login input[type=\"hidden\"][name=\"next\"]")
            .await
    );
    assert_eq!(
        browser.count("figure").await,
        0,
        "nothing shown before login"
    );

    log_in(&browser, "not-the-token").await;
    assert!(
        browser.has("form#login input[name=\"token\"]").await,
        "a wrong token shows the form again"
    );
    assert_eq!(browser.count("figure").await, 0);
    assert!(browser.client.get_all_cookies().await.unwrap().is_empty());

    // The wrong token's 401 is logged; judge the right one on its own.
    browser.console_errors().await;
    log_in(&browser, TOKEN).await;
    assert_eq!(
        browser.client.current_url().await.unwrap().as_str(),
        dashboard,
        "the login leads back to the dashboard"
    );
    browser.assert_clean("the dashboard after login").await;
    let expected = study::expected(&app, "locked", true).await;
    check_dashboard(&browser, &app, "locked", &expected).await;

    let cookies = browser.client.get_all_cookies().await.unwrap();
    assert_eq!(cookies.len(), 1, "{cookies:?}");
    assert_eq!(cookies[0].http_only(), Some(true));
    assert_eq!(format!("{:?}", cookies[0].same_site()), "Some(Strict)");
    let script_sees = browser
        .client
        .execute("return document.cookie;", vec![])
        .await
        .unwrap();
    assert_eq!(script_sees, "", "HttpOnly: scripts cannot read the cookie");

    browser.assert_clean("the last page").await;
    browser.close().await;
    app.stop().await;
}
