//! The HTML of the dashboard: plain server-rendered pages (maud escapes every value), no
//! script, no external resource, so they work offline and behind any proxy.

use maud::{html, Markup, PreEscaped, DOCTYPE};

use super::super::studies::StudyView;
use super::data::Plane;
use crate::engine::Recommendation;
use crate::space::{Param, ParamType};
use crate::store::RecommendationRow;

/// Seconds between the dashboard's own reloads.
const REFRESH_SECONDS: u32 = 15;

const STYLE: &str = "
body { font-family: system-ui, sans-serif; margin: 1.5rem auto; padding: 0 1rem; max-width: 1340px; color: #222; }
h1 { font-size: 1.5rem; margin-bottom: 0.2rem; }
h2 { font-size: 1.1rem; margin-top: 1.6rem; }
table { border-collapse: collapse; margin: 0.4rem 0; }
th, td { padding: 0.25rem 0.7rem; border-bottom: 1px solid #ddd; text-align: left; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
.muted { color: #777; }
.cards { display: flex; flex-wrap: wrap; gap: 1.2rem; }
.card { border: 1px solid #ddd; border-radius: 6px; padding: 0.6rem 1rem; }
figure { margin: 0; border: 1px solid #ddd; border-radius: 6px; padding: 0.4rem; }
figcaption { font-size: 0.9rem; padding: 0.3rem; }
.figures { display: flex; flex-wrap: wrap; gap: 1rem; }
.error { color: #b00020; }
";

fn layout(title: &str, refresh: bool, body: Markup) -> Markup {
    html! {
        (DOCTYPE)
        html lang="en" {
            head {
                meta charset="utf-8";
                @if refresh {
                    meta http-equiv="refresh" content=(REFRESH_SECONDS);
                }
                meta name="viewport" content="width=device-width, initial-scale=1";
                title { (title) " · besd" }
                style { (PreEscaped(STYLE)) }
            }
            body { (body) }
        }
    }
}

/// A number as people read it: four significant digits, no exponent for everyday sizes.
pub(crate) fn num(x: f64) -> String {
    if !x.is_finite() {
        return x.to_string();
    }
    if x == 0.0 {
        return "0".into();
    }
    if (1e-3..1e6).contains(&x.abs()) {
        let digits = (3 - x.abs().log10().floor() as i32).clamp(0, 6) as usize;
        let text = format!("{x:.digits$}");
        if text.contains('.') {
            text.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            text
        }
    } else {
        format!("{x:.3e}")
    }
}

/// θ in the user's values: floats rounded for reading, ints whole, categories by name.
fn theta(space: &[Param], values: &[f64]) -> String {
    let parts: Vec<String> = space
        .iter()
        .zip(values)
        .map(|(p, &v)| value(p, v))
        .collect();
    format!("({})", parts.join(", "))
}

fn value(p: &Param, v: f64) -> String {
    if p.kind == ParamType::Float {
        num(v)
    } else {
        p.value_text(v)
    }
}

fn mean_std(mean: f64, std: Option<f64>) -> String {
    match std {
        Some(s) => format!("{} ± {}", num(mean), num(s)),
        None => num(mean),
    }
}

/// One study on the index page.
pub(crate) struct IndexRow {
    pub(crate) view: StudyView,
    pub(crate) last: Option<RecommendationRow>,
}

pub(crate) fn index(rows: &[IndexRow]) -> Markup {
    layout(
        "studies",
        true,
        html! {
            h1 { "besd studies" }
            p.muted { "Cost-aware multi-fidelity Bayesian optimisation. Each study's page shows \
                       what was tried, what it cost and what the model believes." }
            @if rows.is_empty() {
                p { "No studies yet. Create one with " code { "POST /studies" } "." }
            } @else {
                table id="studies" {
                    thead { tr {
                        th { "study" } th { "strategy" } th { "task" } th { "n" }
                        th { "trials (queued / pending / complete / abandoned / failed / expired)" }
                        th { "cumulative cost" } th { "recommendation θ* (mean ± std at τ_max)" }
                    } }
                    tbody {
                        @for row in rows {
                            @let v = &row.view;
                            @let t = &v.trials;
                            tr data-study=(v.config.name) {
                                td { a href={ "/studies/" (v.config.name) "/dashboard" } { (v.config.name) } }
                                td { (format!("{:?}", v.config.strategy).to_lowercase()) }
                                td { (v.config.task.map_or("—".to_string(), |t| format!("{t:?}").to_lowercase())) }
                                td.num { (v.n_observations) }
                                td { (format!("{} / {} / {} / {} / {} / {}", t.queued, t.pending,
                                              t.complete, t.abandoned, t.failed, t.expired)) }
                                td.num { (num(v.cumulative_cost)) }
                                td {
                                    @match &row.last {
                                        Some(r) => { (theta(&v.config.space, &r.theta)) ": " (mean_std(r.mean, r.std))
                                                     span.muted { " (n = " (r.n) ")" } },
                                        None => span.muted { "none yet" },
                                    }
                                }
                            }
                        }
                    }
                }
            }
            p.muted { a href="/openapi.yaml" { "API (OpenAPI)" } " · " a href="/metrics" { "metrics" } }
        },
    )
}

/// The pictures of one page, as SVG documents.
pub(crate) struct Pictures {
    pub(crate) observations: String,
    pub(crate) path: String,
    pub(crate) posterior: String,
}

pub(crate) fn dashboard(
    view: &StudyView,
    rec: Option<&Recommendation>,
    plane: Plane,
    pictures: &Pictures,
) -> Markup {
    let c = &view.config;
    let name = &c.name;
    let base = format!("/studies/{name}");
    let plane_query = match plane.y {
        Some(y) => format!("?x={}&y={y}", plane.x),
        None => format!("?x={}", plane.x),
    };
    let param = |i: usize| c.space[i].name.as_str();
    html! {
        (layout(name, true, html! {
            p.muted { a href="/" { "all studies" } }
            h1 { (name) }
            p.muted {
                (format!("{:?}", c.strategy).to_lowercase()) " · " (format!("{:?}", c.goal).to_lowercase())
                @if let Some(task) = c.task { " · task " (format!("{task:?}").to_lowercase()) }
                " · created " (view.created_at) " · refreshes every " (REFRESH_SECONDS) " s"
            }
            div.cards {
                div.card id="recommendation" {
                    h2 { "Recommendation at τ_max = " (c.budgets.last().copied().unwrap_or(0)) }
                    @match rec {
                        Some(r) => {
                            table { tbody {
                                @for (i, v) in r.theta.iter().enumerate() {
                                    tr { th { (param(i)) } td.num { (value(&c.space[i], *v)) } }
                                }
                                tr { th { "mean ± std" } td.num { (mean_std(r.mean, r.std)) } }
                                @if let Some(g) = r.best_gain_per_cost {
                                    tr { th { "best gain per cost" } td.num { (num(g)) } }
                                }
                                @if let Some(b) = &r.best_observed {
                                    tr { th { "best observed" } td.num { (num(b.y)) " at " (theta(&c.space, &b.theta)) ", τ = " (b.tau) } }
                                }
                            } }
                        },
                        None => p { "No observations yet: the model has nothing to recommend." },
                    }
                }
                div.card {
                    h2 { "History" }
                    table { tbody {
                        tr { th { "observations n" } td.num id="n" { (view.n_observations) } }
                        tr { th { "cumulative cost" } td.num { (num(view.cumulative_cost)) } }
                        @let t = &view.trials;
                        tr { th { "trials queued / pending / expired" } td.num { (t.queued) " / " (t.pending) " / " (t.expired) } }
                        tr { th { "complete / abandoned / failed" } td.num { (t.complete) " / " (t.abandoned) " / " (t.failed) } }
                    } }
                }
                div.card {
                    h2 { "Cost by budget" }
                    table {
                        thead { tr { th { "τ" } th { "unit cost" } th { "trials" } th { "imports" } th { "cost" } } }
                        tbody {
                            @for b in &view.cost_by_budget {
                                tr { td.num { (b.tau) } td.num { (num(b.unit_cost)) } td.num { (b.completed_trials) }
                                     td.num { (b.imports) } td.num { (num(b.cost)) } }
                            }
                        }
                    }
                }
                div.card {
                    h2 { "Space" }
                    table {
                        thead { tr { th { "parameter" } th { "type" } th { "values" } } }
                        tbody {
                            @for p in &c.space {
                                tr { td { (p.name) } td { (format!("{:?}", p.kind).to_lowercase()) } td.num { (p.domain_text()) } }
                            }
                        }
                    }
                    p.muted { "initial design " (c.initial_design) " · seed " (c.seed) " · lease " (c.lease_seconds) " s"
                              @if c.checkpoints { " · checkpoints" } }
                }
            }
            h2 { "Pictures" }
            div.figures {
                figure id="observations" {
                    (PreEscaped(&pictures.observations))
                    figcaption { "Observations against cumulative cost, by budget, with the recommendation's predicted mean. "
                                 a href={ (base) "/observations.svg" } { "SVG" } }
                }
                figure id="path" {
                    (PreEscaped(&pictures.path))
                    figcaption { "The recommendation's path, light (first) to dark (latest). "
                                 a href={ (base) "/path.svg" (plane_query) } { "SVG" } }
                }
                figure id="posterior" {
                    (PreEscaped(&pictures.posterior))
                    figcaption {
                        "Posterior mean at τ_max over "
                        (param(plane.x)) " and " (plane.y.map_or("the budget τ", param))
                        ", the rest at θ*, with the observations. "
                        a href={ (base) "/posterior.svg" (plane_query) } { "SVG" }
                    }
                }
            }
            @if c.space.len() > 2 {
                form method="get" action={ (base) "/dashboard" } {
                    "Plane: x "
                    select name="x" { @for (i, p) in c.space.iter().enumerate() {
                        option value=(i) selected[i == plane.x] { (p.name) } } }
                    " y "
                    select name="y" { @for (i, p) in c.space.iter().enumerate() {
                        option value=(i) selected[Some(i) == plane.y] { (p.name) } } }
                    " " button type="submit" { "show" }
                }
            }
            p.muted {
                "Data: " a href={ (base) "/observations?format=csv" } { "observations (CSV)" }
                " · " a href={ (base) "/trials" } { "trials" }
                " · " a href={ (base) "/model" } { "model" }
                " · " a href={ "/recommendation?study=" (name) } { "recommendation" }
            }
        }))
    }
}

pub(crate) fn login(next: &str, error: Option<&str>) -> Markup {
    layout(
        "sign in",
        false,
        html! {
            h1 { "besd" }
            p { "This server needs its token. It is kept in an HttpOnly cookie for this browser." }
            @if let Some(e) = error { p.error role="alert" { (e) } }
            form id="login" method="post" action="/login" {
                input type="hidden" name="next" value=(next);
                label { "Token " input name="token" type="password" autocomplete="current-password" autofocus; }
                " " button type="submit" { "sign in" }
            }
        },
    )
}

#[cfg(test)]
mod tests {
    use super::num;

    #[test]
    fn numbers_read_naturally() {
        assert_eq!(num(0.0), "0");
        assert_eq!(num(12.0), "12");
        assert_eq!(num(-0.123456), "-0.1235");
        assert_eq!(num(1234.56), "1235");
        assert_eq!(num(2.5e-7), "2.500e-7");
        assert_eq!(num(3.0e9), "3.000e9");
    }
}
