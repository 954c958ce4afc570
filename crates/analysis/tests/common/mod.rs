//! Hand-built bags for the analysis tests: a run config and true states along its trajectory.
#![allow(dead_code)] // each test file uses a different part

use flatflow_bag::{BagWriter, BagWriterOptions};
use flatflow_core::config::{ControllerConfig, ControllerKind, RunConfig, ShaperKind};
use flatflow_core::params::{ModelParams, VehicleParams};
use flatflow_core::trajectory::{Trajectory, TrajectoryOptions, TrajectorySpec};
use flatflow_msgs::{topics, ControllerDiag, ReferenceWindow, SeqStamp, Timing, TrueState};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Rate of the hand-written true states, Hz: a multiple of 7 and 10, so that the sampled
/// instants of both rates are true-state stamps (interpolation then adds no error).
pub const TRUTH_HZ: f64 = 70.0;
/// Hover time after the trajectory, s.
pub const SETTLE_S: f64 = 1.0;

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(rel)
}

/// A valid run config flying `trajectory` (a `config/trajectories` name).
pub fn config(label: &str, seed: u64, trajectory: &str) -> RunConfig {
    let traj_path = repo(&format!("config/trajectories/{trajectory}.toml"));
    let cfg = RunConfig {
        label: label.into(),
        seed,
        settle_s: SETTLE_S,
        vehicle: VehicleParams::load(&repo("config/vehicles/ardrone.toml")).expect("vehicle"),
        model: ModelParams::PAPER,
        controller: ControllerConfig {
            kind: ControllerKind::Fmpc,
            rate_hz: 10.0,
            fmpc: Default::default(),
            pd: Default::default(),
        },
        shaper: ShaperKind::None,
        shaper_model: None,
        trajectory: TrajectorySpec::load(&traj_path).expect("trajectory"),
        trajectory_options: TrajectoryOptions::default(),
    };
    cfg.validate().expect("valid config");
    cfg
}

/// The trajectory of a config.
pub fn trajectory(cfg: &RunConfig) -> Trajectory {
    Trajectory::generate(&cfg.trajectory, &cfg.trajectory_options).expect("generate")
}

/// Metadata holding the config, as the logger writes it.
pub fn metadata(cfg: &RunConfig) -> BTreeMap<String, String> {
    BTreeMap::from([
        ("run_config".to_string(), cfg.to_toml()),
        ("git_revision".to_string(), "test".to_string()),
    ])
}

/// True states at [`TRUTH_HZ`] over the trajectory and the settle time, at
/// `desired + offset(t)`.
pub fn true_states(cfg: &RunConfig, offset: impl Fn(f64) -> [f64; 3]) -> Vec<TrueState> {
    let traj = trajectory(cfg);
    let n = ((traj.duration_s() + cfg.settle_s) * TRUTH_HZ).round() as u64;
    (0..=n)
        .map(|i| {
            let stamp_ns = (i as f64 * 1e9 / TRUTH_HZ).round() as u64;
            let t = stamp_ns as f64 * 1e-9;
            let (p, d) = (traj.sample(t).pos, offset(t));
            TrueState {
                header: SeqStamp { seq: i, stamp_ns },
                pos_m: std::array::from_fn(|a| p[a] + d[a]),
                ..Default::default()
            }
        })
        .collect()
}

/// Writes a bag with this metadata and these true states; returns its path.
pub fn write_bag(
    path: &Path,
    metadata: &BTreeMap<String, String>,
    states: &[TrueState],
    options: BagWriterOptions,
) -> PathBuf {
    let mut w = BagWriter::create_with(path, metadata, options).expect("create bag");
    for s in states {
        w.write_msg(&topics::TRUE_STATE, s).expect("write");
    }
    w.finish().expect("finish");
    path.to_owned()
}

/// A finished bag of `cfg` whose true states are off the desired path by a constant.
pub fn offset_bag(dir: &Path, name: &str, cfg: &RunConfig, offset: [f64; 3]) -> PathBuf {
    let states = true_states(cfg, |_| offset);
    write_bag(&dir.join(name), &metadata(cfg), &states, Default::default())
}

/// Controller diagnostics of `n` ticks: status cycling through `statuses`, and the running
/// fallback count going up by one at each tick listed in `fallback_at`.
pub fn diagnostics(n: u64, statuses: &[u8], fallback_at: &[u64]) -> Vec<ControllerDiag> {
    (0..n)
        .map(|tick| ControllerDiag {
            header: SeqStamp::at(tick * 100_000_000),
            tick,
            status: statuses[tick as usize % statuses.len()],
            fallback_count: fallback_at.iter().filter(|&&f| f <= tick).count() as u32,
            ..Default::default()
        })
        .collect()
}

/// Timing messages with these solve times, ms.
pub fn timings(solve_ms: &[u64]) -> Vec<Timing> {
    solve_ms
        .iter()
        .enumerate()
        .map(|(tick, ms)| Timing {
            header: SeqStamp::at(tick as u64 * 100_000_000),
            tick: tick as u64,
            solve_time_ns: ms * 1_000_000,
        })
        .collect()
}

/// A shaped reference window whose point 0 is at `pos`.
pub fn shaped_window(tick: u64, pos: [f64; 3], shaped: bool, fallback: bool) -> ReferenceWindow {
    let mut w = ReferenceWindow {
        header: SeqStamp::at(tick * 100_000_000),
        tick,
        dt_s: 0.1,
        len: 2,
        shaped: u8::from(shaped),
        fallback: u8::from(fallback),
        ..Default::default()
    };
    w.points[0].pos_m = pos;
    w
}
