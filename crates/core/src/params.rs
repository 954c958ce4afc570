//! Parameters: the simulated vehicle, the controller's model, the limits, with validation.
//!
//! Every struct deserializes from TOML with unknown fields rejected, and `validate` names the
//! offending field, so a wrong config is a clear error rather than silent garbage.

use serde::{Deserialize, Serialize};
use std::path::Path;

/// Gravitational acceleration used everywhere, m/s^2.
pub const G: f64 = 9.81;

/// Why a configuration could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read {path}")]
    Io {
        /// File.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// The file is not valid TOML for this structure.
    #[error("{path}: {message}")]
    Parse {
        /// File.
        path: String,
        /// Parser message (names the key and line).
        message: String,
    },
    /// A value is out of its allowed range.
    #[error("invalid {field} = {value}: {why}")]
    Invalid {
        /// Field path.
        field: &'static str,
        /// Value found.
        value: f64,
        /// Allowed range.
        why: &'static str,
    },
}

/// Reads and parses a TOML file into `T`.
pub fn load_toml<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
        path: path.display().to_string(),
        source,
    })?;
    parse_toml(&text, &path.display().to_string())
}

/// Parses TOML text into `T`; `origin` names the source in errors.
pub fn parse_toml<T: serde::de::DeserializeOwned>(
    text: &str,
    origin: &str,
) -> Result<T, ConfigError> {
    toml::from_str(text).map_err(|e| ConfigError::Parse {
        path: origin.to_string(),
        message: e.to_string(),
    })
}

pub(crate) fn check(
    field: &'static str,
    value: f64,
    ok: bool,
    why: &'static str,
) -> Result<(), ConfigError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(ConfigError::Invalid { field, value, why })
    }
}

/// Command limits of the vehicle (AR.Drone-like).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Limits {
    /// Largest roll or pitch command.
    pub max_tilt_rad: f64,
    /// Largest vertical-speed command.
    pub max_vz_mps: f64,
    /// Largest yaw-rate command.
    pub max_yaw_rate_radps: f64,
}

impl Limits {
    /// Checks ranges.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check(
            "limits.max_tilt_rad",
            self.max_tilt_rad,
            self.max_tilt_rad > 0.0 && self.max_tilt_rad < 1.2,
            "must be in (0, 1.2) rad",
        )?;
        check(
            "limits.max_vz_mps",
            self.max_vz_mps,
            self.max_vz_mps > 0.0,
            "must be > 0",
        )?;
        check(
            "limits.max_yaw_rate_radps",
            self.max_yaw_rate_radps,
            self.max_yaw_rate_radps > 0.0,
            "must be > 0",
        )
    }
}

/// The controller's model (eq. 3): first-order responses with these time constants.
/// Written by `flatflow identify`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelParams {
    /// Vertical-velocity time constant, s.
    pub tau_z: f64,
    /// Roll time constant, s.
    pub tau_phi: f64,
    /// Pitch time constant, s.
    pub tau_theta: f64,
}

impl ModelParams {
    /// The paper's identified values (Section 5.1).
    pub const PAPER: ModelParams = ModelParams {
        tau_z: 1.0,
        tau_phi: 2.4,
        tau_theta: 2.4,
    };

    /// Checks ranges.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check(
            "model.tau_z",
            self.tau_z,
            self.tau_z > 0.0 && self.tau_z < 10.0,
            "must be in (0, 10) s",
        )?;
        check(
            "model.tau_phi",
            self.tau_phi,
            self.tau_phi > 0.0 && self.tau_phi < 10.0,
            "must be in (0, 10) s",
        )?;
        check(
            "model.tau_theta",
            self.tau_theta,
            self.tau_theta > 0.0 && self.tau_theta < 10.0,
            "must be in (0, 10) s",
        )
    }
}

/// Standard deviations of the measurement noise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoiseParams {
    /// Position noise, m.
    pub pos_m: f64,
    /// Velocity noise, m/s.
    pub vel_mps: f64,
    /// Attitude noise, rad.
    pub att_rad: f64,
}

/// Wind: a steady part plus gusts (first-order Gauss-Markov per axis, seeded).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct WindParams {
    /// Steady wind velocity, world frame.
    pub steady_mps: [f64; 3],
    /// Stationary standard deviation of the gust velocity per axis.
    pub gust_std_mps: f64,
    /// Correlation time of the gusts.
    pub gust_tau_s: f64,
}

/// The simulated "real" vehicle. Deliberately not the controller's model: see
/// `config/vehicles/ardrone.toml` for the reason behind every default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleParams {
    /// Physics (RK4) rate, Hz; at least 200.
    pub physics_hz: f64,
    /// Measurement rate, Hz; must divide physics_hz.
    pub measurement_hz: f64,
    /// Roll response time constant, s (eq. 4).
    pub tau_phi: f64,
    /// Pitch response time constant, s (eq. 4).
    pub tau_theta: f64,
    /// Roll gain k_phi of eq. 4.
    pub k_phi: f64,
    /// Pitch gain k_theta of eq. 4.
    pub k_theta: f64,
    /// Input delay of the attitude commands, s.
    pub att_delay_s: f64,
    /// Natural frequency of the second-order vertical-velocity response, rad/s.
    pub vz_wn_radps: f64,
    /// Damping ratio of the vertical-velocity response.
    pub vz_zeta: f64,
    /// Input delay of the vertical-velocity command, s.
    pub vz_delay_s: f64,
    /// Linear drag per axis, 1/s (acceleration = -drag * airspeed).
    pub drag_per_s: [f64; 3],
    /// Command limits (saturation).
    pub limits: Limits,
    /// Measurement noise.
    pub noise: NoiseParams,
    /// Wind.
    #[serde(default)]
    pub wind: WindParams,
}

impl VehicleParams {
    /// Checks ranges and consistency.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check(
            "vehicle.physics_hz",
            self.physics_hz,
            self.physics_hz >= 200.0 && self.physics_hz <= 10_000.0,
            "must be in [200, 10000] Hz",
        )?;
        check(
            "vehicle.measurement_hz",
            self.measurement_hz,
            self.measurement_hz > 0.0 && self.measurement_hz <= self.physics_hz,
            "must be in (0, physics_hz]",
        )?;
        let ratio = self.physics_hz / self.measurement_hz;
        check(
            "vehicle.measurement_hz",
            self.measurement_hz,
            (ratio - ratio.round()).abs() < 1e-9,
            "physics_hz must be a whole multiple of it",
        )?;
        for (f, v) in [
            ("vehicle.tau_phi", self.tau_phi),
            ("vehicle.tau_theta", self.tau_theta),
        ] {
            check(f, v, v > 0.0 && v < 10.0, "must be in (0, 10) s")?;
        }
        for (f, v) in [
            ("vehicle.k_phi", self.k_phi),
            ("vehicle.k_theta", self.k_theta),
        ] {
            check(f, v, v > 0.2 && v < 5.0, "must be in (0.2, 5)")?;
        }
        for (f, v) in [
            ("vehicle.att_delay_s", self.att_delay_s),
            ("vehicle.vz_delay_s", self.vz_delay_s),
        ] {
            check(f, v, (0.0..=1.0).contains(&v), "must be in [0, 1] s")?;
        }
        check(
            "vehicle.vz_wn_radps",
            self.vz_wn_radps,
            self.vz_wn_radps > 0.0 && self.vz_wn_radps < 100.0,
            "must be in (0, 100) rad/s",
        )?;
        check(
            "vehicle.vz_zeta",
            self.vz_zeta,
            self.vz_zeta > 0.0 && self.vz_zeta < 5.0,
            "must be in (0, 5)",
        )?;
        for v in self.drag_per_s {
            check(
                "vehicle.drag_per_s",
                v,
                (0.0..5.0).contains(&v),
                "must be in [0, 5) 1/s",
            )?;
        }
        self.limits.validate()?;
        for (f, v) in [
            ("vehicle.noise.pos_m", self.noise.pos_m),
            ("vehicle.noise.vel_mps", self.noise.vel_mps),
            ("vehicle.noise.att_rad", self.noise.att_rad),
        ] {
            check(f, v, (0.0..1.0).contains(&v), "must be in [0, 1)")?;
        }
        for v in self.wind.steady_mps {
            check(
                "vehicle.wind.steady_mps",
                v,
                v.abs() < 20.0,
                "must be below 20 m/s",
            )?;
        }
        check(
            "vehicle.wind.gust_std_mps",
            self.wind.gust_std_mps,
            (0.0..10.0).contains(&self.wind.gust_std_mps),
            "must be in [0, 10) m/s",
        )?;
        if self.wind.gust_std_mps > 0.0 {
            check(
                "vehicle.wind.gust_tau_s",
                self.wind.gust_tau_s,
                self.wind.gust_tau_s > 0.0,
                "must be > 0 when gusts are on",
            )?;
        }
        Ok(())
    }

    /// Loads and validates a vehicle file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let v: Self = load_toml(path)?;
        v.validate()?;
        Ok(v)
    }
}
