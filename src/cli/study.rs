//! `flatflow study FILE`: the experiment grid repeated under several conditions (wind, other
//! vehicles), one report per condition and a summary table.

use super::experiment::Method;
use super::run::FlightArgs;
use super::service::TransportArg;
use super::Bar;
use anyhow::Result;
use clap::{Args, ValueEnum};
use flatflow_runtime::grid;
use flatflow_runtime::study::{Study, StudyFile};
use std::path::PathBuf;

/// `flatflow study` options.
#[derive(Debug, Clone, Args)]
pub struct StudyArgs {
    /// Study file (TOML: methods, trajectories, trials, conditions).
    #[arg(default_value = "config/studies/robustness.toml")]
    pub file: PathBuf,
    /// Where the bags go (one directory per condition).
    #[arg(long, default_value = "bags/study")]
    pub bags: PathBuf,
    /// Where the reports go (one directory per condition, summary.md on top).
    #[arg(long, default_value = "docs/results/robustness")]
    pub out: PathBuf,
    /// Only these conditions (names), comma-separated.
    #[arg(long, value_delimiter = ',')]
    pub only: Vec<String>,
    /// Trials per cell [default: the file's].
    #[arg(long)]
    pub trials: Option<u64>,
    /// Also draw the x-y path plots of every condition (large SVGs; off by default).
    #[arg(long)]
    pub xy_plots: bool,
    /// Transport (the bags are identical on all three; inproc is the fastest).
    #[arg(long, value_enum, default_value_t = TransportArg::Inproc)]
    pub transport: TransportArg,
    #[command(flatten)]
    pub flight: FlightArgs,
}

fn methods(names: &[String]) -> Result<Vec<grid::Method>> {
    names
        .iter()
        .map(|n| Method::from_str(n, true).map_err(|e| anyhow::anyhow!("method {n:?}: {e}")))
        .map(|m| m.map(grid::Method::from))
        .collect()
}

/// Runs every condition, then writes the summary.
pub fn main(a: StudyArgs) -> Result<()> {
    let file = StudyFile::load(&a.file)?;
    let methods = methods(&file.methods)?;
    let conditions = file.chosen(&a.only, &a.file)?;
    let trials = a.trials.unwrap_or(file.trials);
    let study = Study {
        cells: grid::cells(&methods, &file.trajectories, trials, &file.extra_models),
        file: &file,
        base: a.flight.choice(),
        how: a.flight.flying(a.transport)?,
        bags: a.bags.clone(),
        out: a.out.clone(),
        xy_plots: a.xy_plots,
    };
    let mut done = Vec::new();
    for c in conditions {
        println!("condition {}: {}", c.name, c.note);
        let (runs, report) = study.fly(c, &mut Bar::new("runs"))?;
        println!("report: {}", report.display());
        done.push(runs);
    }
    let path = study.summary(&done, &format!("flatflow study {}", a.file.display()))?;
    println!("summary: {}", path.display());
    Ok(())
}
