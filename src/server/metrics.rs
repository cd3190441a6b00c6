//! Prometheus metrics, kept by hand: request counts and latency by route, method and status,
//! the compute time of /suggest, and the observations stored.

use std::collections::BTreeMap;
use std::fmt::Write;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use axum::extract::{MatchedPath, Request, State};
use axum::http::header;
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};

use super::error::AppError;
use super::App;
use crate::store::Sizes;

/// Upper bounds of the latency buckets, in seconds.
const BUCKETS: [f64; 14] = [
    0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0,
];

#[derive(Debug, Clone, Default)]
struct Histogram {
    counts: [u64; BUCKETS.len()],
    count: u64,
    sum: f64,
}

impl Histogram {
    fn record(&mut self, seconds: f64) {
        if let Some(i) = BUCKETS.iter().position(|&b| seconds <= b) {
            self.counts[i] += 1;
        }
        self.count += 1;
        self.sum += seconds;
    }

    fn write(&self, out: &mut String, name: &str, labels: &str) {
        let sep = if labels.is_empty() { "" } else { "," };
        let mut cumulative = 0;
        for (bound, n) in BUCKETS.iter().zip(self.counts) {
            cumulative += n;
            let _ = writeln!(
                out,
                "{name}_bucket{{{labels}{sep}le=\"{bound}\"}} {cumulative}"
            );
        }
        let _ = writeln!(
            out,
            "{name}_bucket{{{labels}{sep}le=\"+Inf\"}} {}",
            self.count
        );
        let braced = if labels.is_empty() {
            String::new()
        } else {
            format!("{{{labels}}}")
        };
        let _ = writeln!(out, "{name}_sum{braced} {}", self.sum);
        let _ = writeln!(out, "{name}_count{braced} {}", self.count);
    }
}

#[derive(Default)]
pub(crate) struct Metrics {
    /// (route, method, status) → latency histogram (its count is the request count).
    requests: Mutex<BTreeMap<(String, String, u16), Histogram>>,
    suggest: Mutex<Histogram>,
}

impl Metrics {
    pub(crate) fn record_suggest(&self, elapsed: Duration) {
        self.suggest
            .lock()
            .expect("metrics poisoned")
            .record(elapsed.as_secs_f64());
    }

    fn render(&self, sizes: &Sizes) -> String {
        let mut out = String::new();
        let requests = self.requests.lock().expect("metrics poisoned").clone();
        out.push_str("# HELP besd_http_requests_total HTTP requests answered.\n");
        out.push_str("# TYPE besd_http_requests_total counter\n");
        for ((route, method, status), h) in &requests {
            let _ = writeln!(
                out,
                "besd_http_requests_total{{route=\"{route}\",method=\"{method}\",status=\"{status}\"}} {}",
                h.count
            );
        }
        out.push_str("# HELP besd_http_request_duration_seconds Time to answer a request.\n");
        out.push_str("# TYPE besd_http_request_duration_seconds histogram\n");
        for ((route, method, status), h) in &requests {
            let labels = format!("route=\"{route}\",method=\"{method}\",status=\"{status}\"");
            h.write(&mut out, "besd_http_request_duration_seconds", &labels);
        }
        out.push_str("# HELP besd_suggest_compute_seconds Engine time of a /suggest call.\n");
        out.push_str("# TYPE besd_suggest_compute_seconds histogram\n");
        let suggest = self.suggest.lock().expect("metrics poisoned").clone();
        suggest.write(&mut out, "besd_suggest_compute_seconds", "");
        out.push_str("# HELP besd_observations_stored Observations in the database.\n");
        out.push_str("# TYPE besd_observations_stored gauge\n");
        let observations: i64 = sizes.studies.iter().map(|s| s.observations).sum();
        let _ = writeln!(out, "besd_observations_stored {observations}");
        out.push_str("# HELP besd_database_bytes The database file's size (its pages).\n");
        out.push_str("# TYPE besd_database_bytes gauge\n");
        let _ = writeln!(out, "besd_database_bytes {}", sizes.database_bytes);
        out.push_str("# HELP besd_study_rows Rows a study holds, by table.\n");
        out.push_str("# TYPE besd_study_rows gauge\n");
        for s in &sizes.studies {
            for (table, n) in [
                ("trials", s.trials),
                ("observations", s.observations),
                ("fits", s.fits),
                ("recommendations", s.recommendations),
            ] {
                // Study names are [A-Za-z0-9._-]: nothing to escape in a label.
                let _ = writeln!(
                    out,
                    "besd_study_rows{{study=\"{}\",table=\"{table}\"}} {n}",
                    s.study
                );
            }
        }
        out
    }
}

/// Times every request; the route is the matched template, so ids do not explode the labels.
pub(crate) async fn track(State(app): State<App>, request: Request, next: Next) -> Response {
    let route = request
        .extensions()
        .get::<MatchedPath>()
        .map_or("unmatched", |p| p.as_str())
        .to_string();
    let method = request.method().to_string();
    let start = Instant::now();
    let response = next.run(request).await;
    let elapsed = start.elapsed().as_secs_f64();
    app.metrics
        .requests
        .lock()
        .expect("metrics poisoned")
        .entry((route, method, response.status().as_u16()))
        .or_default()
        .record(elapsed);
    response
}

#[utoipa::path(get, path = "/metrics", tag = "service",
    responses(
        (status = 200, description = "Prometheus text exposition", content_type = "text/plain", body = String),
        (status = 401, description = "missing or wrong bearer token", body = super::error::ErrorBody),
        (status = 503, description = "storage unavailable", body = super::error::ErrorBody),
    ),
    security((), ("bearer" = [])))]
pub(crate) async fn metrics(State(app): State<App>) -> Result<Response, AppError> {
    let sizes = app.service.sizes().await?;
    let body = app.metrics.render(&sizes);
    Ok((
        [(
            header::CONTENT_TYPE,
            "text/plain; version=0.0.4; charset=utf-8",
        )],
        body,
    )
        .into_response())
}
