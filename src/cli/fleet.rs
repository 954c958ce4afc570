//! `flatflow fleet`: several vehicles at once (`flatflow_runtime::fleet`).

use anyhow::{Context, Result};
use clap::Args;
use flatflow_runtime::fleet::{fly_watched, FleetOptions, StatusPrinter};
use std::path::PathBuf;

/// Arguments of `flatflow fleet`.
#[derive(Debug, Args)]
pub struct FleetArgs {
    /// Vehicles, each its own pipeline in its own namespace.
    pub vehicles: usize,
    /// Where the bags go (vehicle-<i>.mcap, with vehicle-<i>-report/ and the services'
    /// stderr in vehicle-<i>-logs/).
    #[arg(long, default_value = "bags/fleet")]
    pub out: PathBuf,
    /// Print the report as JSON (and no live status line).
    #[arg(long)]
    pub json: bool,
    /// Arguments of `flatflow run` for every vehicle, after `--` (e.g. `-- --realtime
    /// --transport iceoryx2 --trajectory 1`); not --bag, --report, --logs, --json.
    #[arg(last = true)]
    pub run: Vec<String>,
}

/// Flies the fleet and prints its summary.
pub fn main(a: FleetArgs) -> Result<()> {
    let options = FleetOptions {
        exe: std::env::current_exe().context("finding the flatflow executable")?,
        vehicles: a.vehicles,
        run_args: a.run,
        out_dir: a.out,
    };
    let mut status = StatusPrinter::new(a.json);
    let report = fly_watched(&options, |live| status.show(live))?;
    status.end();
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        report.table().iter().for_each(|l| println!("{l}"));
    }
    Ok(())
}
