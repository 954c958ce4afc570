//! The logger on the bus: one raw subscriber over every pipeline topic feeding a [`Recorder`].

use crate::{Recorder, RecorderError, RecorderStats};
use flatflow_bus::{Bus, BusError, RawSubscriber};
use flatflow_msgs::topics;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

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

/// The logger service, subscribed to every pipeline topic.
pub struct LoggerService<B: Bus> {
    raw: B::Raw,
    recorder: Recorder,
}

impl<B: Bus> LoggerService<B> {
    /// Subscribes to every topic of `topics::ALL`; records into `recorder`.
    pub fn new(bus: &B, recorder: Recorder) -> Result<Self, LoggerError> {
        let names: Vec<&'static str> = topics::ALL.iter().map(|t| t.name).collect();
        Ok(Self {
            raw: bus.raw_subscriber(&names)?,
            recorder,
        })
    }

    /// Records until `stop` is set, then drains what is already queued and finishes the bag.
    pub fn run_until(mut self, stop: &AtomicBool) -> Result<RecorderStats, LoggerError> {
        loop {
            let stopping = stop.load(Ordering::SeqCst);
            let wait = if stopping {
                Duration::ZERO
            } else {
                Duration::from_millis(50)
            };
            match self.raw.recv_timeout(wait)? {
                Some(sample) => self.recorder.record(sample.topic, &sample.bytes)?,
                None if stopping => return Ok(self.recorder.finish()?),
                None => {}
            }
        }
    }
}
