//! The configuration of one run: everything a bag needs to say how it was produced.

use crate::params::{check, ConfigError, ModelParams, VehicleParams};
use crate::trajectory::{TrajectoryOptions, TrajectorySpec};
use serde::{Deserialize, Serialize};

/// Which controller flies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ControllerKind {
    /// PD with feedback linearization (baseline).
    Pd,
    /// Flatness-based MPC with feedforward linearization.
    Fmpc,
}

/// Which reference shaper runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ShaperKind {
    /// Pass-through.
    None,
    /// Plain 5x30 DNN.
    Dnn,
    /// 5x30 DenseNet.
    Densenet,
}

/// PD gains (paper Section 5.1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PdGains {
    /// x, y proportional gain.
    pub kp_xy: f64,
    /// x, y derivative gain.
    pub kd_xy: f64,
    /// z proportional gain (first-order channel).
    pub kp_z: f64,
    /// yaw proportional gain (first-order channel).
    pub kp_yaw: f64,
}

impl Default for PdGains {
    fn default() -> Self {
        Self {
            kp_xy: 1.0,
            kd_xy: 8.0,
            kp_z: 10.0,
            kp_yaw: 10.0,
        }
    }
}

/// FMPC settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FmpcConfig {
    /// Prediction horizon, steps of the control period.
    pub horizon: usize,
    /// Weights Q on the flat-output error [x, y, z, psi] (eq. 23).
    pub q: [f64; 4],
    /// Weights R on the flat input [xddd, yddd, zdd, psid] (eq. 23).
    pub r: [f64; 4],
    /// Add input limits as bounds in flat space (beyond the paper).
    pub constrained: bool,
    /// Fraction of each vehicle limit the bounds allow (the bounds are linearized).
    pub limit_margin: f64,
    /// Always call Clarabel, even when the closed-form optimum satisfies every bound.
    pub always_solve: bool,
    /// Ticks the shifted previous plan may be used after a failed solve before hovering.
    pub fallback_ticks: u32,
}

impl Default for FmpcConfig {
    fn default() -> Self {
        Self {
            horizon: 20,
            q: [10.0, 10.0, 10.0, 1.0],
            r: [0.1, 0.1, 0.1, 0.1],
            constrained: false,
            limit_margin: 0.9,
            always_solve: false,
            fallback_ticks: 5,
        }
    }
}

impl FmpcConfig {
    /// Reference points needed per tick: the current one plus the horizon.
    pub fn window_len(&self) -> usize {
        self.horizon + 1
    }

    /// Checks ranges.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let h = self.horizon as f64;
        check(
            "fmpc.horizon",
            h,
            (1.0..=127.0).contains(&h),
            "must be in [1, 127]",
        )?;
        for v in self.q {
            check("fmpc.q", v, v >= 0.0, "must be >= 0")?;
        }
        for v in self.r {
            check("fmpc.r", v, v > 0.0, "must be > 0 (R positive definite)")?;
        }
        check(
            "fmpc.limit_margin",
            self.limit_margin,
            self.limit_margin > 0.0 && self.limit_margin <= 1.0,
            "must be in (0, 1]",
        )
    }
}

/// Controller configuration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerConfig {
    /// PD or FMPC.
    pub kind: ControllerKind,
    /// Control rate, Hz (paper: 10).
    pub rate_hz: f64,
    /// FMPC settings.
    #[serde(default)]
    pub fmpc: FmpcConfig,
    /// PD gains.
    #[serde(default)]
    pub pd: PdGains,
}

/// Everything about one run. Stored in every bag.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// Label of the method in reports ("PD", "FMPC", "FMPC (constrained)", ...).
    pub label: String,
    /// Noise and wind seed.
    pub seed: u64,
    /// Hover time after the trajectory ends, s.
    pub settle_s: f64,
    /// The simulated vehicle.
    pub vehicle: VehicleParams,
    /// The controller's model.
    pub model: ModelParams,
    /// The controller.
    pub controller: ControllerConfig,
    /// Reference shaper.
    pub shaper: ShaperKind,
    /// ONNX file of a learned shaper [default: models/<shaper>.onnx]. Recorded so that a bag
    /// names the model it was flown with.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shaper_model: Option<std::path::PathBuf>,
    /// The trajectory flown.
    pub trajectory: TrajectorySpec,
    /// How it is flown.
    pub trajectory_options: TrajectoryOptions,
}

impl RunConfig {
    /// Number of control ticks of a flight along a trajectory of `trajectory_s`: the
    /// trajectory plus the settle time. The plant runs that many; the reference sends
    /// windows ahead up to the last of them.
    pub fn run_ticks(&self, trajectory_s: f64) -> u64 {
        ((trajectory_s + self.settle_s) * self.controller.rate_hz).ceil() as u64
    }

    /// Checks every part.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.vehicle.validate()?;
        self.model.validate()?;
        self.controller.fmpc.validate()?;
        let r = self.controller.rate_hz;
        check(
            "controller.rate_hz",
            r,
            r > 0.0 && r <= self.vehicle.measurement_hz,
            "must be in (0, measurement_hz]",
        )?;
        let ratio = self.vehicle.measurement_hz / r;
        check(
            "controller.rate_hz",
            r,
            (ratio - ratio.round()).abs() < 1e-9,
            "measurement_hz must be a whole multiple of it",
        )?;
        check(
            "settle_s",
            self.settle_s,
            (0.0..=60.0).contains(&self.settle_s),
            "must be in [0, 60] s",
        )
    }

    /// Serializes to TOML (what bags store).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("RunConfig serializes to TOML")
    }

    /// Parses and validates TOML.
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let c: Self = crate::params::parse_toml(text, origin)?;
        c.validate()?;
        Ok(c)
    }
}
