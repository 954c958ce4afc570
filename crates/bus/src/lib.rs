//! The bus: how services exchange typed messages, behind one small interface.
//!
//! Backends: [`inproc::InProcBus`] (threads of one process, here), `flatflow-bus-iceoryx2`
//! (processes of one host, shared memory) and `flatflow-bus-zenoh` (processes anywhere, TCP),
//! all passing [`conformance`]. The interface: typed publishers and subscribers per topic, an
//! untyped subscriber over many topics for the logger, sequence numbers filled in on publish,
//! and malformed input counted at the receiver instead of crashing it.
#![deny(missing_docs)]

#[macro_use]
pub mod conformance;
pub mod inproc;
pub mod latency;
pub mod queue;

use flatflow_msgs::{Message, MsgError, Topic};
use std::time::Duration;

/// Bus failures.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// The backend failed.
    #[error("{backend} bus: {what}")]
    Backend {
        /// Backend name.
        backend: &'static str,
        /// What it was doing.
        what: String,
        /// The backend's own error, when it gave one.
        #[source]
        source: Option<Box<dyn std::error::Error + Send + Sync>>,
    },
    /// Bytes on a topic did not decode (counted by the subscriber as rejected).
    #[error("topic {topic}: {source}")]
    Malformed {
        /// Topic.
        topic: &'static str,
        /// Decoder error.
        source: MsgError,
    },
}

impl BusError {
    /// A backend failure with the backend's own error as its source.
    pub fn backend(
        backend: &'static str,
        what: impl Into<String>,
        source: impl Into<Box<dyn std::error::Error + Send + Sync>>,
    ) -> Self {
        Self::Backend {
            backend,
            what: what.into(),
            source: Some(source.into()),
        }
    }
}

/// A connection to the bus, cheap to clone.
pub trait Bus: Clone + Send + Sync + 'static {
    /// Typed publisher.
    type Pub<M: Message>: Publisher<M>;
    /// Typed subscriber.
    type Sub<M: Message>: Subscriber<M>;
    /// Untyped subscriber over several topics.
    type Raw: RawSubscriber;

    /// Backend name, for messages.
    fn backend(&self) -> &'static str;
    /// A publisher on `topic`.
    fn publisher<M: Message>(&self, topic: Topic<M>) -> Result<Self::Pub<M>, BusError>;
    /// A subscriber on `topic`. It receives what is published after it was created.
    fn subscriber<M: Message>(&self, topic: Topic<M>) -> Result<Self::Sub<M>, BusError>;
    /// One subscriber receiving the CDR bytes of every listed topic.
    fn raw_subscriber(&self, topics: &[&'static str]) -> Result<Self::Raw, BusError>;
}

/// Publishes messages of one type on one topic.
pub trait Publisher<M: Message>: Send {
    /// Publishes `msg`, overwriting its `header.seq` with this publisher's counter.
    fn publish(&mut self, msg: M) -> Result<(), BusError>;
    /// Messages published so far.
    fn published(&self) -> u64;
}

/// Receives messages of one type from one topic, in publication order per publisher.
pub trait Subscriber<M: Message>: Send {
    /// Waits up to `timeout` for a message; `Ok(None)` when none came.
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<M>, BusError>;
    /// A message if one is waiting.
    fn try_recv(&mut self) -> Result<Option<M>, BusError> {
        self.recv_timeout(Duration::ZERO)
    }
    /// Messages received and dropped because they were malformed (a checked subscriber adds
    /// the implausible ones).
    fn rejected(&self) -> u64;
}

/// A message as bytes, with the topic it came on.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawSample {
    /// Topic name.
    pub topic: &'static str,
    /// CDR bytes with encapsulation header.
    pub bytes: Vec<u8>,
}

/// Receives the bytes of several topics.
pub trait RawSubscriber: Send {
    /// Waits up to `timeout` for a sample.
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<RawSample>, BusError>;
}

/// Waits for a message satisfying `want`, discarding the others, until `timeout` passes.
/// Returns the message and how many were skipped.
pub fn recv_matching<M: Message, S: Subscriber<M>>(
    sub: &mut S,
    timeout: Duration,
    mut want: impl FnMut(&M) -> bool,
) -> Result<Option<(M, u64)>, BusError> {
    let deadline = std::time::Instant::now() + timeout;
    let mut skipped = 0;
    loop {
        let left = deadline.saturating_duration_since(std::time::Instant::now());
        match sub.recv_timeout(left)? {
            Some(m) if want(&m) => return Ok(Some((m, skipped))),
            Some(_) => skipped += 1,
            None => return Ok(None),
        }
        if left.is_zero() {
            return Ok(None);
        }
    }
}
