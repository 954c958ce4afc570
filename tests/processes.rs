//! End-to-end across processes: `flatflow run --transport iceoryx2|zenoh` starts every
//! service as a child process over the real transport; the bag must equal the in-process
//! one message for message (the central determinism property), and nothing may be left
//! behind. Services started by hand wait for a plant started after their timeout: before
//! the go, the plant's handshake may take its own limit.

mod common;

use common::*;
use flatflow_bag::Bag;
use flatflow_core::config::ControllerKind;
use flatflow_msgs::topics;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

fn flatflow() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_flatflow"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

/// Flies the short fixture with FMPC (constrained: the Clarabel path runs too) and returns
/// the JSON summary.
fn fly(transport: &str, bag: &Path) -> serde_json::Value {
    let out = flatflow()
        .args([
            "run",
            "--constrained",
            "--seed",
            "4",
            "--settle",
            "0.5",
            "--json",
            "--transport",
            transport,
        ])
        .args(["--trajectory", &common::short_trajectory(), "--bag"])
        .arg(bag)
        .output()
        .expect("flatflow runs");
    assert!(
        out.status.success(),
        "{transport}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON summary")
}

/// iceoryx2 node entries (one per live or stale process node).
fn iceoryx2_nodes() -> usize {
    std::fs::read_dir("/tmp/iceoryx2/nodes")
        .map(|d| d.count())
        .unwrap_or(0)
}

#[test]
fn bags_are_identical_over_inproc_iceoryx2_and_zenoh() {
    let dir = common::tmp();
    let paths: Vec<_> = ["inproc", "iceoryx2", "zenoh"]
        .iter()
        .map(|t| (t.to_string(), dir.path().join(format!("{t}.mcap"))))
        .collect();
    let mut rms = Vec::new();
    let nodes_before = iceoryx2_nodes();
    for (t, p) in &paths {
        let v = fly(t, p);
        rms.push(v["metrics"]["rms_7hz"].as_f64().expect("rms"));
    }
    assert_eq!(
        iceoryx2_nodes(),
        nodes_before,
        "an iceoryx2 run leaves no node behind"
    );
    common::assert_same_bags(&paths[0].1, &paths[1].1, "inproc vs iceoryx2");
    common::assert_same_bags(&paths[0].1, &paths[2].1, "inproc vs zenoh");
    assert!(
        rms.windows(2).all(|w| w[0] == w[1]),
        "RMS must be equal: {rms:?}"
    );
    let counts = Bag::open(&paths[1].1).unwrap().topics();
    assert_eq!(counts.get(topics::REPORT.name), Some(&5), "{counts:?}");
    assert!(counts.get(topics::COMMAND.name).copied().unwrap_or(0) > 0);
}

#[test]
fn services_wait_for_a_plant_started_after_their_timeout() {
    let dir = common::tmp();
    let config = run_file(&dir, &short_config(ControllerKind::Pd, false, 2));
    let bag = dir.path().join("late.mcap");
    // Over zenoh: an iceoryx2 flight here would show in the node count of the test beside.
    let s = Processes::new("zenoh", config, "late", false);
    let mut children = vec![s.start_logger(&bag)];
    let mut args = s.connect();
    args.extend(["--timeout", "2"]);
    for name in ["estimator", "reference", "shaper", "controller"] {
        children.push(s.start(name, &args));
    }
    // Two and a half timeouts later: each service has heard no input yet, nor the go.
    std::thread::sleep(Duration::from_secs(5));
    children.push(s.start("plant", &args));
    wait_all_ok(children);
    let b = Bag::open(&bag).unwrap();
    let clocks = b.decode(&topics::CLOCK).unwrap();
    let running = clocks
        .iter()
        .filter(|c| c.phase == flatflow_msgs::PHASE_RUNNING);
    let commands = b.decode(&topics::COMMAND).unwrap();
    assert!(commands.len() > 10, "{} commands", commands.len());
    assert_eq!(commands.len(), running.count(), "a command for every tick");
}
