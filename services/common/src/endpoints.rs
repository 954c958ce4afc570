//! A service's bus endpoints, made through its registry entry: a topic the registry does not
//! list for the service is refused, and the end-of-run report counts every publisher made
//! here, so no list beside the publishers can leave one out.

use crate::ServiceError;
use flatflow_bus::{Bus, BusError, Publisher};
use flatflow_msgs::{self as msg, Message, ServiceKind, Topic, TopicInfo};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

/// Makes a service's publishers and subscribers and sends its report.
pub struct Endpoints<B: Bus> {
    bus: B,
    kind: ServiceKind,
    report: B::Pub<msg::Report>,
    counts: Vec<(&'static str, Arc<AtomicU64>)>,
}

impl<B: Bus> Endpoints<B> {
    /// The endpoints of `kind` on `bus` (its report publisher made already).
    pub fn new(bus: &B, kind: ServiceKind) -> Result<Self, ServiceError> {
        Ok(Self {
            bus: bus.clone(),
            kind,
            report: bus.publisher(msg::topics::REPORT)?,
            counts: Vec::new(),
        })
    }

    /// A publisher on `topic`, counted for the report.
    pub fn publisher<M: Message>(
        &mut self,
        topic: Topic<M>,
    ) -> Result<Counted<B::Pub<M>>, ServiceError> {
        self.declared(self.kind.spec().produces, topic, "publish")?;
        let count = Arc::new(AtomicU64::new(0));
        self.counts.push((topic.name, count.clone()));
        Ok(Counted {
            inner: self.bus.publisher(topic)?,
            count,
        })
    }

    /// A subscriber on `topic`.
    pub fn subscriber<M: Message>(&self, topic: Topic<M>) -> Result<B::Sub<M>, ServiceError> {
        self.declared(self.kind.spec().consumes, topic, "subscribe to")?;
        Ok(self.bus.subscriber(topic)?)
    }

    /// Publishes the report: messages published so far by every publisher made here, in
    /// the order they were made.
    pub fn report(&mut self, stamp_ns: u64) -> Result<(), BusError> {
        let counts: Vec<(&str, u64)> = self
            .counts
            .iter()
            .map(|(t, n)| (*t, n.load(Ordering::Relaxed)))
            .collect();
        self.report
            .publish(msg::Report::new(self.kind.name(), stamp_ns, &counts))
    }

    fn declared<M: Message>(
        &self,
        list: &[TopicInfo],
        topic: Topic<M>,
        verb: &str,
    ) -> Result<(), ServiceError> {
        if list.contains(&TopicInfo::of(topic)) {
            return Ok(());
        }
        Err(ServiceError::Config {
            service: self.kind.name(),
            what: format!(
                "does not {verb} {} in the registry (flatflow_msgs::graph)",
                topic.name
            ),
        })
    }
}

/// A publisher whose count the report reads.
pub struct Counted<P> {
    inner: P,
    count: Arc<AtomicU64>,
}

impl<M: Message, P: Publisher<M>> Publisher<M> for Counted<P> {
    fn publish(&mut self, msg: M) -> Result<(), BusError> {
        let sent = self.inner.publish(msg);
        self.count.store(self.inner.published(), Ordering::Relaxed);
        sent
    }

    fn published(&self) -> u64 {
        self.inner.published()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use flatflow_bus::inproc::InProcBus;
    use flatflow_bus::Subscriber;
    use flatflow_msgs::topics;
    use std::time::Duration;

    #[test]
    fn the_report_counts_every_publisher_and_undeclared_topics_are_refused() {
        let bus = InProcBus::new();
        let mut reports = bus.subscriber(topics::REPORT).unwrap();
        let mut e = Endpoints::new(&bus, ServiceKind::Reference).unwrap();
        assert!(e.publisher(topics::COMMAND).is_err());
        assert!(e.subscriber(topics::MEASUREMENT).is_err());
        let _clock = e.subscriber(topics::CLOCK).unwrap();
        let mut raw = e.publisher(topics::REFERENCE_RAW).unwrap();
        for _ in 0..3 {
            raw.publish(Default::default()).unwrap();
        }
        e.report(42).unwrap();
        let r = reports.recv_timeout(Duration::ZERO).unwrap().unwrap();
        assert_eq!(r.service(), "reference");
        assert_eq!(r.header.stamp_ns, 42);
        assert_eq!(r.entries().collect::<Vec<_>>(), [("/reference/raw", 3)]);
    }
}
