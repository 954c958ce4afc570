//! The message structs. Field order matches the `.msg` files in `schemas/` (CDR is positional).

use serde::{Deserialize, Serialize};
use serde_big_array::BigArray;

#[cfg(feature = "iceoryx2")]
use iceoryx2::prelude::ZeroCopySend;

/// Most reference points a [`ReferenceWindow`] can carry (horizon 127 plus the current point).
pub const MAX_REF_POINTS: usize = 128;

/// Sequence number and simulated-time stamp carried by every message.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "iceoryx2", derive(ZeroCopySend))]
#[cfg_attr(feature = "iceoryx2", type_name("flatflow_msgs/msg/SeqStamp"))]
pub struct SeqStamp {
    /// Per-publisher sequence number, from 0.
    pub seq: u64,
    /// Simulated time since the start of the run, nanoseconds.
    pub stamp_ns: u64,
}

impl SeqStamp {
    /// A header at this simulated time (seq is filled in by the publisher).
    pub fn at(stamp_ns: u64) -> Self {
        Self { seq: 0, stamp_ns }
    }
    /// The stamp in seconds.
    pub fn t_s(&self) -> f64 {
        self.stamp_ns as f64 * 1e-9
    }
}

/// Noisy measurement of the vehicle.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "iceoryx2", derive(ZeroCopySend))]
#[cfg_attr(feature = "iceoryx2", type_name("flatflow_msgs/msg/Measurement"))]
pub struct Measurement {
    /// Header.
    pub header: SeqStamp,
    /// Position, world frame.
    pub pos_m: [f64; 3],
    /// Velocity, world frame.
    pub vel_mps: [f64; 3],
    /// Roll, pitch, yaw.
    pub att_rad: [f64; 3],
}
message!(Measurement, schema!("Measurement.msg"), |m| [
    m.pos_m, m.vel_mps, m.att_rad
]
.concat());

/// Ground truth of the vehicle (evaluation only).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "iceoryx2", derive(ZeroCopySend))]
#[cfg_attr(feature = "iceoryx2", type_name("flatflow_msgs/msg/TrueState"))]
pub struct TrueState {
    /// Header.
    pub header: SeqStamp,
    /// Position.
    pub pos_m: [f64; 3],
    /// Velocity.
    pub vel_mps: [f64; 3],
    /// Acceleration.
    pub acc_mps2: [f64; 3],
    /// Roll, pitch, yaw.
    pub att_rad: [f64; 3],
    /// Wind velocity acting on the vehicle.
    pub wind_mps: [f64; 3],
    /// Command acting after delay and saturation: zd [m/s], phi [rad], theta [rad], psid [rad/s].
    pub cmd_applied: [f64; 4],
}
message!(TrueState, schema!("TrueState.msg"), |m| {
    [
        &m.pos_m[..],
        &m.vel_mps,
        &m.acc_mps2,
        &m.att_rad,
        &m.wind_mps,
        &m.cmd_applied,
    ]
    .concat()
});

/// Estimated flat state (eq. 16).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "iceoryx2", derive(ZeroCopySend))]
#[cfg_attr(feature = "iceoryx2", type_name("flatflow_msgs/msg/FlatState"))]
pub struct FlatState {
    /// Header.
    pub header: SeqStamp,
    /// x, y, z.
    pub pos_m: [f64; 3],
    /// xd, yd, zd.
    pub vel_mps: [f64; 3],
    /// xdd, ydd, 0 (eq. 18 takes zdd = 0).
    pub acc_mps2: [f64; 3],
    /// psi.
    pub yaw_rad: f64,
    /// Sequence number of the measurement this estimate incorporates.
    pub meas_seq: u64,
    /// Real time: wall clock (Unix ns) when the estimator published it (0 in lock-step).
    pub published_wall_ns: u64,
}
message!(FlatState, schema!("FlatState.msg"), |m| {
    [&m.pos_m[..], &m.vel_mps, &m.acc_mps2, &[m.yaw_rad]].concat()
});

/// One reference sample in flat space.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "iceoryx2", derive(ZeroCopySend))]
#[cfg_attr(feature = "iceoryx2", type_name("flatflow_msgs/msg/RefPoint"))]
pub struct RefPoint {
    /// Position.
    pub pos_m: [f64; 3],
    /// Velocity.
    pub vel_mps: [f64; 3],
    /// Acceleration.
    pub acc_mps2: [f64; 3],
    /// Jerk.
    pub jerk_mps3: [f64; 3],
    /// Yaw.
    pub yaw_rad: f64,
    /// Yaw rate.
    pub yaw_rate_radps: f64,
}

impl RefPoint {
    /// Every field finite; a straight loop the compiler vectorizes (no iterator chain).
    fn all_finite(&self) -> bool {
        let mut ok = self.yaw_rad.is_finite() & self.yaw_rate_radps.is_finite();
        for a in [&self.pos_m, &self.vel_mps, &self.acc_mps2, &self.jerk_mps3] {
            for v in a {
                ok &= v.is_finite();
            }
        }
        ok
    }

    fn floats(&self) -> impl Iterator<Item = f64> + '_ {
        self.pos_m
            .iter()
            .chain(&self.vel_mps)
            .chain(&self.acc_mps2)
            .chain(&self.jerk_mps3)
            .chain([&self.yaw_rad, &self.yaw_rate_radps])
            .copied()
    }
}

/// The reference for one control tick.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "iceoryx2", derive(ZeroCopySend))]
#[cfg_attr(feature = "iceoryx2", type_name("flatflow_msgs/msg/ReferenceWindow"))]
pub struct ReferenceWindow {
    /// Header; stamp is the tick time.
    pub header: SeqStamp,
    /// Control tick index.
    pub tick: u64,
    /// Spacing of the points.
    pub dt_s: f64,
    /// Number of valid points.
    pub len: u32,
    /// 1 when a learned shaper changed this window.
    pub shaped: u8,
    /// 1 when the shaper fell back to the raw reference.
    pub fallback: u8,
    /// points[i] is the reference at stamp + i * dt_s.
    #[serde(with = "BigArray")]
    pub points: [RefPoint; MAX_REF_POINTS],
}
message!(
    ReferenceWindow,
    schema!("ReferenceWindow.msg", "RefPoint"),
    |m| {
        let mut v = vec![m.dt_s];
        v.extend(m.points.iter().flat_map(RefPoint::floats));
        v
    },
    all_finite = |m| m.dt_s.is_finite() && m.points.iter().all(RefPoint::all_finite)
);

impl Default for ReferenceWindow {
    fn default() -> Self {
        Self {
            header: SeqStamp::default(),
            tick: 0,
            dt_s: 0.0,
            len: 0,
            shaped: 0,
            fallback: 0,
            points: [RefPoint::default(); MAX_REF_POINTS],
        }
    }
}

impl ReferenceWindow {
    /// The valid points.
    pub fn valid(&self) -> &[RefPoint] {
        &self.points[..(self.len as usize).min(MAX_REF_POINTS)]
    }
}

/// Command mode: nominal.
pub const MODE_NOMINAL: u8 = 0;
/// Command mode: fallback on the shifted previous plan.
pub const MODE_SHIFTED_PLAN: u8 = 1;
/// Command mode: fallback hover.
pub const MODE_HOVER: u8 = 2;

/// The command of one control tick (eq. 2).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "iceoryx2", derive(ZeroCopySend))]
#[cfg_attr(feature = "iceoryx2", type_name("flatflow_msgs/msg/Command"))]
pub struct Command {
    /// Header; stamp is the tick time.
    pub header: SeqStamp,
    /// Control tick index this command answers.
    pub tick: u64,
    /// Commanded vertical velocity.
    pub zd_cmd_mps: f64,
    /// Commanded roll.
    pub phi_cmd_rad: f64,
    /// Commanded pitch.
    pub theta_cmd_rad: f64,
    /// Commanded yaw rate.
    pub psid_cmd_radps: f64,
    /// MODE_NOMINAL, MODE_SHIFTED_PLAN or MODE_HOVER.
    pub mode: u8,
    /// Real time: `published_wall_ns` of the flat state it was computed from (0 in lock-step).
    pub flat_published_wall_ns: u64,
    /// Real time: wall clock (Unix ns) when the controller published it (0 in lock-step).
    pub published_wall_ns: u64,
}
message!(Command, schema!("Command.msg"), |m| {
    vec![
        m.zd_cmd_mps,
        m.phi_cmd_rad,
        m.theta_cmd_rad,
        m.psid_cmd_radps,
    ]
});

impl Command {
    /// The command as [zd, phi, theta, psid].
    pub fn as_array(&self) -> [f64; 4] {
        [
            self.zd_cmd_mps,
            self.phi_cmd_rad,
            self.theta_cmd_rad,
            self.psid_cmd_radps,
        ]
    }
}

/// Diagnostics status: QP solved.
pub const STATUS_SOLVED: u8 = 0;
/// Diagnostics status: QP solved with reduced accuracy.
pub const STATUS_ALMOST_SOLVED: u8 = 1;
/// Diagnostics status: solve failed, fallback used.
pub const STATUS_FAILED: u8 = 2;
/// Diagnostics status: no bound active; the optimum is the unconstrained (LQ) one.
pub const STATUS_CLOSED_FORM: u8 = 3;
/// Diagnostics status: PD controller, no QP.
pub const STATUS_PD: u8 = 4;
/// Diagnostics status: the previous active set, re-solved with its bounds as equalities,
/// met every KKT condition (exact optimum, no Clarabel call).
pub const STATUS_ACTIVE_SET: u8 = 5;

/// Deterministic controller diagnostics.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "iceoryx2", derive(ZeroCopySend))]
#[cfg_attr(feature = "iceoryx2", type_name("flatflow_msgs/msg/ControllerDiag"))]
pub struct ControllerDiag {
    /// Header.
    pub header: SeqStamp,
    /// Control tick.
    pub tick: u64,
    /// One of the STATUS_* constants.
    pub status: u8,
    /// Interior-point iterations summed over the axes solved this tick.
    pub iterations: u32,
    /// Number of inequality bounds active at the optimum.
    pub active_bounds: u32,
    /// Fallbacks used so far in this run.
    pub fallback_count: u32,
    /// Optimal cost (sum over axes).
    pub cost: f64,
    /// Position predicted one tick ahead.
    pub predicted_pos_m: [f64; 3],
    /// Why this tick fell back: one of the FAILURE_* constants.
    pub failure: u8,
    /// The axis that failed: 0 none, 1 x, 2 y, 3 z, 4 yaw.
    pub failure_axis: u8,
    /// With FAILURE_SOLVER_STATUS: Clarabel's `SolverStatus` (schemas/ControllerDiag.msg).
    pub solver_status: u8,
}

/// Diagnostics failure: none.
pub const FAILURE_NONE: u8 = 0;
/// Diagnostics failure: non-finite flat state or a window shorter than the horizon.
pub const FAILURE_INPUT: u8 = 1;
/// Diagnostics failure: Clarabel refused the tick's data update.
pub const FAILURE_DATA_UPDATE: u8 = 2;
/// Diagnostics failure: Clarabel stopped without a solution (see `solver_status`).
pub const FAILURE_SOLVER_STATUS: u8 = 3;
/// Diagnostics failure: the solution was not finite.
pub const FAILURE_NON_FINITE: u8 = 4;
message!(ControllerDiag, schema!("ControllerDiag.msg"), |m| {
    [&[m.cost][..], &m.predicted_pos_m].concat()
});

/// Wall-clock timing (non-deterministic by nature).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "iceoryx2", derive(ZeroCopySend))]
#[cfg_attr(feature = "iceoryx2", type_name("flatflow_msgs/msg/Timing"))]
pub struct Timing {
    /// Header.
    pub header: SeqStamp,
    /// Control tick.
    pub tick: u64,
    /// Controller compute time.
    pub solve_time_ns: u64,
}
message!(Timing, schema!("Timing.msg"), |_m| Vec::new());

/// Clock phase: running.
pub const PHASE_RUNNING: u8 = 0;
/// Clock phase: end of run.
pub const PHASE_END: u8 = 1;

/// Control-tick clock published by the plant.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "iceoryx2", derive(ZeroCopySend))]
#[cfg_attr(feature = "iceoryx2", type_name("flatflow_msgs/msg/Clock"))]
pub struct Clock {
    /// Header; stamp is the tick time.
    pub header: SeqStamp,
    /// Control tick index.
    pub tick: u64,
    /// PHASE_RUNNING or PHASE_END.
    pub phase: u8,
}
message!(Clock, schema!("Clock.msg"), |_m| Vec::new());

/// Real-time diagnostics of one control tick (wall clock; real-time mode only).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "iceoryx2", derive(ZeroCopySend))]
#[cfg_attr(feature = "iceoryx2", type_name("flatflow_msgs/msg/RealtimeDiag"))]
pub struct RealtimeDiag {
    /// Header; stamp is the tick time.
    pub header: SeqStamp,
    /// Control tick.
    pub tick: u64,
    /// Wall clock (Unix ns) when the tick's measurement and clock were published.
    pub measurement_wall_ns: u64,
    /// From the measurement to the estimator publishing the flat state the command used, ns
    /// (this and the next three: 0 when no command of this tick was applied within it).
    pub flat_published_ns: i64,
    /// From the measurement to the controller publishing the command, ns.
    pub command_published_ns: i64,
    /// From the measurement to the plant receiving the command, ns.
    pub command_received_ns: i64,
    /// From the measurement to the plant applying the command, ns: the end-to-end latency.
    pub command_applied_ns: i64,
    /// Lateness of the tick's measurement against its schedule.
    pub jitter_ns: i64,
    /// Ticks since the newest applied command.
    pub command_age_ticks: u32,
    /// 1 when the plant held hover because the newest command was too old.
    pub failsafe: u8,
}
message!(RealtimeDiag, schema!("RealtimeDiag.msg"), |_m| Vec::new());
