//! Debian's chromium, headless, behind its chromedriver on a free port, driven by fantoccini
//! over plain HTTP (no TLS stack: chromedriver listens on loopback).

use std::io::Write;
use std::net::TcpListener;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use fantoccini::wd::WebDriverCompatibleCommand;
use fantoccini::{Client, ClientBuilder, Locator};
use hyper_util::client::legacy::connect::HttpConnector;
use serde_json::{json, Value};
use tempfile::TempDir;

/// `BESD_BROWSER_TEST=require` turns a missing chromedriver from a skip into a failure (CI).
const REQUIRE: &str = "BESD_BROWSER_TEST";

/// Quiet on a closed network: no background fetches, updates, sync or QUIC probes.
const CHROMIUM_FLAGS: &[&str] = &[
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--window-size=1280,1000",
];

/// How long the browser may take after a load to make its own requests (the favicon).
const SETTLE: Duration = Duration::from_millis(300);

/// A picture as laid out on screen: its points, how many of them fall outside it, and its
/// text (axis labels, titles), which a bare list of dots would lack.
#[derive(Debug)]
pub struct Picture {
    pub circles: usize,
    pub outside: usize,
    pub labels: usize,
}

const PICTURE: &str = "
    const svg = document.querySelector(arguments[0]);
    if (!svg) return null;
    const box = svg.getBoundingClientRect();
    const circles = [...svg.querySelectorAll('circle')];
    const outside = circles.filter(c => {
        const r = c.getBoundingClientRect();
        const x = r.left + r.width / 2, y = r.top + r.height / 2;
        return x < box.left || x > box.right || y < box.top || y > box.bottom;
    });
    return {circles: circles.length, outside: outside.length,
            labels: [...svg.querySelectorAll('text')].filter(t => t.textContent.trim()).length};
";

/// One browser session with its own chromedriver and an empty profile.
pub struct Browser {
    pub client: Client,
    driver: Driver,
    _profile: TempDir,
}

/// The chromedriver process group: killed on drop, so a failing test leaves no chromium behind.
struct Driver(Child);

impl Drop for Driver {
    fn drop(&mut self) {
        let group = format!("-{}", self.0.id());
        let _ = Command::new("kill")
            .args(["-KILL", "--", &group])
            .stderr(Stdio::null())
            .status();
        let _ = self.0.wait();
    }
}

/// A console message as chromedriver reports it.
#[derive(Debug, Clone)]
pub struct LogEntry {
    pub level: String,
    pub message: String,
}

/// A POST to one of chromedriver's own session endpoints, which fantoccini has no call for:
/// `se/log` (the browser console since the last read, from before any script of the page
/// ran, network failures included) and `goog/cdp/execute` (a Chrome DevTools command).
#[derive(Debug)]
struct SessionPost {
    endpoint: &'static str,
    body: Value,
}

impl WebDriverCompatibleCommand for SessionPost {
    fn endpoint(
        &self,
        base_url: &url::Url,
        session_id: Option<&str>,
    ) -> Result<url::Url, url::ParseError> {
        base_url.join(&format!(
            "session/{}/{}",
            session_id.unwrap_or_default(),
            self.endpoint
        ))
    }

    fn method_and_body(&self, _: &url::Url) -> (http::Method, Option<String>) {
        (http::Method::POST, Some(self.body.to_string()))
    }
}

fn on_path(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|dir| dir.join(name))
        .find(|p| p.is_file())
}

fn free_port() -> u16 {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    listener.local_addr().unwrap().port()
}

/// Starts a browser, or `None` (after a loud message) when chromedriver is not installed and
/// the run does not require it.
pub async fn open() -> Option<Browser> {
    let (Some(chromedriver), Some(chromium)) = (on_path("chromedriver"), on_path("chromium"))
    else {
        let required = std::env::var(REQUIRE).is_ok_and(|v| v == "require");
        assert!(
            !required,
            "{REQUIRE}=require but chromedriver or chromium is not on PATH \
             (apt-get install chromium chromium-driver)"
        );
        // Straight to stderr: the test harness would swallow eprintln! of a passing test.
        let _ = writeln!(
            std::io::stderr(),
            "\n*** SKIPPED: browser test needs chromium and chromedriver on PATH \
             (apt-get install chromium chromium-driver); set {REQUIRE}=require to fail instead ***\n"
        );
        return None;
    };
    Some(start(&chromedriver, &chromium).await)
}

async fn start(chromedriver: &Path, chromium: &Path) -> Browser {
    let port = free_port();
    let child = Command::new(chromedriver)
        .arg(format!("--port={port}"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .process_group(0)
        .spawn()
        .expect("chromedriver starts");
    let driver = Driver(child);
    let url = format!("http://127.0.0.1:{port}");
    wait_ready(&url).await;

    let profile = TempDir::new().unwrap();
    let mut args: Vec<String> = CHROMIUM_FLAGS.iter().map(|s| s.to_string()).collect();
    args.push(format!("--user-data-dir={}", profile.path().display()));
    let capabilities = json!({
        "browserName": "chrome",
        "goog:chromeOptions": {"binary": chromium, "args": args},
        "goog:loggingPrefs": {"browser": "ALL"},
    });
    let Value::Object(capabilities) = capabilities else {
        unreachable!()
    };
    let client = ClientBuilder::new(HttpConnector::new())
        .capabilities(capabilities)
        .connect(&url)
        .await
        .expect("chromedriver opens a chromium session");
    Browser {
        client,
        driver,
        _profile: profile,
    }
}

async fn wait_ready(url: &str) {
    let deadline = Instant::now() + Duration::from_secs(20);
    let status = format!("{url}/status");
    loop {
        if let Ok(r) = reqwest::get(&status).await {
            if r.status().is_success() {
                return;
            }
        }
        assert!(Instant::now() < deadline, "chromedriver did not start");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

impl Browser {
    /// Ends the session (chromium quits), then chromedriver.
    pub async fn close(self) {
        let Browser {
            client,
            driver,
            _profile,
        } = self;
        client.close().await.expect("the session ends");
        drop(driver);
    }

    /// The console messages since the last read.
    async fn console(&self) -> Vec<LogEntry> {
        let entries = self
            .client
            .issue_cmd(SessionPost {
                endpoint: "se/log",
                body: json!({"type": "browser"}),
            })
            .await
            .expect("chromedriver answers the log command");
        entries
            .as_array()
            .expect("the log is a list")
            .iter()
            .map(|e| LogEntry {
                level: e["level"].as_str().unwrap_or_default().to_string(),
                message: e["message"].as_str().unwrap_or_default().to_string(),
            })
            .collect()
    }

    /// The console's errors (chromedriver's SEVERE level) since the last read, after letting
    /// late requests settle.
    pub async fn console_errors(&self) -> Vec<LogEntry> {
        tokio::time::sleep(SETTLE).await;
        let mut errors = self.console().await;
        errors.retain(|e| e.level == "SEVERE");
        errors
    }

    /// Loads `url` and asserts that the console has no error since the last read (earlier
    /// pages' late ones included, such as the favicon fetched after the load).
    pub async fn visit_cleanly(&self, url: &str) {
        self.client.goto(url).await.expect("the page loads");
        self.assert_clean(url).await;
    }

    pub async fn assert_clean(&self, context: &str) {
        let errors = self.console_errors().await;
        assert!(errors.is_empty(), "console errors on {context}: {errors:?}");
    }

    /// The number of elements that match a CSS selector, counted by the page's own DOM.
    pub async fn count(&self, selector: &str) -> usize {
        let n = self
            .client
            .execute(
                "return document.querySelectorAll(arguments[0]).length;",
                vec![json!(selector)],
            )
            .await
            .expect("the script runs");
        n.as_u64().expect("a count") as usize
    }

    async fn cdp(&self, cmd: &'static str, params: Value) {
        self.client
            .issue_cmd(SessionPost {
                endpoint: "goog/cdp/execute",
                body: json!({"cmd": cmd, "params": params}),
            })
            .await
            .unwrap_or_else(|e| panic!("{cmd}: {e}"));
    }

    /// What the browser drew for the `svg` that `selector` finds (its first).
    pub async fn picture(&self, selector: &str) -> Picture {
        let found = self
            .client
            .execute(PICTURE, vec![json!(selector)])
            .await
            .expect("the script runs");
        assert!(!found.is_null(), "no picture at {selector}");
        let n = |k: &str| found[k].as_u64().expect("a count") as usize;
        Picture {
            circles: n("circles"),
            outside: n("outside"),
            labels: n("labels"),
        }
    }

    pub async fn has(&self, selector: &str) -> bool {
        self.client.find(Locator::Css(selector)).await.is_ok()
    }

    /// A PNG of the whole page (the viewport stretched to its height), written to each path.
    pub async fn screenshot(&self, paths: &[PathBuf]) {
        let height = self
            .client
            .execute("return document.documentElement.scrollHeight;", vec![])
            .await
            .expect("the script runs");
        let height = height.as_u64().unwrap_or(1700).clamp(600, 8000);
        let metrics =
            json!({"width": 1280, "height": height, "deviceScaleFactor": 1, "mobile": false});
        self.cdp("Emulation.setDeviceMetricsOverride", metrics)
            .await;
        let png = self.client.screenshot().await.expect("a screenshot");
        self.cdp("Emulation.clearDeviceMetricsOverride", json!({}))
            .await;
        assert!(png.starts_with(b"\x89PNG"), "the screenshot is a PNG");
        for path in paths {
            if let Some(dir) = path.parent() {
                std::fs::create_dir_all(dir).unwrap();
            }
            std::fs::write(path, &png).unwrap();
        }
    }
}
