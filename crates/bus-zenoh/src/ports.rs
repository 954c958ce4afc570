//! Publishers and subscribers of the zenoh bus.

use crate::backend_err;
use crossbeam_channel::{bounded, Receiver, RecvTimeoutError};
use flatflow_bus::{BusError, Publisher, RawSample, RawSubscriber, Subscriber};
use flatflow_msgs::{decode, encode, Message, Topic};
use std::marker::PhantomData;
use std::time::{Duration, Instant};
use zenoh::bytes::Encoding;
use zenoh::handlers::{FifoChannel, FifoChannelHandler};
use zenoh::qos::CongestionControl;
use zenoh::sample::Sample;
use zenoh::{Session, Wait};

/// Samples a subscriber's FIFO holds before the delivering zenoh thread blocks.
pub const QUEUE_DEPTH: usize = 256;

/// Publisher of the zenoh bus.
pub struct ZenohPublisher<M> {
    publisher: zenoh::pubsub::Publisher<'static>,
    _session: Session,
    topic: &'static str,
    seq: u64,
    _m: PhantomData<fn(M)>,
}

/// Subscriber of the zenoh bus.
pub struct ZenohSubscriber<M> {
    subscriber: zenoh::pubsub::Subscriber<FifoChannelHandler<Sample>>,
    _session: Session,
    topic: &'static str,
    rejected: u64,
    _m: PhantomData<fn() -> M>,
}

/// Raw subscriber of the zenoh bus: one zenoh subscriber per topic, one shared queue.
pub struct ZenohRaw {
    rx: Receiver<RawSample>,
    _subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
    _session: Session,
}

impl<M: Message> ZenohPublisher<M> {
    pub(crate) fn new(
        session: &Session,
        key: String,
        topic: Topic<M>,
        congestion: CongestionControl,
    ) -> Result<Self, BusError> {
        let publisher = session
            .declare_publisher(key)
            .congestion_control(congestion)
            .encoding(Encoding::APPLICATION_CDR)
            .wait()
            .map_err(|e| backend_err(format!("publisher on {}", topic.name), e))?;
        Ok(Self {
            publisher,
            _session: session.clone(),
            topic: topic.name,
            seq: 0,
            _m: PhantomData,
        })
    }

    /// Waits up to `timeout` until a subscriber anywhere matches this publisher's key
    /// expression; false when none did. Lets a process publish its first message only once
    /// the subscribers of other processes are declared.
    pub fn wait_for_subscribers(&self, timeout: Duration) -> Result<bool, BusError> {
        let err = |e: zenoh::Error| backend_err(format!("matching on {}", self.topic), e);
        let listener = self.publisher.matching_listener().wait().map_err(err)?;
        if self
            .publisher
            .matching_status()
            .wait()
            .map_err(err)?
            .matching()
        {
            return Ok(true);
        }
        let deadline = Instant::now().checked_add(timeout);
        loop {
            let status = match deadline {
                Some(d) => listener.recv_deadline(d).map_err(err)?,
                None => Some(listener.recv().map_err(err)?),
            };
            match status {
                Some(s) if s.matching() => return Ok(true),
                Some(_) => continue,
                None => return Ok(false),
            }
        }
    }
}

impl<M: Message> Publisher<M> for ZenohPublisher<M> {
    fn publish(&mut self, mut msg: M) -> Result<(), BusError> {
        msg.header_mut().seq = self.seq;
        self.seq += 1;
        self.publisher
            .put(encode(&msg))
            .wait()
            .map_err(|e| backend_err(format!("put on {}", self.topic), e))
    }

    fn published(&self) -> u64 {
        self.seq
    }
}

impl<M: Message> ZenohSubscriber<M> {
    pub(crate) fn new(session: &Session, key: String, topic: Topic<M>) -> Result<Self, BusError> {
        let subscriber = session
            .declare_subscriber(key)
            .with(FifoChannel::new(QUEUE_DEPTH))
            .wait()
            .map_err(|e| backend_err(format!("subscriber on {}", topic.name), e))?;
        Ok(Self {
            subscriber,
            _session: session.clone(),
            topic: topic.name,
            rejected: 0,
            _m: PhantomData,
        })
    }

    fn next_sample(&self, deadline: Option<Instant>) -> Result<Option<Sample>, BusError> {
        let got = match deadline {
            Some(d) => self.subscriber.recv_deadline(d),
            None => self.subscriber.recv().map(Some),
        };
        got.map_err(|e| backend_err(format!("receive on {}", self.topic), e))
    }
}

impl<M: Message> Subscriber<M> for ZenohSubscriber<M> {
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<M>, BusError> {
        let deadline = Instant::now().checked_add(timeout);
        while let Some(sample) = self.next_sample(deadline)? {
            match decode::<M>(&sample.payload().to_bytes()) {
                Ok(msg) => return Ok(Some(msg)),
                Err(why) => {
                    self.rejected += 1;
                    if self.rejected == 1 {
                        tracing::warn!(topic = self.topic, %why, "zenoh: malformed sample rejected (further ones only counted)");
                    }
                }
            }
        }
        Ok(None)
    }

    fn rejected(&self) -> u64 {
        self.rejected
    }
}

impl ZenohRaw {
    pub(crate) fn new(
        session: &Session,
        topics: &[(&'static str, String)],
    ) -> Result<Self, BusError> {
        let (tx, rx) = bounded(QUEUE_DEPTH);
        let mut subscribers = Vec::with_capacity(topics.len());
        for (topic, key) in topics {
            let (topic, tx) = (*topic, tx.clone());
            let forward = move |s: Sample| {
                let bytes = s.payload().to_bytes().into_owned();
                // Fails only once the raw subscriber is gone, and its zenoh subscribers with it.
                let _ = tx.send(RawSample { topic, bytes });
            };
            let sub = session
                .declare_subscriber(key.as_str())
                .callback(forward)
                .wait()
                .map_err(|e| backend_err(format!("raw subscriber on {topic}"), e))?;
            subscribers.push(sub);
        }
        Ok(Self {
            rx,
            _subscribers: subscribers,
            _session: session.clone(),
        })
    }
}

impl RawSubscriber for ZenohRaw {
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<RawSample>, BusError> {
        match self.rx.recv_timeout(timeout) {
            Ok(s) => Ok(Some(s)),
            Err(RecvTimeoutError::Timeout) => Ok(None),
            // The senders live in our own zenoh subscribers: cannot happen, treated as silence.
            Err(RecvTimeoutError::Disconnected) => Ok(None),
        }
    }
}
