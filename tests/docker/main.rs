//! compose.yaml with real containers: the image built without a registry (`scripts/images`,
//! once per test run), `docker compose up` alone compared with the in-process flight, one
//! service swapped by a variable, iceoryx2 between containers, the two-network layout, the
//! real-time override's scheduling (realtime.rs), the fault drills in real time
//! (drills.rs), the compose benchmark at smoke size (bench.rs) and the swarm stack on a
//! one-node swarm (swarm.rs). Where no Docker engine answers, these tests say so on stderr
//! and pass, except under CI=true, where a missing engine fails them.

mod bench;
#[path = "../common/mod.rs"]
mod common;
mod drills;
mod project;
mod realtime;
mod swarm;

use common::*;
use flatflow_bag::Bag;
use flatflow_core::config::{ControllerKind, RunConfig};
use flatflow_runtime::pipeline::run_inproc;
use flatflow_service::ServiceOptions;
use project::{engine, Project};
use std::path::Path;

/// The run configuration `flatflow config` makes from these variables (what compose's
/// `setup` service writes).
fn config_from(vars: &[(&str, &str)]) -> RunConfig {
    let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_flatflow"));
    project::clear_variables(&mut c);
    let out = c.arg("config").envs(vars.iter().copied()).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    RunConfig::from_toml(&String::from_utf8(out.stdout).unwrap(), "config").unwrap()
}

/// The bag holds the configuration these variables make, and equals the in-process flight
/// of it message for message (wall-clock topics aside).
fn assert_flies_inproc(bag: &Path, vars: &[(&str, &str)]) -> RunConfig {
    let recorded = Bag::open(bag).expect("the compose bag opens");
    let cfg = RunConfig::from_toml(&recorded.metadata["run_config"], "bag").unwrap();
    assert_eq!(cfg, config_from(vars), "the bag's run configuration");
    let dir = tmp();
    let reference = bag_in(&dir, "inproc.mcap");
    run_inproc(&cfg, &reference, ServiceOptions::default()).unwrap();
    assert_same_bags(&reference, bag, "in-process vs compose");
    cfg
}

#[test]
fn compose_up_alone_flies_the_in_process_flight_on_two_networks() {
    let Some(engine) = engine() else { return };
    let p = Project::new(engine, "up");
    let owner = p.give_bags_to_another_user();
    let out = p.up(&[]);
    assert!(out.ok, "docker compose up failed:\n{}", out.text);
    assert!(
        out.text.contains("rms@7Hz"),
        "the report service printed the RMS table:\n{}",
        out.text
    );
    let bag = p.bag("compose");
    assert_eq!(
        project::owner(&bag),
        owner,
        "the bag belongs to the owner of ./bags"
    );
    let cfg = assert_flies_inproc(&bag, &[]);
    assert_eq!(cfg.controller.kind, ControllerKind::Fmpc);
    assert_eq!(Bag::open(&bag).unwrap().metadata["transport"], "zenoh");
    // Two networks, the router the only container on both.
    assert_eq!(p.networks("router"), ["ground", "vehicle"]);
    for s in ["plant", "estimator"] {
        assert_eq!(p.networks(s), ["vehicle"], "{s}");
    }
    for s in ["reference", "shaper", "controller", "logger"] {
        assert_eq!(p.networks(s), ["ground"], "{s}");
    }
}

#[test]
fn the_viewer_serves_a_live_compose_flight_to_foxglove() {
    let Some(engine) = engine() else { return };
    let python = common::python();
    let p = Project::new(engine, "live");
    let port = free_port();
    let port_var = port.to_string();
    let vars = [
        ("FLATFLOW_REALTIME", "true"),
        ("FLATFLOW_FOXGLOVE_PORT", &port_var),
        ("FLATFLOW_BAG", "live"),
    ];
    let up = p.run(&vars, &["--profile", "live", "up", "-d", "plant", "viewer"]);
    assert!(up.ok, "compose up -d failed:\n{}", up.text);
    let received = common::foxglove::received(common::foxglove::probe(&python, port));
    // The logger finishes its bag on SIGTERM: what the viewer sent must be in it.
    let stop = p.run(&vars, &["--profile", "live", "stop"]);
    assert!(stop.ok, "compose stop failed:\n{}", stop.text);
    common::foxglove::check_against_bag(&received, &p.bag("live"), "compose viewer");
}

#[test]
fn one_variable_swaps_the_controller() {
    let Some(engine) = engine() else { return };
    let p = Project::new(engine, "pd");
    let vars = [("FLATFLOW_CONTROLLER", "pd"), ("FLATFLOW_BAG", "pd")];
    let out = p.up(&vars);
    assert!(out.ok, "docker compose up failed:\n{}", out.text);
    let cfg = assert_flies_inproc(&p.bag("pd"), &vars);
    assert_eq!(cfg.controller.kind, ControllerKind::Pd);
}

#[test]
fn iceoryx2_between_containers_gives_the_zenoh_bag() {
    let Some(engine) = engine() else { return };
    let p = Project::new(engine, "iox");
    let out = p.up(&[("FLATFLOW_BAG", "zenoh")]);
    assert!(out.ok, "zenoh flight failed:\n{}", out.text);
    let vars = [
        ("FLATFLOW_TRANSPORT", "iceoryx2"),
        ("FLATFLOW_BAG", "iceoryx2"),
    ];
    let out = p.up(&vars);
    assert!(out.ok, "iceoryx2 flight failed:\n{}", out.text);
    let (zenoh, iceoryx2) = (p.bag("zenoh"), p.bag("iceoryx2"));
    assert_eq!(
        Bag::open(&iceoryx2).unwrap().metadata["transport"],
        "iceoryx2"
    );
    assert_same_bags(&zenoh, &iceoryx2, "zenoh vs iceoryx2 between containers");
}

#[test]
fn a_failed_flight_fails_compose_up() {
    let Some(engine) = engine() else { return };
    let p = Project::new(engine, "fail");
    // A trajectory that does not exist: the setup service fails, nothing flies.
    let out = p.up(&[("FLATFLOW_TRAJECTORY", "no-such-trajectory")]);
    assert!(
        !out.ok,
        "compose up succeeded without a flight:\n{}",
        out.text
    );
    let log = p.run(&[], &["logs", "setup"]).text;
    assert!(
        log.contains("no-such-trajectory"),
        "the setup service's log names the cause:\n{log}"
    );
}

#[test]
fn an_override_file_puts_a_bag_player_in_place_of_the_plant() {
    let Some(engine) = engine() else { return };
    let p = Project::new(engine, "replay");
    let out = p.up(&[]);
    assert!(out.ok, "the recorded flight failed:\n{}", out.text);
    let files = ["compose.yaml", "compose.replay.yaml"];
    let vars = [("FLATFLOW_REPLAY", "compose"), ("FLATFLOW_BAG", "replayed")];
    let out = p.run_files(&files, &vars, &["up"]);
    assert!(out.ok, "the replayed flight failed:\n{}", out.text);
    assert_same_bags(
        &p.bag("compose"),
        &p.bag("replayed"),
        "flown vs replayed plant",
    );
}
