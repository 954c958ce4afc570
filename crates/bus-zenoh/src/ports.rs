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
use zenoh_ext::{
    AdvancedPublisher, AdvancedPublisherBuilderExt, AdvancedSubscriber,
    AdvancedSubscriberBuilderExt, CacheConfig, MissDetectionConfig, RecoveryConfig, RepliesConfig,
};

/// Samples a subscriber's FIFO holds before the delivering zenoh thread blocks.
pub const QUEUE_DEPTH: usize = 256;

/// Messages a recovering publisher keeps for subscribers that missed them: 10 s of the
/// fastest topic (the plant's 100 Hz measurements), 100 s of a control-rate window.
pub const RECOVERY_DEPTH: usize = 1024;

/// How often a recovering publisher announces the sequence number of its last message: a
/// subscriber that missed messages learns it within this time of being reachable again.
pub const HEARTBEAT: Duration = Duration::from_millis(100);

/// A recovering publisher's cache: its answers are dropped rather than wait for a full link
/// (they are sent from zenoh's thread, which over TLS is also the one that drains the link:
/// a wait there would stall the session until zenoh closes the link, 5 s later).
fn cache_config() -> CacheConfig {
    let replies = RepliesConfig::default().congestion_control(CongestionControl::Drop);
    CacheConfig::default()
        .max_samples(RECOVERY_DEPTH)
        .replies_config(replies)
}

/// A plain zenoh publisher, or an advanced one that keeps messages for recovery.
enum Sender {
    Plain(zenoh::pubsub::Publisher<'static>),
    Recovering(AdvancedPublisher<'static>),
}

/// Publisher of the zenoh bus.
pub struct ZenohPublisher<M> {
    publisher: Sender,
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

/// A plain zenoh subscriber, or an advanced one that recovers what it missed; kept for
/// its callback's life.
enum Listening {
    Plain { _sub: zenoh::pubsub::Subscriber<()> },
    Recovering { _sub: AdvancedSubscriber<()> },
}

/// Raw subscriber of the zenoh bus: one zenoh subscriber per topic, one shared queue.
pub struct ZenohRaw {
    rx: Receiver<RawSample>,
    _subscribers: Vec<Listening>,
    _session: Session,
}

impl<M: Message> ZenohPublisher<M> {
    pub(crate) fn new(
        session: &Session,
        key: String,
        topic: Topic<M>,
        congestion: CongestionControl,
        recovery: bool,
    ) -> Result<Self, BusError> {
        let builder = session
            .declare_publisher(key)
            .congestion_control(congestion)
            .encoding(Encoding::APPLICATION_CDR);
        let publisher = match recovery {
            false => builder.wait().map(Sender::Plain),
            true => builder
                .cache(cache_config())
                .sample_miss_detection(MissDetectionConfig::default().heartbeat(HEARTBEAT))
                .wait()
                .map(Sender::Recovering),
        }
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
        let (listener, status) = match &self.publisher {
            Sender::Plain(p) => (p.matching_listener().wait(), p.matching_status().wait()),
            Sender::Recovering(p) => (p.matching_listener().wait(), p.matching_status().wait()),
        };
        let listener = listener.map_err(err)?;
        if status.map_err(err)?.matching() {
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
        let bytes = encode(&msg);
        match &self.publisher {
            Sender::Plain(p) => p.put(bytes).wait(),
            Sender::Recovering(p) => p.put(bytes).wait(),
        }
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
        recovery: bool,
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
            let builder = session.declare_subscriber(key.as_str()).callback(forward);
            let sub = match recovery {
                false => builder.wait().map(|_sub| Listening::Plain { _sub }),
                true => builder
                    .recovery(RecoveryConfig::default().heartbeat())
                    .wait()
                    .map(|_sub| Listening::Recovering { _sub }),
            };
            subscribers
                .push(sub.map_err(|e| backend_err(format!("raw subscriber on {topic}"), e))?);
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
