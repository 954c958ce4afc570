//! The swarm stack across two Docker engines of this machine: this host's engine is the
//! manager and the ground node, a second engine in a network namespace
//! (`flatflow_swarm::worker`) the vehicle node, joined over a veth pair, the image copied
//! into it. First the default flight in lock-step, its bag compared message by message with
//! the in-process flight and every task's node checked against its role; then fleets of
//! 1..=`--max` vehicles in real time (replicas of the same stack), each judged by its
//! failsafe ticks and p99 to the plant from its bags, up to the first that fails. The
//! capacity is the largest fleet flown with no failsafe tick and every task complete. Runs from the repository's root (where
//! compose.yaml is) as root, on the image `scripts/images` builds; removes every stack, leaves
//! the swarm and stops the second engine.

use crate::judge::{met_in, ms, target_ms, within_target};
use crate::run::{capture, flatflow, without_flatflow_env};
use crate::{BenchError, Context, Outcome, Result};
use flatflow_analysis::table::{Align, Table};
use flatflow_runtime::fleet::{report_of_bags, FleetReport};
use flatflow_swarm::cluster::Cluster;
use flatflow_swarm::docker::{Docker, Stack, Task};
use flatflow_swarm::SwarmError;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The image the stack runs.
const IMAGE: &str = "flatflow:latest";
/// The stack's name.
const STACK: &str = "flatflow-bench";
/// The longest one flight may take: a real-time test-1 flight is about 20 s, plus start-up
/// of every container (slower with many) and the handshake.
const FLIGHT_LIMIT: Duration = Duration::from_secs(300);
/// How long the routers have to leave once the pipeline's services are over (they exit 1 s
/// after the last service token is gone); one still running is counted as not complete.
const ROUTERS_IDLE: Duration = Duration::from_secs(30);

/// `flatflow bench swarm`.
#[derive(Debug, Clone, clap::Args)]
pub struct Options {
    /// Smallest fleet flown in real time.
    #[arg(long, default_value_t = 1)]
    pub min: usize,
    /// Largest fleet flown in real time (fleets of MIN..=MAX); --quick: 1.
    #[arg(long, default_value_t = 4)]
    pub max: usize,
    /// One engine (both roles on this host's node) instead of a second one in a network
    /// namespace.
    #[arg(long)]
    pub one_engine: bool,
}

/// One flight of the stack.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
struct Flight {
    realtime: bool,
    vehicles: usize,
    /// Containers the flight needs: one per task slot (a service's replica).
    slots: usize,
    /// Tasks swarm started again after one failed.
    restarts: usize,
    /// Slots without a complete task, with their last task's state.
    not_complete: Vec<String>,
    /// Tasks on a node of the wrong role.
    misplaced: Vec<String>,
    /// Lock-step only: how the bag differs from the in-process flight (empty: it does not).
    differences: Option<Vec<String>>,
    report: Option<FleetReport>,
    error: Option<String>,
}

impl Flight {
    fn clean(&self) -> bool {
        self.error.is_none() && self.not_complete.is_empty() && self.misplaced.is_empty()
    }

    fn failsafe_free(&self) -> bool {
        self.clean() && self.report.as_ref().is_some_and(|r| r.failsafe_ticks == 0)
    }
}

/// Flies the lock-step flight and the fleets; leaves nothing behind.
pub fn run(ctx: &mut Context<'_>, o: &Options) -> Result<Outcome> {
    let (min, max) = if ctx.quick { (1, 1) } else { (o.min, o.max) };
    if min == 0 || max < min {
        return Err(BenchError::Options(
            "fleets need 1 <= --min <= --max".into(),
        ));
    }
    ready()?;
    let cluster = match o.one_engine {
        true => Cluster::one_engine(),
        false => Cluster::two_engines(IMAGE),
    };
    let cluster = cluster.map_err(swarm_err)?;
    ctx.progress.start(max - min + 2);
    let mut flights = Vec::new();
    for (realtime, vehicles) in std::iter::once((false, 1)).chain((min..=max).map(|n| (true, n))) {
        let mode = if realtime { "real time" } else { "lock-step" };
        ctx.progress
            .flying(&format!("{vehicles} vehicle(s) on the swarm, {mode}"));
        let flight = fly(ctx, &cluster, realtime, vehicles);
        let failed = realtime && !flight.failsafe_free();
        flights.push(flight);
        ctx.progress.flown();
        // A larger fleet on the same machine only fails the same way, more slowly.
        if failed {
            break;
        }
    }
    ctx.progress.finish();
    let engines = match cluster.worker {
        Some(_) => "two engines (a worker in a network namespace)",
        None => "one engine",
    };
    drop(cluster);
    Ok(outcome(o, (min, max), engines, &flights))
}

fn swarm_err(e: SwarmError) -> BenchError {
    BenchError::Options(e.to_string())
}

/// compose.yaml here and the image built.
fn ready() -> Result<()> {
    if !Path::new("compose.yaml").is_file() {
        return Err(BenchError::Options(
            "compose.yaml is not in the current directory: run `flatflow bench swarm` from the \
             repository's root"
                .into(),
        ));
    }
    if Docker::local().run(&["image", "inspect", IMAGE]).is_err() {
        return Err(BenchError::Options(format!(
            "no {IMAGE} image: build it with scripts/images first"
        )));
    }
    Ok(())
}

/// One flight: its bundle, deployment, tasks, bags; the stack removed afterwards.
fn fly(ctx: &Context<'_>, c: &Cluster, realtime: bool, vehicles: usize) -> Flight {
    let mut f = Flight {
        realtime,
        vehicles,
        slots: 0,
        restarts: 0,
        not_complete: Vec::new(),
        misplaced: Vec::new(),
        differences: None,
        report: None,
        error: None,
    };
    let dir = ctx
        .scratch
        .join(format!("{}-{vehicles}", if realtime { "rt" } else { "ls" }));
    if let Err(e) = fly_into(ctx, c, &dir, &mut f) {
        f.error = Some(e.to_string());
    }
    f
}

fn fly_into(ctx: &Context<'_>, c: &Cluster, dir: &Path, f: &mut Flight) -> Result<()> {
    let bags = dir.join("bags");
    std::fs::create_dir_all(&bags).map_err(|e| BenchError::io("a bag directory", e))?;
    let stack_file = bundle(&ctx.exe, dir, &bags, f.vehicles)?;
    let env = [(
        "FLATFLOW_REALTIME",
        if f.realtime { "true" } else { "false" },
    )];
    let mut stack = Stack::deploy(&c.swarm.manager, &stack_file, STACK, &env).map_err(swarm_err)?;
    let services = flatflow_msgs::ServiceKind::ALL.map(|k| k.name());
    let tasks = (stack.wait_over(&services, FLIGHT_LIMIT)).and_then(|_| {
        stack
            .wait_over(&[], ROUTERS_IDLE)
            .or_else(|_| stack.tasks())
    });
    let tasks = match tasks {
        Ok(t) => t,
        Err(e) => {
            let _ = stack.remove();
            return Err(swarm_err(e));
        }
    };
    let mut slots: BTreeMap<&str, Vec<&Task>> = BTreeMap::new();
    tasks
        .iter()
        .for_each(|t| slots.entry(&t.name).or_default().push(t));
    f.slots = slots.len();
    f.restarts = tasks.len() - slots.len();
    f.not_complete = (slots.values())
        .filter(|ts| !ts.iter().any(|t| t.complete()))
        .map(|ts| {
            let states: Vec<String> = ts
                .iter()
                .map(|t| format!("{} {}", t.current, t.error))
                .collect();
            format!("{}: {}", ts[0].name, states.join(", "))
        })
        .collect();
    f.misplaced = misplaced(&stack, c, &tasks);
    stack.remove().map_err(swarm_err)?;
    let bags = bag_files(&bags, f.vehicles);
    if !f.realtime {
        f.differences = Some(against_inproc(&ctx.exe, dir, &bags[0])?);
    }
    f.report = Some(report_of_bags(&bags).map_err(|e| BenchError::Options(e.to_string()))?);
    Ok(())
}

/// `flatflow swarm` for `vehicles` into `dir`; the stack file.
fn bundle(exe: &Path, dir: &Path, bags: &Path, vehicles: usize) -> Result<PathBuf> {
    let out = dir.join("swarm");
    let mut cmd = flatflow(exe, ["swarm", "--vehicles", &vehicles.to_string()]);
    without_flatflow_env(&mut cmd)
        .arg("--bags")
        .arg(bags)
        .arg("--out")
        .arg(&out);
    let o = capture(&mut cmd, "flatflow swarm")?;
    if !o.status.success() {
        return Err(crate::run::failed(
            "flatflow swarm",
            o.status,
            &String::from_utf8_lossy(&o.stderr),
        ));
    }
    Ok(out.join("stack.yaml"))
}

/// The bags of a flight of `vehicles`, as the stack names them.
fn bag_files(dir: &Path, vehicles: usize) -> Vec<PathBuf> {
    match vehicles {
        1 => vec![dir.join("compose.mcap")],
        n => (1..=n)
            .map(|i| dir.join(format!("compose-vehicle-{i}.mcap")))
            .collect(),
    }
}

/// Tasks whose node is not their role's: the vehicle's services on the vehicle node, the
/// rest on the ground node.
fn misplaced(stack: &Stack, c: &Cluster, tasks: &[Task]) -> Vec<String> {
    let vehicle_side = ["plant", "estimator", "router-vehicle"];
    (tasks.iter())
        .filter_map(|t| {
            let want = match vehicle_side.contains(&t.service(&stack.name)) {
                true => &c.vehicle,
                false => &c.ground,
            };
            let node = stack.node_of(t).unwrap_or_default();
            (&node != want).then(|| format!("{} on node {node}", t.name))
        })
        .collect()
}

/// How `bag` differs from the in-process flight of the same (default) configuration.
fn against_inproc(exe: &Path, dir: &Path, bag: &Path) -> Result<Vec<String>> {
    let reference = dir.join("inproc.mcap");
    let mut cmd = flatflow(exe, ["run", "--transport", "inproc", "--bag"]);
    without_flatflow_env(&mut cmd).arg(&reference);
    let o = capture(&mut cmd, "flatflow run --transport inproc")?;
    if !o.status.success() {
        let stderr = String::from_utf8_lossy(&o.stderr);
        return Err(crate::run::failed(
            "flatflow run --transport inproc",
            o.status,
            &stderr,
        ));
    }
    let open = |p: &Path| {
        flatflow_bag::Bag::open(p)
            .map_err(|e| BenchError::output(p.display().to_string(), e.to_string()))
    };
    Ok(flatflow_bag::compare::differences(
        &open(&reference)?,
        &open(bag)?,
    ))
}

fn outcome(o: &Options, (min, max): (usize, usize), engines: &str, flights: &[Flight]) -> Outcome {
    let mut table = Table::new([
        ("flight", Align::Left),
        ("vehicles", Align::Right),
        ("containers", Align::Right),
        ("restarted", Align::Right),
        ("not complete", Align::Right),
        ("placement", Align::Left),
        ("failsafe ticks", Align::Right),
        ("worst p99 to the plant, ms", Align::Right),
        ("worst p99 applied, ms", Align::Right),
        ("worst RMS, m", Align::Right),
        ("bag vs in-process", Align::Left),
    ]);
    for f in flights {
        let r = f.report.as_ref();
        let same = match (&f.differences, &f.error) {
            (_, Some(e)) => format!("error: {e}"),
            (None, None) => "-".into(),
            (Some(d), None) if d.is_empty() => "identical".into(),
            (Some(d), None) => d.join("; "),
        };
        table.row([
            (if f.realtime { "real time" } else { "lock-step" }).to_string(),
            f.vehicles.to_string(),
            f.slots.to_string(),
            f.restarts.to_string(),
            f.not_complete.len().to_string(),
            (if f.misplaced.is_empty() {
                "by role"
            } else {
                "misplaced"
            })
            .to_string(),
            r.map_or("-".into(), |r| r.failsafe_ticks.to_string()),
            ms(r.and_then(|r| r.worst_to_plant_p99_ms)),
            ms(r.and_then(|r| r.worst_end_to_end_p99_ms)),
            r.map_or("-".into(), |r| format!("{:.4}", r.worst_rms_m)),
            same,
        ]);
    }
    let mut command = format!("flatflow bench swarm --min {min} --max {max}");
    if o.one_engine {
        command += " --one-engine";
    }
    Outcome {
        command,
        figures: serde_json::json!({ "engines": engines, "flights": flights }),
        table: table.finish(),
        verdict: verdict(engines, flights),
        chart: None,
    }
}

/// The lock-step bag against the in-process flight, placement, and the capacity.
fn verdict(engines: &str, flights: &[Flight]) -> String {
    let lockstep = flights.iter().find(|f| !f.realtime);
    let same = match lockstep.and_then(|f| f.differences.as_ref()) {
        Some(d) if d.is_empty() => "**identical** to the in-process flight".to_string(),
        Some(_) => "**differs** from the in-process flight".to_string(),
        None => "not compared (the flight failed)".to_string(),
    };
    let placed = flights.iter().all(|f| f.misplaced.is_empty());
    let capacity = (flights.iter())
        .filter(|f| f.realtime)
        .take_while(|f| f.failsafe_free())
        .map(|f| f.vehicles)
        .last();
    let sizes: Vec<usize> = flights
        .iter()
        .filter(|f| f.realtime)
        .map(|f| f.vehicles)
        .collect();
    let tried = format!(
        "{} to {}",
        sizes.first().unwrap_or(&0),
        sizes.last().unwrap_or(&0)
    );
    let p99s: Vec<Option<f64>> = (flights.iter())
        .filter(|f| f.realtime)
        .map(|f| f.report.as_ref().and_then(|r| r.worst_to_plant_p99_ms))
        .collect();
    let within = p99s
        .iter()
        .filter(|p| within_target("zenoh", **p) == Some(true))
        .count();
    let target = target_ms("zenoh").unwrap_or(f64::NAN);
    let capacity = match capacity {
        Some(n) => format!("**{n} vehicle(s)** in real time with no failsafe tick and every task complete (fleets of {tried} tried)"),
        None => format!("**none**: no real-time fleet flew without a failsafe tick ({tried} tried)"),
    };
    format!(
        "On {engines}: the lock-step bag is {same}; every task {} its role's node; capacity \
         {capacity}; the worst vehicle's p99 to the plant under zenoh's {target} ms target: {}.",
        if placed {
            "ran on"
        } else {
            "did **not** always run on"
        },
        met_in(within, p99s.len(), "fleets")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flight(realtime: bool, vehicles: usize, failsafe: u64, p99: f64) -> Flight {
        let report = FleetReport {
            vehicles: Vec::new(),
            failsafe_ticks: failsafe,
            worst_rms_m: 0.17,
            worst_to_plant_p99_ms: Some(p99),
            worst_end_to_end_p99_ms: Some(p99),
        };
        Flight {
            realtime,
            vehicles,
            slots: 6 * vehicles + 2,
            restarts: 0,
            not_complete: Vec::new(),
            misplaced: Vec::new(),
            differences: (!realtime).then(Vec::new),
            report: Some(report),
            error: None,
        }
    }

    #[test]
    fn the_capacity_is_the_largest_fleet_before_the_first_failure() {
        let mut unfinished = flight(true, 3, 0, 1.0);
        unfinished.not_complete = vec!["plant.3: Failed".into()];
        let flights = [
            flight(false, 1, 0, 0.0),
            flight(true, 1, 0, 1.2),
            flight(true, 2, 0, 2.0),
            unfinished,
        ];
        let v = verdict("one engine", &flights);
        assert!(v.contains("bag is **identical**"), "{v}");
        assert!(v.contains("capacity **2 vehicle(s)**"), "{v}");
        assert!(v.contains("(fleets of 1 to 3 tried)"), "{v}");
        assert!(v.contains("**met in 2 of 3 fleets**"), "{v}");
        let failing = [flight(false, 1, 0, 0.0), flight(true, 1, 4, 1.0)];
        assert!(verdict("one engine", &failing).contains("capacity **none**"));
    }
}
