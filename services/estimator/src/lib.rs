//! Estimator service: measurements in, flat states out (one per measurement, same stamp).
#![deny(missing_docs)]

use flatflow_bus::{Bus, Publisher, Subscriber};
use flatflow_core::config::RunConfig;
use flatflow_core::dynamics::Measured;
use flatflow_core::estimator::{Estimator, EstimatorTuning};
use flatflow_msgs::{self as msg, topics, Message, ServiceKind};
use flatflow_service::{
    flat_to_msg, wall_ns, Checked, Counted, Endpoints, Go, Patience, Polled, ServiceError,
    ServiceOptions, END_POLL,
};

/// What the estimator did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EstimatorStats {
    /// Measurements processed.
    pub processed: u64,
    /// Measurements out of order (older than the last), dropped.
    pub out_of_order: u64,
    /// Measurements with a NaN or infinite value, dropped (the filter keeps predicting).
    pub non_finite: u64,
}

/// The estimator service, endpoints created.
pub struct EstimatorService<B: Bus> {
    est: Estimator,
    meas_sub: Checked<B::Sub<msg::Measurement>>,
    clock_sub: Checked<B::Sub<msg::Clock>>,
    flat_pub: Counted<B::Pub<msg::FlatState>>,
    endpoints: Endpoints<B>,
    opts: ServiceOptions,
    last_stamp: Option<u64>,
    stats: EstimatorStats,
    go: Go,
}

impl<B: Bus> EstimatorService<B> {
    /// Creates the endpoints; the filter assumes the vehicle file's noise levels.
    pub fn new(bus: &B, cfg: &RunConfig, opts: ServiceOptions) -> Result<Self, ServiceError> {
        let mut e = Endpoints::new(bus, ServiceKind::Estimator, opts.run)?;
        Ok(Self {
            est: Estimator::new(EstimatorTuning::for_noise(cfg.vehicle.noise)),
            meas_sub: e.subscriber(topics::MEASUREMENT)?,
            clock_sub: e.subscriber(topics::CLOCK)?,
            flat_pub: e.publisher(topics::FLAT_STATE)?,
            endpoints: e,
            opts,
            last_stamp: None,
            stats: EstimatorStats::default(),
            go: Go::default(),
        })
    }

    /// Waits for the first measurement as long as the plant's handshake may last while `go`
    /// is awaited ([`Go::first_input_deadline`]; default: the timeout from the start).
    pub fn with_go(self, go: Go) -> Self {
        Self { go, ..self }
    }

    /// Runs until the plant's END clock and the final measurement it announces.
    pub fn run(mut self) -> Result<EstimatorStats, ServiceError> {
        let mut end_stamp = None;
        let mut patience = Patience::new(self.go.clone(), self.opts.timeout);
        loop {
            while let Some(c) = self.clock_sub.try_recv()? {
                if c.phase == msg::PHASE_END {
                    end_stamp = Some(c.header.stamp_ns);
                }
            }
            if let (Some(end), Some(last)) = (end_stamp, self.last_stamp) {
                if last >= end {
                    self.endpoints.report(end)?;
                    return Ok(self.stats);
                }
            }
            match patience.poll(END_POLL, |t| self.meas_sub.recv_timeout(t))? {
                Polled::Got(m) => self.process(&m)?,
                Polled::TimedOut => {
                    return Err(ServiceError::Timeout {
                        service: "estimator",
                        what: "measurement".into(),
                        peer: "plant",
                        waited: patience.waited(),
                    });
                }
                Polled::Nothing => {}
            }
        }
    }

    fn process(&mut self, m: &msg::Measurement) -> Result<(), ServiceError> {
        let stamp = m.header.stamp_ns;
        if !m.all_finite() {
            self.stats.non_finite += 1;
            tracing::warn!(
                seq = m.header.seq,
                "measurement with a non-finite value dropped"
            );
            return Ok(());
        }
        let dt = match self.last_stamp {
            Some(last) if stamp <= last => {
                self.stats.out_of_order += 1;
                return Ok(());
            }
            Some(last) => (stamp - last) as f64 * 1e-9,
            None => 0.0,
        };
        self.last_stamp = Some(stamp);
        let meas = Measured {
            pos: m.pos_m,
            vel: m.vel_mps,
            att: m.att_rad,
        };
        self.est.update(&meas, dt);
        let mut flat = flat_to_msg(&self.est.flat(), stamp, m.header.seq);
        if self.opts.realtime.is_some() {
            flat.published_wall_ns = wall_ns();
        }
        self.flat_pub.publish(flat)?;
        self.stats.processed += 1;
        Ok(())
    }
}
