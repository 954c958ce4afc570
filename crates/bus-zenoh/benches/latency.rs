//! One-hop round trip in one process between two zenoh sessions over TCP on the loopback:
//! session A pings on one key, session B's thread echoes on another. Over the bus interface,
//! and over the raw zenoh API with the same payload bytes (the CDR encoding of a `Command`
//! and of a `ReferenceWindow`, sent as is, not decoded). The difference is the bus layer's
//! overhead (seq stamp, encode, decode and validation).
//!
//! `cargo bench -p flatflow-bus-zenoh -- --quick`

use criterion::{criterion_group, criterion_main, Criterion};
use flatflow_bus::latency::{self, Echo};
use flatflow_bus::{Bus, Publisher, Subscriber};
use flatflow_bus_zenoh::{ZenohBus, ZenohOptions};
use flatflow_msgs::{encode, Command, Message, ReferenceWindow, Topic};
use std::time::{Duration, Instant};
use zenoh::qos::CongestionControl;
use zenoh::Wait;

const WAIT: Duration = Duration::from_secs(5);
/// Round trips timed one by one for the p50 / p99 line printed before criterion's run.
const SAMPLES: usize = 5000;
const POLL: Duration = Duration::from_millis(50);

/// Session A listening on a free loopback port, session B connected to it.
fn two_buses(label: &str) -> (ZenohBus, ZenohBus) {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let namespace = format!("bench-{}-{label}", std::process::id());
    let a = ZenohOptions {
        listen: vec![endpoint.clone()],
        namespace: namespace.clone(),
        ..Default::default()
    };
    let b = ZenohOptions {
        connect: vec![endpoint],
        namespace,
        ..Default::default()
    };
    (ZenohBus::open(&a).unwrap(), ZenohBus::open(&b).unwrap())
}

fn bench_bus<M: Message + Default>(c: &mut Criterion, label: &str) {
    let (a, b) = two_buses(&format!("bus-{label}"));
    let (ping, pong) = (
        Topic::<M>::new("/bench/ping"),
        Topic::<M>::new("/bench/pong"),
    );
    let (mut echo_in, mut echo_out) = (b.subscriber(ping).unwrap(), b.publisher(pong).unwrap());
    let (mut out, mut back) = (a.publisher(ping).unwrap(), a.subscriber(pong).unwrap());
    assert!(
        out.wait_for_subscribers(WAIT).unwrap() && echo_out.wait_for_subscribers(WAIT).unwrap()
    );
    let _echo = Echo::spawn(move || {
        if let Some(m) = echo_in.recv_timeout(POLL).unwrap() {
            echo_out.publish(m).unwrap();
        }
    });
    let msg = M::default();
    let p = latency::measure(SAMPLES, || {
        out.publish(msg).unwrap();
        back.recv_timeout(WAIT).unwrap().expect("pong");
    });
    latency::print(&format!("zenoh/bus/{label}"), &p);
    c.bench_function(&format!("zenoh/bus/{label}"), |bench| {
        bench.iter_custom(|iters| {
            let start = Instant::now();
            for _ in 0..iters {
                out.publish(msg).unwrap();
                back.recv_timeout(WAIT).unwrap().expect("pong");
            }
            start.elapsed()
        })
    });
}

fn wait_matched(publisher: &zenoh::pubsub::Publisher<'_>) {
    let listener = publisher.matching_listener().wait().unwrap();
    if !publisher.matching_status().wait().unwrap().matching() {
        while !listener
            .recv_timeout(WAIT)
            .unwrap()
            .expect("a matching subscriber")
            .matching()
        {}
    }
}

fn bench_raw(c: &mut Criterion, label: &str, payload: Vec<u8>) {
    let (a, b) = two_buses(&format!("raw-{label}"));
    let (a, b) = (a.session().clone(), b.session().clone());
    let declare = |s: &zenoh::Session, key: &str| {
        let p = s
            .declare_publisher(key.to_owned())
            .congestion_control(CongestionControl::Block);
        p.wait().unwrap()
    };
    let (ping, pong) = (format!("bench/{label}/ping"), format!("bench/{label}/pong"));
    let echo_in = b.declare_subscriber(ping.clone()).wait().unwrap();
    let echo_out = declare(&b, &pong);
    let back = a.declare_subscriber(pong).wait().unwrap();
    let out = declare(&a, &ping);
    wait_matched(&out);
    wait_matched(&echo_out);
    let _echo = Echo::spawn(move || {
        if let Some(s) = echo_in.recv_timeout(POLL).unwrap() {
            echo_out.put(s.payload().clone()).wait().unwrap();
        }
    });
    let p = latency::measure(SAMPLES, || {
        out.put(payload.clone()).wait().unwrap();
        back.recv_timeout(WAIT).unwrap().expect("pong");
    });
    latency::print(&format!("zenoh/raw/{label}"), &p);
    c.bench_function(&format!("zenoh/raw/{label}"), |bench| {
        bench.iter_custom(|iters| {
            let start = Instant::now();
            for _ in 0..iters {
                out.put(payload.clone()).wait().unwrap();
                back.recv_timeout(WAIT).unwrap().expect("pong");
            }
            start.elapsed()
        })
    });
}

fn round_trips(c: &mut Criterion) {
    bench_bus::<Command>(c, "Command");
    bench_raw(c, "Command", encode(&Command::default()));
    bench_bus::<ReferenceWindow>(c, "ReferenceWindow");
    bench_raw(c, "ReferenceWindow", encode(&ReferenceWindow::default()));
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(3));
    targets = round_trips
}
criterion_main!(benches);
