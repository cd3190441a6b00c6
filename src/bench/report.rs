//! The bench's outputs: the summary (mean regret ± standard error over seeds at each fraction
//! of the budget, and the share of the cost the initial design spent), as a text table and as
//! `regret.csv` / `summary.csv`, and every trial's regret as `trace.csv`. No field holds a comma, so no quoting is needed; numbers are
//! in Rust's shortest round-trip form, so equal runs write equal files.

use std::fmt::Write as _;
use std::path::Path;

use super::{ProblemResult, FRACTIONS};
use crate::engine::Phase;

pub const REGRET_HEADER: &str = "problem,arm,seed,fraction,cost,regret";
pub const TRACE_HEADER: &str = "problem,arm,seed,trial,tau,phase,cost,regret";
pub const SUMMARY_HEADER: &str =
    "problem,arm,fraction,cost,seeds,regret_mean,regret_se,initial_cost_share";

/// One arm on one problem at one fraction, over seeds.
#[derive(Debug, Clone, PartialEq)]
pub struct SummaryRow {
    pub problem: String,
    pub arm: String,
    pub fraction: f64,
    pub cost: f64,
    /// Seeds with a recommendation at this fraction.
    pub seeds: usize,
    pub regret_mean: f64,
    /// Sample standard deviation / √seeds (0 with one seed).
    pub regret_se: f64,
    /// Mean over seeds of (cost of the initial design) / budget.
    pub initial_cost_share: f64,
}

/// Arms in the order they were asked for, fractions in order.
pub fn summarise(result: &ProblemResult) -> Vec<SummaryRow> {
    let mut arms: Vec<String> = Vec::new();
    for r in &result.runs {
        if !arms.contains(&r.arm.name()) {
            arms.push(r.arm.name());
        }
    }
    let mut rows = Vec::new();
    for arm in &arms {
        let runs: Vec<_> = result
            .runs
            .iter()
            .filter(|r| &r.arm.name() == arm)
            .collect();
        let share = runs.iter().map(|r| r.initial_cost / r.budget).sum::<f64>() / runs.len() as f64;
        for &fraction in &FRACTIONS {
            let values: Vec<f64> = result
                .regrets
                .iter()
                .filter(|g| &g.arm == arm && g.fraction == fraction && !g.regret.is_nan())
                .map(|g| g.regret)
                .collect();
            let (mean, se) = mean_se(&values);
            rows.push(SummaryRow {
                problem: result.problem.to_string(),
                arm: arm.clone(),
                fraction,
                cost: fraction * result.budget,
                seeds: values.len(),
                regret_mean: mean,
                regret_se: se,
                initial_cost_share: share,
            });
        }
    }
    rows
}

/// Mean and standard error; NaN for no values, a standard error of 0 for one.
pub fn mean_se(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    if values.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let mean = values.iter().sum::<f64>() / n;
    if values.len() == 1 {
        return (mean, 0.0);
    }
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

/// One problem's table: a line per arm with mean ± se at each fraction and the initial share.
pub fn table(result: &ProblemResult) -> String {
    let rows = summarise(result);
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{} (cost budget {}, {} runs, wall {:.1} s): regret of the recommendation, mean ± se over seeds",
        result.problem,
        result.budget,
        result.runs.len(),
        result.wall.as_secs_f64()
    );
    let _ = write!(s, "  {:<12}", "arm");
    for f in FRACTIONS {
        let _ = write!(s, " {:>22}", format!("{:.0} %", 100.0 * f));
    }
    let _ = writeln!(s, " {:>9}", "initial");
    for chunk in rows.chunks(FRACTIONS.len()) {
        let _ = write!(s, "  {:<12}", chunk[0].arm);
        for r in chunk {
            let _ = write!(
                s,
                " {:>22}",
                format!("{:.4} ± {:.4}", r.regret_mean, r.regret_se)
            );
        }
        let _ = writeln!(s, " {:>8.1}%", 100.0 * chunk[0].initial_cost_share);
    }
    if let Some(line) = besd_against_the_rest(&rows) {
        let _ = writeln!(s, "  {line}");
    }
    s
}

/// Issue 13's target in one line: at each fraction, whether BESD's mean regret is no worse
/// than every other arm's, and if not, the best arm there.
fn besd_against_the_rest(rows: &[SummaryRow]) -> Option<String> {
    let mut parts = Vec::new();
    for &fraction in &FRACTIONS {
        let at: Vec<&SummaryRow> = rows.iter().filter(|r| r.fraction == fraction).collect();
        let besd = at.iter().find(|r| r.arm == "besd")?;
        let best_other = at
            .iter()
            .filter(|r| r.arm != "besd")
            .min_by(|a, b| a.regret_mean.total_cmp(&b.regret_mean))?;
        parts.push(if besd.regret_mean <= best_other.regret_mean {
            format!("{:.0} % yes", 100.0 * fraction)
        } else {
            format!(
                "{:.0} % no ({} {:.4})",
                100.0 * fraction,
                best_other.arm,
                best_other.regret_mean
            )
        });
    }
    Some(format!(
        "besd no worse than every other arm: {}",
        parts.join(", ")
    ))
}

pub fn regret_csv(results: &[ProblemResult]) -> String {
    let mut s = format!("{REGRET_HEADER}\n");
    for result in results {
        for g in &result.regrets {
            let _ = writeln!(
                s,
                "{},{},{},{},{},{}",
                g.problem, g.arm, g.seed, g.fraction, g.cost, g.regret
            );
        }
    }
    s
}

/// Every trial of every run with the regret of the recommendation after it.
pub fn trace_csv(results: &[ProblemResult]) -> String {
    let mut s = format!("{TRACE_HEADER}\n");
    for result in results {
        for run in &result.runs {
            for r in &run.records {
                let phase = match r.phase {
                    Phase::Initial => "initial",
                    Phase::Model => "model",
                };
                let _ = writeln!(
                    s,
                    "{},{},{},{},{},{phase},{},{}",
                    run.problem,
                    run.arm.name(),
                    run.seed,
                    r.trial,
                    r.tau,
                    r.cost,
                    r.regret
                );
            }
        }
    }
    s
}

pub fn summary_csv(results: &[ProblemResult]) -> String {
    let mut s = format!("{SUMMARY_HEADER}\n");
    for result in results {
        for r in summarise(result) {
            let _ = writeln!(
                s,
                "{},{},{},{},{},{},{},{}",
                r.problem,
                r.arm,
                r.fraction,
                r.cost,
                r.seeds,
                r.regret_mean,
                r.regret_se,
                r.initial_cost_share
            );
        }
    }
    s
}

/// Writes `regret.csv`, `summary.csv` and `trace.csv` into `dir` (created if needed); returns their paths.
pub fn write(dir: &Path, results: &[ProblemResult]) -> std::io::Result<Vec<std::path::PathBuf>> {
    std::fs::create_dir_all(dir)?;
    let files = [
        ("regret.csv", regret_csv(results)),
        ("summary.csv", summary_csv(results)),
        ("trace.csv", trace_csv(results)),
    ];
    let mut paths = Vec::new();
    for (name, text) in files {
        let path = dir.join(name);
        std::fs::write(&path, text)?;
        paths.push(path);
    }
    Ok(paths)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_and_standard_error_by_hand() {
        // Values 1, 2, 3, 6: mean 3, sample variance (4 + 1 + 0 + 9)/3 = 14/3, se √(14/12).
        let (m, se) = mean_se(&[1.0, 2.0, 3.0, 6.0]);
        assert!((m - 3.0).abs() < 1e-15);
        assert!((se - (14.0f64 / 12.0).sqrt()).abs() < 1e-15);
        assert_eq!(mean_se(&[2.5]), (2.5, 0.0));
        assert!(mean_se(&[]).0.is_nan());
    }
}
