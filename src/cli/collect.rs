//! `flatflow collect`: fly FMPC on the training trajectories and extract the data set.

use super::run::FlightArgs;
use super::Bar;
use anyhow::Result;
use clap::{Args, ValueEnum};
use flatflow_learn::dataset::StateSource;
use flatflow_runtime::collect::Collection;
use flatflow_runtime::flight::Progress;
use std::path::PathBuf;

/// Where the reached flat state of a tuple comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum StateArg {
    /// The true state (position, velocity, true acceleration): noise-free, like the
    /// reference states the network sees at inference.
    True,
    /// The estimator's flat state (what the controller saw).
    Estimator,
}

/// `flatflow collect` options.
#[derive(Debug, Clone, Args)]
pub struct CollectArgs {
    /// Training trajectories (names in CONFIG/trajectories), comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "train-1,train-2,train-3")]
    pub trajectories: Vec<String>,
    /// Loops per direction: each trajectory is flown this many loops forward and reversed
    /// [default: the trajectory file's `loops`: 10 for train-1..3, 3 for the random train-4..6].
    #[arg(long)]
    pub loops: Option<u32>,
    /// Directory of the training bags.
    #[arg(long, value_name = "DIR", default_value = "bags/train")]
    pub bags: PathBuf,
    /// Data set file (CSV: in0..in11, out0..out5).
    #[arg(long, value_name = "FILE", default_value = "bags/train/dataset.csv")]
    pub out: PathBuf,
    /// Source of the reached flat states.
    #[arg(long, value_enum, default_value_t = StateArg::True)]
    pub state: StateArg,
    /// Fly the constrained FMPC (input limits) instead of the paper's unconstrained one: data
    /// for a shaper that will run in front of the constrained controller.
    #[arg(long)]
    pub constrained: bool,
    /// Do not fly: extract from the bags already in --bags.
    #[arg(long)]
    pub extract_only: bool,
    #[command(flatten)]
    pub flight: FlightArgs,
}

/// Flies, extracts, writes the data set and prints its size next to the paper's.
pub fn main(a: CollectArgs) -> Result<()> {
    let c = Collection {
        trajectories: a.trajectories.clone(),
        loops: a.loops,
        bags: a.bags.clone(),
        constrained: a.constrained,
        choice: a.flight.choice(),
        service: a.flight.service_options()?,
    };
    let source = match a.state {
        StateArg::True => StateSource::True,
        StateArg::Estimator => StateSource::Estimator,
    };
    let mut bar = (!a.extract_only).then(|| Bar::new("flights"));
    let progress = bar.as_mut().map(|b| b as &mut dyn Progress);
    c.collect(source, &a.out, progress, &mut |line| println!("{line}"))?;
    Ok(())
}
