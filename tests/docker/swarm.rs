//! The swarm stack (`flatflow swarm`, crates/swarm) on a one-node swarm made and left by the
//! test: both role labels on the one node, `docker stack deploy` of the generated stack, the
//! bag equal to the in-process flight, and `docker stack rm` leaving nothing behind. The
//! two-engine flight and the fleet's capacity are `flatflow bench swarm` (too slow for
//! every run).

use super::project::{clear_variables, engine, skip};
use flatflow_bag::Bag;
use flatflow_swarm::docker::{Docker, Stack, Swarm};
use flatflow_swarm::{Role, SwarmError};
use std::path::Path;
use std::process::Command;
use std::time::Duration;

/// A lock-step flight is seconds; container start-up and the handshake take the rest.
const FLIGHT_LIMIT: Duration = Duration::from_secs(180);

/// `flatflow swarm` into `dir/swarm`, bags into `dir/bags`.
fn bundle(dir: &Path) -> std::path::PathBuf {
    let bags = dir.join("bags");
    std::fs::create_dir_all(&bags).unwrap();
    let compose = concat!(env!("CARGO_MANIFEST_DIR"), "/compose.yaml");
    let mut c = Command::new(env!("CARGO_BIN_EXE_flatflow"));
    clear_variables(&mut c);
    let out = (c.args(["swarm", "--compose", compose, "--bags"]))
        .arg(&bags)
        .arg("--out")
        .arg(dir.join("swarm"))
        .output()
        .unwrap();
    let text =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "flatflow swarm failed:\n{text}");
    assert!(
        text.contains("docker stack deploy --resolve-image never -c"),
        "{text}"
    );
    dir.join("swarm").join("stack.yaml")
}

#[test]
fn a_one_node_swarm_flies_the_in_process_flight_and_leaves_nothing_behind() {
    let Some(_engine) = engine() else { return };
    let manager = Docker::local();
    let swarm = match Swarm::init(manager.clone(), "127.0.0.1") {
        Ok(s) => s,
        Err(e @ SwarmError::InSwarm(_)) => return skip(&e.to_string()),
        Err(e) => panic!("docker swarm init: {e}"),
    };
    let node = manager.node_id().unwrap();
    swarm.label(&node, &[Role::Vehicle, Role::Ground]).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let stack_file = bundle(dir.path());
    let mut stack = Stack::deploy(&manager, &stack_file, "flatflow-test").unwrap();
    let tasks = stack.wait_over(&["logger", "plant"], FLIGHT_LIMIT).unwrap();
    let names: Vec<&str> = tasks.iter().map(|t| t.service(&stack.name)).collect();
    for service in [
        "router",
        "router-vehicle",
        "logger",
        "estimator",
        "reference",
        "shaper",
        "controller",
        "plant",
    ] {
        assert!(names.contains(&service), "no task of {service}: {tasks:?}");
    }
    let plant = tasks
        .iter()
        .find(|t| t.service(&stack.name) == "plant")
        .unwrap();
    assert!(
        plant.complete()
            && tasks
                .iter()
                .filter(|t| t.service(&stack.name) == "logger")
                .all(|t| t.complete()),
        "the flight did not complete: {tasks:?}\nlogger:\n{}\nplant:\n{}",
        stack.logs("logger"),
        stack.logs("plant")
    );
    let bag = dir.path().join("bags").join("compose.mcap");
    super::assert_flies_inproc(&bag, &[]);
    assert_eq!(Bag::open(&bag).unwrap().metadata["transport"], "zenoh");
    stack
        .remove()
        .expect("docker stack rm leaves nothing of the stack");
    assert_eq!(stack.leftovers().unwrap(), Vec::<String>::new());
    drop(swarm);
    assert_eq!(
        manager.swarm_state().unwrap(),
        "inactive",
        "the test leaves the swarm"
    );
}
