//! `flatflow seeds`: the training-seed study. Collects the data set if missing,
//! trains K models per architecture, flies every method on the test and unseen trajectories,
//! and hands the flights to `flatflow_seedstudy` for the intervals, tests, report and plots.

use super::run::FlightArgs;
use anyhow::Result;
use clap::Args;
use flatflow_runtime::lab::{rewrite_report, SeedStudy};
use flatflow_runtime::seeds::{SeedsRun, DEFAULT_TEST, DEFAULT_UNSEEN};
use flatflow_seedstudy::Plan;
use std::path::PathBuf;

/// `flatflow seeds` options.
#[derive(Debug, Clone, Args)]
pub struct SeedsArgs {
    /// Training runs (seeds 1..=K) per architecture.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..))]
    pub k: u64,
    /// Flight seeds (1..=N) per model and trajectory, the same for every method.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u64).range(1..))]
    pub flight_seeds: u64,
    /// The paper's test trajectories.
    #[arg(long, value_delimiter = ',', default_value = DEFAULT_TEST)]
    pub test: Vec<String>,
    /// The generalization set (no model is trained or tuned on it).
    #[arg(long, value_delimiter = ',', default_value = DEFAULT_UNSEEN)]
    pub unseen: Vec<String>,
    /// Data set (`flatflow collect`'s default output; collected first when missing).
    #[arg(long, value_name = "FILE", default_value = "bags/train/dataset.csv")]
    pub data: PathBuf,
    /// Training epochs (the paper: 60; fewer only to try the study out quickly).
    #[arg(long, default_value_t = 60)]
    pub epochs: usize,
    /// Seed of the validation split every model shares.
    #[arg(long, default_value_t = 1)]
    pub split_seed: u64,
    /// Where the models (models/seed-NN/) and flights go.
    #[arg(long, value_name = "DIR", default_value = "bags/seeds")]
    pub work: PathBuf,
    /// Where study.json, analysis.json, README.md and the plots go.
    #[arg(long, value_name = "DIR", default_value = "docs/results/seeds")]
    pub out: PathBuf,
    /// The committed models (to say which seed they are).
    #[arg(long, value_name = "DIR", default_value = "models")]
    pub committed: PathBuf,
    /// Only rewrite the report from OUT/study.json (no training, no flights).
    #[arg(long)]
    pub report_only: bool,
    /// Keep every flight's bag (they are deleted once analysed).
    #[arg(long)]
    pub keep_bags: bool,
    #[command(flatten)]
    pub flight: FlightArgs,
}

/// Runs the study and writes its outputs.
pub fn main(a: SeedsArgs) -> Result<()> {
    if a.report_only {
        let report = rewrite_report(&a.out.join("study.json"), &a.committed, &a.out)?;
        println!("report: {}", report.display());
        return Ok(());
    }
    let run = SeedsRun {
        study: SeedStudy {
            data: a.data.clone(),
            epochs: a.epochs,
            split_seed: a.split_seed,
            work: a.work.clone(),
            keep_bags: a.keep_bags,
            choice: a.flight.choice(),
            service: a.flight.service_options()?,
        },
        plan: Plan {
            training_seeds: (1..=a.k).collect(),
            flight_seeds: (1..=a.flight_seeds).collect(),
            test: a.test.clone(),
            unseen: a.unseen.clone(),
        },
        out: a.out.clone(),
        committed: a.committed.clone(),
    };
    Ok(run.run(&mut |line| println!("{line}"))?)
}
