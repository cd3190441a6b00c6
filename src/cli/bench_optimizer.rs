//! `besd bench-optimizer`: the engine on multi-fidelity test problems, every arm over seeds,
//! regret at 25/50/75/100 % of a cost budget (docs/benchmarks.md).

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

use super::CliError;
use crate::bench::{self, report, Arm, Config, Problem};

#[derive(Debug, clap::Args)]
pub(crate) struct Args {
    /// Comma-separated problems among branin, hartmann6, borehole, demo, gw10, gw20, mixed (a
    /// category, an int, a log-scale float and a float; not in the default set).
    #[arg(long, default_value = "branin,hartmann6,borehole,demo,gw10,gw20")]
    problems: String,
    /// Comma-separated strategies among besd, ei, lcb, hyperband, random.
    #[arg(long, default_value = "besd,ei,lcb,hyperband,random")]
    strategies: String,
    /// Comma-separated fidelity kernels among linear, power, quadratic, shared, auto: every
    /// strategy runs with each (arms strategy/kernel) [default: a new study's, arms named by
    /// the strategy alone].
    #[arg(long)]
    fidelity_kernels: Option<String>,
    /// Runs (seeds 0..N) per problem and arm.
    #[arg(long, default_value_t = 5)]
    seeds: u64,
    /// Cost budget of one run: one number for every problem, or problem=cost pairs
    /// (branin=3000,gw10=600000); a problem not named keeps its default.
    #[arg(long)]
    cost_budget: Option<String>,
    /// Standard deviation of the Gaussian noise added to y on branin, hartmann6 and borehole.
    #[arg(long, default_value_t = 0.05)]
    noise: f64,
    /// Runs in parallel [default: the available cores].
    #[arg(long)]
    jobs: Option<usize>,
    /// Directory for regret.csv and summary.csv.
    #[arg(long, default_value = "bench-optimizer")]
    out: PathBuf,
}

fn parse_list<T>(
    option: &str,
    text: &str,
    parse: impl Fn(&str) -> Result<T, String>,
) -> Result<Vec<T>, CliError>
where
    T: PartialEq,
{
    let mut out = Vec::new();
    for part in text.split(',').map(str::trim) {
        let v = parse(part).map_err(|e| CliError::usage(format!("{option}: {e}")))?;
        if !out.contains(&v) {
            out.push(v);
        }
    }
    Ok(out)
}

fn parse_cost(text: &str) -> Result<f64, CliError> {
    match text.trim().parse::<f64>() {
        Ok(c) if c.is_finite() && c > 0.0 => Ok(c),
        _ => Err(CliError::usage(format!(
            "--cost-budget: {text:?} is not a positive number"
        ))),
    }
}

fn parse_budgets(text: &str, problems: &[Problem]) -> Result<BTreeMap<Problem, f64>, CliError> {
    if !text.contains('=') {
        let c = parse_cost(text)?;
        return Ok(problems.iter().map(|&p| (p, c)).collect());
    }
    let mut budgets = BTreeMap::new();
    for pair in text.split(',') {
        let (name, cost) = pair.split_once('=').ok_or_else(|| {
            CliError::usage(format!("--cost-budget: {pair:?} is not problem=cost"))
        })?;
        let p: Problem = name
            .trim()
            .parse()
            .map_err(|e: String| CliError::usage(format!("--cost-budget: {e}")))?;
        budgets.insert(p, parse_cost(cost)?);
    }
    Ok(budgets)
}

pub(crate) fn run(args: Args) -> Result<(), CliError> {
    let problems = parse_list("--problems", &args.problems, |s| s.parse::<Problem>())?;
    let strategies = parse_list("--strategies", &args.strategies, bench::parse_strategy)?;
    let kernels = match &args.fidelity_kernels {
        Some(text) => parse_list("--fidelity-kernels", text, bench::parse_kernel)?
            .into_iter()
            .map(Some)
            .collect(),
        None => vec![None],
    };
    if args.seeds == 0 {
        return Err(CliError::usage("--seeds must be at least 1"));
    }
    if !(args.noise.is_finite() && args.noise >= 0.0) {
        return Err(CliError::usage(format!(
            "--noise must be a non-negative number, got {}",
            args.noise
        )));
    }
    let budgets = match &args.cost_budget {
        Some(text) => parse_budgets(text, &problems)?,
        None => BTreeMap::new(),
    };
    let jobs = match args.jobs {
        Some(0) => return Err(CliError::usage("--jobs must be at least 1")),
        Some(j) => j,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let config = Config {
        problems,
        arms: strategies
            .iter()
            .flat_map(|&strategy| {
                kernels.iter().map(move |&fidelity_kernel| Arm {
                    strategy,
                    fidelity_kernel,
                })
            })
            .collect(),
        seeds: args.seeds,
        budgets,
        noise: args.noise,
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .map_err(anyhow::Error::from)?;
    let start = Instant::now();
    let results = pool
        .install(|| bench::run(&config, |r| println!("{}", report::table(r))))
        .map_err(anyhow::Error::from)?;
    let files = report::write(&args.out, &results)
        .map_err(|e| anyhow::anyhow!("writing {}: {e}", args.out.display()))?;
    for r in &results {
        println!("wall time {}: {:.1} s", r.problem, r.wall.as_secs_f64());
    }
    println!(
        "total {:.1} s on {jobs} threads; wrote {}",
        start.elapsed().as_secs_f64(),
        files
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(())
}
