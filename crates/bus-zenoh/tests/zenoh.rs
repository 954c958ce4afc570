//! The shared conformance suite and the zenoh-specific cases: malformed payloads put on a
//! topic, and two sessions talking over TCP on the loopback. Every test has its own session
//! and namespace, so tests run in parallel.

use flatflow_bus::conformance::unique_namespace as namespace;
use flatflow_bus::{Bus, Publisher, RawSubscriber, Subscriber};
use flatflow_bus_zenoh::{Mode, ZenohBus, ZenohOptions};
use flatflow_msgs::{encode, topics, Clock, Command};
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};
use zenoh::Wait;

const WAIT: Duration = Duration::from_secs(5);

/// A peer listening on a free loopback port only, reachable by nobody else.
fn make_bus() -> ZenohBus {
    let options = ZenohOptions {
        listen: vec!["tcp/127.0.0.1:0".into()],
        namespace: namespace(),
        ..Default::default()
    };
    ZenohBus::open(&options).expect("zenoh session")
}

flatflow_bus::conformance_suite!(make_bus());

fn put(bus: &ZenohBus, topic: &str, bytes: Vec<u8>) {
    bus.session()
        .put(bus.key_expr(topic), bytes)
        .wait()
        .unwrap();
}

#[test]
fn key_expressions_follow_the_namespace() {
    let bus = make_bus();
    let key = bus.key_expr(topics::MEASUREMENT.name);
    assert!(
        key.starts_with("flatflow/test-") && key.ends_with("/plant/measurement"),
        "{key}"
    );
}

#[test]
fn malformed_payloads_are_rejected_and_counted() {
    let bus = make_bus();
    let mut sub = bus.subscriber(topics::COMMAND).unwrap();
    let topic = topics::COMMAND.name;
    put(&bus, topic, b"not cdr at all".to_vec());
    put(&bus, topic, Vec::new());
    put(
        &bus,
        topic,
        encode(&Command {
            zd_cmd_mps: f64::NAN,
            ..Default::default()
        }),
    );
    put(
        &bus,
        topic,
        encode(&Clock {
            tick: 3,
            ..Default::default()
        }),
    );
    let mut publ = bus.publisher(topics::COMMAND).unwrap();
    publ.publish(Command {
        tick: 5,
        ..Default::default()
    })
    .unwrap();
    let got = sub.recv_timeout(WAIT).unwrap().expect("the valid command");
    assert_eq!(got.tick, 5);
    assert_eq!(sub.rejected(), 4);
}

#[test]
fn raw_subscriber_passes_bytes_through() {
    let bus = make_bus();
    let mut raw = bus.raw_subscriber(&[topics::COMMAND.name]).unwrap();
    put(&bus, topics::COMMAND.name, b"garbage".to_vec());
    let r = raw.recv_timeout(WAIT).unwrap().expect("raw sample");
    assert_eq!(
        (r.topic, r.bytes.as_slice()),
        (topics::COMMAND.name, &b"garbage"[..])
    );
}

#[test]
fn bad_namespaces_are_refused() {
    let options = ZenohOptions {
        namespace: "a/*".into(),
        ..Default::default()
    };
    assert!(ZenohBus::open(&options).is_err());
}

fn free_port() -> u16 {
    let probe = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    probe.local_addr().unwrap().port()
}

/// Session A listens on a loopback port; session B connects to it in `mode`, scouting off.
fn two_sessions(mode: Mode) -> (ZenohBus, ZenohBus) {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let namespace = namespace();
    let a = ZenohOptions {
        listen: vec![endpoint.clone()],
        namespace: namespace.clone(),
        ..Default::default()
    };
    let b = ZenohOptions {
        mode,
        connect: vec![endpoint],
        namespace,
        ..Default::default()
    };
    let a = ZenohBus::open(&a).expect("listening session");
    let b = ZenohBus::open(&b).expect("connecting session");
    (a, b)
}

/// Lock-step across the two sessions: nothing lost, order kept.
fn lock_step_across(a: &ZenohBus, b: &ZenohBus) {
    let mut ticks_in = b.subscriber(topics::CLOCK).unwrap();
    let mut answers = b.publisher(topics::COMMAND).unwrap();
    let mut answers_in = a.subscriber(topics::COMMAND).unwrap();
    let mut ticks_out = a.publisher(topics::CLOCK).unwrap();
    assert!(
        ticks_out.wait_for_subscribers(WAIT).unwrap(),
        "B's subscriber reached A"
    );
    assert!(
        answers.wait_for_subscribers(WAIT).unwrap(),
        "A's subscriber reached B"
    );
    for t in 0..50 {
        ticks_out
            .publish(Clock {
                tick: t,
                ..Default::default()
            })
            .unwrap();
        let c = ticks_in.recv_timeout(WAIT).unwrap().expect("tick over TCP");
        assert_eq!((c.tick, c.header.seq), (t, t));
        answers
            .publish(Command {
                tick: c.tick,
                ..Default::default()
            })
            .unwrap();
        let r = answers_in
            .recv_timeout(WAIT)
            .unwrap()
            .expect("answer over TCP");
        assert_eq!(r.tick, t);
    }
}

#[test]
fn two_sessions_peer_connects_to_peer() {
    let (a, b) = two_sessions(Mode::Peer);
    lock_step_across(&a, &b);
}

#[test]
fn two_sessions_client_connects_to_peer() {
    let (a, b) = two_sessions(Mode::Client);
    lock_step_across(&a, &b);
}

/// A client started before its router waits for it (compose starts containers in dependency
/// order without waiting for readiness).
#[test]
fn a_client_started_first_waits_for_its_router() {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let namespace = namespace();
    let client = ZenohOptions {
        mode: Mode::Client,
        connect: vec![endpoint.clone()],
        namespace: namespace.clone(),
        ..Default::default()
    };
    let b = std::thread::spawn(move || ZenohBus::open(&client));
    std::thread::sleep(Duration::from_millis(500));
    let a = ZenohBus::open(&ZenohOptions {
        listen: vec![endpoint],
        namespace,
        ..Default::default()
    })
    .expect("listening session");
    let b = b.join().unwrap().expect("the client waited for its router");
    lock_step_across(&a, &b);
}

#[test]
fn burst_across_sessions_arrives_whole() {
    let (a, b) = two_sessions(Mode::Peer);
    let mut sub = b.subscriber(topics::CLOCK).unwrap();
    let mut publ = a.publisher(topics::CLOCK).unwrap();
    assert!(publ.wait_for_subscribers(WAIT).unwrap());
    for t in 0..200 {
        publ.publish(Clock {
            tick: t,
            ..Default::default()
        })
        .unwrap();
    }
    for t in 0..200 {
        assert_eq!(sub.recv_timeout(WAIT).unwrap().map(|c| c.tick), Some(t));
    }
}

/// What a peer keeps its session open for after its report: the logger's token. Nobody's
/// token: no wait; a token held: still held at the limit; the holder closed: gone.
#[test]
fn a_peer_can_wait_for_the_logger_to_be_gone() {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let namespace = namespace();
    let logger = ZenohBus::open(&ZenohOptions {
        listen: vec![endpoint.clone()],
        namespace: namespace.clone(),
        alive_as: Some("logger".into()),
        ..Default::default()
    })
    .unwrap();
    let peer = ZenohBus::open(&ZenohOptions {
        connect: vec![endpoint],
        namespace: namespace.clone(),
        ..Default::default()
    })
    .unwrap();
    static STOP: AtomicBool = AtomicBool::new(false);
    assert!(peer.wait_until_gone("shaper", WAIT, &STOP).unwrap());
    // Once the peer has heard of the token, it is held at the limit.
    let key = flatflow_bus_zenoh::alive_key(&namespace, "logger").unwrap();
    let mut watch = peer.watch_alive().unwrap();
    let heard_by = Instant::now() + WAIT;
    while !watch.update().contains(&key) && Instant::now() < heard_by {
        std::thread::sleep(Duration::from_millis(10));
    }
    assert!(
        watch.update().contains(&key),
        "the peer never heard of {key}"
    );
    let short = Duration::from_millis(300);
    assert!(!peer.wait_until_gone("logger", short, &STOP).unwrap());
    // A waiter under way sees the logger's session close (not the 10 s limit).
    let waiter = std::thread::spawn(move || peer.wait_until_gone("logger", 2 * WAIT, &STOP));
    std::thread::sleep(Duration::from_millis(500));
    drop(logger);
    assert!(waiter.join().unwrap().unwrap());
}

/// Clock ticks a raw subscriber receives until `until` has arrived (or `limit` passes).
fn ticks_until(raw: &mut impl RawSubscriber, until: u64, limit: Duration) -> Vec<u64> {
    let mut got = Vec::new();
    let deadline = Instant::now() + limit;
    while got.last() != Some(&until) && Instant::now() < deadline {
        if let Some(s) = raw.recv_timeout(Duration::from_millis(100)).unwrap() {
            got.push(flatflow_msgs::decode::<Clock>(&s.bytes).unwrap().tick);
        }
    }
    got
}

/// The router between a publisher and two listeners is stopped and started again on its
/// port while the publisher goes on: the recovering listener still gets every message, in
/// order; the plain one misses what was published while the router was down.
#[test]
fn recovery_fills_what_a_router_restart_dropped() {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let namespace = namespace();
    let router_options = ZenohOptions {
        mode: Mode::Router,
        listen: vec![endpoint.clone()],
        namespace: namespace.clone(),
        ..Default::default()
    };
    let router = ZenohBus::open(&router_options).unwrap();
    let client = |recovery| {
        ZenohBus::open(&ZenohOptions {
            mode: Mode::Client,
            connect: vec![endpoint.clone()],
            namespace: namespace.clone(),
            drop_when_congested: true,
            recovery,
            ..Default::default()
        })
        .unwrap()
    };
    let (publishing, recovering, plain) = (client(true), client(true), client(false));
    let mut rec = recovering.raw_subscriber(&[topics::CLOCK.name]).unwrap();
    let mut pla = plain.raw_subscriber(&[topics::CLOCK.name]).unwrap();
    let mut publ = publishing.publisher(topics::CLOCK).unwrap();
    assert!(publ.wait_for_subscribers(WAIT).unwrap());
    std::thread::sleep(Duration::from_millis(300));
    let mut publish = |ticks: std::ops::Range<u64>| {
        for tick in ticks {
            publ.publish(Clock {
                tick,
                ..Default::default()
            })
            .unwrap();
            std::thread::sleep(Duration::from_millis(5));
        }
    };
    publish(0..50);
    assert_eq!(ticks_until(&mut rec, 49, WAIT), (0..50).collect::<Vec<_>>());
    assert_eq!(ticks_until(&mut pla, 49, WAIT), (0..50).collect::<Vec<_>>());
    drop(router);
    std::thread::sleep(Duration::from_millis(500));
    publish(50..100);
    let _router = ZenohBus::open(&router_options).unwrap();
    publish(100..600);
    let limit = 4 * WAIT;
    assert_eq!(
        ticks_until(&mut rec, 599, limit),
        (50..600).collect::<Vec<_>>()
    );
    let heard = ticks_until(&mut pla, 599, limit);
    assert!(
        heard.first() > Some(&99) && heard.last() == Some(&599),
        "{heard:?}"
    );
}
