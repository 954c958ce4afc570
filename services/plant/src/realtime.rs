//! Real-time mode: the plant follows the wall clock and never waits for a command. It
//! integrates the vehicle at the physics rate (400 Hz by default), each step once the wall
//! clock has passed its end, blocking on its command subscriber until then: a command is
//! applied from the instant it arrived, inside the step it arrived in
//! ([`Vehicle::step_switching`](flatflow_core::dynamics::Vehicle::step_switching)), so the
//! vehicle sees the delay the pipeline really has. A measurement is published when the wall
//! clock reaches its instant, after the steps before it. Hover holds when the newest command
//! is too old. `/plant/realtime` records, per tick, where the time went on the way from the
//! tick's measurement to its command's application ([`Hops`]). Which command is in force, its
//! age, the failsafe and where a command switches in are the rules of [`CommandRules`]: this
//! loop reads the clock, receives the commands, feeds them to the rules and flies what they
//! answer.

use super::command_rules::{Arrival, Asked, CommandRules, Offer, Stamps, MAX_WAITING};
use super::{Plant, PlantStats};
use flatflow_bus::{Bus, Publisher, Subscriber};
use flatflow_msgs::{self as msg, SeqStamp};
use flatflow_service::{input_from_msg, wall_ns, Realtime, ServiceError};
use std::ops::Range;
use std::time::{Duration, Instant};

/// Most commands taken at one physics step once its end has passed: as many as may wait for
/// their step (a flood of valid-looking commands cannot hold the plant).
const MAX_DRAIN: usize = MAX_WAITING;

/// Wall-clock instants (Unix ns) of one tick's way from measurement to applied command.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
struct Hops {
    measurement: u64,
    flat_published: u64,
    command_published: u64,
    received: u64,
    applied: u64,
}

impl Hops {
    /// `t` as an offset from the measurement (0 when `t` was not measured).
    fn offset(&self, t: u64) -> i64 {
        if t == 0 || self.measurement == 0 {
            return 0;
        }
        (t as i128 - self.measurement as i128) as i64
    }
}

/// What a real-time flight carries from one physics step to the next.
struct Flight {
    /// What the rules count their nanoseconds from: no later than any instant fed to them.
    origin: Instant,
    /// Wall-clock instant of simulated time 0, and simulated seconds per wall second.
    start: Instant,
    speed: f64,
    rules: CommandRules,
    gaps: Gaps,
    /// The way of the tick being flown, and how late its measurement was.
    hops: Hops,
    jitter: Duration,
    /// The step being flown (wall-clock start, tick), integrated once its end has passed.
    flying: Option<(Instant, u64)>,
    /// Measurements flown so far.
    index: u64,
}

impl Flight {
    fn new(origin: Instant, start: Instant, rt: Realtime) -> Self {
        Self {
            origin,
            start,
            speed: rt.speed,
            rules: CommandRules::new(u64::from(rt.max_command_age_ticks)),
            gaps: Gaps::default(),
            hops: Hops::default(),
            jitter: Duration::ZERO,
            flying: None,
            index: 0,
        }
    }

    /// The wall-clock instant of simulated time `stamp_ns`.
    fn wall(&self, stamp_ns: u64) -> Instant {
        self.start + Duration::from_secs_f64(stamp_ns as f64 * 1e-9 / self.speed)
    }

    /// `at` as the rules take it: monotonic ns from the origin.
    fn ns(&self, at: Instant) -> u64 {
        at.saturating_duration_since(self.origin).as_nanos() as u64
    }
}

impl<B: Bus> Plant<B> {
    pub(crate) fn run_realtime(mut self, rt: Realtime) -> Result<PlantStats, ServiceError> {
        let origin = Instant::now();
        let mut f = Flight::new(origin, self.tick0(rt), rt);
        for tick in 0..self.n_ticks {
            for j in 0..self.meas_per_tick {
                self.fly_measurement(&mut f, tick, j)?;
                f.index += 1;
            }
        }
        self.land(&mut f)?;
        // The plant's own account of its failsafe, whatever reached the logger (a cut link
        // loses /plant/realtime records too; the container fault drills read this line).
        tracing::info!(
            "real-time flight over: failsafe gaps (first-last tick): {}",
            f.gaps
        );
        self.finish(f.index)
    }

    /// The physics steps up to measurement `j` of tick `tick` and the next: each integrated
    /// once the wall clock passed its end, the commands taken as they came meanwhile.
    fn fly_measurement(&mut self, f: &mut Flight, tick: u64, j: u64) -> Result<(), ServiceError> {
        let stamp = f.index * self.meas_ns;
        let step_ns = self.meas_ns / self.steps_per_meas;
        for s in 0..self.steps_per_meas {
            let boundary = f.wall(stamp + s * step_ns);
            let asked = Asked {
                tick,
                clock_out: (j, s) != (0, 0),
            };
            let late = self.receive_until(f, boundary, asked)?;
            if let Some((from, t)) = f.flying {
                self.integrate(f, from..boundary, t);
            }
            f.flying = Some((boundary, tick));
            match (j, s) {
                (0, 0) => self.start_tick(f, tick, late)?,
                (_, 0) => self.publish_sample(f.index)?,
                _ => {}
            }
        }
        Ok(())
    }

    /// Tick `tick`'s measurement and clock, and the record of the tick before, whose last
    /// step was just integrated.
    fn start_tick(
        &mut self,
        f: &mut Flight,
        tick: u64,
        late: Duration,
    ) -> Result<(), ServiceError> {
        let stamp = f.index * self.meas_ns;
        // Taken before publishing: a fast subscriber hears it at once.
        let done = std::mem::take(&mut f.hops);
        f.hops.measurement = wall_ns();
        self.publish_sample(f.index)?;
        self.clock_pub.publish(msg::Clock {
            header: SeqStamp::at(stamp),
            tick,
            phase: msg::PHASE_RUNNING,
        })?;
        let done_jitter = std::mem::replace(&mut f.jitter, late);
        if tick > 0 {
            self.tick_done(tick - 1, &f.rules, &done, done_jitter, &mut f.gaps)?;
        }
        Ok(())
    }

    /// The last step, to the end of the last tick, and that tick's record.
    fn land(&mut self, f: &mut Flight) -> Result<(), ServiceError> {
        let Some((from, t)) = f.flying else {
            return Ok(());
        };
        let end = f.wall(f.index * self.meas_ns);
        let asked = Asked {
            tick: self.n_ticks,
            clock_out: false,
        };
        self.receive_until(f, end, asked)?;
        self.integrate(f, from..end, t);
        self.tick_done(t, &f.rules, &f.hops, f.jitter, &mut f.gaps)
    }

    /// When tick 0 is flown: one control period (simulated) from now, the run's start (just
    /// after the go, or after `--startup-grace-ms`). The reference sends the windows of ticks
    /// 0 and 1 at the go, so tick 0's window is ahead of its measurement like every later one.
    fn tick0(&self, rt: Realtime) -> Instant {
        let lead =
            Duration::from_secs_f64((self.meas_ns * self.meas_per_tick) as f64 * 1e-9 / rt.speed);
        // The wall-clock anchor of tick 0, for whoever lines up outside events with ticks
        // (the container fault drills read it from the plant's log).
        tracing::info!(
            "real-time flight starts: tick 0 at unix time {:.3} s",
            (wall_ns() + lead.as_nanos() as u64) as f64 * 1e-9
        );
        Instant::now() + lead
    }

    /// Takes commands as they arrive until `deadline` (blocking on the subscriber, no
    /// polling) and offers them to the rules; returns how late the deadline already was.
    fn receive_until(
        &mut self,
        f: &mut Flight,
        deadline: Instant,
        asked: Asked,
    ) -> Result<Duration, ServiceError> {
        let late = Instant::now().saturating_duration_since(deadline);
        // Past the deadline only what is already queued, and not without end (a flood).
        let mut drained = 0;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            drained += usize::from(left.is_zero());
            if drained > MAX_DRAIN {
                return Ok(late);
            }
            let Some(c) = self.cmd_sub.recv_timeout(left)? else {
                return Ok(late);
            };
            let (at, received) = (Instant::now(), wall_ns());
            let arrival = Arrival {
                tick: c.tick,
                input: input_from_msg(&c),
                at_ns: f.ns(at),
                stamps: Stamps {
                    received,
                    flat_published: c.flat_published_wall_ns,
                    command_published: c.published_wall_ns,
                },
            };
            match f.rules.offer(arrival, asked) {
                Offer::Taken => {}
                Offer::TakenDroppingOldest | Offer::NotAnnounced | Offer::Older => {
                    self.stats.stale_commands += 1;
                }
            }
        }
    }

    /// Integrates the physics step spanning `step` (wall clock) of tick `tick` as the rules
    /// say: the command in force, and the newest one that arrived within the step from its
    /// arrival (those it supersedes count as stale).
    fn integrate(&mut self, f: &mut Flight, step: Range<Instant>, tick: u64) {
        let plan = f.rules.step(f.ns(step.start)..f.ns(step.end), tick);
        self.stats.stale_commands += plan.superseded;
        let Some(sw) = plan.switch else {
            self.vehicle.step(&plan.before);
            return;
        };
        self.vehicle
            .step_switching(&plan.before, &sw.after, sw.fraction);
        if sw.arrival.tick == tick {
            // In force from its arrival: applied when received.
            let stamps = sw.arrival.stamps;
            f.hops.flat_published = stamps.flat_published;
            f.hops.command_published = stamps.command_published;
            f.hops.received = stamps.received;
            f.hops.applied = stamps.received;
        }
    }

    /// Publishes tick `tick`'s record once its last step is integrated; counts the tick, and
    /// notes it in `gaps` if flown on the failsafe.
    fn tick_done(
        &mut self,
        tick: u64,
        rules: &CommandRules,
        hops: &Hops,
        jitter: Duration,
        gaps: &mut Gaps,
    ) -> Result<(), ServiceError> {
        let age = rules.age(tick).unwrap_or(u64::MAX);
        let failsafe = rules.failsafe(tick).is_some();
        if failsafe {
            self.stats.failsafe_ticks += 1;
            gaps.add(tick);
        }
        self.stats.ticks += 1;
        // All hops or none: a command of this tick that was not applied within it is late.
        let hops = if hops.applied != 0 {
            *hops
        } else {
            Hops {
                measurement: hops.measurement,
                ..Hops::default()
            }
        };
        let diag = msg::RealtimeDiag {
            header: SeqStamp::at(tick * self.meas_ns * self.meas_per_tick),
            tick,
            measurement_wall_ns: hops.measurement,
            flat_published_ns: hops.offset(hops.flat_published),
            command_published_ns: hops.offset(hops.command_published),
            command_received_ns: hops.offset(hops.received),
            command_applied_ns: hops.offset(hops.applied),
            jitter_ns: jitter.as_nanos() as i64,
            command_age_ticks: age.min(u64::from(u32::MAX)) as u32,
            failsafe: u8::from(failsafe),
        };
        if let Some(p) = self.rt_pub.as_mut() {
            p.publish(diag)?;
        }
        Ok(())
    }
}

/// Runs of consecutive failsafe ticks, as (first, last).
#[derive(Debug, Default)]
struct Gaps(Vec<(u64, u64)>);

impl Gaps {
    fn add(&mut self, tick: u64) {
        match self.0.last_mut() {
            Some((_, last)) if *last + 1 == tick => *last = tick,
            _ => self.0.push((tick, tick)),
        }
    }
}

impl std::fmt::Display for Gaps {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.0.is_empty() {
            return write!(f, "none");
        }
        let runs: Vec<String> = self.0.iter().map(|(a, b)| format!("{a}-{b}")).collect();
        write!(f, "{}", runs.join(", "))
    }
}

#[cfg(test)]
mod tests {
    use super::Gaps;

    #[test]
    fn failsafe_ticks_are_told_as_runs() {
        let mut g = Gaps::default();
        assert_eq!(g.to_string(), "none");
        for t in [4, 5, 6, 9, 11, 12] {
            g.add(t);
        }
        assert_eq!(g.to_string(), "4-6, 9-9, 11-12");
    }
}
