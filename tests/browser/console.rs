use crate::driver;
use crate::helpers::spawn_app;

/// The console check sees what the page does before any script of ours runs: a page that
/// answers 404 is logged as an error, so a clean result elsewhere means something.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_failed_load_is_caught_as_a_console_error() {
    let Some(browser) = driver::open().await else {
        return;
    };
    let app = spawn_app().await;
    browser
        .client
        .goto(&format!("{}/no/such/page", app.base))
        .await
        .unwrap();
    let errors = browser.console_errors().await;
    assert!(
        errors
            .iter()
            .any(|e| e.message.contains("Failed to load resource") && e.message.contains("404")),
        "{errors:?}"
    );
    browser.close().await;
    app.stop().await;
}
