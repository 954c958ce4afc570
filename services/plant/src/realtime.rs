//! Real-time mode: the plant follows the wall clock, never waits for a command, applies the
//! newest one as soon as it arrives, and holds hover when its newest command is too old.

use super::{Plant, PlantStats};
use flatflow_bus::{Bus, Publisher, Subscriber};
use flatflow_core::flatness::Input;
use flatflow_msgs::{self as msg, SeqStamp};
use flatflow_service::{input_from_msg, Realtime, ServiceError};
use std::time::{Duration, Instant};

/// State of the command channel during a real-time run.
struct Commands {
    newest: Option<(u64, Input)>,
    received_at: Option<Instant>,
}

impl<B: Bus> Plant<B> {
    pub(crate) fn run_realtime(mut self, rt: Realtime) -> Result<PlantStats, ServiceError> {
        let start = Instant::now();
        // The wall-clock anchor of tick 0, for whoever lines up outside events with ticks
        // (the container fault drills read it from the plant's log).
        let unix_s = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0.0, |d| d.as_secs_f64());
        tracing::info!("real-time flight starts: tick 0 at unix time {unix_s:.3} s");
        let wall =
            |stamp_ns: u64| start + Duration::from_secs_f64(stamp_ns as f64 * 1e-9 / rt.speed);
        let mut cmds = Commands {
            newest: None,
            received_at: None,
        };
        let mut index = 0u64;
        let mut gaps = Gaps::default();
        for tick in 0..self.n_ticks {
            let tick_wall = wall(index * self.meas_ns);
            let jitter = sleep_until(tick_wall);
            let published = Instant::now();
            for j in 0..self.meas_per_tick {
                if j > 0 {
                    sleep_until(wall(index * self.meas_ns));
                }
                self.publish_sample(index)?;
                if j == 0 {
                    let clock = msg::Clock {
                        header: SeqStamp::at(index * self.meas_ns),
                        tick,
                        phase: msg::PHASE_RUNNING,
                    };
                    self.clock_pub.publish(clock)?;
                }
                self.take_commands(&mut cmds, tick)?;
                let u = self.applied_command(&cmds, tick, rt);
                for _ in 0..self.steps_per_meas {
                    self.vehicle.step(&u);
                }
                index += 1;
            }
            if self.publish_realtime(tick, &cmds, published, jitter, rt)? {
                gaps.add(tick);
            }
            self.stats.ticks += 1;
        }
        // The plant's own account of its failsafe, whatever reached the logger (a cut link
        // loses /plant/realtime records too; the container fault drills read this line).
        tracing::info!("real-time flight over: failsafe gaps (first-last tick): {gaps}");
        self.finish(index)
    }

    /// Drains the command queue, keeping the newest command (by tick).
    fn take_commands(&mut self, cmds: &mut Commands, tick: u64) -> Result<(), ServiceError> {
        while let Some(c) = self.cmd_sub.try_recv()? {
            if cmds.newest.is_none_or(|(t, _)| c.tick >= t) && c.tick <= tick {
                cmds.newest = Some((c.tick, input_from_msg(&c)));
                if c.tick == tick {
                    cmds.received_at = Some(Instant::now());
                }
            } else {
                self.stats.stale_commands += 1;
            }
        }
        Ok(())
    }

    /// The newest command, or hover when it is older than the allowed age.
    fn applied_command(&self, cmds: &Commands, tick: u64, rt: Realtime) -> Input {
        match cmds.newest {
            Some((t, u)) if tick - t <= u64::from(rt.max_command_age_ticks) => u,
            _ => Input::default(),
        }
    }

    fn publish_realtime(
        &mut self,
        tick: u64,
        cmds: &Commands,
        published: Instant,
        jitter: Duration,
        rt: Realtime,
    ) -> Result<bool, ServiceError> {
        let age = cmds.newest.map_or(u64::MAX, |(t, _)| tick - t);
        let failsafe = age > u64::from(rt.max_command_age_ticks);
        if failsafe {
            self.stats.failsafe_ticks += 1;
        }
        let latency_ns = match (cmds.newest, cmds.received_at) {
            (Some((t, _)), Some(at)) if t == tick => {
                at.saturating_duration_since(published).as_nanos() as u64
            }
            _ => 0,
        };
        let diag = msg::RealtimeDiag {
            header: SeqStamp::at(tick * self.meas_ns * self.meas_per_tick),
            tick,
            latency_ns,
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

/// Sleeps until `t`; returns how late it already was.
fn sleep_until(t: Instant) -> Duration {
    let now = Instant::now();
    match t.checked_duration_since(now) {
        Some(wait) => {
            std::thread::sleep(wait);
            Duration::ZERO
        }
        None => now - t,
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
