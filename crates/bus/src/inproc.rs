//! In-memory backend: every subscriber has an unbounded queue (lock-step bounds its length;
//! nothing is ever dropped) whose receiver sleeps at once when it is empty
//! ([`crate::queue`]). Typed subscribers receive copies of the value, raw subscribers its CDR
//! encoding, made once per publish when any raw subscriber listens.

use crate::queue::{unbounded, Receiver, RecvTimeoutError, Sender};
use crate::{Bus, BusError, Publisher, RawSample, RawSubscriber, Subscriber};
use flatflow_msgs::{encode, Message, Topic};
use std::any::Any;
use std::collections::HashMap;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

#[derive(Default)]
struct TopicEntry {
    typed: Vec<Box<dyn Any + Send>>,
    raw: Vec<Sender<RawSample>>,
}

/// The in-process bus.
#[derive(Clone, Default)]
pub struct InProcBus {
    topics: Arc<Mutex<HashMap<&'static str, TopicEntry>>>,
}

impl InProcBus {
    /// A new, empty bus.
    pub fn new() -> Self {
        Self::default()
    }

    fn lock(&self) -> MutexGuard<'_, HashMap<&'static str, TopicEntry>> {
        // A panic while holding the lock leaves only whole Vec pushes behind: safe to reuse.
        self.topics.lock().unwrap_or_else(|p| p.into_inner())
    }
}

/// Publisher of the in-process bus.
pub struct InProcPublisher<M> {
    bus: InProcBus,
    topic: &'static str,
    seq: u64,
    _m: std::marker::PhantomData<fn(M)>,
}

/// Subscriber of the in-process bus.
pub struct InProcSubscriber<M> {
    rx: Receiver<M>,
}

/// Raw subscriber of the in-process bus.
pub struct InProcRaw {
    rx: Receiver<RawSample>,
}

impl Bus for InProcBus {
    type Pub<M: Message> = InProcPublisher<M>;
    type Sub<M: Message> = InProcSubscriber<M>;
    type Raw = InProcRaw;

    fn backend(&self) -> &'static str {
        "inproc"
    }

    fn publisher<M: Message>(&self, topic: Topic<M>) -> Result<Self::Pub<M>, BusError> {
        self.lock().entry(topic.name).or_default();
        Ok(InProcPublisher {
            bus: self.clone(),
            topic: topic.name,
            seq: 0,
            _m: Default::default(),
        })
    }

    fn subscriber<M: Message>(&self, topic: Topic<M>) -> Result<Self::Sub<M>, BusError> {
        let (tx, rx) = unbounded::<M>();
        self.lock()
            .entry(topic.name)
            .or_default()
            .typed
            .push(Box::new(tx));
        Ok(InProcSubscriber { rx })
    }

    fn raw_subscriber(&self, topics: &[&'static str]) -> Result<Self::Raw, BusError> {
        let (tx, rx) = unbounded();
        let mut map = self.lock();
        for t in topics {
            map.entry(t).or_default().raw.push(tx.clone());
        }
        Ok(InProcRaw { rx })
    }
}

impl<M: Message> Publisher<M> for InProcPublisher<M> {
    fn publish(&mut self, mut msg: M) -> Result<(), BusError> {
        msg.header_mut().seq = self.seq;
        self.seq += 1;
        let mut map = self.bus.lock();
        let entry = map.entry(self.topic).or_default();
        // Receivers that were dropped are forgotten: a subscriber that disappears is not an error.
        entry.typed.retain(|s| match s.downcast_ref::<Sender<M>>() {
            Some(tx) => tx.send(msg).is_ok(),
            None => true,
        });
        if !entry.raw.is_empty() {
            let bytes = encode(&msg);
            let topic = self.topic;
            entry.raw.retain(|tx| {
                tx.send(RawSample {
                    topic,
                    bytes: bytes.clone(),
                })
                .is_ok()
            });
        }
        Ok(())
    }

    fn published(&self) -> u64 {
        self.seq
    }
}

impl<M: Message> Subscriber<M> for InProcSubscriber<M> {
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<M>, BusError> {
        match self.rx.recv_timeout(timeout) {
            Ok(m) => Ok(Some(m)),
            Err(RecvTimeoutError::Timeout) => Ok(None),
            // Cannot happen while the bus holds the sender; treated as silence.
            Err(RecvTimeoutError::Disconnected) => Ok(None),
        }
    }

    fn rejected(&self) -> u64 {
        0 // values are typed in memory: nothing to reject
    }
}

impl RawSubscriber for InProcRaw {
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<RawSample>, BusError> {
        match self.rx.recv_timeout(timeout) {
            Ok(s) => Ok(Some(s)),
            Err(_) => Ok(None),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    conformance_suite!(InProcBus::new());
}
