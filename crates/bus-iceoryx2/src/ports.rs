//! Publishers and subscribers of the iceoryx2 bus.

use crate::dispatch::{check_finite, for_type, ForType, ReceivePort, SendPort, ShmMessage};
use crate::{backend, IceoryxBus, Ipc, QUEUE_DEPTH};
use flatflow_bus::{BusError, Publisher, RawSample, RawSubscriber, Subscriber};
use flatflow_msgs::{topics, Message, MsgError, Topic};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::port::{BackpressureAction, BackpressureInfo};
use iceoryx2::prelude::BackpressureStrategy;
use iceoryx2::service::port_factory::event;
use std::marker::PhantomData;
use std::time::{Duration, Instant};

/// Publisher of the iceoryx2 bus.
pub struct IceoryxPublisher<M> {
    bus: IceoryxBus,
    topic: &'static str,
    port: Box<dyn SendPort>,
    topic_notifier: Notifier<Ipc>,
    namespace_notifier: Notifier<Ipc>,
    seq: u64,
    _m: PhantomData<fn(M)>,
}

/// Subscriber of the iceoryx2 bus.
pub struct IceoryxSubscriber<M> {
    topic: &'static str,
    port: Box<dyn ReceivePort>,
    listener: Listener<Ipc>,
    rejected: Rejections,
    _m: PhantomData<fn() -> M>,
}

/// Raw subscriber of the iceoryx2 bus: typed subscribers whose samples it encodes to CDR.
pub struct IceoryxRaw {
    ports: Vec<(&'static str, Box<dyn ReceivePort>)>,
    listener: Listener<Ipc>,
    rejected: Rejections,
    next: usize,
}

/// Builds the sending port of a topic.
struct MakeSend<'a> {
    bus: &'a IceoryxBus,
    topic: &'a str,
}

impl ForType for MakeSend<'_> {
    type Out = Box<dyn SendPort>;
    fn build<T: ShmMessage>(self) -> Result<Self::Out, BusError> {
        let timeout = self.bus.options().block_timeout;
        let drop_now = self.bus.options().drop_when_full;
        let dropped = self.bus.drop_counter();
        let give_up = move |info: &BackpressureInfo| {
            if drop_now {
                dropped.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                BackpressureAction::DiscardData
            } else if info.elapsed_time < timeout {
                BackpressureAction::Retry
            } else {
                BackpressureAction::DiscardDataAndFail
            }
        };
        let port = self
            .bus
            .pubsub::<T>(self.topic)?
            .publisher_builder()
            .max_loaned_samples(1)
            .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
            .set_backpressure_handler(give_up)
            .create()
            .map_err(|e| backend(format!("publisher on {}: {e}", self.topic)))?;
        Ok(Box::new(port))
    }
}

/// Builds the receiving port of a topic.
struct MakeReceive<'a> {
    bus: &'a IceoryxBus,
    topic: &'a str,
}

impl ForType for MakeReceive<'_> {
    type Out = Box<dyn ReceivePort>;
    fn build<T: ShmMessage>(self) -> Result<Self::Out, BusError> {
        let port = self
            .bus
            .pubsub::<T>(self.topic)?
            .subscriber_builder()
            .buffer_size(QUEUE_DEPTH)
            .create()
            .map_err(|e| backend(format!("subscriber on {}: {e}", self.topic)))?;
        // Attach to the publishers already there now, not at the first receive, so that
        // their full-queue blocking applies from the start.
        port.update_connections()
            .map_err(|e| backend(format!("connect subscriber on {}: {e}", self.topic)))?;
        Ok(Box::new(port))
    }
}

fn notifier(service: event::PortFactory<Ipc>, what: &str) -> Result<Notifier<Ipc>, BusError> {
    service
        .notifier_builder()
        .create()
        .map_err(|e| backend(format!("notifier of {what}: {e}")))
}

fn listener(service: event::PortFactory<Ipc>, what: &str) -> Result<Listener<Ipc>, BusError> {
    service
        .listener_builder()
        .create()
        .map_err(|e| backend(format!("listener of {what}: {e}")))
}

impl<M: Message> IceoryxPublisher<M> {
    pub(crate) fn new(bus: &IceoryxBus, topic: Topic<M>) -> Result<Self, BusError> {
        let port = for_type(
            M::TYPE_NAME,
            MakeSend {
                bus,
                topic: topic.name,
            },
        )?;
        Ok(Self {
            bus: bus.clone(),
            topic: topic.name,
            port,
            topic_notifier: notifier(bus.topic_event(topic.name)?, topic.name)?,
            namespace_notifier: notifier(bus.namespace_event()?, "the namespace")?,
            seq: 0,
            _m: PhantomData,
        })
    }

    fn notify(&self) -> Result<(), BusError> {
        for n in [&self.topic_notifier, &self.namespace_notifier] {
            n.notify()
                .map_err(|e| backend(format!("notify on {}: {e}", self.topic)))?;
        }
        Ok(())
    }
}

impl<M: Message> Publisher<M> for IceoryxPublisher<M> {
    fn publish(&mut self, mut msg: M) -> Result<(), BusError> {
        msg.header_mut().seq = self.seq;
        self.seq += 1;
        let sent = self.port.send(&msg);
        if sent.is_err() {
            // A subscriber that never drains may belong to a crashed process: disconnect it.
            self.bus.cleanup_dead_nodes();
        }
        // Notify even after a partial failure: the subscribers that got it should wake.
        let notified = self.notify();
        sent.and(notified)
    }

    fn published(&self) -> u64 {
        self.seq
    }
}

impl<M: Message> IceoryxSubscriber<M> {
    pub(crate) fn new(bus: &IceoryxBus, topic: Topic<M>) -> Result<Self, BusError> {
        Ok(Self {
            topic: topic.name,
            port: for_type(
                M::TYPE_NAME,
                MakeReceive {
                    bus,
                    topic: topic.name,
                },
            )?,
            listener: listener(bus.topic_event(topic.name)?, topic.name)?,
            rejected: Rejections::default(),
            _m: PhantomData,
        })
    }

    /// The next valid queued message; invalid ones are counted and skipped.
    fn take(&mut self) -> Result<Option<M>, BusError> {
        let mut slot: Option<M> = None;
        while self.port.receive_into(&mut slot)? {
            let Some(msg) = slot.take() else { continue };
            match check_finite(&msg) {
                Ok(()) => return Ok(Some(msg)),
                Err(e) => self.rejected.reject(self.topic, &e),
            }
        }
        Ok(None)
    }
}

impl<M: Message> Subscriber<M> for IceoryxSubscriber<M> {
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<M>, BusError> {
        let deadline = Instant::now().checked_add(timeout);
        loop {
            if let Some(msg) = self.take()? {
                return Ok(Some(msg));
            }
            if !wait(&self.listener, deadline)? {
                return Ok(None);
            }
        }
    }

    fn rejected(&self) -> u64 {
        self.rejected.count
    }
}

impl IceoryxRaw {
    pub(crate) fn new(bus: &IceoryxBus, names: &[&'static str]) -> Result<Self, BusError> {
        let mut ports = Vec::with_capacity(names.len());
        for &name in names {
            let info =
                topics::info(name).ok_or_else(|| backend(format!("unknown topic {name}")))?;
            ports.push((
                name,
                for_type(info.type_name, MakeReceive { bus, topic: name })?,
            ));
        }
        let listener = listener(bus.namespace_event()?, "the namespace")?;
        Ok(Self {
            ports,
            listener,
            rejected: Rejections::default(),
            next: 0,
        })
    }

    /// Samples received and dropped because a float in them was not finite.
    pub fn rejected(&self) -> u64 {
        self.rejected.count
    }

    /// The next valid queued sample of any topic, taking the topics in turn.
    fn take(&mut self) -> Result<Option<RawSample>, BusError> {
        for _ in 0..self.ports.len() {
            let (topic, port) = (self.ports[self.next].0, &self.ports[self.next].1);
            self.next = (self.next + 1) % self.ports.len();
            while let Some(got) = port.receive_cdr()? {
                match got {
                    Ok(bytes) => return Ok(Some(RawSample { topic, bytes })),
                    Err(e) => self.rejected.reject(topic, &e),
                }
            }
        }
        Ok(None)
    }
}

impl RawSubscriber for IceoryxRaw {
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<RawSample>, BusError> {
        let deadline = Instant::now().checked_add(timeout);
        loop {
            if let Some(sample) = self.take()? {
                return Ok(Some(sample));
            }
            if !wait(&self.listener, deadline)? {
                return Ok(None);
            }
        }
    }
}

/// Blocks until a notification or the deadline (`None`: no deadline); false once it passed.
fn wait(listener: &Listener<Ipc>, deadline: Option<Instant>) -> Result<bool, BusError> {
    use iceoryx2::port::listener::ListenerWaitError::InterruptSignal;
    let waited = match deadline {
        Some(d) => {
            let left = d.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(false);
            }
            listener.timed_wait(|_| {}, left)
        }
        None => listener.blocking_wait(|_| {}),
    };
    match waited {
        // A signal cut the wait short: look at the queue, then wait for the rest.
        Ok(_) | Err(InterruptSignal) => Ok(true),
        Err(e) => Err(backend(format!("wait: {e}"))),
    }
}

/// Counts rejected samples and warns about the first one.
#[derive(Default)]
struct Rejections {
    count: u64,
}

impl Rejections {
    fn reject(&mut self, topic: &str, why: &MsgError) {
        self.count += 1;
        if self.count == 1 {
            tracing::warn!(topic, %why, "iceoryx2: invalid sample rejected (further ones only counted)");
        }
    }
}
