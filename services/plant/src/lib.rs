//! Plant service: the simulated vehicle and the clock of the run.
//!
//! Lock-step protocol: at each control tick the plant publishes the measurement and true
//! state of that instant, then the tick's `Clock`, then waits for the `Command` of that tick;
//! it integrates until the next tick, publishing measurements at the measurement rate. After
//! the last tick it publishes a final measurement and a `Clock` with phase END.
#![deny(missing_docs)]

use flatflow_bus::{recv_matching, Bus, Publisher};
use flatflow_core::config::RunConfig;
use flatflow_core::dynamics::{Measured, Truth, Vehicle};
use flatflow_core::flatness::Input;
use flatflow_core::trajectory::Trajectory;
use flatflow_msgs::{self as msg, topics, SeqStamp, ServiceKind};
use flatflow_service::{
    input_from_msg, measurement_ns, measurements_per_tick, Checked, Counted, Endpoints,
    ServiceError, ServiceOptions,
};

/// What the plant did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PlantStats {
    /// Control ticks run.
    pub ticks: u64,
    /// Measurements published.
    pub measurements: u64,
    /// Commands for an older tick that were skipped.
    pub stale_commands: u64,
    /// Real-time mode: ticks flown on the failsafe hover because commands were too old.
    pub failsafe_ticks: u64,
}

/// The plant, with its bus endpoints created (ready for the run).
pub struct Plant<B: Bus> {
    vehicle: Vehicle,
    meas_pub: Counted<B::Pub<msg::Measurement>>,
    truth_pub: Counted<B::Pub<msg::TrueState>>,
    clock_pub: Counted<B::Pub<msg::Clock>>,
    cmd_sub: Checked<B::Sub<msg::Command>>,
    rt_pub: Option<Counted<B::Pub<msg::RealtimeDiag>>>,
    endpoints: Endpoints<B>,
    n_ticks: u64,
    meas_per_tick: u64,
    steps_per_meas: u64,
    meas_ns: u64,
    opts: ServiceOptions,
    stats: PlantStats,
}

impl<B: Bus> Plant<B> {
    /// The plant of a flight along `traj`: hovering at its start, running for the
    /// trajectory plus the settle time ([`RunConfig::run_ticks`]).
    pub fn for_trajectory(
        bus: &B,
        cfg: &RunConfig,
        traj: &Trajectory,
        opts: ServiceOptions,
    ) -> Result<Self, ServiceError> {
        let start = traj.sample(0.0);
        let n_ticks = cfg.run_ticks(traj.duration_s());
        Self::new(bus, cfg, (start.pos, start.yaw), n_ticks, opts)
    }

    /// Creates the vehicle hovering at `start` (position, yaw) and the bus endpoints.
    pub fn new(
        bus: &B,
        cfg: &RunConfig,
        start: ([f64; 3], f64),
        n_ticks: u64,
        opts: ServiceOptions,
    ) -> Result<Self, ServiceError> {
        let v = &cfg.vehicle;
        let meas_per_tick = measurements_per_tick(cfg);
        let mut e = Endpoints::new(bus, ServiceKind::Plant, opts.run)?;
        Ok(Self {
            vehicle: Vehicle::new(v, start.0, start.1, cfg.seed),
            meas_pub: e.publisher(topics::MEASUREMENT)?,
            truth_pub: e.publisher(topics::TRUE_STATE)?,
            clock_pub: e.publisher(topics::CLOCK)?,
            cmd_sub: e.subscriber(topics::COMMAND)?,
            rt_pub: opts
                .realtime
                .map(|_| e.publisher(topics::REALTIME))
                .transpose()?,
            endpoints: e,
            n_ticks,
            meas_per_tick,
            steps_per_meas: (v.physics_hz / v.measurement_hz).round() as u64,
            meas_ns: measurement_ns(cfg),
            opts,
            stats: PlantStats::default(),
        })
    }

    /// Runs the whole flight: in lock-step, or paced by the wall clock in real-time mode.
    pub fn run(mut self) -> Result<PlantStats, ServiceError> {
        if let Some(rt) = self.opts.realtime {
            return self.run_realtime(rt);
        }
        let mut index = 0u64; // measurement index; stamp = index * meas_ns
        for tick in 0..self.n_ticks {
            let mut u = Input::default();
            for j in 0..self.meas_per_tick {
                self.publish_sample(index)?;
                if j == 0 {
                    u = self.command_for(tick, index * self.meas_ns)?;
                }
                for _ in 0..self.steps_per_meas {
                    self.vehicle.step(&u);
                }
                index += 1;
            }
            self.stats.ticks += 1;
        }
        self.finish(index)
    }

    /// Final measurement, END clock, report.
    fn finish(mut self, index: u64) -> Result<PlantStats, ServiceError> {
        self.publish_sample(index)?;
        let end = msg::Clock {
            header: SeqStamp::at(index * self.meas_ns),
            tick: self.n_ticks,
            phase: msg::PHASE_END,
        };
        self.clock_pub.publish(end)?;
        self.endpoints.report(end.header.stamp_ns)?;
        Ok(self.stats)
    }

    fn publish_sample(&mut self, index: u64) -> Result<(), ServiceError> {
        let stamp = index * self.meas_ns;
        let m = self.vehicle.measure();
        self.meas_pub.publish(measurement_msg(&m, stamp))?;
        self.truth_pub
            .publish(truth_msg(&self.vehicle.truth(), stamp))?;
        self.stats.measurements += 1;
        Ok(())
    }

    /// Publishes the tick's clock and waits for its command.
    fn command_for(&mut self, tick: u64, stamp: u64) -> Result<Input, ServiceError> {
        let clock = msg::Clock {
            header: SeqStamp::at(stamp),
            tick,
            phase: msg::PHASE_RUNNING,
        };
        self.clock_pub.publish(clock)?;
        // Only the tick just announced: an older command is stale, a newer one was never asked
        // for (forged or confused); both are skipped and counted.
        let got = recv_matching(&mut self.cmd_sub, self.opts.timeout, |c| c.tick == tick)?;
        let Some((cmd, skipped)) = got else {
            return Err(ServiceError::Timeout {
                service: "plant",
                what: format!("command for tick {tick}"),
                peer: "controller",
                waited: self.opts.timeout,
            });
        };
        self.stats.stale_commands += skipped;
        Ok(input_from_msg(&cmd))
    }
}

mod command_rules;
mod realtime;

fn measurement_msg(m: &Measured, stamp: u64) -> msg::Measurement {
    msg::Measurement {
        header: SeqStamp::at(stamp),
        pos_m: m.pos,
        vel_mps: m.vel,
        att_rad: m.att,
    }
}

fn truth_msg(t: &Truth, stamp: u64) -> msg::TrueState {
    msg::TrueState {
        header: SeqStamp::at(stamp),
        pos_m: t.state.pos,
        vel_mps: t.state.vel,
        acc_mps2: t.acc,
        att_rad: t.state.att,
        wind_mps: t.wind,
        cmd_applied: t.cmd_applied,
    }
}
