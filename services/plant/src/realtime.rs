//! Real-time mode: the plant follows the wall clock and never waits for a command. It steps
//! the vehicle at the physics rate (400 Hz by default) on the wall clock, blocking on its
//! command subscriber until each step boundary: a command is applied from the first physics
//! step that starts after it arrived, so the vehicle sees the delay the pipeline really has
//! (plus at most one physics step). Hover holds when the newest command is too old.
//! `/plant/realtime` records, per tick, where the time went on the way from the tick's
//! measurement to its command's application ([`Hops`]).

use super::{Plant, PlantStats};
use flatflow_bus::{Bus, Publisher, Subscriber};
use flatflow_core::flatness::Input;
use flatflow_msgs::{self as msg, SeqStamp};
use flatflow_service::{input_from_msg, wall_ns, Realtime, ServiceError};
use std::time::{Duration, Instant};

/// Most commands taken at one physics step once its start has passed.
const MAX_DRAIN: usize = 64;

/// The newest command and when it came.
#[derive(Debug, Default)]
struct Commands {
    /// (tick, input) of the newest command not newer than the current tick.
    newest: Option<(u64, Input)>,
    /// The newest command is waiting for the next physics step.
    pending: bool,
}

/// The tick being flown, and whether its clock is out (before, its command was not asked for).
#[derive(Debug, Clone, Copy)]
struct Asked {
    tick: u64,
    clock_out: bool,
}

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

impl<B: Bus> Plant<B> {
    pub(crate) fn run_realtime(mut self, rt: Realtime) -> Result<PlantStats, ServiceError> {
        let start = Instant::now();
        // The wall-clock anchor of tick 0, for whoever lines up outside events with ticks
        // (the container fault drills read it from the plant's log).
        tracing::info!(
            "real-time flight starts: tick 0 at unix time {:.3} s",
            wall_ns() as f64 * 1e-9
        );
        let wall =
            |stamp_ns: u64| start + Duration::from_secs_f64(stamp_ns as f64 * 1e-9 / rt.speed);
        let step_ns = self.meas_ns / self.steps_per_meas;
        let mut cmds = Commands::default();
        let mut index = 0u64;
        let mut gaps = Gaps::default();
        for tick in 0..self.n_ticks {
            let mut hops = Hops::default();
            let mut jitter = Duration::ZERO;
            for j in 0..self.meas_per_tick {
                let stamp = index * self.meas_ns;
                for s in 0..self.steps_per_meas {
                    let deadline = wall(stamp + s * step_ns);
                    let asked = Asked {
                        tick,
                        clock_out: (j, s) != (0, 0),
                    };
                    let late = self.receive_until(&mut cmds, deadline, asked, &mut hops)?;
                    if s == 0 {
                        if j == 0 {
                            // Taken before publishing: a fast subscriber hears it at once.
                            hops.measurement = wall_ns();
                        }
                        self.publish_sample(index)?;
                        if j == 0 {
                            jitter = late;
                            self.clock_pub.publish(msg::Clock {
                                header: SeqStamp::at(stamp),
                                tick,
                                phase: msg::PHASE_RUNNING,
                            })?;
                        }
                    }
                    let u = self.applied_command(&mut cmds, tick, rt, &mut hops);
                    self.vehicle.step(&u);
                }
                index += 1;
            }
            if self.publish_realtime(tick, &cmds, &hops, jitter, rt)? {
                gaps.add(tick);
            }
            self.stats.ticks += 1;
        }
        // The plant's own account of its failsafe, whatever reached the logger (a cut link
        // loses /plant/realtime records too; the container fault drills read this line).
        tracing::info!("real-time flight over: failsafe gaps (first-last tick): {gaps}");
        self.finish(index)
    }

    /// Takes commands as they arrive until `deadline` (blocking on the subscriber, no
    /// polling); returns how late the deadline already was.
    fn receive_until(
        &mut self,
        cmds: &mut Commands,
        deadline: Instant,
        asked: Asked,
        hops: &mut Hops,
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
            let received = wall_ns();
            // Only an announced tick, and never older than the newest taken.
            let announced = c.tick < asked.tick || (c.tick == asked.tick && asked.clock_out);
            if announced && cmds.newest.is_none_or(|(t, _)| c.tick >= t) {
                cmds.newest = Some((c.tick, input_from_msg(&c)));
                cmds.pending = true;
                if c.tick == asked.tick {
                    hops.flat_published = c.flat_published_wall_ns;
                    hops.command_published = c.published_wall_ns;
                    hops.received = received;
                }
            } else {
                self.stats.stale_commands += 1;
            }
        }
    }

    /// The input of the next physics step: the newest command (marked applied now if it
    /// just came), or hover when it is older than the allowed age.
    fn applied_command(
        &self,
        cmds: &mut Commands,
        tick: u64,
        rt: Realtime,
        hops: &mut Hops,
    ) -> Input {
        let Some((t, u)) = cmds.newest else {
            return Input::default();
        };
        if std::mem::take(&mut cmds.pending) && t == tick && hops.received != 0 {
            hops.applied = wall_ns();
        }
        if tick - t <= u64::from(rt.max_command_age_ticks) {
            u
        } else {
            Input::default()
        }
    }

    fn publish_realtime(
        &mut self,
        tick: u64,
        cmds: &Commands,
        hops: &Hops,
        jitter: Duration,
        rt: Realtime,
    ) -> Result<bool, ServiceError> {
        let age = cmds.newest.map_or(u64::MAX, |(t, _)| tick - t);
        let failsafe = age > u64::from(rt.max_command_age_ticks);
        if failsafe {
            self.stats.failsafe_ticks += 1;
        }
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
        Ok(failsafe)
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
