//! Real-time mode across processes, over zenoh and over iceoryx2: the controller process is
//! killed mid-flight; the plant must hold hover (failsafe) while commands are missing, record
//! the gap, and hand control back to a restarted controller.

mod common;

use common::*;
use flatflow_bag::Bag;
use flatflow_core::config::ControllerKind;
use flatflow_msgs::topics;
use std::path::Path;
use std::process::Child;
use std::time::Duration;

fn failsafe_flags(bag: &Path) -> Vec<(u64, u8)> {
    let bag = Bag::open(bag).unwrap();
    bag.decode(&topics::REALTIME)
        .unwrap()
        .iter()
        .map(|d| (d.tick, d.failsafe))
        .collect()
}

#[test]
fn killed_controller_means_hover_then_a_restarted_one_takes_over_zenoh() {
    killed_controller_then_restarted("zenoh");
}

#[test]
fn killed_controller_means_hover_then_a_restarted_one_takes_over_iceoryx2() {
    killed_controller_then_restarted("iceoryx2");
}

fn killed_controller_then_restarted(transport: &'static str) {
    let dir = tmp();
    let mut cfg = short_config(ControllerKind::Fmpc, false, 1);
    cfg.settle_s = 2.0;
    let config = dir.path().join("run.toml");
    std::fs::write(&config, cfg.to_toml()).unwrap();
    let bag = dir.path().join("rt.mcap");
    let s = Processes::new(transport, config, "rt", true);
    let mut logger_args = s.endpoint_args("--listen");
    logger_args.extend(["--bag", bag.to_str().unwrap()]);
    let mut logger = s.start("logger", &logger_args);
    let mut others: Vec<Child> = ["estimator", "reference", "shaper"]
        .iter()
        .map(|n| s.start(n, &s.connect()))
        .collect();
    let mut controller = s.start("controller", &s.connect());
    let mut plant = s.start("plant", &s.connect());
    std::thread::sleep(Duration::from_millis(2500));
    controller.kill().unwrap();
    controller.wait().unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let mut restarted = s.start("controller", &s.connect());
    assert!(
        plant.wait().unwrap().success(),
        "the plant flies through the gap"
    );
    for c in others.iter_mut().chain([&mut restarted, &mut logger]) {
        assert!(c.wait().unwrap().success());
    }
    let flags = failsafe_flags(&bag);
    let first = flags
        .iter()
        .position(|f| f.1 == 1)
        .expect("the gap is recorded as failsafe ticks");
    let last = flags.iter().rposition(|f| f.1 == 1).unwrap();
    assert!(
        first > 5,
        "the controller was flying before it was killed: {flags:?}"
    );
    assert!(
        flags[first..=last].iter().all(|f| f.1 == 1),
        "one contiguous gap: {flags:?}"
    );
    assert!(
        last + 5 < flags.len() && flags[last + 1..].iter().all(|f| f.1 == 0),
        "the restarted controller took over: {flags:?}"
    );
    // During the failsafe the plant applied the hover command.
    let b = Bag::open(&bag).unwrap();
    let truth = b.decode(&topics::TRUE_STATE).unwrap();
    let gap_ns = flags[last].0 * 100_000_000;
    let at_gap = truth
        .iter()
        .rfind(|t| t.header.stamp_ns + 50_000_000 == gap_ns)
        .expect("true state in the gap");
    assert!(
        at_gap.cmd_applied.iter().all(|c| *c == 0.0),
        "{:?}",
        at_gap.cmd_applied
    );
}
