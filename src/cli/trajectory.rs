//! `flatflow trajectory ...`.

use anyhow::Result;
use clap::{Args, Subcommand};
use flatflow_runtime::setup::{check_trajectory, CheckChoice};
use std::path::PathBuf;

/// Trajectory tools.
#[derive(Debug, Clone, Subcommand)]
pub enum TrajectoryCommand {
    /// What the inverse map demands along a trajectory, against the vehicle limits.
    Check(CheckArgs),
}

/// `flatflow trajectory check`.
#[derive(Debug, Clone, Args)]
pub struct CheckArgs {
    /// Test trajectory number, name in config/trajectories, or file.
    pub trajectory: String,
    /// Vehicle file (for the limits).
    #[arg(long, value_name = "FILE")]
    pub vehicle: Option<PathBuf>,
    /// Model file (for the time constants of the inverse map).
    #[arg(long, value_name = "FILE")]
    pub model: Option<PathBuf>,
    /// Sampling step, s.
    #[arg(long, default_value_t = 0.01)]
    pub dt: f64,
    /// Also find the slowest-down time scale that makes it feasible at this fraction of the limits.
    #[arg(long, value_name = "MARGIN")]
    pub fit: Option<f64>,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// Runs the subcommand.
pub fn main(c: TrajectoryCommand) -> Result<()> {
    match c {
        TrajectoryCommand::Check(a) => check_main(a),
    }
}

fn check_main(a: CheckArgs) -> Result<()> {
    let c = check_trajectory(&CheckChoice {
        trajectory: a.trajectory,
        vehicle: a.vehicle,
        model: a.model,
        dt: a.dt,
        fit: a.fit,
    })?;
    match a.json {
        true => println!("{}", serde_json::to_string_pretty(&c.json())?),
        false => print!("{}", c.text(a.fit.unwrap_or(1.0))),
    }
    Ok(())
}
