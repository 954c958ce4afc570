//! What every flatflow service shares: its endpoints made through the registry, counted for
//! the end-of-run report and checked for plausibility on receipt ([`Endpoints`]), the run's
//! facts those checks use, conversions between bus messages and the maths types, the
//! lock-step timeout, real-time scheduling, the start-up handshake across processes
//! ([`handshake`]) and the common error type.
#![deny(missing_docs)]

mod endpoints;
mod go;
pub mod handshake;
mod priority;
pub mod stages;

pub use endpoints::{Checked, Counted, Endpoints};
pub use go::{Go, Patience, Polled, GO_POLL, HANDSHAKE_LIMIT};
pub use handshake::{wait_for_peers, Greeter, HandshakeError};
pub use priority::{priority_for, set_realtime_priority, PRIORITY_RANGE};

use flatflow_bus::BusError;
use flatflow_core::config::RunConfig;
use flatflow_core::flatness::{FlatState, Input};
use flatflow_core::trajectory::RefSample;
use flatflow_msgs as msg;
use std::time::Duration;

/// How long a service that must also watch for the END clock waits for its main input
/// before looking again (estimator, shaper): after the last input, the END is noticed this
/// late at most.
pub const END_POLL: Duration = Duration::from_millis(5);

/// Settings every service takes besides the run configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServiceOptions {
    /// How long a lock-step wait may last before the run ends with an error naming the peer
    /// (a service's first input, before the plant's go, may also wait out the handshake:
    /// [`Go::first_input_deadline`]).
    pub timeout: Duration,
    /// Real-time mode instead of lock-step (`None`: lock-step).
    pub realtime: Option<Realtime>,
    /// What the run is, for the plausibility checks of every received message (`None`:
    /// ranges and sequence numbers only; the registry's builder always sets it).
    pub run: Option<msg::RunFacts>,
}

impl Default for ServiceOptions {
    fn default() -> Self {
        Self {
            timeout: Duration::from_secs(10),
            realtime: None,
            run: None,
        }
    }
}

/// Measurements per control tick (the plant publishes the clock with every n-th one).
pub fn measurements_per_tick(cfg: &RunConfig) -> u64 {
    (cfg.vehicle.measurement_hz / cfg.controller.rate_hz).round() as u64
}

/// Simulated time between measurements, ns.
pub fn measurement_ns(cfg: &RunConfig) -> u64 {
    (1e9 / cfg.vehicle.measurement_hz).round() as u64
}

/// The facts of a flight under `cfg` along a trajectory of `trajectory_s` seconds with
/// reference windows of `window_len` points: what every receiver checks messages against.
pub fn run_facts(cfg: &RunConfig, trajectory_s: f64, window_len: usize) -> msg::RunFacts {
    msg::RunFacts {
        tick_ns: measurement_ns(cfg) * measurements_per_tick(cfg),
        measurement_ns: measurement_ns(cfg),
        ticks: cfg.run_ticks(trajectory_s),
        window_len: window_len as u32,
        window_dt_s: 1.0 / cfg.controller.rate_hz,
    }
}

/// Real-time mode: the plant paces itself on the wall clock and never waits for a command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Realtime {
    /// Simulated seconds per wall second (1 = real time).
    pub speed: f64,
    /// The plant holds hover when its newest command is older than this many ticks.
    pub max_command_age_ticks: u32,
    /// SCHED_FIFO priority of the services on the control path (None: the default policy);
    /// every service takes its own from it with [`priority_for`].
    pub priority: Option<u8>,
}

impl Default for Realtime {
    fn default() -> Self {
        Self {
            speed: 1.0,
            max_command_age_ticks: 3,
            priority: None,
        }
    }
}

/// Errors of a service.
#[derive(Debug, thiserror::Error)]
pub enum ServiceError {
    /// The bus failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// The end-of-run report cannot hold what the service opened.
    #[error(transparent)]
    Report(#[from] msg::ReportError),
    /// A lock-step wait timed out.
    #[error("{service}: no {what} within {waited:?} (is the {peer} running?)")]
    Timeout {
        /// This service.
        service: &'static str,
        /// What it waited for.
        what: String,
        /// The silent service.
        peer: &'static str,
        /// How long it waited.
        waited: Duration,
    },
    /// The configuration cannot be used.
    #[error("{service}: {what}")]
    Config {
        /// This service.
        service: &'static str,
        /// What is wrong.
        what: String,
    },
    /// Real-time scheduling was asked for and refused.
    #[error("SCHED_FIFO priority {priority}: {reason} (it needs root or CAP_SYS_NICE)")]
    Priority {
        /// The priority asked for.
        priority: u8,
        /// What the system said.
        reason: String,
    },
}

/// An error and its causes on one line, `error: cause: cause`: what is logged where an error
/// is said rather than returned.
pub fn error_chain(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        text += &format!(": {c}");
        cause = c.source();
    }
    text
}

/// The wall clock, Unix ns: what the real-time hops of `/plant/realtime` are measured with
/// (one clock for every process of a host; across hosts as good as their synchronization).
pub fn wall_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

/// Simulated time of tick `k` at `rate_hz`, ns.
pub fn tick_ns(k: u64, rate_hz: f64) -> u64 {
    (k as f64 * 1e9 / rate_hz).round() as u64
}

/// Flat state message -> maths type.
pub fn flat_from_msg(m: &msg::FlatState) -> FlatState {
    FlatState {
        x: m.pos_m[0],
        xd: m.vel_mps[0],
        xdd: m.acc_mps2[0],
        y: m.pos_m[1],
        yd: m.vel_mps[1],
        ydd: m.acc_mps2[1],
        z: m.pos_m[2],
        zd: m.vel_mps[2],
        psi: m.yaw_rad,
    }
}

/// Maths flat state -> message (seq is filled in on publish; no wall-clock time).
pub fn flat_to_msg(z: &FlatState, stamp_ns: u64, meas_seq: u64) -> msg::FlatState {
    msg::FlatState {
        header: msg::SeqStamp::at(stamp_ns),
        pos_m: [z.x, z.y, z.z],
        vel_mps: [z.xd, z.yd, z.zd],
        acc_mps2: [z.xdd, z.ydd, 0.0],
        yaw_rad: z.psi,
        meas_seq,
        published_wall_ns: 0,
    }
}

/// Reference sample -> message point.
pub fn ref_to_msg(r: &RefSample) -> msg::RefPoint {
    msg::RefPoint {
        pos_m: r.pos,
        vel_mps: r.vel,
        acc_mps2: r.acc,
        jerk_mps3: r.jerk,
        yaw_rad: r.yaw,
        yaw_rate_radps: r.yaw_rate,
    }
}

/// Message point -> reference sample.
pub fn ref_from_msg(p: &msg::RefPoint) -> RefSample {
    RefSample {
        pos: p.pos_m,
        vel: p.vel_mps,
        acc: p.acc_mps2,
        jerk: p.jerk_mps3,
        yaw: p.yaw_rad,
        yaw_rate: p.yaw_rate_radps,
    }
}

/// The valid points of a window as reference samples.
pub fn window_samples(w: &msg::ReferenceWindow) -> Vec<RefSample> {
    w.valid().iter().map(ref_from_msg).collect()
}

/// Command message -> input.
pub fn input_from_msg(c: &msg::Command) -> Input {
    Input {
        zd_cmd: c.zd_cmd_mps,
        phi_cmd: c.phi_cmd_rad,
        theta_cmd: c.theta_cmd_rad,
        psid_cmd: c.psid_cmd_radps,
    }
}

/// Input -> command message for `tick` (no wall-clock times).
pub fn input_to_msg(u: &Input, tick: u64, stamp_ns: u64, mode: u8) -> msg::Command {
    msg::Command {
        header: msg::SeqStamp::at(stamp_ns),
        tick,
        zd_cmd_mps: u.zd_cmd,
        phi_cmd_rad: u.phi_cmd,
        theta_cmd_rad: u.theta_cmd,
        psid_cmd_radps: u.psid_cmd,
        mode,
        flat_published_wall_ns: 0,
        published_wall_ns: 0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conversions_round_trip() {
        let z = FlatState {
            x: 1.0,
            xd: 2.0,
            xdd: 3.0,
            y: 4.0,
            yd: 5.0,
            ydd: 6.0,
            z: 7.0,
            zd: 8.0,
            psi: 9.0,
        };
        assert_eq!(flat_from_msg(&flat_to_msg(&z, 5, 6)), z);
        let r = RefSample {
            pos: [1.0; 3],
            vel: [2.0; 3],
            acc: [3.0; 3],
            jerk: [4.0; 3],
            yaw: 5.0,
            yaw_rate: 6.0,
        };
        assert_eq!(ref_from_msg(&ref_to_msg(&r)), r);
        let u = Input {
            zd_cmd: 1.0,
            phi_cmd: 2.0,
            theta_cmd: 3.0,
            psid_cmd: 4.0,
        };
        assert_eq!(input_from_msg(&input_to_msg(&u, 1, 2, 0)), u);
        assert_eq!(tick_ns(3, 10.0), 300_000_000);
    }
}
