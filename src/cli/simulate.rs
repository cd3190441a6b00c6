//! `besd simulate`: score one design on one environment of a simulated task (docs/commands.md).

use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::Serialize;

use super::CliError;
use crate::rl::{score, Checkpoint, Env, Task};

#[derive(Debug, clap::Args)]
pub(crate) struct Args {
    /// Task family: gw10, gw20, key or mc.
    #[arg(long)]
    env: String,
    /// Subgoals, comma-separated (row1,col1,row2,col2 on the grids; x1,x2 on mc); none runs
    /// the plain agent.
    #[arg(long, allow_hyphen_values = true)]
    theta: Option<String>,
    /// Training interactions (default: the task's τ_max). Every task budget below it is
    /// reported as a checkpoint on the way.
    #[arg(long, allow_hyphen_values = true)]
    tau: Option<i64>,
    /// Replications (default: the task's r).
    #[arg(long, allow_hyphen_values = true)]
    reps: Option<i64>,
    /// Seed of the environment draw and of every replication.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Pin the grid map index (otherwise drawn from the task's distribution).
    #[arg(long, allow_hyphen_values = true)]
    map: Option<i64>,
    /// Pin the grid wind probability in [0, 1] (otherwise drawn).
    #[arg(long, allow_hyphen_values = true)]
    wind: Option<f64>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct Report<'a> {
    env: &'a str,
    theta: Option<&'a [f64]>,
    xi: Env,
    seed: u64,
    tau: u64,
    reps: usize,
    y: f64,
    y_var: f64,
    steps_mean: f64,
    checkpoints: &'a [Checkpoint],
}

pub(crate) fn run(args: Args) -> Result<(), CliError> {
    let usage = |e: crate::rl::RlError| CliError::usage(e.to_string());
    let task: Task = args.env.parse().map_err(usage)?;
    let theta = args.theta.as_deref().map(parse_theta).transpose()?;
    let tau = match args.tau {
        None => task.tau_max(),
        Some(t) if t > 0 => t as u64,
        Some(t) => return Err(CliError::usage(format!("--tau must be positive, got {t}"))),
    };
    let reps = match args.reps {
        None => task.replications(),
        Some(r) if r > 0 => r as usize,
        Some(r) => {
            return Err(CliError::usage(format!(
                "--reps must be at least 1, got {r}"
            )))
        }
    };
    let xi = environment(task, args.seed, args.map, args.wind)?;
    let mut budgets: Vec<u64> = task
        .budgets()
        .iter()
        .copied()
        .filter(|&b| b < tau)
        .collect();
    budgets.push(tau);
    let checkpoints =
        score(task, &xi, theta.as_deref(), &budgets, reps, args.seed).map_err(usage)?;
    let last = checkpoints.last().expect("at least one budget");
    if args.json {
        let report = Report {
            env: task.name(),
            theta: theta.as_deref(),
            xi,
            seed: args.seed,
            tau,
            reps,
            y: last.y,
            y_var: last.y_var,
            steps_mean: last.steps_mean,
            checkpoints: &checkpoints,
        };
        let text = serde_json::to_string(&report).map_err(anyhow::Error::from)?;
        println!("{text}");
    } else {
        println!(
            "task {task}, environment {xi:?}, seed {}, {reps} replications",
            args.seed
        );
        match &theta {
            Some(t) => println!("subgoals {t:?}"),
            None => println!("plain agent (no subgoals)"),
        }
        println!(
            "{:>8} {:>12} {:>12} {:>12}",
            "tau", "y", "y_var", "steps_mean"
        );
        for c in &checkpoints {
            println!(
                "{:>8} {:>12.6} {:>12.6} {:>12.3}",
                c.tau, c.y, c.y_var, c.steps_mean
            );
        }
    }
    Ok(())
}

fn parse_theta(text: &str) -> Result<Vec<f64>, CliError> {
    text.split(',')
        .map(|part| {
            part.trim()
                .parse::<f64>()
                .map_err(|_| CliError::usage(format!("--theta: {part:?} is not a number")))
        })
        .collect()
}

/// ξ: drawn from the task's distribution with the seed, with --map/--wind pinning its parts.
fn environment(
    task: Task,
    seed: u64,
    map: Option<i64>,
    wind: Option<f64>,
) -> Result<Env, CliError> {
    let usage = |e: crate::rl::RlError| CliError::usage(e.to_string());
    let drawn = task.sample_env(&mut Xoshiro256PlusPlus::seed_from_u64(seed));
    match drawn {
        Env::MountainCar { .. } if map.is_some() || wind.is_some() => Err(CliError::usage(
            "--map and --wind pin grid environments; mc has neither",
        )),
        Env::MountainCar { .. } => Ok(drawn),
        Env::Grid {
            map: drawn_map,
            wind: drawn_wind,
        } => {
            let map = match map {
                None => drawn_map,
                Some(m) if m >= 0 => m as usize,
                Some(m) => {
                    return Err(CliError::usage(format!(
                        "--map {m}: {task} has maps 0..{}",
                        task.map_count()
                    )))
                }
            };
            task.grid_env(map, wind.unwrap_or(drawn_wind))
                .map_err(usage)
        }
    }
}
