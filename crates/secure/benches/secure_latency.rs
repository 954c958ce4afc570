//! One-hop round trip through a zenoh router, plain TCP against mutual TLS with the
//! pipeline's access-control policy, in one process and one run: the "controller" client
//! publishes `/controller/command`, the "plant" client echoes each as a `/plant/clock` (topics
//! the policy allows those two identities, so the router checks every message it forwards).
//! Every session runs on one thread (zenoh 1.10's TLS needs it; the plain variant does the
//! same so that only TLS and the ACL differ). Prints p50 / p99 of 5 000 timed round trips per
//! variant, alternating the variants over several rounds.
//!
//! `cargo bench -p flatflow-secure --bench secure_latency`

use flatflow_bus::latency::{self, Echo};
use flatflow_bus::{Bus, Publisher, Subscriber};
use flatflow_bus_zenoh::{Mode, ZenohBus, ZenohOptions};
use flatflow_msgs::{topics, Clock, Command, SeqStamp};
use std::path::Path;
use std::time::Duration;

const SAMPLES: usize = 5000;
const ROUNDS: usize = 3;
const WAIT: Duration = Duration::from_secs(5);
const POLL: Duration = Duration::from_millis(50);

fn free_endpoint(scheme: &str) -> String {
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    format!("{scheme}/127.0.0.1:{}", l.local_addr().unwrap().port())
}

/// The router and the controller and plant clients; `certs`: secure, else plain TCP.
fn sessions(certs: Option<&Path>, ns: &str) -> (ZenohBus, ZenohBus, ZenohBus) {
    let endpoint = free_endpoint(if certs.is_some() { "tls" } else { "tcp" });
    let tls = |name: &str| certs.map(|d| flatflow_secure::find_identity(d, name).unwrap());
    let router = ZenohBus::open(&ZenohOptions {
        mode: Mode::Router,
        listen: vec![endpoint.clone()],
        tls: tls("router"),
        access_control: certs.map(|_| flatflow_secure::pipeline_policy(&[ns]).unwrap()),
        ..Default::default()
    })
    .unwrap();
    let client = |name: &str| {
        ZenohBus::open(&ZenohOptions {
            mode: Mode::Client,
            connect: vec![endpoint.clone()],
            namespace: ns.into(),
            tls: tls(name),
            ..Default::default()
        })
        .unwrap()
    };
    (router, client("controller"), client("plant"))
}

fn round_trips(certs: Option<&Path>, ns: &str) -> latency::Percentiles {
    let (_router, controller, plant) = sessions(certs, ns);
    let mut commands = plant.subscriber(topics::COMMAND).unwrap();
    let mut clocks_out = plant.publisher(topics::CLOCK).unwrap();
    let mut clocks = controller.subscriber(topics::CLOCK).unwrap();
    let mut command_out = controller.publisher(topics::COMMAND).unwrap();
    let _echo = Echo::spawn(move || {
        if let Some(c) = commands.recv_timeout(POLL).unwrap() {
            let answer = Clock {
                header: SeqStamp::at(c.header.stamp_ns),
                tick: c.tick,
                phase: 0,
            };
            clocks_out.publish(answer).unwrap();
        }
    });
    // Until the routes exist, pings are lost: ping until one comes back.
    let ping = Command::default();
    while {
        command_out.publish(ping).unwrap();
        clocks
            .recv_timeout(Duration::from_millis(200))
            .unwrap()
            .is_none()
    } {}
    while clocks
        .recv_timeout(Duration::from_millis(200))
        .unwrap()
        .is_some()
    {}
    latency::measure(SAMPLES, || {
        command_out.publish(ping).unwrap();
        clocks.recv_timeout(WAIT).unwrap().expect("echo");
    })
}

fn main() {
    flatflow_bus_zenoh::run_on_one_thread();
    let dir = tempfile::tempdir().unwrap();
    let ids: [(&str, &[&str]); 3] = [
        ("router", &["127.0.0.1"]),
        ("controller", &[]),
        ("plant", &[]),
    ];
    flatflow_secure::make_identities(dir.path(), &ids).unwrap();
    let ns = format!("bench{}", std::process::id());
    for round in 1..=ROUNDS {
        latency::print(&format!("round {round} plain TCP"), &round_trips(None, &ns));
        let p = round_trips(Some(dir.path()), &ns);
        latency::print(&format!("round {round} mutual TLS + ACL"), &p);
    }
}
