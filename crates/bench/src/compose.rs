//! A fleet across the two-network compose topology: N compose projects at once (`docker
//! compose -p flatflow-fleet-<i> up`, or `docker-compose` where the v2 plugin is missing),
//! each a whole vehicle with its own router, `vehicle` and `ground` networks, certificates
//! and six service containers, flying compose.yaml's default flight in real time (the
//! caller's FLATFLOW_* variables left out, FLATFLOW_REALTIME=true), one bag each
//! (bags/compose-fleet-<i>.mcap, kept). Per vehicle: whether `up` succeeded, and from its bag
//! the failsafe ticks, the p99s to the plant and to the applied command, and the RMS; judged
//! by the real-time targets of [`crate::judge`] with no failsafe tick. Runs from the
//! repository's root (where compose.yaml is) on the image `scripts/images` builds; removes
//! every project it started.

use crate::judge::{hop, met_in, ms, target_ms, within_target, END_TO_END, TO_THE_PLANT};
use crate::output::{group, point_chart};
use crate::run::{capture, command, log_file, log_tail, spawn, without_flatflow_env, Guard};
use crate::{BenchError, Context, Outcome, Result};
use flatflow_analysis::table::{escape_cell, Align, Table};
use flatflow_analysis::{AnalyzeOptions, PointChart, RunMetrics};
use flatflow_bag::Bag;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus};
use std::time::{Duration, Instant};

/// The image compose.yaml runs.
const IMAGE: &str = "flatflow:latest";

/// The longest one vehicle's `up` may take: a real-time test-1 flight is about 20 s, plus
/// the containers' start-up, slower with several projects starting at once.
const UP_LIMIT: Duration = Duration::from_secs(300);

/// Lines of a vehicle's compose output its row keeps when it has no bag.
const LOG_LINES: usize = 5;

/// `flatflow bench compose`.
#[derive(Debug, Clone, clap::Args)]
pub struct Options {
    /// Vehicles: compose projects flown at once; --quick: 1.
    #[arg(long, default_value_t = 2)]
    pub vehicles: usize,
}

/// One vehicle's project and what its bag says.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
struct Vehicle {
    index: usize,
    project: String,
    up_ok: bool,
    bag: PathBuf,
    transport: Option<String>,
    ticks: Option<usize>,
    failsafe_ticks: Option<usize>,
    to_plant_p99_ms: Option<f64>,
    applied_p99_ms: Option<f64>,
    rms_m: Option<f64>,
    /// Why the bag could not be read, or the end of compose's output when there was none.
    error: Option<String>,
}

impl Vehicle {
    /// `up` succeeded, its bag is real-time with no failsafe tick and its p99 to the plant
    /// is within its transport's target (a bag that does not say its transport is not).
    fn meets(&self) -> bool {
        let transport = self.transport.as_deref().unwrap_or("unknown");
        self.up_ok
            && self.failsafe_ticks == Some(0)
            && within_target(transport, self.to_plant_p99_ms) == Some(true)
    }
}

/// The compose projects started, brought down (`down -v --remove-orphans`) when dropped.
struct Projects {
    compose: Vec<String>,
    names: Vec<String>,
}

impl Projects {
    /// The compose command with `args`, without the caller's FLATFLOW_* variables.
    fn command(&self, args: &[&str]) -> Command {
        let mut cmd = command(Path::new(&self.compose[0]), &self.compose[1..]);
        without_flatflow_env(cmd.args(args));
        cmd
    }
}

impl Drop for Projects {
    fn drop(&mut self) {
        for name in &self.names {
            let args = ["-p", name, "down", "-v", "--remove-orphans", "-t", "1"];
            let down = capture(&mut self.command(&args), "compose down");
            if !down.is_ok_and(|o| o.status.success()) {
                eprintln!("warning: `compose -p {name} down` failed; remove the project by hand");
            }
        }
    }
}

/// Flies the projects at once, reads their bags, brings them down.
pub fn run(ctx: &mut Context<'_>, o: &Options) -> Result<Outcome> {
    let n = if ctx.quick { 1 } else { o.vehicles };
    let mut projects = ready(n)?;
    std::fs::create_dir_all("bags").map_err(|e| BenchError::io("./bags", e))?;
    ctx.progress.start(n);
    ctx.progress
        .flying(&format!("{n} compose projects at once"));
    let mut ups = Guard::default();
    for i in 1..=n {
        ups.0.push(start(&mut projects, i, &ctx.scratch)?);
    }
    let statuses = wait_all(&mut ups)?;
    drop(ups);
    let vehicles: Vec<Vehicle> = (1..=n)
        .zip(&statuses)
        .map(|(i, status)| read_vehicle(i, status.is_some_and(|s| s.success()), &ctx.scratch))
        .collect();
    drop(projects);
    (0..n).for_each(|_| ctx.progress.flown());
    ctx.progress.finish();
    Ok(outcome(n, &vehicles))
}

/// No project yet, after checking what the flights need: vehicles, compose.yaml, compose and
/// the image.
fn ready(n: usize) -> Result<Projects> {
    if n == 0 {
        return Err(BenchError::Options("--vehicles must be at least 1".into()));
    }
    if !Path::new("compose.yaml").is_file() {
        return Err(BenchError::Options(
            "compose.yaml is not in the current directory: run `flatflow bench compose` from \
             the repository's root"
                .into(),
        ));
    }
    let succeeds = |argv: &[&str]| {
        let mut cmd = command(Path::new(argv[0]), &argv[1..]);
        capture(&mut cmd, argv[0]).is_ok_and(|o| o.status.success())
    };
    let compose = match succeeds(&["docker", "compose", "version"]) {
        true => vec!["docker".into(), "compose".into()],
        false if succeeds(&["docker-compose", "version"]) => vec!["docker-compose".into()],
        false => {
            return Err(BenchError::Options(
                "neither `docker compose` nor `docker-compose` runs".into(),
            ))
        }
    };
    if !succeeds(&["docker", "image", "inspect", IMAGE]) {
        return Err(BenchError::Options(format!(
            "no {IMAGE} image: build it with scripts/images first"
        )));
    }
    Ok(Projects {
        compose,
        names: Vec::new(),
    })
}

fn project(i: usize) -> String {
    format!("flatflow-fleet-{i}")
}

fn bag_of(i: usize) -> PathBuf {
    PathBuf::from(format!("bags/compose-fleet-{i}.mcap"))
}

/// Starts vehicle `i`'s `up` (its output to a log in `scratch`), its project registered
/// first so that it comes down whatever happens; an older bag of that name is removed.
fn start(projects: &mut Projects, i: usize, scratch: &Path) -> Result<std::process::Child> {
    let bag = bag_of(i);
    match std::fs::remove_file(&bag) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            return Err(BenchError::io(format!("an older {}", bag.display()), e))
        }
        _ => {}
    }
    let log = log_file(&scratch.join(format!("compose-{i}.log")))?;
    let err = log
        .try_clone()
        .map_err(|e| BenchError::io("a compose log", e))?;
    let name = project(i);
    projects.names.push(name.clone());
    let mut up = projects.command(&["-p", &name, "up"]);
    up.env("FLATFLOW_REALTIME", "true")
        .env("FLATFLOW_BAG", format!("compose-fleet-{i}"))
        .stdout(log)
        .stderr(err);
    spawn(
        &mut up,
        &format!("`{} -p {name} up`", projects.compose.join(" ")),
    )
}

/// Waits for every `up`; one still running after [`UP_LIMIT`] is `None` (the guard stops it).
fn wait_all(ups: &mut Guard) -> Result<Vec<Option<ExitStatus>>> {
    let deadline = Instant::now() + UP_LIMIT;
    let mut statuses = vec![None; ups.0.len()];
    while statuses.iter().any(Option::is_none) && Instant::now() < deadline {
        for (up, status) in ups.0.iter_mut().zip(statuses.iter_mut()) {
            if status.is_none() {
                *status = up
                    .try_wait()
                    .map_err(|e| BenchError::io("waiting for compose up", e))?;
            }
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    Ok(statuses)
}

/// Vehicle `i` from its bag, or, without one, the end of its compose output.
fn read_vehicle(i: usize, up_ok: bool, scratch: &Path) -> Vehicle {
    let bag = bag_of(i);
    let mut v = Vehicle {
        index: i,
        project: project(i),
        up_ok,
        bag: bag.clone(),
        ..Default::default()
    };
    if !bag.exists() {
        let log = log_tail(&scratch.join(format!("compose-{i}.log")), LOG_LINES);
        v.error = Some(format!("no bag; {log}"));
        return v;
    }
    match analyzed(&bag) {
        Ok((transport, m)) => {
            let rt = m.realtime.as_ref();
            let p99 = |name| Some(hop(rt?, name)?.p99_ms);
            v.to_plant_p99_ms = p99(TO_THE_PLANT);
            v.applied_p99_ms = p99(END_TO_END);
            v.ticks = rt.map(|r| r.ticks);
            v.failsafe_ticks = rt.map(|r| r.failsafe_ticks);
            v.rms_m = Some(m.rms_7hz);
            v.transport = transport;
        }
        Err(e) => v.error = Some(e.to_string()),
    }
    v
}

/// The bag's transport (its metadata) and metrics.
fn analyzed(bag: &Path) -> Result<(Option<String>, RunMetrics)> {
    let b =
        Bag::open(bag).map_err(|e| BenchError::output(bag.display().to_string(), e.to_string()))?;
    let analysis = flatflow_analysis::analyze(&b, bag, &AnalyzeOptions::default())?;
    Ok((b.metadata.get("transport").cloned(), analysis.metrics))
}

/// Vehicles within the target, with the worst p99 and the failsafe ticks measured.
fn verdict(vehicles: &[Vehicle]) -> String {
    let met = vehicles.iter().filter(|v| v.meets()).count();
    let flown = vehicles.iter().filter(|v| v.rms_m.is_some()).count();
    let failsafe: usize = vehicles.iter().filter_map(|v| v.failsafe_ticks).sum();
    let worst = (vehicles.iter())
        .filter_map(|v| Some((v.to_plant_p99_ms?, v.transport.as_deref()?)))
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map_or("no p99 measured".into(), |(p, t)| {
            let target = target_ms(t).map_or("no target".into(), |x| format!("target {x} ms"));
            format!("worst p99 {p:.3} ms over {t}, {target}")
        });
    format!(
        "p99 to the plant under the target with no failsafe tick and `up` succeeded: {} \
         ({worst}; {failsafe} failsafe ticks; {flown} of {} bags read).",
        met_in(met, vehicles.len(), "vehicles"),
        vehicles.len()
    )
}

fn outcome(n: usize, vehicles: &[Vehicle]) -> Outcome {
    let mut table = Table::new([
        ("vehicle", Align::Right),
        ("up", Align::Left),
        ("failsafe ticks", Align::Right),
        ("p99 to the plant, ms", Align::Right),
        ("p99 applied, ms", Align::Right),
        ("RMS, m", Align::Right),
        ("error", Align::Left),
    ]);
    for v in vehicles {
        let opt = |x: Option<usize>| x.map_or("-".into(), |x| x.to_string());
        table.row([
            v.index.to_string(),
            (if v.up_ok { "ok" } else { "failed" }).to_string(),
            format!("{} of {}", opt(v.failsafe_ticks), opt(v.ticks)),
            ms(v.to_plant_p99_ms),
            ms(v.applied_p99_ms),
            v.rms_m.map_or("-".into(), |r| format!("{r:.4}")),
            v.error
                .as_deref()
                .map_or("-".into(), |e| escape_cell(&e.replace('\n', " "))),
        ]);
    }
    Outcome {
        command: format!("flatflow bench compose --vehicles {n}"),
        figures: serde_json::json!({ "vehicles": vehicles }),
        table: table.finish(),
        verdict: verdict(vehicles),
        chart: chart(vehicles),
    }
}

/// p99 to the plant and applied per vehicle; none if no bag had them.
fn chart(vehicles: &[Vehicle]) -> Option<PointChart> {
    let groups = (vehicles.iter())
        .map(|v| {
            let values = [v.to_plant_p99_ms, v.applied_p99_ms];
            group(
                format!("vehicle {}", v.index),
                0,
                values.into_iter().flatten().collect(),
            )
        })
        .collect();
    let title = "Compose projects at once: p99 to the plant and applied, per vehicle";
    point_chart(title, "p99 [ms]", groups, &["p99 to the plant, applied"])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vehicle(up_ok: bool, failsafe: usize, p99: Option<f64>) -> Vehicle {
        Vehicle {
            index: 1,
            up_ok,
            transport: Some("zenoh".into()),
            ticks: Some(200),
            failsafe_ticks: Some(failsafe),
            to_plant_p99_ms: p99,
            rms_m: Some(0.17),
            ..Default::default()
        }
    }

    #[test]
    fn a_vehicle_meets_the_target_only_flown_without_failsafe_and_fast_enough() {
        let good = vehicle(true, 0, Some(1.2));
        assert!(good.meets());
        assert!(!vehicle(true, 0, Some(1.6)).meets());
        assert!(!vehicle(true, 1, Some(1.0)).meets());
        assert!(!vehicle(false, 0, Some(1.0)).meets());
        assert!(!vehicle(true, 0, None).meets());
        let iox = Vehicle {
            transport: Some("iceoryx2".into()),
            ..good.clone()
        };
        assert!(!iox.meets(), "1.2 ms is over iceoryx2's 0.5 ms");
        let unknown = Vehicle {
            transport: None,
            ..good.clone()
        };
        assert!(
            !unknown.meets(),
            "a bag without its transport is not judged met"
        );
        assert_eq!(
            verdict(&[good, vehicle(false, 2, Some(1.6))]),
            "p99 to the plant under the target with no failsafe tick and `up` succeeded: **met \
             in 1 of 2 vehicles** (worst p99 1.600 ms over zenoh, target 1.5 ms; 2 failsafe \
             ticks; 2 of 2 bags read)."
        );
    }

    #[test]
    fn a_vehicle_without_a_bag_says_what_compose_said() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(
            dir.path().join("compose-7.log"),
            "a\nb\nError: setup failed\n",
        )
        .unwrap();
        let v = read_vehicle(7, false, dir.path());
        assert_eq!(v.project, "flatflow-fleet-7");
        assert_eq!(
            v.error.as_deref(),
            Some("no bag; a\nb\nError: setup failed")
        );
        assert_eq!((v.rms_m, v.failsafe_ticks), (None, None));
        let row = outcome(1, &[v]).table;
        assert!(row.contains("| 7 | failed | - of - |"), "{row}");
        assert!(row.contains("no bag; a b Error: setup failed |"), "{row}");
        assert!(outcome(1, &[]).verdict.contains("no vehicles"));
    }
}
