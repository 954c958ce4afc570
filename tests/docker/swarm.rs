//! The swarm stack (`flatflow swarm`, crates/swarm) on swarms made and left by the tests: on
//! one node carrying both role labels, `docker stack deploy` of the generated stack, the bag
//! equal to the in-process flight, and `docker stack rm` leaving nothing behind; and drills
//! in real time on two engines (the vehicle's a second engine in a network namespace,
//! `flatflow_swarm::worker`): either side's router killed (swarm restarts it), the network
//! between the engines cut for 2 s, the vehicle node drained. Their records go where the compose drills' go
//! (drills.rs, docs/faults.md). The two-engine lock-step flight and the fleets' capacity are
//! `flatflow bench swarm`.

use super::drills::{
    assert_gap_bounds, failsafe_gap, gap_figures, lost_messages, no_loss_bounds, record, unix_now,
    Deployment, Flight, VARS,
};
use super::project::{clear_variables, engine, skip};
use flatflow_bag::Bag;
use flatflow_swarm::cluster::Cluster;
use flatflow_swarm::docker::{Docker, Stack, Task};
use flatflow_swarm::SwarmError;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::MutexGuard;
use std::time::{Duration, Instant};

/// The image the stacks run (`scripts/images`, built once per test run by `engine()`).
const IMAGE: &str = "flatflow:latest";
/// The drills' stack.
const STACK: &str = "flatflow-drill";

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
    let cluster = match Cluster::one_engine() {
        Ok(c) => c,
        Err(e @ SwarmError::InSwarm(_)) => return skip(&e.to_string()),
        Err(e) => panic!("docker swarm init: {e}"),
    };
    let manager = cluster.swarm.manager.clone();
    let dir = tempfile::tempdir().unwrap();
    let stack_file = bundle(dir.path());
    let mut stack = Stack::deploy(&manager, &stack_file, "flatflow-test", &[]).unwrap();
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
    drop(cluster);
    assert_eq!(
        manager.swarm_state().unwrap(),
        "inactive",
        "the test leaves the swarm"
    );
}

/// A real-time flight of the stack on two engines: dropped, the stack removed, the swarm
/// left and the second engine stopped (fields drop in order).
struct OnSwarm {
    stack: Stack,
    cluster: Cluster,
    dir: tempfile::TempDir,
    _serial: MutexGuard<'static, ()>,
}

impl OnSwarm {
    /// The two-engine swarm with the default flight deployed in real time; `None` (after
    /// saying why) without an engine or on one already in a swarm.
    fn start() -> Option<Flight<OnSwarm>> {
        let (_engine, serial) = engine()?;
        let cluster = match Cluster::two_engines(IMAGE) {
            Ok(c) => c,
            Err(e @ SwarmError::InSwarm(_)) => {
                skip(&e.to_string());
                return None;
            }
            Err(e) => panic!("the two-engine swarm: {e}"),
        };
        let dir = tempfile::tempdir().unwrap();
        let file = bundle(dir.path());
        let stack = Stack::deploy(&cluster.swarm.manager, &file, STACK, &VARS).unwrap();
        let p = OnSwarm {
            stack,
            cluster,
            dir,
            _serial: serial,
        };
        Some(Flight::anchored(p))
    }

    /// The engine running `service`.
    fn engine_of(&self, service: &str) -> &Docker {
        match ["plant", "estimator", "router-vehicle"].contains(&service) {
            true => self.cluster.vehicle_engine(),
            false => &self.cluster.swarm.manager,
        }
    }

    /// The running container of `service`, once there is one other than `not` (60 s at most).
    fn container(&self, service: &str, not: Option<&str>) -> String {
        let name = format!("{STACK}_{service}");
        let deadline = Instant::now() + Duration::from_secs(60);
        loop {
            match Cluster::container(self.engine_of(service), &name) {
                Ok(id) if Some(id.as_str()) != not => return id,
                _ => assert!(Instant::now() < deadline, "no new container of {service}"),
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    fn tasks_of(&self, service: &str) -> Vec<Task> {
        let tasks = self.stack.tasks().unwrap();
        let of = |t: &Task| t.service(STACK) == service;
        tasks.into_iter().filter(of).collect()
    }
}

impl Deployment for OnSwarm {
    fn log(&self, service: &str) -> String {
        self.stack.logs(service)
    }

    /// 0 once a task of it completed; else the status of its failed task, once none runs.
    fn exit_code(&self, service: &str) -> i64 {
        let deadline = Instant::now() + Duration::from_secs(90);
        loop {
            let tasks = self.tasks_of(service);
            if tasks.iter().any(Task::complete) {
                return 0;
            }
            if !tasks.is_empty() && tasks.iter().all(Task::over) {
                let code = |t: &Task| -> Option<i64> {
                    let at = t.error.find("non-zero exit (")? + "non-zero exit (".len();
                    t.error[at..].split(')').next()?.parse().ok()
                };
                return tasks.iter().find_map(code).unwrap_or(-1);
            }
            assert!(
                Instant::now() < deadline,
                "{service} still running: {tasks:?}"
            );
            std::thread::sleep(Duration::from_millis(200));
        }
    }

    fn bag(&self) -> PathBuf {
        self.dir.path().join("bags").join("compose.mcap")
    }
}

/// The last lines of each service's logs, on stderr: what a failed drill shows.
fn say_logs(p: &OnSwarm, services: &[&str]) {
    for service in services {
        let log = p.stack.logs(service);
        let tail: Vec<&str> = log.lines().rev().take(40).collect();
        let tail: Vec<&str> = tail.into_iter().rev().collect();
        eprintln!(
            "--- {service} (last {} lines)\n{}",
            tail.len(),
            tail.join("\n")
        );
    }
}

/// Kills `service`'s container (SIGKILL: swarm sees it fail and starts a new one after the
/// stack's restart delay) at tick 40; records the failsafe gap, the messages lost and what
/// swarm did.
fn router_killed(service: &str, drill: &str) {
    let Some(f) = OnSwarm::start() else { return };
    f.wait_for_tick(40.0);
    let old = f.p.container(service, None);
    f.p.engine_of(service).run(&["kill", &old]).unwrap();
    let fault = f.tick_at(unix_now());
    f.p.container(service, Some(&old));
    let repair = f.tick_at(unix_now());
    assert_eq!(f.exit_code("plant"), 0, "the plant flies through the gap");
    let started = ("router_tasks_started", f.p.tasks_of(service).len());
    record_gap(&f, drill, (fault, repair), started);
}

/// Once the flight is over: the failsafe gap between `fault` and `repair`, the messages lost
/// and the logger's exit, with `what_swarm_did`, recorded and held to the compose bounds.
fn record_gap(
    f: &Flight<OnSwarm>,
    drill: &str,
    (fault, repair): (f64, f64),
    what_swarm_did: (&str, usize),
) {
    let logger = f.exit_code("logger");
    let (bag, d) = f.realtime();
    let g = failsafe_gap(f, &d, fault, repair);
    let (lost, which) = lost_messages(&bag);
    let mut figures = gap_figures(&g);
    figures["messages_lost"] = lost.into();
    figures["logger_exit"] = logger.into();
    figures[what_swarm_did.0] = what_swarm_did.1.into();
    figures["lost_per_topic"] = which.into();
    let met = record(drill, figures, no_loss_bounds(0.0));
    if !met {
        say_logs(
            &f.p,
            &["router", "router-vehicle", "logger", "plant", "controller"],
        );
    }
    assert_gap_bounds(&g, &d, 0.0);
    assert_eq!((lost, logger), (0, 0), "the logger recovered every message");
    assert!(met, "the renderer finds the bounds met");
}

#[test]
fn drill_swarm_vehicle_router_killed_and_restarted_by_swarm() {
    router_killed(
        "router-vehicle",
        "swarm: vehicle router killed, swarm restarts it",
    );
}

#[test]
fn drill_swarm_ground_router_killed_and_restarted_by_swarm() {
    router_killed("router", "swarm: ground router killed, swarm restarts it");
}

#[test]
fn drill_swarm_network_between_the_engines_cut_for_two_seconds() {
    let Some(f) = OnSwarm::start() else { return };
    let worker = f.p.cluster.worker.as_ref().unwrap();
    f.wait_for_tick(40.0);
    worker.set_link(false).unwrap();
    let fault = f.tick_at(unix_now());
    f.wait_for_tick(fault + 20.0);
    worker.set_link(true).unwrap();
    let repair = f.tick_at(unix_now());
    assert_eq!(f.exit_code("plant"), 0, "the plant flies through the cut");
    let started = ("tasks_started", f.p.stack.tasks().unwrap().len());
    let drill = "swarm: network between the engines cut for 2 s";
    record_gap(&f, drill, (fault, repair), started);
}

/// The logger's silence limit (the services' `--timeout`, 10 s), its shortfall wait (2 s)
/// and 3 s of slack for the tasks' shutdown, in ticks.
const BAG_FINISHED_BOUND_TICKS: f64 = 150.0;

/// The vehicle node drained at tick 40 (`docker node update --availability drain`): swarm
/// stops the vehicle's tasks and, the only vehicle node gone, keeps their replacements
/// pending instead of placing them on the ground node; the logger finishes the bag, every
/// tick up to the drain in it.
#[test]
fn drill_swarm_vehicle_node_drained_mid_flight() {
    let Some(f) = OnSwarm::start() else { return };
    let cluster = &f.p.cluster;
    f.wait_for_tick(40.0);
    let drain = [
        "node",
        "update",
        "--availability",
        "drain",
        &cluster.vehicle,
    ];
    cluster.swarm.manager.run(&drain).unwrap();
    let fault = f.tick_at(unix_now());
    let logger = f.exit_code("logger");
    let finished = f.tick_at(unix_now());
    let (_, d) = f.realtime();
    let before = fault.floor() as u64;
    let recorded_before = d.iter().filter(|r| r.tick < before).count() as u64;
    let plant = f.p.tasks_of("plant");
    let pending = plant.iter().filter(|t| t.current.starts_with("Pending"));
    let running = plant.iter().filter(|t| t.current.starts_with("Running"));
    let on_ground = running
        .filter(|t| f.p.stack.node_of(t).unwrap() == cluster.ground)
        .count();
    let figures = serde_json::json!({
        "fault_tick": fault,
        "ticks_lost_before_the_drain": before - recorded_before,
        "last_tick_recorded": d.last().map_or(0, |r| r.tick),
        "logger_exit": logger,
        "drain_to_bag_finished_ticks": ((finished - fault) * 10.0).round() / 10.0,
        "plant_tasks_pending": pending.count(),
        "plant_tasks_on_ground": on_ground,
    });
    let bounds = serde_json::json!({
        "ticks_lost_before_the_drain": {"max": 0.0},
        "drain_to_bag_finished_ticks": {"max": BAG_FINISHED_BOUND_TICKS},
        "plant_tasks_pending": {"min": 1.0},
        "plant_tasks_on_ground": {"max": 0.0},
    });
    let drill = "swarm: vehicle node drained";
    assert!(record(drill, figures.clone(), bounds), "{figures}");
}
