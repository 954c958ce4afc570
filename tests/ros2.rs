//! ROS 2 sees a flight, checked with an independent ROS 2 implementation: the node of
//! `tests/oracles/ros2_listener` (hiroz, rmw_zenoh's wire format; none of our code), given only
//! a router's address, lists the topics `flatflow ros2 bridge` declares through the
//! liveliness graph and receives a lock-step flight's measurements, each equal bit for bit to
//! the bag's at its stamp, none missing; and its reference windows reach our side, the
//! malformed ones counted by the bridge and never forwarded.
//!
//! The oracle is built here with its own lock file and target directory
//! ([`ORACLE_TARGET`] under $HOME), apart from the workspace's: hiroz turns on zenoh features
//! the workspace does not want.

mod common;

use common::*;
use flatflow_bus::{Bus, Subscriber};
use flatflow_bus_zenoh::{Mode, ZenohBus, ZenohOptions};
use flatflow_core::config::ControllerKind;
use flatflow_msgs::{decode, topics, Checker, Measurement, Message, ReferenceWindow};
use serde_json::Value;
use std::collections::BTreeMap;
use std::io::BufRead;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

const EXE: &str = env!("CARGO_BIN_EXE_flatflow");

/// Where the oracle builds, under $HOME.
const ORACLE_TARGET: &str = ".cache/flatflow/oracle-target";

fn checkout() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// Builds the hiroz oracle once per test process; its binary.
fn oracle() -> &'static Path {
    static BUILT: OnceLock<PathBuf> = OnceLock::new();
    BUILT.get_or_init(|| {
        let home = std::env::var_os("HOME").expect("HOME is set");
        let target = PathBuf::from(home).join(ORACLE_TARGET);
        let manifest = checkout().join("tests/oracles/ros2_listener/Cargo.toml");
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let started = Instant::now();
        let out = Command::new(&cargo)
            .args(["build", "--release", "--locked", "--manifest-path"])
            .arg(&manifest)
            .env("CARGO_TARGET_DIR", &target)
            .output()
            .unwrap_or_else(|e| panic!("{cargo} runs: {e}"));
        assert!(
            out.status.success(),
            "the hiroz oracle does not build (CARGO_TARGET_DIR=$HOME/{ORACLE_TARGET} cargo build \
             --release --locked --manifest-path {}):\n{}",
            manifest.display(),
            String::from_utf8_lossy(&out.stderr)
        );
        eprintln!("oracle built in {:.1} s", started.elapsed().as_secs_f64());
        target.join("release/ros2-listener")
    })
}

/// A child's stdout, line by line, read on a thread (the child never blocks on a full pipe).
fn lines_of(child: &mut Child) -> Receiver<String> {
    let out = child.stdout.take().expect("stdout piped");
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in std::io::BufReader::new(out).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    rx
}

/// Lines from `rx` into `seen` until one satisfies `want` (returned), or panics after `limit`.
fn wait_for(rx: &Receiver<String>, seen: &mut Vec<String>, want: &str, limit: Duration) -> String {
    let deadline = Instant::now() + limit;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        match rx.recv_timeout(left) {
            Ok(l) if l.contains(want) => return l,
            Ok(l) => seen.push(l),
            Err(RecvTimeoutError::Timeout) => panic!("no {want:?} within {limit:?}; got {seen:?}"),
            Err(RecvTimeoutError::Disconnected) => panic!("ended before {want:?}; got {seen:?}"),
        }
    }
}

/// Every line left in `rx`, until the child closes its stdout.
fn rest(rx: &Receiver<String>, seen: &mut Vec<String>) {
    seen.extend(rx.iter());
}

fn json_lines(lines: &[String], kind: &str) -> Vec<Value> {
    lines
        .iter()
        .filter_map(|l| serde_json::from_str::<Value>(l).ok())
        .filter(|v| v["kind"] == kind)
        .collect()
}

/// A child killed if still running when dropped: a failed assertion leaves no process behind.
struct Guard(Option<Child>);

impl Guard {
    fn take(&mut self) -> Child {
        self.0.take().expect("the child is still held")
    }
}

impl Drop for Guard {
    fn drop(&mut self) {
        if let Some(mut c) = self.0.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// A router on a free loopback port, its endpoint.
fn router() -> (Guard, String) {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let c = Command::new(EXE)
        .args(["router", "--listen", &endpoint])
        .stdout(Stdio::piped())
        .spawn()
        .expect("router starts");
    (Guard(Some(ready(c, "router"))), endpoint)
}

/// `flatflow ros2 bridge` of `ns`, a client of `router`, once it said READY; its stdout.
fn bridge(ns: &str, router: &str, extra: &[&str]) -> (Guard, Receiver<String>) {
    let mut c = Command::new(EXE)
        .args(["ros2", "bridge", "--transport", "zenoh", "--namespace", ns])
        .args(["--mode", "client", "--connect", router])
        .args(extra)
        .stdout(Stdio::piped())
        .spawn()
        .expect("the bridge starts");
    let rx = lines_of(&mut c);
    let c = Guard(Some(c));
    wait_for(
        &rx,
        &mut Vec::new(),
        "READY ros2-bridge",
        Duration::from_secs(30),
    );
    (c, rx)
}

/// Stops the bridge with SIGTERM; what it says went each way.
fn stop_bridge(mut g: Guard, rx: &Receiver<String>) -> Value {
    let mut c = g.take();
    run_ok("kill", &["-TERM", &c.id().to_string()]);
    let status = c.wait().expect("the bridge ends");
    assert!(status.success(), "the bridge failed: {status}");
    let mut lines = Vec::new();
    rest(rx, &mut lines);
    let last = lines
        .last()
        .unwrap_or_else(|| panic!("no statistics line: {lines:?}"));
    serde_json::from_str(last).unwrap_or_else(|e| panic!("{last}: {e}"))
}

fn oracle_process(args: &[&str]) -> (Guard, Receiver<String>) {
    let mut c = Command::new(oracle())
        .args(args)
        .stdout(Stdio::piped())
        .spawn()
        .expect("the oracle starts");
    let rx = lines_of(&mut c);
    (Guard(Some(c)), rx)
}

/// Waits for the oracle to end by itself; panics unless it succeeded.
fn oracle_ok(mut g: Guard, lines: &[String]) {
    let status = g.take().wait().expect("the oracle ends");
    assert!(status.success(), "the oracle failed: {status}: {lines:?}");
}

/// The bag's measurements by stamp.
fn recorded_measurements(bag: &Path) -> BTreeMap<u64, Measurement> {
    let all = bag_content(bag)
        .remove(topics::MEASUREMENT.name)
        .unwrap_or_default();
    all.iter()
        .map(|(_, bytes)| decode::<Measurement>(bytes).expect("a recorded measurement decodes"))
        .map(|m| (m.header.stamp_ns, m))
        .collect()
}

/// The oracle derived the type hashes we compute (else it subscribed to another key).
fn assert_same_hashes(types: &Value) {
    let ours = flatflow_ros2::message_hash::<Measurement>().unwrap();
    assert_eq!(
        types["measurement"]["hash"],
        ours.as_str(),
        "Measurement's hash, hiroz vs ours"
    );
    assert_eq!(types["measurement"]["ros"], Measurement::TYPE_NAME);
    let ours = flatflow_ros2::message_hash::<ReferenceWindow>().unwrap();
    assert_eq!(
        types["reference_window"]["hash"],
        ours.as_str(),
        "ReferenceWindow's hash"
    );
}

/// Every recorded topic is in the oracle's graph with its ROS 2 name and type.
fn assert_listed(lines: &[String], ns: &str) {
    let listed: BTreeMap<String, Value> = json_lines(lines, "topic")
        .into_iter()
        .map(|v| (v["name"].as_str().unwrap_or_default().to_owned(), v))
        .collect();
    for t in topics::ALL {
        let name = format!("/flatflow/{ns}{}", t.name);
        let v = listed
            .get(&name)
            .unwrap_or_else(|| panic!("{name} not listed: {listed:?}"));
        assert_eq!(v["type"], t.type_name, "{name}");
        let dds = flatflow_ros2_bridge::names::dds_type_name(t.type_name).unwrap();
        assert_eq!(v["graph_type"], dds.as_str(), "{name}");
    }
}

/// Each received measurement is the bag's at its stamp, bit for bit; returns how many.
fn assert_measurements_match(received: &[Value], bag: &BTreeMap<u64, Measurement>) -> usize {
    for r in received {
        let stamp = r["stamp_ns"].as_u64().expect("a stamp");
        let m = bag
            .get(&stamp)
            .unwrap_or_else(|| panic!("no measurement at {stamp} in the bag: {r}"));
        assert_eq!(r["seq"].as_u64(), Some(m.header.seq), "{r}");
        let bits: Vec<u64> = m.floats().iter().map(|f| f.to_bits()).collect();
        let theirs: Vec<u64> = r["bits"]
            .as_array()
            .expect("bits")
            .iter()
            .filter_map(Value::as_u64)
            .collect();
        assert_eq!(theirs, bits, "floats at {stamp}: {r}");
    }
    received.len()
}

/// rmw_zenoh's attachment: one GID, sequence numbers 1, 2, ... without a gap.
fn assert_attachments(received: &[Value]) {
    let gids: std::collections::BTreeSet<&str> = received
        .iter()
        .filter_map(|r| r["attachment"]["gid"].as_str())
        .collect();
    assert_eq!(gids.len(), 1, "one publisher GID: {gids:?}");
    for (i, r) in received.iter().enumerate() {
        assert_eq!(r["attachment"]["seq"].as_u64(), Some(i as u64 + 1), "{r}");
    }
}

#[test]
fn a_hiroz_node_lists_our_topics_and_receives_a_lock_step_flight() {
    oracle(); // built before anything starts
    let dir = tmp();
    let cfg = short_config(ControllerKind::Pd, false, 1);
    let (router, endpoint) = router();
    let p = Processes::new("zenoh", run_file(&dir, &cfg), "ros2", false);
    let (bridge, bridge_rx) = bridge(&p.ns, &endpoint, &[]);
    let args = [
        "--router",
        &endpoint,
        "--namespace",
        &p.ns,
        "--seconds",
        "300",
    ];
    let (listener, rx) = oracle_process(&args);
    let mut lines = Vec::new();
    let types = wait_for(&rx, &mut lines, "\"types\"", Duration::from_secs(30));
    // Another hash is another key: it would hear nothing, so say so before flying.
    assert_same_hashes(&serde_json::from_str(&types).unwrap());
    wait_for(&rx, &mut lines, "\"ready\"", Duration::from_secs(30));

    let bag = bag_in(&dir, "flight.mcap");
    let client = ["--mode", "client", "--connect", endpoint.as_str()];
    let logger_args = [&client[..], &["--bag", bag.to_str().unwrap()]].concat();
    let mut children = vec![p.start("logger", &logger_args)];
    children.extend(AFTER_LOGGER.iter().map(|n| p.start(n, &client)));
    wait_all_ok(children);
    rest(&rx, &mut lines);
    oracle_ok(listener, &lines);
    let stats = stop_bridge(bridge, &bridge_rx);
    drop(router);
    eprintln!("oracle: {} lines; bridge: {stats}", lines.len());

    assert_listed(&lines, &p.ns);
    let recorded = recorded_measurements(&bag);
    let received = json_lines(&lines, "measurement");
    let n = assert_measurements_match(&received, &recorded);
    // Lock-step: every link blocks instead of dropping, so nothing may be missing.
    assert_eq!(
        n,
        recorded.len(),
        "measurements received of the bag's {}",
        recorded.len()
    );
    assert_eq!(
        stats["to_ros"][topics::MEASUREMENT.name],
        n as u64,
        "{stats}"
    );
    assert_attachments(&received);
}

/// Windows as the oracle makes them: stamped at their tick, `len` points along x at 1 m/s.
fn expected_window(tick: u64, facts: &flatflow_msgs::RunFacts, w: &ReferenceWindow) -> bool {
    let len = facts.window_len as usize;
    let point_ok = |i: usize, p: &flatflow_msgs::RefPoint| {
        let t = tick as f64 * facts.tick_ns as f64 * 1e-9 + i as f64 * facts.window_dt_s;
        p.pos_m == [t, 0.0, 1.0] && p.vel_mps == [1.0, 0.0, 0.0]
    };
    w.tick == tick
        && w.header.stamp_ns == tick * facts.tick_ns
        && w.dt_s.to_bits() == facts.window_dt_s.to_bits()
        && w.points
            .iter()
            .take(len)
            .enumerate()
            .all(|(i, p)| point_ok(i, p))
}

#[test]
fn a_hiroz_publishers_reference_windows_reach_our_side_and_malformed_ones_do_not() {
    oracle(); // built before anything starts
    let cfg = short_config(ControllerKind::Pd, false, 1);
    let facts = flatflow_runtime::services::run_facts(&cfg).unwrap();
    let (router, endpoint) = router();
    let ns = format!("ros2back{}", std::process::id());
    let (bridge, bridge_rx) = bridge(&ns, &endpoint, &["--accept", "reference"]);
    let ours = ZenohBus::open(&ZenohOptions {
        mode: Mode::Client,
        connect: vec![endpoint.clone()],
        namespace: ns.clone(),
        ..Default::default()
    })
    .expect("our zenoh session opens");
    let mut sub = ours.subscriber(topics::REFERENCE_RAW).unwrap();
    // Our subscription reaches the bridge's zenoh session (through the router) before any put.
    std::thread::sleep(Duration::from_secs(1));

    let (n, malformed) = (5u64, 2u64);
    let tick_ns = facts.tick_ns.to_string();
    let (len, dt) = (facts.window_len.to_string(), facts.window_dt_s.to_string());
    let args = [
        "--router",
        &endpoint,
        "--namespace",
        &ns,
        "--publish-references",
        &n.to_string(),
        "--publish-malformed",
        &malformed.to_string(),
        "--tick-ns",
        &tick_ns,
        "--window-len",
        &len,
        "--window-dt",
        &dt,
    ];
    let (publisher, rx) = oracle_process(&args);
    let mut got = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(60);
    while (got.len() as u64) < n && Instant::now() < deadline {
        if let Some(w) = sub.recv_timeout(Duration::from_millis(200)).unwrap() {
            got.push(w);
        }
    }
    let mut lines = Vec::new();
    rest(&rx, &mut lines);
    oracle_ok(publisher, &lines);
    // Nothing more comes: the malformed ones were not forwarded.
    while let Some(w) = sub.recv_timeout(Duration::from_secs(1)).unwrap() {
        got.push(w);
    }
    let stats = stop_bridge(bridge, &bridge_rx);
    drop(router);

    assert_eq!(got.len() as u64, n, "windows received; bridge: {stats}");
    let mut checker = Checker::new(topics::REFERENCE_RAW.name, Some(facts));
    for (tick, w) in (0..).zip(&got) {
        assert!(expected_window(tick, &facts, w), "window {tick}: {w:?}");
        checker
            .check(w)
            .unwrap_or_else(|e| panic!("window {tick} is implausible: {e}"));
    }
    assert_eq!(sub.rejected(), 0, "our subscriber refused none");
    let topic = topics::REFERENCE_RAW.name;
    assert_eq!(stats["from_ros"][topic], n, "{stats}");
    assert_eq!(stats["malformed"][topic], malformed + 1, "{stats}");
}
