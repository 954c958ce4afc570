//! Helpers shared by the end-to-end tests.
#![allow(dead_code)]

use flatflow::setup::{build, RunChoice};
use flatflow_core::config::{ControllerKind, RunConfig};
use std::path::PathBuf;

/// The short fixture trajectory.
pub fn short_trajectory() -> String {
    format!("{}/tests/fixtures/short.toml", env!("CARGO_MANIFEST_DIR"))
}

/// A run config on the short trajectory.
pub fn short_config(kind: ControllerKind, constrained: bool, seed: u64) -> RunConfig {
    let choice = RunChoice {
        controller: Some(kind),
        constrained: Some(constrained),
        trajectory: short_trajectory(),
        seed,
        settle_s: 1.0,
        ..Default::default()
    };
    build(&choice).expect("fixture config builds")
}

/// Reads a started service's first stdout line and checks it is its `READY`; returns the
/// child (its stdout is consumed).
pub fn ready(mut c: std::process::Child, what: &str) -> std::process::Child {
    use std::io::BufRead;
    let mut line = String::new();
    std::io::BufReader::new(c.stdout.take().expect("stdout piped"))
        .read_line(&mut line)
        .expect("READY line");
    assert!(line.starts_with("READY"), "{what}: {line:?}");
    c
}

/// Runs `program` with `args`; panics with its stderr if it fails; returns its stdout, trimmed.
pub fn run_ok(program: &str, args: &[&str]) -> String {
    let out = std::process::Command::new(program)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("{program} runs: {e}"));
    assert!(
        out.status.success(),
        "{program} {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).trim().to_string()
}

/// A free TCP port on the loopback (for a zenoh endpoint).
pub fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").expect("a free port");
    l.local_addr().expect("its address").port()
}

/// A fresh temporary directory.
pub fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().expect("temp dir")
}

/// Path of a bag in `dir`.
pub fn bag_in(dir: &tempfile::TempDir, name: &str) -> PathBuf {
    dir.path().join(name)
}

/// Every recorded message per topic, wall-clock topics aside, canonically ordered: threads
/// and processes interleave topics (and the publishers of a shared topic such as
/// /system/report) differently from run to run, but each topic's messages must be identical
/// to the byte. Sorting by (stamp, bytes) keeps a single publisher's order.
pub fn bag_content(
    bag: &std::path::Path,
) -> std::collections::BTreeMap<String, Vec<(u64, Vec<u8>)>> {
    let bag = flatflow_bag::Bag::open(bag).expect("bag opens");
    assert!(!bag.truncated, "bag is complete");
    let mut per_topic: std::collections::BTreeMap<String, Vec<(u64, Vec<u8>)>> = Default::default();
    let wall = flatflow_msgs::topics::WALL_CLOCK_TOPICS;
    for m in bag
        .messages
        .iter()
        .filter(|m| !wall.contains(&m.topic.as_str()))
    {
        per_topic
            .entry(m.topic.clone())
            .or_default()
            .push((m.log_time_ns, m.data.clone()));
    }
    per_topic.values_mut().for_each(|v| v.sort());
    per_topic
}

/// Asserts two bags hold the same messages per topic.
pub fn assert_same_bags(a: &std::path::Path, b: &std::path::Path, what: &str) {
    let (ca, cb) = (bag_content(a), bag_content(b));
    assert_eq!(
        ca.keys().collect::<Vec<_>>(),
        cb.keys().collect::<Vec<_>>(),
        "{what}: topics"
    );
    for (topic, msgs) in &ca {
        assert_eq!(msgs.len(), cb[topic].len(), "{what}: count on {topic}");
        assert!(msgs == &cb[topic], "{what}: {topic} differs");
    }
}
