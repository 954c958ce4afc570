//! `flatflow experiment`: the comparison grid and its report.

use super::run::{default_bag, FlightArgs};
use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use flatflow::pipeline::run_inproc;
use flatflow::setup::build;
use flatflow_analysis::{analyze_bag, write_json, write_report, AnalyzeOptions};
use flatflow_core::config::{ControllerKind, ShaperKind};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;

/// A method of the comparison.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Method {
    /// PD with feedback linearization.
    Pd,
    /// FMPC as in the paper (no input limits).
    Fmpc,
    /// FMPC with input limits as flat-space bounds (beyond the paper).
    FmpcC,
    /// FMPC with the DNN reference shaper (models/dnn.onnx).
    FmpcDnn,
    /// FMPC with the DenseNet reference shaper (models/densenet.onnx).
    FmpcDensenet,
}

impl Method {
    fn controller(self) -> (ControllerKind, bool) {
        match self {
            Method::Pd => (ControllerKind::Pd, false),
            Method::FmpcC => (ControllerKind::Fmpc, true),
            _ => (ControllerKind::Fmpc, false),
        }
    }

    fn shaper(self) -> ShaperKind {
        match self {
            Method::FmpcDnn => ShaperKind::Dnn,
            Method::FmpcDensenet => ShaperKind::Densenet,
            _ => ShaperKind::None,
        }
    }
}

/// Methods x test trajectories x trials (noise seeds 1..=trials), then the report.
#[derive(Debug, Clone, Args)]
pub struct ExperimentArgs {
    /// Methods to compare.
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = [Method::Pd, Method::Fmpc, Method::FmpcC])]
    pub methods: Vec<Method>,
    /// Trajectories (numbers, names or files).
    #[arg(long, value_delimiter = ',', default_values_t = ["1".to_string(), "2".to_string(), "3".to_string()])]
    pub trajectories: Vec<String>,
    /// Trials per method and trajectory (the paper: 3).
    #[arg(long, default_value_t = 3)]
    pub trials: u64,
    /// Where the bags go.
    #[arg(long, default_value = "bags/experiment")]
    pub bags: PathBuf,
    /// Where the report goes.
    #[arg(long, default_value = "docs/results")]
    pub out: PathBuf,
    #[command(flatten)]
    pub flight: FlightArgs,
}

const PAPER_NOTES: &str = "The paper reports (Section 5.3): FMPC about 35 % better than PD on average; \
PD and FMPC unable to track trajectory 3 (inputs beyond the vehicle's limits); FMPC+DNN and FMPC+DenseNet \
59 % and 62 % better than PD and 37 % and 41 % better than FMPC on trajectories 1-2.";

/// Runs the grid.
pub fn main(a: ExperimentArgs) -> Result<()> {
    let total = a.methods.len() as u64 * a.trajectories.len() as u64 * a.trials;
    let bar = ProgressBar::new(total).with_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} runs  {msg}  [{elapsed_precise}]")
            .expect("static template"),
    );
    let mut bags = Vec::new();
    for traj in &a.trajectories {
        for &m in &a.methods {
            for seed in 1..=a.trials {
                let mut choice = a.flight.choice();
                let (kind, constrained) = m.controller();
                choice.controller = Some(kind);
                choice.constrained = Some(constrained);
                choice.shaper = m.shaper();
                choice.trajectory = traj.clone();
                choice.seed = seed;
                let cfg = build(&choice)?;
                bar.set_message(format!(
                    "{} on {} seed {seed}",
                    cfg.label, cfg.trajectory.name
                ));
                let name = default_bag(&cfg.trajectory.name, &cfg.label, seed);
                let bag = a.bags.join(name.file_name().context("bag name")?);
                run_inproc(&cfg, &bag, a.flight.service_options())
                    .with_context(|| format!("{} on {}", cfg.label, cfg.trajectory.name))?;
                bags.push(bag);
                bar.inc(1);
            }
        }
    }
    bar.finish_with_message("flights done");
    let runs = bags
        .iter()
        .map(|b| analyze_bag(b, &AnalyzeOptions::default()))
        .collect::<Result<Vec<_>, _>>()?;
    let report = write_report(
        &runs,
        &a.out,
        "flatflow experiment: PD vs FMPC",
        PAPER_NOTES,
    )?;
    write_json(&runs, &a.out.join("metrics.json"))?;
    println!("report: {}", report.display());
    Ok(())
}
