//! The conformance suite every backend passes: `conformance_suite!(make_bus_expr)` expands to
//! the tests, run in the backend's own test module.

use crate::{Bus, Publisher, RawSubscriber, Subscriber};
use flatflow_msgs::{decode, topics, Clock, Message, ReferenceWindow, SeqStamp};
use std::time::Duration;

const WAIT: Duration = Duration::from_secs(5);

fn clock(tick: u64) -> Clock {
    Clock { header: SeqStamp::at(tick * 100), tick, phase: 0 }
}

/// Messages arrive in order, with the publisher's sequence numbers.
pub fn delivery_and_order<B: Bus>(bus: B) {
    let mut sub = bus.subscriber(topics::CLOCK).unwrap();
    let mut publ = bus.publisher(topics::CLOCK).unwrap();
    for t in 0..100 {
        publ.publish(clock(t)).unwrap();
    }
    for t in 0..100 {
        let m = sub.recv_timeout(WAIT).unwrap().expect("message within the deadline");
        assert_eq!((m.tick, m.header.seq), (t, t));
    }
    assert_eq!(publ.published(), 100);
    assert_eq!(sub.try_recv().unwrap(), None);
}

/// The largest message arrives intact.
pub fn large_messages<B: Bus>(bus: B) {
    let mut sub = bus.subscriber(topics::REFERENCE_RAW).unwrap();
    let mut publ = bus.publisher(topics::REFERENCE_RAW).unwrap();
    let mut w = ReferenceWindow { len: 128, dt_s: 0.1, ..Default::default() };
    for (i, p) in w.points.iter_mut().enumerate() {
        p.pos_m = [i as f64, -(i as f64), 0.5];
        p.yaw_rad = 1e-3 * i as f64;
    }
    publ.publish(w).unwrap();
    let got = sub.recv_timeout(WAIT).unwrap().expect("window");
    assert_eq!(got, w);
}

/// Every subscriber gets every message; the raw subscriber gets the CDR bytes.
pub fn several_subscribers<B: Bus>(bus: B) {
    let mut a = bus.subscriber(topics::CLOCK).unwrap();
    let mut b = bus.subscriber(topics::CLOCK).unwrap();
    let mut raw = bus.raw_subscriber(&[topics::CLOCK.name, topics::COMMAND.name]).unwrap();
    let mut publ = bus.publisher(topics::CLOCK).unwrap();
    publ.publish(clock(7)).unwrap();
    for s in [&mut a, &mut b] {
        assert_eq!(s.recv_timeout(WAIT).unwrap().map(|m| m.tick), Some(7));
    }
    let r = raw.recv_timeout(WAIT).unwrap().expect("raw sample");
    assert_eq!(r.topic, topics::CLOCK.name);
    let m: Clock = decode(&r.bytes).unwrap();
    assert_eq!(m.tick, 7);
}

/// A subscriber created after a publish does not see it, but sees what follows.
pub fn late_joiner<B: Bus>(bus: B) {
    let mut publ = bus.publisher(topics::CLOCK).unwrap();
    let mut early = bus.subscriber(topics::CLOCK).unwrap();
    publ.publish(clock(1)).unwrap();
    assert!(early.recv_timeout(WAIT).unwrap().is_some());
    let mut late = bus.subscriber(topics::CLOCK).unwrap();
    publ.publish(clock(2)).unwrap();
    assert_eq!(late.recv_timeout(WAIT).unwrap().map(|m| m.tick), Some(2));
}

/// A subscriber that disappears does not disturb the publisher or the others.
pub fn vanished_subscriber<B: Bus>(bus: B) {
    let mut publ = bus.publisher(topics::CLOCK).unwrap();
    let gone = bus.subscriber(topics::CLOCK).unwrap();
    let mut kept = bus.subscriber(topics::CLOCK).unwrap();
    drop(gone);
    publ.publish(clock(3)).unwrap();
    assert_eq!(kept.recv_timeout(WAIT).unwrap().map(|m| m.tick), Some(3));
    assert_eq!(kept.recv_timeout(Duration::from_millis(50)).unwrap(), None, "timeout is silence, not an error");
}

/// `Message` is implemented consistently (a sanity check the suite relies on).
pub fn header_access<M: Message + Default>() {
    let mut m = M::default();
    m.header_mut().seq = 9;
    assert_eq!(m.header().seq, 9);
}

/// Expands the conformance suite for a backend.
#[macro_export]
macro_rules! conformance_suite {
    ($make:expr) => {
        #[test]
        fn conformance_delivery_and_order() {
            $crate::conformance::delivery_and_order($make);
        }
        #[test]
        fn conformance_large_messages() {
            $crate::conformance::large_messages($make);
        }
        #[test]
        fn conformance_several_subscribers() {
            $crate::conformance::several_subscribers($make);
        }
        #[test]
        fn conformance_late_joiner() {
            $crate::conformance::late_joiner($make);
        }
        #[test]
        fn conformance_vanished_subscriber() {
            $crate::conformance::vanished_subscriber($make);
        }
        #[test]
        fn conformance_header_access() {
            $crate::conformance::header_access::<flatflow_msgs::Command>();
        }
    };
}
