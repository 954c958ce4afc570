//! The Foxglove live view from outside: a WebSocket client speaking the Foxglove protocol
//! (`clients/python/examples/foxglove_probe.py`: `websockets` and `rosbags` from PyPI, no
//! flatflow code; `common::foxglove`) subscribes to `/tf` and `/plant/true_state` of a live real-time flight and
//! then of its replay, and decodes what arrives with the schemas the server advertised. What
//! it decoded must be what the bag holds, stamp for stamp.

mod common;

use common::foxglove::{check_against_bag, probe, received};
use common::{assert_same_bags, bag_in, free_port, python, short_config, short_trajectory, tmp};
use flatflow_core::config::ControllerKind;
use flatflow_runtime::pipeline::run_inproc;
use flatflow_service::ServiceOptions;
use std::process::{Child, Command, Stdio};

const FLATFLOW: &str = env!("CARGO_BIN_EXE_flatflow");

fn wait_ok(child: Child, what: &str) -> String {
    let out = child.wait_with_output().expect("it ends");
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{what} failed: {stderr}");
    stderr
}

#[test]
fn a_live_flight_and_its_replay_are_seen_in_foxglove() {
    let python = python();
    let dir = tmp();
    let bag = bag_in(&dir, "live.mcap");
    let port = free_port();
    let run = Command::new(FLATFLOW)
        .args(["run", "--realtime", "--speed", "2", "--controller", "pd"])
        .args(["--trajectory", &short_trajectory(), "--settle", "1"])
        .args(["--transport", "iceoryx2", "--bag", bag.to_str().unwrap()])
        .args(["--report", dir.path().join("report").to_str().unwrap()])
        .args(["--foxglove", &format!("127.0.0.1:{port}"), "--wait-viewer"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("flatflow run starts");
    let live = received(probe(&python, port));
    let stderr = wait_ok(run, "the real-time flight");
    check_against_bag(&live, &bag, "live");
    let last = stderr.lines().rev().find(|l| l.contains("latency p99"));
    let last = last.unwrap_or_else(|| panic!("a final status line in: {stderr}"));
    assert!(
        last.contains("(ended)") && last.contains("failsafe 0"),
        "{last}"
    );

    let port = free_port();
    let replay = Command::new(FLATFLOW)
        .args(["replay", bag.to_str().unwrap(), "--transport", "inproc"])
        .args([
            "--speed",
            "4",
            "--startup-ms",
            "0",
            "--wait-viewer",
            "--once",
        ])
        .args(["--foxglove", &format!("127.0.0.1:{port}")])
        .stderr(Stdio::piped())
        .spawn()
        .expect("flatflow replay starts");
    let replayed = received(probe(&python, port));
    wait_ok(replay, "the replay");
    check_against_bag(&replayed, &bag, "replay");
}

#[test]
fn a_watched_lock_step_flight_gives_the_unwatched_bag() {
    let dir = tmp();
    let cfg = short_config(ControllerKind::Pd, false, 1);
    let unwatched = bag_in(&dir, "unwatched.mcap");
    run_inproc(&cfg, &unwatched, ServiceOptions::default()).unwrap();
    let watched = bag_in(&dir, "watched.mcap");
    let run = Command::new(FLATFLOW)
        .args([
            "run",
            "--controller",
            "pd",
            "--trajectory",
            &short_trajectory(),
        ])
        .args(["--settle", "1", "--transport", "iceoryx2"])
        .args(["--bag", watched.to_str().unwrap()])
        .args(["--report", dir.path().join("report").to_str().unwrap()])
        .args(["--foxglove", "127.0.0.1:0"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("flatflow run starts");
    let stderr = wait_ok(run, "the watched flight");
    assert!(stderr.contains("Foxglove live view closed"), "{stderr}");
    assert_same_bags(&unwatched, &watched, "watched vs unwatched");
}
