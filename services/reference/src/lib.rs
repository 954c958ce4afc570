//! Reference generator service: samples the minimum-snap trajectory into one window per
//! control tick, clocked by the plant's `Clock`, one tick ahead: a window depends on its
//! tick only, so answering clock `k` with the window of tick `k + 1` lets the shaper work
//! on it while the plant integrates, off the path from measurement to command. The windows
//! of ticks 0 and 1 go out at the plant's go ([`Go`]), before clock 0, when this process
//! hears it; otherwise at the first clock.
#![deny(missing_docs)]

use flatflow_bus::{Bus, Publisher, Subscriber};
use flatflow_core::config::RunConfig;
use flatflow_core::trajectory::Trajectory;
use flatflow_msgs::{self as msg, topics, SeqStamp, ServiceKind, MAX_REF_POINTS};
use flatflow_service::{
    ref_to_msg, tick_ns, Checked, Counted, Endpoints, Go, Patience, Polled, ServiceError,
    ServiceOptions, END_POLL, GO_POLL,
};

/// The reference service, endpoints created.
pub struct ReferenceService<B: Bus> {
    traj: Trajectory,
    dt: f64,
    len: usize,
    ticks: u64,
    /// The next tick without a published window (None before the go or the first clock).
    next: Option<u64>,
    clock_sub: Checked<B::Sub<msg::Clock>>,
    ref_pub: Counted<B::Pub<msg::ReferenceWindow>>,
    endpoints: Endpoints<B>,
    opts: ServiceOptions,
    go: Go,
}

impl<B: Bus> ReferenceService<B> {
    /// `len` points per window spaced by `dt` (the controller's period), for a flight of
    /// `ticks` running ticks (the plant's; windows are published ahead up to tick
    /// `ticks - 1`, and on demand for any later tick a clock names).
    pub fn new(
        bus: &B,
        traj: Trajectory,
        dt: f64,
        len: usize,
        ticks: u64,
        opts: ServiceOptions,
    ) -> Result<Self, ServiceError> {
        if len == 0 || len > MAX_REF_POINTS {
            return Err(ServiceError::Config {
                service: "reference",
                what: format!("window length {len} not in 1..={MAX_REF_POINTS}"),
            });
        }
        let mut e = Endpoints::new(bus, ServiceKind::Reference, opts.run)?;
        Ok(Self {
            traj,
            dt,
            len,
            ticks,
            next: None,
            clock_sub: e.subscriber(topics::CLOCK)?,
            ref_pub: e.publisher(topics::REFERENCE_RAW)?,
            endpoints: e,
            opts,
            go: Go::default(),
        })
    }

    /// Sends the first windows once `go` is given, before the first clock (default: a go
    /// never given, the first windows answer the first clock).
    pub fn with_go(self, go: Go) -> Self {
        Self { go, ..self }
    }

    /// The reference of a flight along `traj` under `cfg`: windows of `len` points at the
    /// control period, sent ahead up to the plant's last tick ([`RunConfig::run_ticks`]).
    pub fn for_trajectory(
        bus: &B,
        cfg: &RunConfig,
        traj: Trajectory,
        len: usize,
        opts: ServiceOptions,
    ) -> Result<Self, ServiceError> {
        let ticks = cfg.run_ticks(traj.duration_s());
        Self::new(bus, traj, 1.0 / cfg.controller.rate_hz, len, ticks, opts)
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

    /// Publishes one window per running tick, in tick order, until the END clock: on clock
    /// `k` the window of tick `k` unless it went out ahead, and tick `k + 1` if the flight
    /// has it. Returns windows published.
    pub fn run(mut self) -> Result<u64, ServiceError> {
        let mut patience = Patience::new(self.go.clone(), self.opts.timeout);
        loop {
            let Some(c) = self.next_clock(&mut patience)? else {
                return Err(ServiceError::Timeout {
                    service: "reference",
                    what: "clock".into(),
                    peer: "plant",
                    waited: patience.waited(),
                });
            };
            if c.phase == msg::PHASE_END {
                self.endpoints.report(c.header.stamp_ns)?;
                return Ok(self.ref_pub.published());
            }
            self.publish_through(&c)?;
        }
    }

    /// The next clock within `patience`. Before the first one, looks at the go every
    /// [`GO_POLL`] and, once it is given, publishes the windows of ticks 0 and 1 at once.
    fn next_clock(&mut self, patience: &mut Patience) -> Result<Option<msg::Clock>, ServiceError> {
        while self.next.is_none() {
            if self.go.is_given() {
                self.publish_first()?;
                break;
            }
            match patience.poll(GO_POLL, |t| self.clock_sub.recv_timeout(t))? {
                Polled::Got(c) => return Ok(Some(c)),
                Polled::TimedOut => return Ok(None),
                Polled::Nothing => {}
            }
        }
        let clock_sub = &mut self.clock_sub;
        Ok(patience.recv(END_POLL, |t| clock_sub.recv_timeout(t))?)
    }

    /// The windows of ticks 0 and 1 (those the flight has), as clock 0 asks for them: a
    /// flight starts at simulated time 0, so the plant stamps tick 0 at 0 ns.
    fn publish_first(&mut self) -> Result<(), ServiceError> {
        self.publish_through(&msg::Clock {
            header: SeqStamp::at(0),
            tick: 0,
            phase: msg::PHASE_RUNNING,
        })
    }

    /// Publishes the clock's window unless it went out ahead, and the next tick's (within
    /// the flight). Starts at the go or else at the first clock seen; ticks whose clocks never
    /// came get none.
    fn publish_through(&mut self, c: &msg::Clock) -> Result<(), ServiceError> {
        let from = self.next.map_or(c.tick, |n| n.max(c.tick));
        let last = if c.tick + 1 < self.ticks {
            c.tick + 1
        } else {
            c.tick
        };
        // Never backwards: a stale or repeated clock publishes nothing twice.
        self.next = Some(from.max(last + 1));
        for k in from..=last {
            // The plant's stamps: the clock's, plus whole tick periods of the run (the plant
            // stamps tick k at k x measurement period x measurements per tick).
            let stamp = match self.opts.run {
                Some(run) => c.header.stamp_ns + (k - c.tick) * run.tick_ns,
                None if k == c.tick => c.header.stamp_ns,
                None => tick_ns(k, 1.0 / self.dt),
            };
            let w = self.window(k, stamp);
            self.ref_pub.publish(w)?;
        }
        Ok(())
    }
}
