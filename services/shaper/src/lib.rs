//! Reference shaper service. For now a pass-through: the learned shapers (DNN, DenseNet)
//! arrive with the learning issue and plug in behind [`Shaper`].
#![deny(missing_docs)]

use flatflow_bus::{Bus, Publisher, Subscriber};
use flatflow_msgs::{self as msg, topics};
use flatflow_service::{ServiceError, ServiceOptions};

/// A reference shaper: turns the raw window into the one the controller follows.
pub trait Shaper: Send {
    /// Shapes one window (may return it unchanged).
    fn shape(&mut self, raw: &msg::ReferenceWindow) -> msg::ReferenceWindow;
}

/// The identity shaper (`--shaper none`).
#[derive(Debug, Default, Clone, Copy)]
pub struct PassThrough;

impl Shaper for PassThrough {
    fn shape(&mut self, raw: &msg::ReferenceWindow) -> msg::ReferenceWindow {
        *raw
    }
}

/// The shaper service, endpoints created.
pub struct ShaperService<B: Bus, S: Shaper> {
    shaper: S,
    raw_sub: B::Sub<msg::ReferenceWindow>,
    clock_sub: B::Sub<msg::Clock>,
    out_pub: B::Pub<msg::ReferenceWindow>,
    report_pub: B::Pub<msg::Report>,
    opts: ServiceOptions,
}

impl<B: Bus, S: Shaper> ShaperService<B, S> {
    /// Creates the endpoints.
    pub fn new(bus: &B, shaper: S, opts: ServiceOptions) -> Result<Self, ServiceError> {
        Ok(Self {
            shaper,
            raw_sub: bus.subscriber(topics::REFERENCE_RAW)?,
            clock_sub: bus.subscriber(topics::CLOCK)?,
            out_pub: bus.publisher(topics::REFERENCE_SHAPED)?,
            report_pub: bus.publisher(topics::REPORT)?,
            opts,
        })
    }

    /// Shapes every raw window of ticks 0..END. Returns windows published.
    pub fn run(mut self) -> Result<u64, ServiceError> {
        let mut end: Option<(u64, u64)> = None;
        let mut next_tick = 0;
        let mut silent = std::time::Duration::ZERO;
        loop {
            while let Some(c) = self.clock_sub.try_recv()? {
                if c.phase == msg::PHASE_END {
                    end = Some((c.tick, c.header.stamp_ns));
                }
            }
            if let Some((_, stamp)) = end.filter(|(end_tick, _)| next_tick >= *end_tick) {
                let n = self.out_pub.published();
                let counts = [(topics::REFERENCE_SHAPED.name, n)];
                self.report_pub
                    .publish(msg::Report::new("shaper", stamp, &counts))?;
                return Ok(n);
            }
            let poll = std::time::Duration::from_millis(20).min(self.opts.timeout);
            let Some(raw) = self.raw_sub.recv_timeout(poll)? else {
                silent += poll;
                if silent >= self.opts.timeout {
                    return Err(ServiceError::Timeout {
                        service: "shaper",
                        what: "raw reference".into(),
                        peer: "reference",
                        waited: silent,
                    });
                }
                continue;
            };
            silent = std::time::Duration::ZERO;
            next_tick = raw.tick + 1;
            let shaped = self.shaper.shape(&raw);
            self.out_pub.publish(shaped)?;
        }
    }
}
