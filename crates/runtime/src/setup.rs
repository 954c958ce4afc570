//! Building a [`RunConfig`] from the committed config files plus command-line choices.

use crate::{Result, RuntimeError};
use flatflow_core::config::{ControllerConfig, ControllerKind, RunConfig, ShaperKind};
use flatflow_core::params::ConfigError;
use flatflow_core::params::{load_toml, Limits, ModelParams, VehicleParams};
use flatflow_core::trajectory::{
    check, time_scale_for_limits, CheckReport, Trajectory, TrajectoryOptions, TrajectorySpec,
};
use std::path::{Path, PathBuf};

/// The config directory: `./config` when present, else the one of this source tree.
pub fn default_config_dir() -> PathBuf {
    let local = PathBuf::from("config");
    if local.join("controller.toml").exists() {
        return local;
    }
    // This crate sits two levels below the workspace root (crates/runtime).
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    here.ancestors().nth(2).unwrap_or(here).join("config")
}

/// What a user chooses for one run; everything else comes from the config files.
#[derive(Debug, Clone, PartialEq)]
pub struct RunChoice {
    /// Config directory.
    pub config_dir: PathBuf,
    /// Vehicle file (default: config/vehicles/ardrone.toml).
    pub vehicle: Option<PathBuf>,
    /// Model file (default: config/model.toml).
    pub model: Option<PathBuf>,
    /// Controller kind (default: the controller file's).
    pub controller: Option<ControllerKind>,
    /// Input limits in the FMPC.
    pub constrained: Option<bool>,
    /// Horizon override.
    pub horizon: Option<usize>,
    /// Control-rate override, Hz.
    pub rate_hz: Option<f64>,
    /// Trajectory: a test-trajectory number ("1"), a name ("train-2") or a file.
    pub trajectory: String,
    /// Loops, reverse, time scale.
    pub options: TrajectoryOptions,
    /// Shaper.
    pub shaper: ShaperKind,
    /// Seed.
    pub seed: u64,
    /// Settle time after the trajectory, s.
    pub settle_s: f64,
    /// Report label (default derived from the controller).
    pub label: Option<String>,
    /// Steady wind override, m/s.
    pub wind: Option<[f64; 3]>,
    /// Gust standard deviation override, m/s.
    pub gusts: Option<f64>,
    /// Physics (RK4) rate override, Hz: real time applies commands at this step.
    pub physics_hz: Option<f64>,
    /// Directory of the learned shapers' models (`<dir>/<shaper>.onnx`) instead of
    /// `models/`; its name is appended to the label ("FMPC+DNN (broad)").
    pub models_dir: Option<PathBuf>,
}

impl Default for RunChoice {
    fn default() -> Self {
        Self {
            config_dir: default_config_dir(),
            vehicle: None,
            model: None,
            controller: None,
            constrained: None,
            horizon: None,
            rate_hz: None,
            trajectory: "1".into(),
            options: TrajectoryOptions::default(),
            shaper: ShaperKind::None,
            seed: 1,
            settle_s: 2.0,
            label: None,
            wind: None,
            gusts: None,
            physics_hz: None,
            models_dir: None,
        }
    }
}

/// Resolves a trajectory argument to a file.
pub fn trajectory_path(config_dir: &Path, arg: &str) -> PathBuf {
    let dir = config_dir.join("trajectories");
    if arg.parse::<u32>().is_ok() {
        dir.join(format!("test-{arg}.toml"))
    } else if !arg.ends_with(".toml") && !arg.contains('/') {
        dir.join(format!("{arg}.toml"))
    } else {
        PathBuf::from(arg)
    }
}

/// Label of a method in reports.
pub fn method_label(kind: ControllerKind, constrained: bool, shaper: ShaperKind) -> String {
    let base = match (kind, constrained) {
        (ControllerKind::Pd, _) => "PD".to_string(),
        (ControllerKind::Fmpc, false) => "FMPC".to_string(),
        (ControllerKind::Fmpc, true) => "FMPC-c".to_string(),
    };
    match shaper {
        ShaperKind::None => base,
        ShaperKind::Dnn => format!("{base}+DNN"),
        ShaperKind::Densenet => format!("{base}+DenseNet"),
    }
}

/// Writes a run configuration as TOML (the file `service --config` reads).
pub fn write_config(cfg: &RunConfig, path: &Path) -> Result<()> {
    std::fs::write(path, cfg.to_toml()).map_err(|source| RuntimeError::WriteFile {
        path: path.to_owned(),
        source,
    })
}

/// What `flatflow trajectory check` is asked: the trajectory and the files of the limits
/// and time constants (default: the config directory's).
#[derive(Debug, Clone)]
pub struct CheckChoice {
    /// Test trajectory number, name in config/trajectories, or file.
    pub trajectory: String,
    /// Vehicle file (for the limits).
    pub vehicle: Option<PathBuf>,
    /// Model file (for the time constants of the inverse map).
    pub model: Option<PathBuf>,
    /// Sampling step, s (clamped to [1e-4, 1]).
    pub dt: f64,
    /// Also find the time scale that makes it feasible at this fraction of the limits.
    pub fit: Option<f64>,
}

/// What the inverse map demands along a trajectory, against the vehicle's limits.
#[derive(Debug, Clone)]
pub struct TrajectoryCheck {
    /// The trajectory's name.
    pub name: String,
    /// Its duration, s.
    pub duration_s: f64,
    /// The demands found.
    pub report: CheckReport,
    /// The vehicle's limits.
    pub limits: Limits,
    /// With [`CheckChoice::fit`]: the slowest-down time scale that is feasible.
    pub feasible_time_scale: Option<f64>,
}

/// Checks a trajectory against the vehicle limits.
pub fn check_trajectory(c: &CheckChoice) -> Result<TrajectoryCheck> {
    let dir = default_config_dir();
    let vehicle_path = c.vehicle.clone();
    let vehicle =
        VehicleParams::load(&vehicle_path.unwrap_or_else(|| dir.join("vehicles/ardrone.toml")))?;
    let model: ModelParams = load_toml(&c.model.clone().unwrap_or_else(|| dir.join("model.toml")))?;
    let traj_err = RuntimeError::TrajectoryCheck;
    let spec = TrajectorySpec::load(&trajectory_path(&dir, &c.trajectory)).map_err(traj_err)?;
    let opts = TrajectoryOptions::default();
    let traj = Trajectory::generate(&spec, &opts).map_err(traj_err)?;
    let report = check(&traj, &model, &vehicle.limits, c.dt.clamp(1e-4, 1.0));
    let fit = c
        .fit
        .map(|m| time_scale_for_limits(&spec, &opts, &model, &vehicle.limits, m));
    Ok(TrajectoryCheck {
        duration_s: traj.duration_s(),
        name: spec.name,
        report,
        limits: vehicle.limits,
        feasible_time_scale: fit.transpose().map_err(traj_err)?,
    })
}

impl TrajectoryCheck {
    /// The check as JSON (`flatflow trajectory check --json`).
    pub fn json(&self) -> serde_json::Value {
        serde_json::json!({ "trajectory": self.name, "duration_s": self.duration_s,
            "check": self.report, "feasible_time_scale": self.feasible_time_scale })
    }

    /// The check for a person: the verdict, each demand's peak against its limit, the share
    /// of samples over a limit and, with a fitted time scale, the fraction `margin` of the
    /// limits it was fitted at.
    pub fn text(&self, margin: f64) -> String {
        let (r, l) = (&self.report, &self.limits);
        let verdict = match r.feasible {
            true => "within the limits",
            false => "EXCEEDS the limits",
        };
        let mut s = format!("{} ({:.1} s): {verdict}\n", self.name, self.duration_s);
        let rows = [
            ("tilt command    ", "rad", r.max_tilt_rad, l.max_tilt_rad),
            ("vertical speed  ", "m/s", r.max_vz_mps, l.max_vz_mps),
            (
                "yaw rate        ",
                "rad/s",
                r.max_yaw_rate_radps,
                l.max_yaw_rate_radps,
            ),
        ];
        for (what, unit, (peak, t), limit) in rows {
            s += &format!(
                "  {what} max {peak:.3} {unit} at t = {t:.2} s   limit {limit:.3}  ({:.0} %)\n",
                100.0 * peak / limit
            );
        }
        s += &format!(
            "  samples over a limit: {:.1} %\n",
            100.0 * r.violating_fraction
        );
        if let Some(scale) = self.feasible_time_scale {
            s += &format!(
                "  feasible at {:.0} % of the limits with --time-scale {scale:.3}\n",
                100.0 * margin
            );
        }
        s
    }
}

/// Builds and validates the run configuration.
pub fn build(choice: &RunChoice) -> Result<RunConfig> {
    let dir = &choice.config_dir;
    let vehicle_path = choice
        .vehicle
        .clone()
        .unwrap_or_else(|| dir.join("vehicles/ardrone.toml"));
    let mut vehicle = VehicleParams::load(&vehicle_path).map_err(about("vehicle file"))?;
    if let Some(w) = choice.wind {
        vehicle.wind.steady_mps = w;
    }
    if let Some(g) = choice.gusts {
        vehicle.wind.gust_std_mps = g;
    }
    if let Some(h) = choice.physics_hz {
        vehicle.physics_hz = h;
        vehicle.validate().map_err(about("--physics-hz"))?;
    }
    let model_path = choice
        .model
        .clone()
        .unwrap_or_else(|| dir.join("model.toml"));
    let model: ModelParams = load_toml(&model_path).map_err(about("model file"))?;
    let mut controller: ControllerConfig =
        load_toml(&dir.join("controller.toml")).map_err(about("controller file"))?;
    controller.kind = choice.controller.unwrap_or(controller.kind);
    controller.fmpc.constrained = choice.constrained.unwrap_or(controller.fmpc.constrained);
    controller.fmpc.horizon = choice.horizon.unwrap_or(controller.fmpc.horizon);
    controller.rate_hz = choice.rate_hz.unwrap_or(controller.rate_hz);
    let traj_path = trajectory_path(dir, &choice.trajectory);
    let trajectory =
        TrajectorySpec::load(&traj_path).map_err(|source| RuntimeError::TrajectoryFile {
            path: traj_path.clone(),
            source,
        })?;
    if choice.options.loops.is_some() && !trajectory.closed {
        return Err(RuntimeError::OpenTrajectory {
            trajectory: trajectory.name,
        });
    }
    let shaper_model = shaper_model(choice)?;
    let label = choice.label.clone().unwrap_or_else(|| {
        let base = method_label(controller.kind, controller.fmpc.constrained, choice.shaper);
        match (&shaper_model, &choice.models_dir) {
            (Some(_), Some(dir)) => format!("{base} ({})", dir_name(dir)),
            _ => base,
        }
    });
    let cfg = RunConfig {
        label,
        seed: choice.seed,
        settle_s: choice.settle_s,
        vehicle,
        model,
        controller,
        shaper: choice.shaper,
        shaper_model,
        trajectory,
        trajectory_options: choice.options,
    };
    cfg.validate().map_err(about("run configuration"))?;
    Ok(cfg)
}

/// The learned shaper's model file from `--models DIR`, made absolute so that every service
/// process finds it whatever its working directory.
fn shaper_model(choice: &RunChoice) -> Result<Option<PathBuf>> {
    let (Some(dir), Some(name)) = (
        &choice.models_dir,
        flatflow_shaper::model_file(choice.shaper),
    ) else {
        return Ok(None);
    };
    let file = dir.join(name);
    let abs = std::fs::canonicalize(&file)
        .map_err(|source| RuntimeError::ShaperModel { path: file, source })?;
    Ok(Some(abs))
}

/// Names the file or option a [`ConfigError`] is about.
fn about(what: &'static str) -> impl FnOnce(ConfigError) -> RuntimeError {
    move |source| RuntimeError::ConfigFile {
        what: what.into(),
        source,
    }
}

fn dir_name(dir: &Path) -> String {
    dir.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| dir.display().to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_trajectory_check_reads_as_its_verdict_and_each_demand_against_its_limit() {
        let c = TrajectoryCheck {
            name: "test-3".into(),
            duration_s: 12.0,
            report: CheckReport {
                max_tilt_rad: (0.5, 2.0),
                max_vz_mps: (0.25, 3.0),
                max_yaw_rate_radps: (0.1, 4.0),
                violating_fraction: 0.125,
                feasible: false,
            },
            limits: Limits {
                max_tilt_rad: 0.25,
                max_vz_mps: 1.0,
                max_yaw_rate_radps: 1.0,
            },
            feasible_time_scale: Some(1.5),
        };
        let text = c.text(0.9);
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "test-3 (12.0 s): EXCEEDS the limits");
        assert_eq!(
            lines[1],
            "  tilt command     max 0.500 rad at t = 2.00 s   limit 0.250  (200 %)"
        );
        assert!(
            lines[2].starts_with("  vertical speed   max 0.250 m/s"),
            "{text}"
        );
        assert!(lines[3].ends_with("(10 %)"), "{text}");
        assert_eq!(lines[4], "  samples over a limit: 12.5 %");
        assert_eq!(
            lines[5],
            "  feasible at 90 % of the limits with --time-scale 1.500"
        );
        let no_fit = TrajectoryCheck {
            feasible_time_scale: None,
            ..c.clone()
        };
        assert_eq!(no_fit.text(1.0).lines().count(), 5);
        assert_eq!(c.json()["check"]["feasible"], false);
        assert_eq!(c.json()["feasible_time_scale"], 1.5);
    }
}
