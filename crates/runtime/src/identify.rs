//! Identification of the controller model's time constants (`flatflow identify`): step
//! commands on the simulated vehicle, first-order fits, and the model file they make.

use crate::setup::default_config_dir;
use crate::{Result, RuntimeError};
use flatflow_core::ident::{identify, IdentSettings, Identification};
use flatflow_core::params::{ModelParams, VehicleParams};
use std::path::{Path, PathBuf};

/// The fits of one vehicle file.
#[derive(Debug, Clone)]
pub struct Identified {
    /// The vehicle file.
    pub vehicle: PathBuf,
    /// Noise seed of the step experiments.
    pub seed: u64,
    /// The fitted channels.
    pub fit: Identification,
}

/// Identifies the vehicle of `vehicle` (default: the config directory's ardrone.toml).
pub fn identify_vehicle(vehicle: Option<&Path>, seed: u64) -> Result<Identified> {
    let vehicle = vehicle.map_or_else(
        || default_config_dir().join("vehicles/ardrone.toml"),
        Path::to_path_buf,
    );
    let params = VehicleParams::load(&vehicle)?;
    let settings = IdentSettings {
        seed,
        ..Default::default()
    };
    let fit = identify(&params, &settings);
    Ok(Identified { vehicle, seed, fit })
}

/// Where the model file goes by default: the config directory's model.toml.
pub fn default_model_path() -> PathBuf {
    default_config_dir().join("model.toml")
}

impl Identified {
    /// Per channel the fitted time constant next to the paper's, the fit's residual and the
    /// observed gain, under a header.
    pub fn table(&self) -> String {
        let paper = ModelParams::PAPER;
        let mut s =
            "channel   fitted tau [s]   paper [s]   fit RMS residual   observed gain\n".to_string();
        for (name, fit, p) in [
            ("z", self.fit.z, paper.tau_z),
            ("phi", self.fit.phi, paper.tau_phi),
            ("theta", self.fit.theta, paper.tau_theta),
        ] {
            s += &format!(
                "{name:<9} {:>14.3} {:>11.1} {:>18.4} {:>15.3}\n",
                fit.tau, p, fit.rms_residual, fit.observed_gain
            );
        }
        s
    }

    /// The model file: the fitted model, under a comment saying how it was made.
    pub fn model_file(&self) -> Result<String> {
        Ok(format!(
            "# Written by `flatflow identify --seed {}` from {}.\n# First-order fits of step responses; the paper identified 1.0 / 2.4 / 2.4.\n{}",
            self.seed,
            self.vehicle.display(),
            toml::to_string(&self.fit.model())?
        ))
    }

    /// Writes [`Self::model_file`] to `path`.
    pub fn write_model(&self, path: &Path) -> Result<()> {
        std::fs::write(path, self.model_file()?).map_err(|source| RuntimeError::WriteModel {
            path: path.to_owned(),
            source,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_model_file_reads_back_as_the_fitted_model() {
        let id = identify_vehicle(None, 1).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("model.toml");
        id.write_model(&path).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.starts_with("# Written by `flatflow identify --seed 1` from "));
        let back: ModelParams = toml::from_str(&text).unwrap();
        assert_eq!(back, id.fit.model());
        let table = id.table();
        let rows: Vec<&str> = table
            .lines()
            .map(|l| l.split(' ').next().unwrap())
            .collect();
        assert_eq!(rows, ["channel", "z", "phi", "theta"]);
        let tau_z: f64 = table
            .lines()
            .nth(1)
            .unwrap()
            .split_whitespace()
            .nth(1)
            .unwrap()
            .parse()
            .unwrap();
        assert!((tau_z - id.fit.z.tau).abs() < 5e-4, "{table}");
    }
}
