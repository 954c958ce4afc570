//! `flatflow resim`.

use super::run::ControllerArg;
use anyhow::Result;
use clap::Args;
use flatflow_core::config::ControllerKind;
use flatflow_runtime::process::ServiceKind;
use flatflow_runtime::resim::{resim, Changes};
use std::path::PathBuf;

/// Feeds a bag's recorded inputs of one service to a fresh instance and compares outputs.
#[derive(Debug, Clone, Args)]
pub struct ResimArgs {
    /// The bag.
    pub bag: PathBuf,
    /// The service to re-run: plant, estimator, reference, shaper or controller.
    #[arg(long)]
    pub replace: ServiceKind,
    /// Change the controller kind of the fresh service.
    #[arg(long, value_enum)]
    pub controller: Option<ControllerArg>,
    /// Change the FMPC horizon.
    #[arg(long)]
    pub horizon: Option<usize>,
    /// Change whether the FMPC has input limits.
    #[arg(long)]
    pub constrained: Option<bool>,
    /// Exit with an error unless every output is identical.
    #[arg(long)]
    pub expect_identical: bool,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// Runs the resim and prints the difference report.
pub fn main(a: ResimArgs) -> Result<()> {
    let changes = Changes {
        controller: a.controller.map(ControllerKind::from),
        horizon: a.horizon,
        constrained: a.constrained,
    };
    let report = resim(&a.bag, a.replace, |cfg| changes.apply(cfg))?;
    match a.json {
        true => println!("{}", serde_json::to_string_pretty(&report)?),
        false => print!("{}", report.text(&a.bag)),
    }
    if a.expect_identical {
        report.expect_identical()?;
    }
    Ok(())
}
