//! `flatflow fleet`: several vehicles at once (crate `flatflow-fleet`).

use anyhow::{Context, Result};
use clap::Args;
use flatflow_fleet::{fly, FleetOptions, FleetReport};
use std::path::PathBuf;

/// Arguments of `flatflow fleet`.
#[derive(Debug, Args)]
pub struct FleetArgs {
    /// Vehicles, each its own pipeline in its own namespace.
    pub vehicles: usize,
    /// Where the bags go (vehicle-<i>.mcap).
    #[arg(long, default_value = "bags/fleet")]
    pub out: PathBuf,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    /// Arguments of `flatflow run` for every vehicle, after `--` (e.g. `-- --realtime
    /// --transport iceoryx2 --trajectory 1`); not --bag, --report, --json.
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
    let report = fly(&options)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print(&report);
    }
    Ok(())
}

fn print(r: &FleetReport) {
    let ms = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.3}"));
    println!(
        "{:<8} {:>10} {:>10} {:>18} {:>18}  bag",
        "vehicle", "rms (m)", "failsafe", "to plant p99 (ms)", "applied p99 (ms)"
    );
    for v in &r.vehicles {
        println!(
            "{:<8} {:>10.4} {:>10} {:>18} {:>18}  {}",
            v.index,
            v.rms_m,
            v.failsafe_ticks,
            ms(v.to_plant_p99_ms),
            ms(v.end_to_end_p99_ms),
            v.bag.display()
        );
    }
    println!(
        "fleet of {}: {} failsafe ticks, worst RMS {:.4} m, worst p99 to the plant {} ms, applied {} ms",
        r.vehicles.len(),
        r.failsafe_ticks,
        r.worst_rms_m,
        ms(r.worst_to_plant_p99_ms),
        ms(r.worst_end_to_end_p99_ms)
    );
}
