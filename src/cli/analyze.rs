//! `flatflow analyze`.

use anyhow::{Context, Result};
use clap::Args;
use flatflow_analysis::{analyze_bag, write_json, write_report, AnalyzeOptions};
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
}

/// Analyzes the bags.
pub fn main(a: AnalyzeArgs) -> Result<()> {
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
        println!(
            "{:<24} {:<10} {:>5} {:>10} {:>10} {:>10}",
            "method", "trajectory", "seed", "rms@7Hz", "rms(all)", "max"
        );
        for r in &runs {
            let m = &r.metrics;
            let cut = if m.truncated { " (truncated bag)" } else { "" };
            println!(
                "{:<24} {:<10} {:>5} {:>10.4} {:>10.4} {:>10.4}{cut}",
                m.label, m.trajectory, m.seed, m.rms_7hz, m.rms_all, m.max_error
            );
        }
        for r in runs.iter().filter(|r| r.metrics.realtime.is_some()) {
            print_realtime(&r.metrics);
        }
    }
    if let Some(dir) = a.out {
        let report = write_report(&runs, &dir, "flatflow analysis", "")?;
        write_json(&runs, &dir.join("metrics.json"))?;
        eprintln!("report: {}", report.display());
    }
    Ok(())
}

/// The per-hop timing of a real-time run: p50 / p99 / max, and the mean over the slowest 1 %
/// of ticks (by end to end), which says where their time went.
fn print_realtime(m: &flatflow_analysis::RunMetrics) {
    let Some(t) = &m.realtime else { return };
    println!(
        "\nreal time, {} on {} (seed {}): {} ticks, {} with their own command applied within the tick, {} on the failsafe; jitter p99 {:.3} ms",
        m.label, m.trajectory, m.seed, t.ticks, t.measured_ticks, t.failsafe_ticks, t.jitter_p99_ms
    );
    println!(
        "{:<12} {:>10} {:>10} {:>10} {:>12}",
        "hop (ms)", "p50", "p99", "max", "slowest 1 %"
    );
    for (hop, h) in &t.hops {
        println!(
            "{hop:<12} {:>10.3} {:>10.3} {:>10.3} {:>12.3}",
            h.p50_ms, h.p99_ms, h.max_ms, h.slowest_mean_ms
        );
    }
}
