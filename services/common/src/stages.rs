//! Where a service's wall time goes, as its own endpoints measure it: waiting in a receive
//! (the transport's copy or decode included), the plausibility checks, publishing (encode
//! and send) and, for the logger, recording (decode, checks, the bag's write and its chunk
//! compression); the rest of its lifetime is its own computing and its start-up. Logged once
//! at the end of the run, at info level under the target [`TARGET`]
//! (`RUST_LOG=warn,flatflow::stages=info`), one `stage times` line per service, which
//! `flatflow bench throughput` reads to say where a lock-step tick's wall time goes.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

/// The log target of the stage times.
pub const TARGET: &str = "flatflow::stages";

/// A stage of a service's tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// In a receive: waiting for the input, and the transport's copy or decode.
    Waiting,
    /// The plausibility checks of what was received.
    Checking,
    /// Encoding and sending.
    Publishing,
    /// The logger's recording: decode, checks, the bag's write and compression.
    Recording,
}

/// Nanoseconds per stage since the clock was made.
#[derive(Debug)]
pub struct Stages {
    started: Instant,
    ns: [AtomicU64; 4],
}

impl Default for Stages {
    fn default() -> Self {
        Self {
            started: Instant::now(),
            ns: Default::default(),
        }
    }
}

impl Stages {
    /// Adds the wall time since `t0` to `stage`. Taken as a start instant rather than a
    /// closure around the work: a received window (14 KB) then is not moved through it.
    pub fn add(&self, stage: Stage, t0: Instant) {
        let ns = u64::try_from(t0.elapsed().as_nanos()).unwrap_or(u64::MAX);
        self.ns[stage as usize].fetch_add(ns, Ordering::Relaxed);
    }

    /// Microseconds in `stage` so far.
    pub fn us(&self, stage: Stage) -> u64 {
        self.ns[stage as usize].load(Ordering::Relaxed) / 1000
    }

    /// Logs the `stage times` line of `service` (its lifetime so far and each stage, µs).
    pub fn log(&self, service: &str) {
        let lifetime_us = u64::try_from(self.started.elapsed().as_micros()).unwrap_or(u64::MAX);
        tracing::info!(
            target: TARGET,
            service,
            lifetime_us,
            waiting_us = self.us(Stage::Waiting),
            checking_us = self.us(Stage::Checking),
            publishing_us = self.us(Stage::Publishing),
            recording_us = self.us(Stage::Recording),
            "stage times"
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn each_stage_adds_up_what_ran_in_it() {
        let s = Stages::default();
        let t0 = Instant::now();
        std::thread::sleep(Duration::from_millis(5));
        s.add(Stage::Waiting, t0);
        s.add(Stage::Publishing, Instant::now());
        assert!(s.us(Stage::Waiting) >= 5_000, "{}", s.us(Stage::Waiting));
        assert_eq!(s.us(Stage::Checking), 0);
        assert!(s.us(Stage::Publishing) < s.us(Stage::Waiting));
    }
}
