//! The conformance suite every backend passes: each case is written once below, as a function
//! generic over the [`Bus`], and `conformance_suite!(make_bus_expr)` turns every one of them
//! into a `#[test]` in the backend's own test module (`conformance::<case>`), so a new case
//! runs on every backend without being listed anywhere else.

use crate::{Bus, Publisher, RawSubscriber, Subscriber};
use flatflow_msgs::{decode, topics, Clock, Command, Message, ReferenceWindow, SeqStamp, Timing};
use std::time::Duration;

const WAIT: Duration = Duration::from_secs(5);

fn clock(tick: u64) -> Clock {
    Clock {
        header: SeqStamp::at(tick * 100),
        tick,
        phase: 0,
    }
}

/// A namespace no other test of this process uses (`test-<pid>-<n>`), so that a backend's
/// tests can run in parallel on one host.
pub fn unique_namespace() -> String {
    static N: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    format!(
        "test-{}-{}",
        std::process::id(),
        N.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
    )
}

/// Declares the cases once: each becomes a public generic function of this module, and the
/// exported `conformance_suite!` instantiates all of them for a backend. (`$d` is a `$`
/// passed in, so that the inner macro can have variables of its own.)
macro_rules! cases {
    ($d:tt $($(#[$attr:meta])* fn $name:ident<B: Bus>($bus:ident: B) $body:block)*) => {
        $($(#[$attr])* pub fn $name<B: Bus>($bus: B) $body)*

        /// Expands the conformance suite for a backend: one `#[test]` per case of
        /// `flatflow_bus::conformance`, each on a fresh bus made by the given expression.
        #[macro_export]
        macro_rules! conformance_suite {
            ($d make:expr) => {
                mod conformance {
                    #[allow(unused_imports)]
                    use super::*;
                    $(
                        #[test]
                        fn $name() {
                            $crate::conformance::$name($d make);
                        }
                    )*
                }
            };
        }
    };
}

cases! { $
/// Messages arrive in order, with the publisher's sequence numbers.
fn delivery_and_order<B: Bus>(bus: B) {
    let mut sub = bus.subscriber(topics::CLOCK).unwrap();
    let mut publ = bus.publisher(topics::CLOCK).unwrap();
    for t in 0..100 {
        publ.publish(clock(t)).unwrap();
    }
    for t in 0..100 {
        let m = sub
            .recv_timeout(WAIT)
            .unwrap()
            .expect("message within the deadline");
        assert_eq!((m.tick, m.header.seq), (t, t));
    }
    assert_eq!(publ.published(), 100);
    assert_eq!(sub.try_recv().unwrap(), None);
}

/// The largest message arrives intact.
fn large_messages<B: Bus>(bus: B) {
    let mut sub = bus.subscriber(topics::REFERENCE_RAW).unwrap();
    let mut publ = bus.publisher(topics::REFERENCE_RAW).unwrap();
    let mut w = ReferenceWindow {
        len: 128,
        dt_s: 0.1,
        ..Default::default()
    };
    for (i, p) in w.points.iter_mut().enumerate() {
        p.pos_m = [i as f64, -(i as f64), 0.5];
        p.yaw_rad = 1e-3 * i as f64;
    }
    publ.publish(w).unwrap();
    let got = sub.recv_timeout(WAIT).unwrap().expect("window");
    assert_eq!(got, w);
}

/// Every subscriber gets every message; the raw subscriber gets the CDR bytes.
fn several_subscribers<B: Bus>(bus: B) {
    let mut a = bus.subscriber(topics::CLOCK).unwrap();
    let mut b = bus.subscriber(topics::CLOCK).unwrap();
    let mut raw = bus
        .raw_subscriber(&[topics::CLOCK.name, topics::COMMAND.name])
        .unwrap();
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
fn late_joiner<B: Bus>(bus: B) {
    let mut publ = bus.publisher(topics::CLOCK).unwrap();
    let mut early = bus.subscriber(topics::CLOCK).unwrap();
    publ.publish(clock(1)).unwrap();
    assert!(early.recv_timeout(WAIT).unwrap().is_some());
    let mut late = bus.subscriber(topics::CLOCK).unwrap();
    publ.publish(clock(2)).unwrap();
    assert_eq!(late.recv_timeout(WAIT).unwrap().map(|m| m.tick), Some(2));
}

/// A subscriber that disappears does not disturb the publisher or the others.
fn vanished_subscriber<B: Bus>(bus: B) {
    let mut publ = bus.publisher(topics::CLOCK).unwrap();
    let gone = bus.subscriber(topics::CLOCK).unwrap();
    let mut kept = bus.subscriber(topics::CLOCK).unwrap();
    drop(gone);
    publ.publish(clock(3)).unwrap();
    assert_eq!(kept.recv_timeout(WAIT).unwrap().map(|m| m.tick), Some(3));
    assert_eq!(
        kept.recv_timeout(Duration::from_millis(50)).unwrap(),
        None,
        "timeout is silence, not an error"
    );
}

/// Several publishers on one topic: every message arrives, each publisher numbers its own
/// messages from 0, and each publisher's messages keep their order.
fn several_publishers<B: Bus>(bus: B) {
    let mut sub = bus.subscriber(topics::CLOCK).unwrap();
    let mut a = bus.publisher(topics::CLOCK).unwrap();
    let mut b = bus.publisher(topics::CLOCK).unwrap();
    for t in 0..20 {
        a.publish(clock(t)).unwrap();
        b.publish(clock(1000 + t)).unwrap();
    }
    let mut got = Vec::new();
    for _ in 0..40 {
        got.push(
            sub.recv_timeout(WAIT)
                .unwrap()
                .expect("message within the deadline"),
        );
    }
    let (from_a, from_b): (Vec<&Clock>, Vec<&Clock>) = got.iter().partition(|m| m.tick < 1000);
    for (msgs, base) in [(from_a, 0), (from_b, 1000)] {
        let ticks: Vec<_> = msgs.iter().map(|m| (m.tick, m.header.seq)).collect();
        let want: Vec<_> = (0..20).map(|t| (base + t, t)).collect();
        assert_eq!(ticks, want);
    }
    assert_eq!(sub.try_recv().unwrap(), None);
}

/// A publisher that disappears while a subscriber waits: what it sent is delivered, then the
/// wait ends in a timeout (not an error, not a panic), and a new publisher is heard again.
fn vanished_publisher<B: Bus>(bus: B) {
    let mut sub = bus.subscriber(topics::CLOCK).unwrap();
    let mut publ = bus.publisher(topics::CLOCK).unwrap();
    publ.publish(clock(1)).unwrap();
    let dropper = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(20));
        drop(publ);
    });
    assert_eq!(sub.recv_timeout(WAIT).unwrap().map(|m| m.tick), Some(1));
    assert_eq!(
        sub.recv_timeout(Duration::from_millis(200)).unwrap(),
        None,
        "timeout, not an error"
    );
    dropper.join().unwrap();
    let mut again = bus.publisher(topics::CLOCK).unwrap();
    again.publish(clock(2)).unwrap();
    let m = sub
        .recv_timeout(WAIT)
        .unwrap()
        .expect("the new publisher is heard");
    assert_eq!((m.tick, m.header.seq), (2, 0));
}

/// The raw subscriber hears every listed topic, labels each sample with its topic, and
/// ignores topics it did not list.
fn raw_several_topics<B: Bus>(bus: B) {
    let mut raw = bus
        .raw_subscriber(&[topics::CLOCK.name, topics::COMMAND.name])
        .unwrap();
    let mut clocks = bus.publisher(topics::CLOCK).unwrap();
    let mut commands = bus.publisher(topics::COMMAND).unwrap();
    let mut unlisted = bus.publisher(topics::TIMING).unwrap();
    unlisted.publish(Timing::default()).unwrap();
    clocks.publish(clock(5)).unwrap();
    commands
        .publish(Command {
            tick: 6,
            zd_cmd_mps: 0.25,
            ..Default::default()
        })
        .unwrap();
    let mut seen = Vec::new();
    for _ in 0..2 {
        let r = raw.recv_timeout(WAIT).unwrap().expect("raw sample");
        let tick = match r.topic {
            t if t == topics::CLOCK.name => decode::<Clock>(&r.bytes).unwrap().tick,
            t if t == topics::COMMAND.name => decode::<Command>(&r.bytes).unwrap().tick,
            other => panic!("unexpected topic {other}"),
        };
        seen.push((r.topic, tick));
    }
    seen.sort();
    assert_eq!(seen, [(topics::COMMAND.name, 6), (topics::CLOCK.name, 5)]);
    assert_eq!(raw.recv_timeout(Duration::from_millis(50)).unwrap(), None);
}

/// Lock-step between two threads (tick out, answer back) loses nothing and keeps order.
fn lock_step_round_trip<B: Bus>(bus: B) {
    const TICKS: u64 = 200;
    let mut ticks_in = bus.subscriber(topics::CLOCK).unwrap();
    let mut answers = bus.publisher(topics::COMMAND).unwrap();
    let mut ticks_out = bus.publisher(topics::CLOCK).unwrap();
    let mut answers_in = bus.subscriber(topics::COMMAND).unwrap();
    let echo = std::thread::spawn(move || {
        for _ in 0..TICKS {
            let c = ticks_in
                .recv_timeout(WAIT)
                .unwrap()
                .expect("tick within the deadline");
            answers
                .publish(Command {
                    tick: c.tick,
                    ..Default::default()
                })
                .unwrap();
        }
    });
    for t in 0..TICKS {
        ticks_out.publish(clock(t)).unwrap();
        let a = answers_in
            .recv_timeout(WAIT)
            .unwrap()
            .expect("answer within the deadline");
        assert_eq!((a.tick, a.header.seq), (t, t));
    }
    echo.join().unwrap();
    assert_eq!(answers_in.rejected(), 0);
}

/// `Message` is implemented consistently (a sanity check the suite relies on).
fn header_access<B: Bus>(_bus: B) {
    let mut m = Command::default();
    m.header_mut().seq = 9;
    assert_eq!(m.header().seq, 9);
}

/// Waits of any length end: a timeout below a microsecond (what a real-time loop's deadline
/// leaves) returns instead of blocking (a socket timeout of 0 us means "never" to Linux).
fn tiny_timeouts_return<B: Bus>(bus: B) {
    let mut sub = bus.subscriber(topics::CLOCK).unwrap();
    let (done, waited) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for ns in [0, 1, 500, 999, 1_000, 1_500] {
            assert_eq!(sub.recv_timeout(Duration::from_nanos(ns)).unwrap(), None);
        }
        done.send(()).unwrap();
    });
    assert!(waited.recv_timeout(WAIT).is_ok(), "a sub-microsecond wait blocked");
}
}
