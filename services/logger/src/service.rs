//! The logger on the bus: one raw subscriber over every recorded topic feeding a [`Recorder`],
//! and the end-of-run rule: the bag is finished once every expected service has reported what
//! it published and all of it has been recorded, when every expected service has reported
//! and nothing more has arrived for [`SHORTFALL_WAIT`] (messages lost on the way: the bag is
//! finished with its shortfalls), once the flight has begun and nothing has arrived for the
//! silence limit ([`LoggerService::with_silence_limit`]), or when told to stop.

use crate::{Recorder, RecorderError, RecorderStats};
use flatflow_bus::{Bus, BusError, RawSubscriber};
use flatflow_msgs::{decode, topics, Report, ServiceKind};
use flatflow_service::stages::{Stage, Stages};
use flatflow_service::Go;
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Once every expected service has reported, how long the logger waits for a message still
/// missing before it finishes the bag without it (a link cut in real time loses messages;
/// in lock-step nothing is lost and the wait ends as soon as the last one is recorded).
pub const SHORTFALL_WAIT: Duration = Duration::from_secs(2);

/// How long the logger naps when its queue is empty before it blocks for the next message.
const NAP: Duration = Duration::from_millis(1);

/// Errors of the logger service.
#[derive(Debug, thiserror::Error)]
pub enum LoggerError {
    /// The bus failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// Writing the bag failed.
    #[error(transparent)]
    Recorder(#[from] RecorderError),
}

/// A topic whose recorded count falls short of what its publisher reported.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Shortfall {
    /// Topic.
    pub topic: String,
    /// Published, as reported.
    pub reported: u64,
    /// Recorded.
    pub recorded: u64,
}

/// How the recording ended.
#[derive(Debug, Clone, PartialEq)]
pub struct LoggerOutcome {
    /// What was recorded.
    pub stats: RecorderStats,
    /// Services that reported.
    pub reported: Vec<String>,
    /// Expected services that did not report.
    pub silent: Vec<String>,
    /// Topics with messages missing from the bag.
    pub shortfalls: Vec<Shortfall>,
}

impl LoggerOutcome {
    /// Every expected service reported and every reported message is in the bag.
    pub fn complete(&self) -> bool {
        self.silent.is_empty() && self.shortfalls.is_empty()
    }
}

/// The logger service, subscribed to every recorded topic.
pub struct LoggerService<B: Bus> {
    raw: B::Raw,
    recorder: Recorder,
    reports: BTreeMap<String, Report>,
    silence_limit: Option<Duration>,
    go: Go,
    stages: Stages,
}

impl<B: Bus> LoggerService<B> {
    /// Subscribes to every topic the registry says the logger consumes (every recorded
    /// one); records into `recorder`.
    pub fn new(bus: &B, recorder: Recorder) -> Result<Self, LoggerError> {
        let consumes = ServiceKind::Logger.spec().consumes;
        let names: Vec<&'static str> = consumes.iter().map(|t| t.name).collect();
        Ok(Self {
            raw: bus.raw_subscriber(&names)?,
            recorder,
            reports: BTreeMap::new(),
            silence_limit: None,
            go: Go::default(),
            stages: Stages::default(),
        })
    }

    /// Once the flight has begun (something was recorded, or the plant's go was heard:
    /// [`LoggerService::with_go`]), finish the bag (incomplete, naming who did not report)
    /// when nothing has arrived for `limit`: the flight died (a peer crashed or timed out),
    /// or, after a go with nothing recorded, no publication reaches the logger; a logger
    /// waiting forever would keep a container, a launcher or compose waiting too.
    pub fn with_silence_limit(mut self, limit: Duration) -> Self {
        self.silence_limit = Some(limit);
        self
    }

    /// The go of this process's greeter: the flight has begun once it is given, whether or
    /// not anything has been recorded (without one, only a recorded message begins it).
    pub fn with_go(mut self, go: Go) -> Self {
        self.go = go;
        self
    }

    /// Since when the logger has been waiting for a message, once the flight has begun.
    fn quiet_since(&self, last_message: Instant, recorded_any: bool) -> Option<Instant> {
        match recorded_any {
            false => self.go.given_at().map(|at| at.max(last_message)),
            true => Some(last_message),
        }
    }

    /// Records until every service in `expected` has reported and everything it reported is
    /// recorded, or until `stop` is set (then what is queued is drained). Finishes the bag.
    pub fn run(
        mut self,
        expected: &[&str],
        stop: &AtomicBool,
    ) -> Result<LoggerOutcome, LoggerError> {
        let mut last_message = Instant::now();
        // Kept here rather than summed from the recorder's counts at every message.
        let mut recorded_any = false;
        loop {
            let stopping = stop.load(Ordering::SeqCst);
            let wait = if stopping {
                Duration::ZERO
            } else {
                Duration::from_millis(50)
            };
            let t0 = Instant::now();
            let sample = match self.raw.recv_timeout(Duration::ZERO)? {
                Some(s) => Some(s),
                None if stopping => None,
                None => {
                    // Queue empty: nap before blocking, so that the logger drains bursts
                    // instead of waking once per message. It is a sink, never on the
                    // lock-step path; the queues (128 per publisher) absorb a nap.
                    std::thread::sleep(NAP);
                    self.raw.recv_timeout(wait)?
                }
            };
            self.stages.add(Stage::Waiting, t0);
            match sample {
                Some(sample) => {
                    // Only a report the recorder believed counts towards the end of the run.
                    let t0 = Instant::now();
                    let recorded = self.recorder.record(sample.topic, &sample.bytes)?;
                    self.stages.add(Stage::Recording, t0);
                    recorded_any |= recorded;
                    if recorded && sample.topic == topics::REPORT.name {
                        if let Ok(r) = decode::<Report>(&sample.bytes) {
                            self.reports.insert(r.service().to_string(), r);
                        }
                    }
                    last_message = Instant::now();
                }
                None if stopping => {
                    tracing::info!("told to stop and the queue is drained");
                    return self.finish(expected);
                }
                None => {}
            }
            let quiet = self
                .quiet_since(last_message, recorded_any)
                .map(|t| t.elapsed());
            if let Some(limit) = self
                .silence_limit
                .filter(|&l| quiet.is_some_and(|q| q >= l))
            {
                match recorded_any {
                    false => tracing::warn!("nothing recorded {limit:?} after the plant's go: no publication reaches the logger"),
                    true => tracing::warn!("nothing recorded for {limit:?}: the flight is over"),
                }
                return self.finish(expected);
            }
            if expected.iter().all(|s| self.reports.contains_key(*s)) {
                if self.outcome_so_far(expected).complete() {
                    tracing::info!("every service reported and all of it is recorded");
                    return self.finish(expected);
                }
                if last_message.elapsed() >= SHORTFALL_WAIT {
                    tracing::info!("every service reported; nothing more for {SHORTFALL_WAIT:?}");
                    return self.finish(expected);
                }
            }
        }
    }

    /// Ends the chunk under way and hands it to the OS, so that a SIGKILL loses at most what
    /// comes after (the bag writer also does so on its own, every 2 s of log time).
    pub fn flush(&mut self) -> Result<(), LoggerError> {
        Ok(self.recorder.flush()?)
    }

    fn outcome_so_far(&self, expected: &[&str]) -> LoggerOutcome {
        let stats = self.recorder.stats();
        let silent = expected
            .iter()
            .filter(|s| !self.reports.contains_key(**s))
            .map(|s| s.to_string())
            .collect();
        let shortfalls = self
            .reports
            .values()
            .flat_map(Report::entries)
            .filter_map(|(topic, reported)| {
                let recorded = stats.recorded(topic);
                (recorded < reported).then(|| Shortfall {
                    topic: topic.to_string(),
                    reported,
                    recorded,
                })
            })
            .collect();
        LoggerOutcome {
            stats: stats.clone(),
            reported: self.reports.keys().cloned().collect(),
            silent,
            shortfalls,
        }
    }

    fn finish(self, expected: &[&str]) -> Result<LoggerOutcome, LoggerError> {
        let mut outcome = self.outcome_so_far(expected);
        for s in &outcome.shortfalls {
            tracing::warn!(topic = %s.topic, reported = s.reported, recorded = s.recorded, "messages missing from the bag");
        }
        let started = Instant::now();
        outcome.stats = self.recorder.finish()?;
        self.stages.add(Stage::Recording, started);
        self.stages.log(ServiceKind::Logger.name());
        // Said at info: when a logger outlives its plant, this tells whether the bag got done.
        tracing::info!(
            recorded = outcome.stats.recorded_total(),
            rejected = outcome.stats.total_rejected(),
            took_ms = started.elapsed().as_millis() as u64,
            "bag finished"
        );
        Ok(outcome)
    }
}
