//! Controller service: FMPC or PD. Per control tick it takes the flat state stamped at the
//! tick and the shaped reference window of the tick, and publishes the command, deterministic
//! diagnostics, and wall-clock timing.
#![deny(missing_docs)]

use flatflow_bus::{recv_matching, Bus, Publisher, Subscriber};
use flatflow_core::config::{ControllerKind, RunConfig};
use flatflow_core::flatness::{FlatState, Input};
use flatflow_core::fmpc::{Failure, Fmpc, FmpcError, FmpcStep, Outcome};
use flatflow_core::pd::Pd;
use flatflow_core::trajectory::RefSample;
use flatflow_msgs::{self as msg, topics, SeqStamp, ServiceKind};
use flatflow_service::{
    flat_from_msg, input_to_msg, wall_ns, window_samples, Checked, Counted, Endpoints, Go,
    Patience, ServiceError, ServiceOptions, END_POLL,
};
use std::time::{Duration, Instant};

/// Reference points PD needs per tick: the current one.
const PD_WINDOW_LEN: usize = 1;

/// Reference points per tick the law of `cfg` needs, without building it (the reference
/// generator's window length).
pub fn window_len(cfg: &RunConfig) -> usize {
    match cfg.controller.kind {
        ControllerKind::Fmpc => cfg.controller.fmpc.window_len(),
        ControllerKind::Pd => PD_WINDOW_LEN,
    }
}

/// The control law.
pub enum Law {
    /// FMPC.
    Fmpc(Box<Fmpc>),
    /// PD with feedback linearization.
    Pd(Pd),
}

/// A tick's result in message form.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickOutput {
    /// Command.
    pub input: Input,
    /// MODE_*.
    pub mode: u8,
    /// Diagnostics.
    pub diag: msg::ControllerDiag,
    /// Why the FMPC fell back this tick, if it did.
    pub failure: Option<Failure>,
}

impl Law {
    /// Builds the law the run config asks for.
    pub fn from_config(cfg: &RunConfig) -> Result<Self, FmpcError> {
        let c = &cfg.controller;
        Ok(match c.kind {
            ControllerKind::Pd => Law::Pd(Pd::new(c.pd)),
            ControllerKind::Fmpc => Law::Fmpc(Box::new(Fmpc::new(
                &c.fmpc,
                &cfg.model,
                &cfg.vehicle.limits,
                1.0 / c.rate_hz,
            )?)),
        })
    }

    /// Reference points this law needs per tick.
    pub fn window_len(&self) -> usize {
        match self {
            Law::Fmpc(f) => f.window_len(),
            Law::Pd(_) => PD_WINDOW_LEN,
        }
    }

    /// One tick.
    pub fn tick(&mut self, z: &FlatState, window: &[RefSample]) -> TickOutput {
        match self {
            Law::Fmpc(f) => fmpc_output(&f.step(z, window)),
            Law::Pd(pd) => {
                let r = window.first().copied().unwrap_or_else(|| hold(z));
                let input = pd.step(z, &r);
                let diag = msg::ControllerDiag {
                    status: msg::STATUS_PD,
                    ..Default::default()
                };
                TickOutput {
                    input,
                    mode: msg::MODE_NOMINAL,
                    diag,
                    failure: None,
                }
            }
        }
    }
}

/// The failure fields of `/controller/diagnostics` (the rest default).
fn failure_fields(f: Option<Failure>) -> msg::ControllerDiag {
    let axis = |name: &str| match name {
        "x" => 1,
        "y" => 2,
        "z" => 3,
        _ => 4,
    };
    let (failure, failure_axis, solver_status) = match f {
        None => (msg::FAILURE_NONE, 0, 0),
        Some(Failure::Input) => (msg::FAILURE_INPUT, 0, 0),
        Some(Failure::Update { axis: a }) => (msg::FAILURE_DATA_UPDATE, axis(a), 0),
        Some(Failure::Status { axis: a, status }) => {
            (msg::FAILURE_SOLVER_STATUS, axis(a), status as u8)
        }
        Some(Failure::NonFinite { axis: a }) => (msg::FAILURE_NON_FINITE, axis(a), 0),
    };
    msg::ControllerDiag {
        failure,
        failure_axis,
        solver_status,
        ..Default::default()
    }
}

/// A reference that holds the current position (PD without a window).
fn hold(z: &FlatState) -> RefSample {
    RefSample {
        pos: [z.x, z.y, z.z],
        yaw: z.psi,
        ..Default::default()
    }
}

fn fmpc_output(s: &FmpcStep) -> TickOutput {
    let (status, mode) = match s.outcome {
        Outcome::Optimal {
            solved: 0, warm: 0, ..
        } => (msg::STATUS_CLOSED_FORM, msg::MODE_NOMINAL),
        Outcome::Optimal { solved: 0, .. } => (msg::STATUS_ACTIVE_SET, msg::MODE_NOMINAL),
        Outcome::Optimal {
            reduced_accuracy: true,
            ..
        } => (msg::STATUS_ALMOST_SOLVED, msg::MODE_NOMINAL),
        Outcome::Optimal { .. } => (msg::STATUS_SOLVED, msg::MODE_NOMINAL),
        Outcome::ShiftedPlan => (msg::STATUS_FAILED, msg::MODE_SHIFTED_PLAN),
        Outcome::Hover => (msg::STATUS_FAILED, msg::MODE_HOVER),
    };
    let diag = msg::ControllerDiag {
        header: SeqStamp::default(),
        tick: 0,
        status,
        iterations: s.iterations,
        active_bounds: s.active_bounds,
        fallback_count: s.fallback_count,
        cost: s.cost,
        predicted_pos_m: [s.z_op.x, s.z_op.y, s.z_op.z],
        ..failure_fields(s.failure)
    };
    TickOutput {
        input: s.input,
        mode,
        diag,
        failure: s.failure,
    }
}

/// The controller service, endpoints created.
pub struct ControllerService<B: Bus> {
    law: Law,
    rate_hz: f64,
    clock_sub: Checked<B::Sub<msg::Clock>>,
    flat_sub: Checked<B::Sub<msg::FlatState>>,
    ref_sub: Checked<B::Sub<msg::ReferenceWindow>>,
    cmd_pub: Counted<B::Pub<msg::Command>>,
    diag_pub: Counted<B::Pub<msg::ControllerDiag>>,
    timing_pub: Counted<B::Pub<msg::Timing>>,
    endpoints: Endpoints<B>,
    opts: ServiceOptions,
    /// Real time: ticks skipped because fresh inputs did not arrive in time.
    skipped_ticks: u64,
    go: Go,
}

impl<B: Bus> ControllerService<B> {
    /// Creates the law and the endpoints.
    pub fn new(bus: &B, cfg: &RunConfig, opts: ServiceOptions) -> Result<Self, ServiceError> {
        let law = Law::from_config(cfg).map_err(|e| ServiceError::Config {
            service: "controller",
            what: e.to_string(),
        })?;
        let mut e = Endpoints::new(bus, ServiceKind::Controller, opts.run)?;
        Ok(Self {
            law,
            rate_hz: cfg.controller.rate_hz,
            clock_sub: e.subscriber(topics::CLOCK)?,
            flat_sub: e.subscriber(topics::FLAT_STATE)?,
            ref_sub: e.subscriber(topics::REFERENCE_SHAPED)?,
            cmd_pub: e.publisher(topics::COMMAND)?,
            diag_pub: e.publisher(topics::CONTROLLER_DIAG)?,
            timing_pub: e.publisher(topics::TIMING)?,
            endpoints: e,
            opts,
            skipped_ticks: 0,
            go: Go::default(),
        })
    }

    /// Waits for the first clock as long as the plant's handshake may last while `go` is
    /// awaited ([`Go::first_input_deadline`]; default: the timeout from the start).
    pub fn with_go(self, go: Go) -> Self {
        Self { go, ..self }
    }

    /// Reference points the law needs.
    pub fn window_len(&self) -> usize {
        self.law.window_len()
    }

    /// Answers every running tick until the END clock. Returns ticks answered.
    pub fn run(mut self) -> Result<u64, ServiceError> {
        let mut patience = Patience::new(self.go.clone(), self.opts.timeout);
        loop {
            let clock_sub = &mut self.clock_sub;
            let Some(mut c) = patience.recv(END_POLL, |t| clock_sub.recv_timeout(t))? else {
                return Err(self.timeout("clock", "plant", patience.waited()));
            };
            if self.opts.realtime.is_some() {
                // Behind the wall clock: answer the newest tick only.
                while let Some(newer) = self.clock_sub.try_recv()? {
                    self.skipped_ticks += u64::from(c.phase != msg::PHASE_END);
                    c = newer;
                }
            }
            if c.phase == msg::PHASE_END {
                if self.skipped_ticks > 0 {
                    tracing::warn!(
                        skipped = self.skipped_ticks,
                        "controller skipped ticks to keep up with real time"
                    );
                }
                self.endpoints.report(c.header.stamp_ns)?;
                return Ok(self.cmd_pub.published());
            }
            self.tick(c.tick, c.header.stamp_ns)?;
            // The wait for the next clock starts once this tick is answered.
            patience.heard();
        }
    }

    fn tick(&mut self, tick: u64, stamp: u64) -> Result<(), ServiceError> {
        // Real time: inputs older than this tick are useless; wait at most half a period.
        let t = match self.opts.realtime {
            Some(rt) => Duration::from_secs_f64(0.5 / self.rate_hz / rt.speed),
            None => self.opts.timeout,
        };
        let flat = recv_matching(&mut self.flat_sub, t, |f| f.header.stamp_ns >= stamp)?;
        let window = match flat {
            Some(_) => recv_matching(&mut self.ref_sub, t, |w| w.tick >= tick)?,
            None => None,
        };
        let (Some((flat, _)), Some((window, _))) = (flat, window) else {
            if self.opts.realtime.is_some() {
                self.skipped_ticks += 1;
                return Ok(());
            }
            let (what, peer) = if flat.is_none() {
                (format!("flat state at {stamp} ns"), "estimator")
            } else {
                (format!("reference window of tick {tick}"), "shaper")
            };
            return Err(self.timeout(&what, peer, self.opts.timeout));
        };
        let started = Instant::now();
        let out = self
            .law
            .tick(&flat_from_msg(&flat), &window_samples(&window));
        let solve_time_ns = started.elapsed().as_nanos() as u64;
        if let Some(failure) = out.failure.filter(|_| out.diag.fallback_count == 1) {
            // Later ones show as fallback_count in /controller/diagnostics.
            tracing::warn!(tick, ?failure, "FMPC fell back");
        }
        let mut command = input_to_msg(&out.input, tick, stamp, out.mode);
        if self.opts.realtime.is_some() {
            command.flat_published_wall_ns = flat.published_wall_ns;
            command.published_wall_ns = wall_ns();
        }
        self.cmd_pub.publish(command)?;
        let diag = msg::ControllerDiag {
            header: SeqStamp::at(stamp),
            tick,
            ..out.diag
        };
        self.diag_pub.publish(diag)?;
        let timing = msg::Timing {
            header: SeqStamp::at(stamp),
            tick,
            solve_time_ns,
        };
        self.timing_pub.publish(timing)?;
        Ok(())
    }

    fn timeout(&self, what: &str, peer: &'static str, waited: Duration) -> ServiceError {
        ServiceError::Timeout {
            service: "controller",
            what: what.to_string(),
            peer,
            waited,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn why_the_fmpc_fell_back_reaches_the_diagnostics() {
        let step = FmpcStep {
            input: Input::default(),
            z_op: FlatState::default(),
            v_op: Default::default(),
            outcome: Outcome::ShiftedPlan,
            iterations: 0,
            active_bounds: 0,
            cost: 0.0,
            fallback_count: 1,
            failure: Some(Failure::Input),
        };
        let out = fmpc_output(&step);
        assert_eq!(out.diag.status, msg::STATUS_FAILED);
        assert_eq!(out.diag.failure, msg::FAILURE_INPUT);
        let status = Failure::Status {
            axis: "z",
            status: flatflow_core::fmpc::SolverStatus::MaxIterations,
        };
        let f = failure_fields(Some(status));
        assert_eq!((f.failure, f.failure_axis, f.solver_status), (3, 3, 7));
        assert_eq!(failure_fields(None).failure, msg::FAILURE_NONE);
    }
}
