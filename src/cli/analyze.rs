//! `flatflow analyze`.

use anyhow::{Context, Result};
use clap::Args;
use flatflow_analysis::{
    analyze_bag, metrics_table, realtime_table, write_json, write_report, AnalyzeOptions,
};
use std::path::PathBuf;

/// RMS error (eq. 32) of recorded flights, with a markdown report and plots.
#[derive(Debug, Clone, Args)]
pub struct AnalyzeArgs {
    /// Bags to analyze.
    #[arg(required = true)]
    pub bags: Vec<PathBuf>,
    /// Sampling rate of eq. 32, Hz (the paper: 7).
    #[arg(long, default_value_t = 7.0)]
    pub sample_hz: f64,
    /// Write report.md, metrics.json and SVG plots into this directory.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print JSON metrics instead of a table.
    #[arg(long)]
    pub json: bool,
    /// The bags are one fleet's vehicles (a swarm's replicas): print the fleet's table, as
    /// `flatflow fleet` does.
    #[arg(long, conflicts_with = "out")]
    pub fleet: bool,
}

/// Analyzes the bags.
pub fn main(a: AnalyzeArgs) -> Result<()> {
    if a.fleet {
        let report = flatflow_runtime::fleet::report_of_bags(&a.bags)?;
        match a.json {
            true => println!("{}", serde_json::to_string_pretty(&report)?),
            false => report.table().iter().for_each(|l| println!("{l}")),
        }
        return Ok(());
    }
    let opts = AnalyzeOptions {
        sample_hz: a.sample_hz,
    };
    let runs = a
        .bags
        .iter()
        .map(|b| analyze_bag(b, &opts).with_context(|| format!("analyzing {}", b.display())))
        .collect::<Result<Vec<_>>>()?;
    if a.json {
        let m: Vec<_> = runs.iter().map(|r| &r.metrics).collect();
        println!("{}", serde_json::to_string_pretty(&m)?);
    } else {
        print!("{}", metrics_table(runs.iter().map(|r| &r.metrics)));
        for t in runs.iter().filter_map(|r| realtime_table(&r.metrics)) {
            print!("{t}");
        }
    }
    if let Some(dir) = a.out {
        let report = write_report(&runs, &dir, "flatflow analysis", "")?;
        write_json(&runs, &dir.join("metrics.json"))?;
        eprintln!("report: {}", report.display());
    }
    Ok(())
}
