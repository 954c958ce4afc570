//! Publishers and subscribers of the iceoryx2 bus.

use crate::raw::{check_finite, raw_port, ReceiveCdr};
use crate::{backend_err, IceoryxBus, Ipc, QUEUE_DEPTH};
use flatflow_bus::{BusError, Publisher, RawSample, RawSubscriber, Subscriber};
use flatflow_msgs::{topics, Message, MsgError, Topic};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher as Iox2Publisher;
use iceoryx2::port::subscriber::Subscriber as Iox2Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::port::{BackpressureAction, BackpressureInfo};
use iceoryx2::prelude::BackpressureStrategy;
use iceoryx2::service::port_factory::event;
use std::time::{Duration, Instant};

/// Publisher of the iceoryx2 bus.
pub struct IceoryxPublisher<M: Message> {
    bus: IceoryxBus,
    topic: &'static str,
    port: Iox2Publisher<Ipc, M, ()>,
    topic_notifier: Notifier<Ipc>,
    namespace_notifier: Notifier<Ipc>,
    seq: u64,
}

/// Subscriber of the iceoryx2 bus.
pub struct IceoryxSubscriber<M: Message> {
    topic: &'static str,
    port: Iox2Subscriber<Ipc, M, ()>,
    listener: Listener<Ipc>,
    rejected: Rejections,
}

/// Raw subscriber of the iceoryx2 bus: typed subscribers whose samples it encodes to CDR.
pub struct IceoryxRaw {
    ports: Vec<(&'static str, Box<dyn ReceiveCdr>)>,
    listener: Listener<Ipc>,
    rejected: Rejections,
    next: usize,
}

/// The sending port of `topic`: blocks on a full queue up to the bus's `block_timeout`, or
/// drops for that subscriber at once with `drop_when_full` (but for `NEVER_DROPPED` topics).
fn send_port<M: Message>(
    bus: &IceoryxBus,
    topic: &str,
) -> Result<Iox2Publisher<Ipc, M, ()>, BusError> {
    let timeout = bus.options().block_timeout;
    let drop_now = bus.options().drop_when_full && !topics::NEVER_DROPPED.contains(&topic);
    let dropped = bus.drop_counter();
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
    bus.pubsub::<M>(topic)?
        .publisher_builder()
        .max_loaned_samples(1)
        .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
        .set_backpressure_handler(give_up)
        .create()
        .map_err(|e| backend_err(format!("publisher on {topic}"), e))
}

/// The receiving port of `topic`, attached to the publishers already there.
pub(crate) fn receive_port<M: Message>(
    bus: &IceoryxBus,
    topic: &str,
) -> Result<Iox2Subscriber<Ipc, M, ()>, BusError> {
    let port = bus
        .pubsub::<M>(topic)?
        .subscriber_builder()
        .buffer_size(QUEUE_DEPTH)
        .create()
        .map_err(|e| backend_err(format!("subscriber on {topic}"), e))?;
    // Attach to the publishers already there now, not at the first receive, so that their
    // full-queue blocking applies from the start.
    port.update_connections()
        .map_err(|e| backend_err(format!("connect subscriber on {topic}"), e))?;
    Ok(port)
}

fn notifier(service: event::PortFactory<Ipc>, what: &str) -> Result<Notifier<Ipc>, BusError> {
    service
        .notifier_builder()
        .create()
        .map_err(|e| backend_err(format!("notifier of {what}"), e))
}

fn listener(service: event::PortFactory<Ipc>, what: &str) -> Result<Listener<Ipc>, BusError> {
    service
        .listener_builder()
        .create()
        .map_err(|e| backend_err(format!("listener of {what}"), e))
}

impl<M: Message> IceoryxPublisher<M> {
    pub(crate) fn new(bus: &IceoryxBus, topic: Topic<M>) -> Result<Self, BusError> {
        Ok(Self {
            bus: bus.clone(),
            topic: topic.name,
            port: send_port(bus, topic.name)?,
            topic_notifier: notifier(bus.topic_event(topic.name)?, topic.name)?,
            namespace_notifier: notifier(bus.namespace_event()?, "the namespace")?,
            seq: 0,
        })
    }

    /// Loans a slot, writes `msg` into it and sends it.
    fn send(&self, msg: M) -> Result<(), BusError> {
        let slot = self
            .port
            .loan_uninit()
            .map_err(|e| backend_err("loan", e))?;
        slot.write_payload(msg)
            .send()
            .map_err(|e| backend_err("send", e))?;
        Ok(())
    }

    fn notify(&self) -> Result<(), BusError> {
        for n in [&self.topic_notifier, &self.namespace_notifier] {
            n.notify()
                .map_err(|e| backend_err(format!("notify on {}", self.topic), e))?;
        }
        Ok(())
    }
}

impl<M: Message> Publisher<M> for IceoryxPublisher<M> {
    fn publish(&mut self, mut msg: M) -> Result<(), BusError> {
        msg.header_mut().seq = self.seq;
        self.seq += 1;
        let sent = self.send(msg);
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
            port: receive_port(bus, topic.name)?,
            listener: listener(bus.topic_event(topic.name)?, topic.name)?,
            rejected: Rejections::default(),
        })
    }

    /// The next valid queued message; invalid ones are counted and skipped.
    fn take(&mut self) -> Result<Option<M>, BusError> {
        let receive = || self.port.receive().map_err(|e| backend_err("receive", e));
        while let Some(sample) = receive()? {
            let msg = *sample.payload();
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
            ports.push((name, raw_port(bus, name)?));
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
    let Some(deadline) = deadline else {
        return match listener.blocking_wait(|_| {}) {
            // A signal cut the wait short: look at the queue, then wait for the rest.
            Ok(_) | Err(InterruptSignal) => Ok(true),
            Err(e) => Err(backend_err("wait", e)),
        };
    };
    let left = deadline.saturating_duration_since(Instant::now());
    if left.is_zero() {
        return Ok(false);
    }
    match poll_readable(listener, left)? {
        true => listener
            .try_wait(|_| {})
            .map(|_| true)
            .map_err(|e| backend_err("wait", e)),
        false => Ok(false),
    }
}

/// Waits up to `left` for the listener's descriptor to become readable. Not the listener's
/// own timed wait: that is a socket timeout, which Linux counts in scheduler ticks (4 ms at
/// 250 Hz, and 0 us means never), too coarse for a real-time deadline; ppoll sleeps on a
/// high-resolution timer. The one `unsafe` of the backend: iceoryx2 hands out the descriptor
/// only as a raw number.
#[allow(unsafe_code)]
fn poll_readable(listener: &Listener<Ipc>, left: std::time::Duration) -> Result<bool, BusError> {
    use iceoryx2::prelude::FileDescriptorBased;
    use nix::errno::Errno;
    use nix::poll::{ppoll, PollFd, PollFlags};
    use nix::sys::time::TimeSpec;
    // SAFETY: the descriptor belongs to the listener, which outlives this call.
    let fd =
        unsafe { std::os::fd::BorrowedFd::borrow_raw(listener.file_descriptor().native_handle()) };
    let mut fds = [PollFd::new(fd, PollFlags::POLLIN)];
    match ppoll(&mut fds, Some(TimeSpec::from_duration(left)), None) {
        Ok(n) => Ok(n > 0),
        Err(Errno::EINTR) => Ok(true), // look at the queue, then wait for the rest
        Err(e) => Err(backend_err("poll", e)),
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
