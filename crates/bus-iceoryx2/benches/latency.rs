//! One-hop round trip in one process: ping on one topic, a second thread echoes it on
//! another, over the bus interface and over the raw iceoryx2 API with the same payloads
//! (a `Command` and a `ReferenceWindow`) and the same event-based wake-ups. The difference
//! is the bus layer's overhead (seq stamp, type dispatch, finiteness check, two notifies).
//!
//! `cargo bench -p flatflow-bus-iceoryx2 -- --quick`

use criterion::{criterion_group, criterion_main, Criterion};
use flatflow_bus::latency::{self, Echo};
use flatflow_bus::{Bus, Publisher, Subscriber};
use flatflow_bus_iceoryx2::IceoryxBus;
use flatflow_msgs::{Command, Message, ReferenceWindow, Topic};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher as RawPublisher;
use iceoryx2::port::subscriber::Subscriber as RawSubscriber;
use iceoryx2::prelude::*;
use std::time::{Duration, Instant};

type Ipc = ipc_threadsafe::Service;
const WAIT: Duration = Duration::from_secs(5);
/// Round trips timed one by one for the p50 / p99 line printed before criterion's run.
const SAMPLES: usize = 5000;
const POLL: Duration = Duration::from_millis(50);

fn bench_bus<M: Message + Default>(c: &mut Criterion, label: &str) {
    let bus = IceoryxBus::new(&format!("bench-bus-{}-{label}", std::process::id())).unwrap();
    let (ping, pong) = (
        Topic::<M>::new("/bench/ping"),
        Topic::<M>::new("/bench/pong"),
    );
    let (mut echo_in, mut echo_out) = (bus.subscriber(ping).unwrap(), bus.publisher(pong).unwrap());
    let _echo = Echo::spawn(move || {
        if let Some(m) = echo_in.recv_timeout(POLL).unwrap() {
            echo_out.publish(m).unwrap();
        }
    });
    let (mut out, mut back) = (bus.publisher(ping).unwrap(), bus.subscriber(pong).unwrap());
    let msg = M::default();
    let p = latency::measure(SAMPLES, || {
        out.publish(msg).unwrap();
        back.recv_timeout(WAIT).unwrap().expect("pong");
    });
    latency::print(&format!("iceoryx2/bus/{label}"), &p);
    c.bench_function(&format!("iceoryx2/bus/{label}"), |b| {
        b.iter_custom(|iters| {
            let start = Instant::now();
            for _ in 0..iters {
                out.publish(msg).unwrap();
                back.recv_timeout(WAIT).unwrap().expect("pong");
            }
            start.elapsed()
        })
    });
}

/// Raw iceoryx2 ports of one direction.
struct RawPorts<T: ZeroCopySend + std::fmt::Debug + Copy + 'static> {
    publisher: RawPublisher<Ipc, T, ()>,
    notifier: Notifier<Ipc>,
    subscriber: RawSubscriber<Ipc, T, ()>,
    listener: Listener<Ipc>,
}

impl<T: ZeroCopySend + std::fmt::Debug + Copy + 'static> RawPorts<T> {
    fn open(node: &Node<Ipc>, out: &str, back: &str) -> Self {
        let (out, back) = (
            ServiceName::new(out).unwrap(),
            ServiceName::new(back).unwrap(),
        );
        let pubsub = |n: &ServiceName| {
            let b = node.service_builder(n).publish_subscribe::<T>();
            b.enable_safe_overflow(false)
                .subscriber_max_buffer_size(8)
                .open_or_create()
                .unwrap()
        };
        let event = |n: &ServiceName| node.service_builder(n).event().open_or_create().unwrap();
        Self {
            publisher: pubsub(&out).publisher_builder().create().unwrap(),
            notifier: event(&out).notifier_builder().create().unwrap(),
            subscriber: pubsub(&back).subscriber_builder().create().unwrap(),
            listener: event(&back).listener_builder().create().unwrap(),
        }
    }

    fn send(&self, value: T) {
        self.publisher
            .loan_uninit()
            .unwrap()
            .write_payload(value)
            .send()
            .unwrap();
        self.notifier.notify().unwrap();
    }

    fn receive(&self, timeout: Duration) -> Option<T> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(s) = self.subscriber.receive().unwrap() {
                return Some(*s.payload());
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return None;
            }
            self.listener.timed_wait(|_| {}, left).unwrap();
        }
    }
}

fn bench_raw<T: ZeroCopySend + std::fmt::Debug + Copy + Default + Send + 'static>(
    c: &mut Criterion,
    label: &str,
) {
    let node = NodeBuilder::new().create::<Ipc>().unwrap();
    let root = format!("flatflow/bench-raw-{}-{label}", std::process::id());
    let (ping, pong) = (format!("{root}/ping"), format!("{root}/pong"));
    let echo_ports = RawPorts::<T>::open(&node, &pong, &ping);
    let _echo = Echo::spawn(move || {
        if let Some(m) = echo_ports.receive(POLL) {
            echo_ports.send(m);
        }
    });
    let ports = RawPorts::<T>::open(&node, &ping, &pong);
    let msg = T::default();
    let p = latency::measure(SAMPLES, || {
        ports.send(msg);
        ports.receive(WAIT).expect("pong");
    });
    latency::print(&format!("iceoryx2/raw/{label}"), &p);
    c.bench_function(&format!("iceoryx2/raw/{label}"), |b| {
        b.iter_custom(|iters| {
            let start = Instant::now();
            for _ in 0..iters {
                ports.send(msg);
                ports.receive(WAIT).expect("pong");
            }
            start.elapsed()
        })
    });
}

fn round_trips(c: &mut Criterion) {
    bench_bus::<Command>(c, "Command");
    bench_raw::<Command>(c, "Command");
    bench_bus::<ReferenceWindow>(c, "ReferenceWindow");
    bench_raw::<ReferenceWindow>(c, "ReferenceWindow");
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(3));
    targets = round_trips
}
criterion_main!(benches);
