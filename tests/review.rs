//! Reviewing flights in Foxglove, checked from outside: `clients/python/examples/
//! foxglove_playback.py` (a client of the Foxglove protocol's playback control, `websockets`
//! from PyPI, no flatflow code) drives `flatflow replay --foxglove` with pause, seek, speed
//! and the end, and collects what `flatflow review` serves: a what-if with nothing changed
//! serves the recording twice, one with the PD controller serves the commands `flatflow run
//! --controller pd` records, bit for bit.

mod common;

use common::{bag_in, free_port, python, short_trajectory, tmp};
use flatflow_analysis::{analyze_bag, AnalyzeOptions};
use flatflow_bag::Bag;
use flatflow_msgs::topics;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const FLATFLOW: &str = env!("CARGO_BIN_EXE_flatflow");
/// The recording's position error over time, as served.
const ERRORS: &str = "/recorded/viz/position_error";

fn client() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("clients/python/examples/foxglove_playback.py")
}

/// `flatflow run` in-process (lock-step) with `extra` arguments into `bag`.
fn fly(bag: &Path, extra: &[&str]) {
    let out = Command::new(FLATFLOW)
        .args(["run", "--transport", "inproc", "--settle", "1"])
        .args(["--bag", bag.to_str().unwrap()])
        .args(["--report", bag.with_extension("report").to_str().unwrap()])
        .args(extra)
        .output()
        .expect("flatflow run starts");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A serving `flatflow` (stderr to `log`), killed if the test fails before it is interrupted.
struct Server {
    child: Option<Child>,
    log: PathBuf,
}

impl Drop for Server {
    fn drop(&mut self) {
        if let Some(c) = &mut self.child {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn spawn(args: &[&str], log: PathBuf) -> Server {
    let file = std::fs::File::create(&log).expect("a log file");
    let child = Command::new(FLATFLOW)
        .args(args)
        .stderr(Stdio::from(file))
        .spawn()
        .expect("flatflow starts");
    Server {
        child: Some(child),
        log,
    }
}

/// Interrupts a server (it serves until then) and checks that it stopped cleanly, within
/// 30 s; its stderr.
fn interrupt(mut server: Server, what: &str) -> String {
    let mut child = server.child.take().expect("running");
    let sent = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status();
    assert!(sent.is_ok_and(|s| s.success()), "SIGINT to {what}");
    let deadline = Instant::now() + Duration::from_secs(30);
    let status = loop {
        match child.try_wait().expect("its status") {
            Some(status) => break status,
            None if Instant::now() > deadline => {
                let _ = child.kill();
                panic!("{what} still serving 30 s after SIGINT");
            }
            None => std::thread::sleep(Duration::from_millis(50)),
        }
    };
    let stderr = std::fs::read_to_string(&server.log).unwrap_or_default();
    assert!(
        status.success() && stderr.contains("served "),
        "{what}: {stderr}"
    );
    stderr
}

fn client_run(args: &[&str]) -> String {
    let out = Command::new(python())
        .arg(client())
        .args(args)
        .output()
        .expect("the client starts");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "the playback client: {stderr}");
    String::from_utf8(out.stdout).expect("UTF-8")
}

#[test]
fn the_play_bar_pauses_seeks_and_sets_the_speed_of_a_replay() {
    let dir = tmp();
    let bag = bag_in(&dir, "pd.mcap");
    fly(&bag, &["--controller", "pd", "--trajectory", "1"]);
    let port = free_port();
    let addr = format!("127.0.0.1:{port}");
    let replay = [
        "replay",
        bag.to_str().unwrap(),
        "--transport",
        "inproc",
        "--paused",
    ];
    let args = [&replay[..], &["--foxglove", &addr]].concat();
    let server = spawn(&args, dir.path().join("replay.log"));
    let url = format!("ws://{addr}");
    let measured = client_run(&["check", &url, "--topic", topics::CLOCK.name]);
    let measured: Value = serde_json::from_str(measured.trim()).expect("JSON");
    // The range is the bag's: from its first to its last log time.
    let bag = Bag::open(&bag).unwrap();
    let times = || bag.messages.iter().map(|m| m.log_time_ns);
    assert_eq!(
        measured["range_ns"][0].as_u64(),
        times().min(),
        "{measured}"
    );
    assert_eq!(
        measured["range_ns"][1].as_u64(),
        times().max(),
        "{measured}"
    );
    interrupt(server, "the replay");
}

/// The client's collected messages of `topic`: (log time, bytes).
fn collected(lines: &str, topic: &str) -> Vec<(u64, Vec<u8>)> {
    let hex = |s: &str| -> Vec<u8> {
        (0..s.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&s[i..i + 2], 16).expect("hex"))
            .collect()
    };
    (lines.lines())
        .map(|l| serde_json::from_str::<Value>(l).expect("a JSON line"))
        .filter(|v| v["topic"] == topic)
        .map(|v| {
            (
                v["log_time_ns"].as_u64().unwrap(),
                hex(v["data"].as_str().unwrap()),
            )
        })
        .collect()
}

/// `got` is `want`, message for message; a failure says where they part (not every byte).
fn assert_same(got: &[(u64, Vec<u8>)], want: &[(u64, Vec<u8>)], what: &str) {
    let first = got.iter().zip(want).position(|(g, w)| g != w);
    let at = |m: Option<&(u64, Vec<u8>)>| m.map(|m| m.0);
    assert!(
        first.is_none() && got.len() == want.len(),
        "{what}: {} messages, {} wanted; first difference at {first:?} (stamps {:?} / {:?}); \
         first stamps {:?} / {:?}, last {:?} / {:?}",
        got.len(),
        want.len(),
        first.and_then(|i| at(got.get(i))),
        first.and_then(|i| at(want.get(i))),
        at(got.first()),
        at(want.first()),
        at(got.last()),
        at(want.last()),
    );
}

fn recorded(bag: &Path, topic: &str) -> Vec<(u64, Vec<u8>)> {
    let bag = Bag::open(bag).expect("bag opens");
    let mut msgs: Vec<_> = bag
        .on(topic)
        .map(|m| (m.log_time_ns, m.data.clone()))
        .collect();
    msgs.sort_by_key(|m| m.0);
    msgs
}

/// Serves `flatflow review BAG` with `extra` and collects both flights' commands.
fn review(bag: &Path, extra: &[&str]) -> String {
    let addr = format!("127.0.0.1:{}", free_port());
    let mut args = vec![
        "review",
        bag.to_str().unwrap(),
        "--foxglove",
        &addr,
        "--paused",
    ];
    args.extend(extra);
    let server = spawn(&args, bag.with_extension("review.log"));
    let command = topics::COMMAND.name;
    let (rec, what) = (format!("/recorded{command}"), format!("/whatif{command}"));
    let url = format!("ws://{addr}");
    let lines = client_run(&["collect", &url, &rec, &what, ERRORS, "--speed", "10"]);
    interrupt(server, "the review");
    lines
}

#[test]
fn a_whatif_serves_the_recording_beside_the_flight_flown_again() {
    let dir = tmp();
    let (fmpc, pd) = (bag_in(&dir, "fmpc.mcap"), bag_in(&dir, "pd.mcap"));
    let short = short_trajectory();
    fly(&fmpc, &["--controller", "fmpc", "--trajectory", &short]);
    fly(&pd, &["--controller", "pd", "--trajectory", &short]);
    let command = topics::COMMAND.name;
    let want_fmpc = recorded(&fmpc, command);
    assert!(want_fmpc.len() > 50, "{} commands", want_fmpc.len());

    let same = review(&fmpc, &[]);
    let (rec, what) = (format!("/recorded{command}"), format!("/whatif{command}"));
    assert_same(
        &collected(&same, &rec),
        &want_fmpc,
        "the recording as served",
    );
    assert_same(
        &collected(&same, &what),
        &want_fmpc,
        "nothing changed: the same",
    );

    // The error plot is eq. 32 at every true state: its RMS is the analysis' all-samples RMS.
    let errors: Vec<f64> = (collected(&same, ERRORS).iter())
        .map(|(_, b)| f64::from_le_bytes(b[4..12].try_into().expect("a Float64")))
        .collect();
    let metrics = analyze_bag(&fmpc, &AnalyzeOptions::default())
        .unwrap()
        .metrics;
    assert_eq!(errors.len(), metrics.all_samples);
    let rms = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
    assert!(
        (rms - metrics.rms_all).abs() < 1e-12,
        "{rms} vs {}",
        metrics.rms_all
    );

    let changed = review(&fmpc, &["--controller", "pd"]);
    assert_same(
        &collected(&changed, &rec),
        &want_fmpc,
        "the recording as served",
    );
    let flown = collected(&changed, &what);
    assert_same(
        &flown,
        &recorded(&pd, command),
        "the PD what-if is the PD flight",
    );
    assert_ne!(flown, want_fmpc);
}

#[test]
fn two_bags_share_one_timeline_each_under_its_prefix() {
    let dir = tmp();
    let (fmpc, pd) = (bag_in(&dir, "fmpc.mcap"), bag_in(&dir, "pd.mcap"));
    let short = short_trajectory();
    fly(&fmpc, &["--controller", "fmpc", "--trajectory", &short]);
    fly(&pd, &["--controller", "pd", "--trajectory", &short]);
    let addr = format!("127.0.0.1:{}", free_port());
    let (a, b) = (fmpc.to_str().unwrap(), pd.to_str().unwrap());
    let args = [
        "replay",
        a,
        b,
        "--transport",
        "inproc",
        "--foxglove",
        &addr,
        "--paused",
    ];
    let server = spawn(&args, dir.path().join("two.log"));
    let command = topics::COMMAND.name;
    let (on_a, on_b) = (format!("/fmpc{command}"), format!("/pd{command}"));
    let url = format!("ws://{addr}");
    let lines = client_run(&["collect", &url, &on_a, &on_b, "--speed", "10"]);
    interrupt(server, "the two-bag replay");
    assert_same(
        &collected(&lines, &on_a),
        &recorded(&fmpc, command),
        "/fmpc",
    );
    assert_same(&collected(&lines, &on_b), &recorded(&pd, command), "/pd");
}
