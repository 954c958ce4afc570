//! A service's bus endpoints, made through its registry entry: a topic the registry does not
//! list for the service is refused; every subscriber made here checks what it receives for
//! plausibility ([`flatflow_msgs::plausible`]) and counts what it refuses; the end-of-run
//! report counts every publisher and every refusal made here, so no list beside the
//! endpoints can leave one out.

use crate::stages::{Stage, Stages};
use crate::ServiceError;
use flatflow_bus::{Bus, BusError, Publisher, Subscriber};
use flatflow_msgs::{self as msg, Checker, Message, RunFacts, ServiceKind, Topic, TopicInfo};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Makes a service's publishers and subscribers and sends its report.
pub struct Endpoints<B: Bus> {
    bus: B,
    kind: ServiceKind,
    run: Option<RunFacts>,
    report: B::Pub<msg::Report>,
    counts: Vec<(&'static str, Arc<AtomicU64>)>,
    refusals: Vec<(&'static str, Arc<Refusals>)>,
    stages: Arc<Stages>,
}

/// What one checked subscriber refused.
#[derive(Debug, Default)]
struct Refusals {
    malformed: AtomicU64,
    implausible: AtomicU64,
}

impl<B: Bus> Endpoints<B> {
    /// The endpoints of `kind` on `bus` (its report publisher made already); received
    /// messages are checked against `run` (`None`: ranges and sequence numbers only).
    pub fn new(bus: &B, kind: ServiceKind, run: Option<RunFacts>) -> Result<Self, ServiceError> {
        Ok(Self {
            bus: bus.clone(),
            kind,
            run,
            report: bus.publisher(msg::topics::REPORT)?,
            counts: Vec::new(),
            refusals: Vec::new(),
            stages: Arc::default(),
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
            stages: self.stages.clone(),
        })
    }

    /// A subscriber on `topic` that hands on only plausible messages, counted for the report.
    pub fn subscriber<M: Message>(
        &mut self,
        topic: Topic<M>,
    ) -> Result<Checked<B::Sub<M>>, ServiceError> {
        self.declared(self.kind.spec().consumes, topic, "subscribe to")?;
        let refusals = Arc::new(Refusals::default());
        self.refusals.push((topic.name, refusals.clone()));
        Ok(Checked {
            inner: self.bus.subscriber(topic)?,
            topic: topic.name,
            checker: Checker::new(topic.name, self.run),
            refusals,
            stages: self.stages.clone(),
        })
    }

    /// Publishes the report: messages published so far by every publisher made here, and
    /// refused by every subscriber made here, in the order they were made; logs the stage
    /// times ([`crate::stages`]).
    pub fn report(&mut self, stamp_ns: u64) -> Result<(), ServiceError> {
        let counts: Vec<(&str, u64)> = self
            .counts
            .iter()
            .map(|(t, n)| (*t, n.load(Ordering::Relaxed)))
            .collect();
        let refused: Vec<(&str, u64, u64)> = self
            .refusals
            .iter()
            .map(|(t, r)| {
                let (m, i) = (&r.malformed, &r.implausible);
                (*t, m.load(Ordering::Relaxed), i.load(Ordering::Relaxed))
            })
            .collect();
        let name = self.kind.name();
        self.stages.log(name);
        for (topic, malformed, implausible) in refused.iter().filter(|r| r.1 + r.2 > 0) {
            tracing::warn!(topic, malformed, implausible, "{name}: messages refused");
        }
        let report = msg::Report::new(name, stamp_ns, &counts, &refused)?;
        Ok(self.report.publish(report)?)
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
    stages: Arc<Stages>,
}

impl<M: Message, P: Publisher<M>> Publisher<M> for Counted<P> {
    fn publish(&mut self, msg: M) -> Result<(), BusError> {
        let t0 = Instant::now();
        let sent = self.inner.publish(msg);
        self.stages.add(Stage::Publishing, t0);
        self.count.store(self.inner.published(), Ordering::Relaxed);
        sent
    }

    fn published(&self) -> u64 {
        self.inner.published()
    }
}

/// Past its deadline a [`Checked`] subscriber skips at most this many implausible messages
/// before it says "none": a flood must not keep its receiver in the loop.
const MAX_SKIPPED_AT_ONCE: usize = 64;

/// A subscriber that hands on only the messages its [`Checker`] believes; the others are
/// counted (with a warning for the first) and skipped.
pub struct Checked<S> {
    inner: S,
    topic: &'static str,
    checker: Checker,
    refusals: Arc<Refusals>,
    stages: Arc<Stages>,
}

impl<M: Message, S: Subscriber<M>> Subscriber<M> for Checked<S> {
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<M>, BusError> {
        let deadline = Instant::now() + timeout;
        let mut skipped = 0;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let t0 = Instant::now();
            let got = self.inner.recv_timeout(left);
            self.stages.add(Stage::Waiting, t0);
            let malformed = self.inner.rejected();
            self.refusals.malformed.store(malformed, Ordering::Relaxed);
            let Some(m) = got? else { return Ok(None) };
            let t0 = Instant::now();
            let checked = self.checker.check(&m);
            self.stages.add(Stage::Checking, t0);
            match checked {
                Ok(()) => return Ok(Some(m)),
                Err(why) => {
                    let n = self.refusals.implausible.fetch_add(1, Ordering::Relaxed) + 1;
                    if n == 1 {
                        let topic = self.topic;
                        tracing::warn!(topic, %why, "implausible message refused (further ones only counted)");
                    }
                }
            }
            skipped += 1;
            if left.is_zero() && skipped >= MAX_SKIPPED_AT_ONCE {
                return Ok(None);
            }
        }
    }

    /// Refused messages: malformed and implausible.
    fn rejected(&self) -> u64 {
        self.inner.rejected() + self.refusals.implausible.load(Ordering::Relaxed)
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
        let mut e = Endpoints::new(&bus, ServiceKind::Reference, None).unwrap();
        assert!(e.publisher(topics::COMMAND).is_err());
        assert!(e.subscriber(topics::MEASUREMENT).is_err());
        let mut clock = e.subscriber(topics::CLOCK).unwrap();
        let mut clock_pub = bus.publisher(topics::CLOCK).unwrap();
        let phase = |phase| msg::Clock {
            phase,
            ..Default::default()
        };
        for p in [msg::PHASE_RUNNING, 9, msg::PHASE_END] {
            clock_pub.publish(phase(p)).unwrap();
        }
        let got = |c: &mut Checked<_>| {
            c.recv_timeout(Duration::ZERO)
                .unwrap()
                .map(|m: msg::Clock| m.phase)
        };
        assert_eq!(got(&mut clock), Some(msg::PHASE_RUNNING));
        assert_eq!(got(&mut clock), Some(msg::PHASE_END), "phase 9 skipped");
        assert_eq!(clock.rejected(), 1);
        let mut raw = e.publisher(topics::REFERENCE_RAW).unwrap();
        for _ in 0..3 {
            raw.publish(Default::default()).unwrap();
        }
        e.report(42).unwrap();
        let r = reports.recv_timeout(Duration::ZERO).unwrap().unwrap();
        assert_eq!(r.service(), "reference");
        assert_eq!(r.header.stamp_ns, 42);
        assert_eq!(r.entries().collect::<Vec<_>>(), [("/reference/raw", 3)]);
        assert_eq!(r.rejections().collect::<Vec<_>>(), [("/plant/clock", 0, 1)]);
    }

    #[test]
    fn a_report_that_cannot_list_every_publisher_fails_the_service() {
        let bus = InProcBus::new();
        let mut e = Endpoints::new(&bus, ServiceKind::Reference, None).unwrap();
        let _raw: Vec<_> = (0..=msg::MAX_REPORTED_TOPICS)
            .map(|_| e.publisher(topics::REFERENCE_RAW).unwrap())
            .collect();
        let err = e.report(42).unwrap_err();
        assert!(matches!(err, ServiceError::Report(_)), "{err}");
    }
}
