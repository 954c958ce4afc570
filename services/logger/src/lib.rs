//! The logger service: records every pipeline topic to an MCAP bag, plus the Foxglove
//! channels derived from them (`/tf`, `/viz/*_path`).
//!
//! [`Recorder`] is the part that knows nothing of the bus: it takes (topic, bytes) pairs,
//! validates them, writes them and the derived channels, and counts what it recorded and
//! what it rejected. The service binary feeds it from an untyped bus subscriber.
#![deny(missing_docs)]

mod recorder;
mod service;

pub use recorder::{
    refusals_metadata, Recorder, RecorderError, RecorderOptions, RecorderStats, TopicCounts,
    REJECTED_KEY,
};
pub use service::{LoggerError, LoggerOutcome, LoggerService, Shortfall};
