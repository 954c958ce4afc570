//! Reference trajectories: files, options, sampling, feasibility checks.
//! (Interface stub; the implementation lives with the minimum-snap generator.)

use crate::params::{ConfigError, Limits, ModelParams};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A trajectory file (`config/trajectories/*.toml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrajectorySpec {
    /// Short name.
    pub name: String,
    /// What it is for and why it is shaped so.
    #[serde(default)]
    pub description: String,
    /// The last waypoint connects back to the first.
    pub closed: bool,
    /// Default number of loops (closed trajectories only).
    #[serde(default = "one")]
    pub loops: u32,
    /// Waypoints, m.
    pub waypoints_m: Vec<[f64; 3]>,
    /// Yaw at each waypoint, rad (default all 0).
    #[serde(default)]
    pub yaw_rad: Vec<f64>,
    /// Time of each segment, s: one per waypoint when closed, one fewer when open.
    pub segment_times_s: Vec<f64>,
}

fn one() -> u32 {
    1
}

/// How to fly a spec.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrajectoryOptions {
    /// Loops (closed only); overrides the file's default when set.
    pub loops: Option<u32>,
    /// Fly the waypoints in reverse order.
    pub reverse: bool,
    /// Multiply every segment time by this (> 1 is slower).
    pub time_scale: f64,
}

impl Default for TrajectoryOptions {
    fn default() -> Self {
        Self { loops: None, reverse: false, time_scale: 1.0 }
    }
}

/// A sample of the reference: position and derivatives, yaw and yaw rate.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RefSample {
    /// Position.
    pub pos: [f64; 3],
    /// Velocity.
    pub vel: [f64; 3],
    /// Acceleration.
    pub acc: [f64; 3],
    /// Jerk.
    pub jerk: [f64; 3],
    /// Yaw.
    pub yaw: f64,
    /// Yaw rate.
    pub yaw_rate: f64,
}

/// Why a trajectory could not be built.
#[derive(Debug, thiserror::Error)]
pub enum TrajectoryError {
    /// File problem.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// Spec inconsistent.
    #[error("trajectory {name}: {why}")]
    BadSpec {
        /// Trajectory name.
        name: String,
        /// What is wrong.
        why: String,
    },
    /// The QP could not be solved.
    #[error("trajectory {name}: minimum-snap QP failed: {why}")]
    Solve {
        /// Trajectory name.
        name: String,
        /// Solver status.
        why: String,
    },
}

/// A generated trajectory.
#[derive(Debug, Clone)]
pub struct Trajectory {
    _private: (),
}

impl TrajectorySpec {
    /// Loads and validates a spec.
    pub fn load(_path: &Path) -> Result<Self, TrajectoryError> {
        todo!()
    }
}

impl Trajectory {
    /// Generates the minimum-snap trajectory; starts and ends at rest.
    pub fn generate(_spec: &TrajectorySpec, _opts: &TrajectoryOptions) -> Result<Self, TrajectoryError> {
        todo!()
    }
    /// Total duration, s.
    pub fn duration_s(&self) -> f64 {
        todo!()
    }
    /// Sample at time t (clamped to [0, duration]).
    pub fn sample(&self, _t: f64) -> RefSample {
        todo!()
    }
}

/// What the inverse map demands along a trajectory, against the limits.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CheckReport {
    /// Largest |roll or pitch command|, rad, and when.
    pub max_tilt_rad: (f64, f64),
    /// Largest |vertical speed command|, m/s, and when.
    pub max_vz_mps: (f64, f64),
    /// Largest |yaw rate command|, rad/s, and when.
    pub max_yaw_rate_radps: (f64, f64),
    /// Fraction of samples where any limit is exceeded.
    pub violating_fraction: f64,
    /// True when no sample exceeds a limit.
    pub feasible: bool,
}

/// Samples the trajectory every `dt` and runs the inverse map (corrected eq. 19).
pub fn check(_traj: &Trajectory, _model: &ModelParams, _limits: &Limits, _dt: f64) -> CheckReport {
    todo!()
}
