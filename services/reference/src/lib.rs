//! Reference generator service: samples the minimum-snap trajectory into one window per
//! control tick, clocked by the plant's `Clock`.
#![deny(missing_docs)]

use flatflow_bus::{Bus, Publisher, Subscriber};
use flatflow_core::trajectory::Trajectory;
use flatflow_msgs::{self as msg, topics, SeqStamp, MAX_REF_POINTS};
use flatflow_service::{ref_to_msg, ServiceError, ServiceOptions};

/// The reference service, endpoints created.
pub struct ReferenceService<B: Bus> {
    traj: Trajectory,
    dt: f64,
    len: usize,
    clock_sub: B::Sub<msg::Clock>,
    ref_pub: B::Pub<msg::ReferenceWindow>,
    report_pub: B::Pub<msg::Report>,
    opts: ServiceOptions,
}

impl<B: Bus> ReferenceService<B> {
    /// `len` points per window spaced by `dt` (the controller's period).
    pub fn new(
        bus: &B,
        traj: Trajectory,
        dt: f64,
        len: usize,
        opts: ServiceOptions,
    ) -> Result<Self, ServiceError> {
        if len == 0 || len > MAX_REF_POINTS {
            return Err(ServiceError::Config {
                service: "reference",
                what: format!("window length {len} not in 1..={MAX_REF_POINTS}"),
            });
        }
        Ok(Self {
            traj,
            dt,
            len,
            clock_sub: bus.subscriber(topics::CLOCK)?,
            ref_pub: bus.publisher(topics::REFERENCE_RAW)?,
            report_pub: bus.publisher(topics::REPORT)?,
            opts,
        })
    }

    /// The window of tick `tick` at `stamp_ns`.
    pub fn window(&self, tick: u64, stamp_ns: u64) -> msg::ReferenceWindow {
        let mut w = msg::ReferenceWindow {
            header: SeqStamp::at(stamp_ns),
            tick,
            dt_s: self.dt,
            len: self.len as u32,
            ..Default::default()
        };
        let t0 = stamp_ns as f64 * 1e-9;
        for (i, p) in w.points.iter_mut().take(self.len).enumerate() {
            *p = ref_to_msg(&self.traj.sample(t0 + i as f64 * self.dt));
        }
        w
    }

    /// Publishes a window per running tick until the END clock. Returns windows published.
    pub fn run(mut self) -> Result<u64, ServiceError> {
        loop {
            let Some(c) = self.clock_sub.recv_timeout(self.opts.timeout)? else {
                return Err(ServiceError::Timeout {
                    service: "reference",
                    what: "clock".into(),
                    peer: "plant",
                    waited: self.opts.timeout,
                });
            };
            if c.phase == msg::PHASE_END {
                let n = self.ref_pub.published();
                let counts = [(topics::REFERENCE_RAW.name, n)];
                self.report_pub.publish(msg::Report::new(
                    "reference",
                    c.header.stamp_ns,
                    &counts,
                ))?;
                return Ok(n);
            }
            let w = self.window(c.tick, c.header.stamp_ns);
            self.ref_pub.publish(w)?;
        }
    }
}
