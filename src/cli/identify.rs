//! `flatflow identify`.

use anyhow::Result;
use clap::Args;
use flatflow_runtime::identify::{default_model_path, identify_vehicle};
use std::path::PathBuf;

/// Step commands on the simulated vehicle; fits tau_z, tau_phi, tau_theta (paper Section 5.1).
#[derive(Debug, Clone, Args)]
pub struct IdentifyArgs {
    /// Vehicle file [default: config/vehicles/ardrone.toml].
    #[arg(long, value_name = "FILE")]
    pub vehicle: Option<PathBuf>,
    /// Where to write the fitted model [default: config/model.toml]; "-" prints it only.
    #[arg(long, value_name = "FILE")]
    pub out: Option<String>,
    /// Noise seed of the step experiments.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// Runs the identification and writes the model file.
pub fn main(a: IdentifyArgs) -> Result<()> {
    let id = identify_vehicle(a.vehicle.as_deref(), a.seed)?;
    print!("{}", id.table());
    match a.out.as_deref() {
        Some("-") => print!("{}", id.model_file()?),
        out => {
            let path = out.map_or_else(default_model_path, PathBuf::from);
            id.write_model(&path)?;
            println!("model written to {}", path.display());
        }
    }
    Ok(())
}
