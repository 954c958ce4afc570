//! Fault drills in real time with real containers, on compose.yaml's default flight (FMPC on
//! test trajectory 1, 176 ticks of 100 ms): the controller killed and restarted, cut off
//! its network for 2 s, the router restarted, the logger killed. Outside events are lined
//! up with ticks through the wall-clock anchor the plant logs at tick 0. Bounds are counted
//! in ticks and messages. Each drill's record (its figures and the bounds asserted on them)
//! is appended to $FLATFLOW_DRILL_OUT (JSON lines) when it is set, as `flatflow bench drills`
//! sets it to render every run's records into docs/faults.md, and is rendered alone by
//! `flatflow bench drills --figures` in every test run, so the renderer meets real records.

use super::project::{docker, engine, Project};
use flatflow_bag::{Bag, BagWriterOptions};
use flatflow_msgs::{topics, RealtimeDiag};
use std::time::{Duration, Instant, SystemTime};

/// Control period of the default configuration, s.
const PERIOD_S: f64 = 0.1;
/// The plant's default `--max-command-age`, ticks.
const MAX_AGE: f64 = 3.0;
/// Normal control must be back this many ticks after the repair.
const RECOVERY_BOUND_TICKS: f64 = 30.0;

pub const VARS: [(&str, &str); 2] = [
    ("FLATFLOW_REALTIME", "true"),
    ("RUST_LOG", "warn,flatflow_plant=info"),
];

pub fn unix_now() -> f64 {
    SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .unwrap()
        .as_secs_f64()
}

/// Where a drilled flight runs: a compose project, or a swarm stack (swarm.rs).
pub trait Deployment {
    /// What the service has logged so far (its stderr, where the plant's markers are).
    fn log(&self, service: &str) -> String;
    /// Waits for the service to exit; its exit code.
    fn exit_code(&self, service: &str) -> i64;
    /// The flight's bag.
    fn bag(&self) -> std::path::PathBuf;
}

impl Deployment for Project {
    fn log(&self, service: &str) -> String {
        let out = std::process::Command::new("docker")
            .args(["logs", &self.container(service)])
            .output()
            .unwrap();
        String::from_utf8_lossy(&out.stderr).to_string()
    }

    fn exit_code(&self, service: &str) -> i64 {
        let deadline = Instant::now() + Duration::from_secs(90);
        loop {
            let s = self.inspect(service, "{{.State.Status}} {{.State.ExitCode}}");
            if let Some(code) = s.strip_prefix("exited ") {
                return code.parse().unwrap();
            }
            assert!(Instant::now() < deadline, "{service} still {s}");
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    fn bag(&self) -> std::path::PathBuf {
        Project::bag(self, "compose")
    }
}

/// A real-time flight under way: where it runs and the wall-clock time of tick 0.
pub struct Flight<D: Deployment = Project> {
    pub p: D,
    t0: f64,
}

impl Flight {
    /// Starts the compose flight detached (everything but `report`), then [`Flight::anchored`].
    fn start(p: Project) -> Self {
        let up = p.run(&VARS, &["up", "-d", "plant"]);
        assert!(up.ok, "compose up -d failed:\n{}", up.text);
        Flight::anchored(p)
    }
}

impl<D: Deployment> Flight<D> {
    /// Waits for the plant's wall-clock anchor of tick 0 (logged one control period before
    /// tick 0) in a flight started in real time with `flatflow_plant=info` logs ([`VARS`]).
    pub fn anchored(p: D) -> Self {
        let deadline = Instant::now() + Duration::from_secs(60);
        let marker = "tick 0 at unix time ";
        loop {
            let err = p.log("plant");
            if let Some(at) = err.find(marker) {
                let rest = &err[at + marker.len()..];
                let t0: f64 = rest.split_whitespace().next().unwrap().parse().unwrap();
                return Self { p, t0 };
            }
            assert!(Instant::now() < deadline, "the plant never started:\n{err}");
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    pub fn tick_at(&self, unix: f64) -> f64 {
        (unix - self.t0) / PERIOD_S
    }

    /// Sleeps until the flight is at `tick`.
    pub fn wait_for_tick(&self, tick: f64) {
        let due = self.t0 + tick * PERIOD_S - unix_now();
        if due > 0.0 {
            std::thread::sleep(Duration::from_secs_f64(due));
        }
    }

    /// Waits for the service to exit; returns its exit code.
    pub fn exit_code(&self, service: &str) -> i64 {
        self.p.exit_code(service)
    }

    pub fn realtime(&self) -> (Bag, Vec<RealtimeDiag>) {
        let bag = Bag::open(&self.p.bag()).expect("the bag opens");
        let diags = bag.decode(&topics::REALTIME).unwrap();
        (bag, diags)
    }
}

/// What a drill measured on the plant's side.
#[derive(Debug)]
pub struct Gap {
    fault_tick: f64,
    first_failsafe: u64,
    last_failsafe: u64,
    repair_tick: f64,
    /// `/plant/realtime` records in the bag.
    records: usize,
}

impl Gap {
    fn to_failsafe(&self) -> f64 {
        self.first_failsafe as f64 - self.fault_tick
    }

    fn repair_to_control_s(&self) -> f64 {
        (self.last_failsafe as f64 + 1.0 - self.repair_tick) * PERIOD_S
    }
}

/// The failsafe gaps the plant logs at the end of a real-time flight.
fn plant_gaps(f: &Flight<impl Deployment>) -> Vec<(u64, u64)> {
    let log = f.p.log("plant");
    let marker = "failsafe gaps (first-last tick): ";
    let at = log
        .find(marker)
        .unwrap_or_else(|| panic!("the plant logs its gaps:\n{log}"));
    let line = log[at + marker.len()..].lines().next().unwrap().trim();
    if line == "none" {
        return Vec::new();
    }
    line.split(", ")
        .map(|run| {
            let (a, b) = run.split_once('-').unwrap();
            (a.parse().unwrap(), b.parse().unwrap())
        })
        .collect()
}

/// The one failsafe gap of the flight (the plant's account), which the bag's
/// `/plant/realtime` records agree with.
pub fn failsafe_gap(
    f: &Flight<impl Deployment>,
    d: &[RealtimeDiag],
    fault_tick: f64,
    repair_tick: f64,
) -> Gap {
    let gaps = plant_gaps(f);
    assert_eq!(gaps.len(), 1, "one failsafe gap: {gaps:?}");
    let (first, last) = gaps[0];
    for r in d {
        let inside = (first..=last).contains(&r.tick);
        assert_eq!(
            r.failsafe == 1,
            inside,
            "tick {} in the bag vs the plant's {gaps:?}",
            r.tick
        );
    }
    Gap {
        fault_tick,
        first_failsafe: first,
        last_failsafe: last,
        repair_tick,
        records: d.len(),
    }
}

/// The gap's bounds: it starts no earlier than the fault and within `MAX_AGE` (+1 for the
/// tick in progress) ticks of it, and ends within the recovery bound after the repair.
/// `slack`: ticks more allowed before the failsafe, for a fault noted when its command is
/// issued rather than when it has taken effect.
pub fn gap_bounds(slack: f64) -> serde_json::Value {
    serde_json::json!({
        "ticks_fault_to_failsafe": {"min": 0.0, "max": MAX_AGE + 1.0 + slack},
        "repair_to_control_s": {"max": (RECOVERY_BOUND_TICKS * PERIOD_S * 100.0).round() / 100.0},
    })
}

/// [`gap_bounds`] and nothing lost: what a router restart or a cut link drops, the logger
/// recovers from the publishers' caches.
pub fn no_loss_bounds(slack: f64) -> serde_json::Value {
    let mut b = gap_bounds(slack);
    b["messages_lost"] = serde_json::json!({"max": 0.0});
    b
}

/// Asserts the bounds of [`gap_bounds`] on the gap, and normal control after it to the end
/// of the flight (`d`).
pub fn assert_gap_bounds(g: &Gap, d: &[RealtimeDiag], slack: f64) {
    assert!(
        g.first_failsafe as f64 >= g.fault_tick,
        "no failsafe before the fault: {g:?}"
    );
    assert!(
        g.to_failsafe() <= MAX_AGE + 1.0 + slack,
        "failsafe within {MAX_AGE} ticks of the fault: {g:?}"
    );
    assert!(
        (g.last_failsafe as f64 + 1.0 - g.repair_tick) <= RECOVERY_BOUND_TICKS,
        "normal control within {RECOVERY_BOUND_TICKS} ticks of the repair: {g:?}"
    );
    let end = d.last().map_or(0, |r| r.tick);
    assert!(
        g.last_failsafe + 10 < end,
        "normal control after the repair: {g:?}"
    );
}

/// Appends one drill's record to $FLATFLOW_DRILL_OUT when it is set, then renders it alone;
/// whether the renderer finds its bounds met (the test asserts them itself afterwards, so
/// that a run past its bounds is still recorded).
pub fn record(drill: &str, figures: serde_json::Value, bounds: serde_json::Value) -> bool {
    let line = serde_json::json!({"drill": drill, "figures": figures, "bounds": bounds});
    eprintln!("drill {line}");
    if let Ok(path) = std::env::var("FLATFLOW_DRILL_OUT") {
        use std::io::Write;
        let mut f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .unwrap();
        writeln!(f, "{line}").unwrap();
    }
    render_alone(drill, &line)
}

/// `flatflow bench drills --quick --figures` on the one record `line`: the fault report has
/// the drill's section with each figure's value, the JSON the record; whether the renderer
/// finds the record's bounds met.
fn render_alone(drill: &str, line: &serde_json::Value) -> bool {
    let dir = crate::common::tmp();
    let (records, faults) = (
        dir.path().join("records.jsonl"),
        dir.path().join("faults.md"),
    );
    std::fs::write(&records, format!("{line}\n")).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_flatflow"))
        .args(["bench", "drills", "--quick", "--figures"])
        .arg(&records)
        .arg("--faults")
        .arg(&faults)
        .arg("--out")
        .arg(dir.path())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "flatflow bench drills: {stderr}");
    let md = std::fs::read_to_string(&faults).expect("the fault report is written");
    assert!(md.contains(&format!("\n## {drill}\n\n1 runs.\n")), "{md}");
    for (key, value) in line["figures"].as_object().unwrap() {
        if value.is_number() {
            assert!(
                md.contains(&format!(" | {value} |")),
                "{key} = {value}:\n{md}"
            );
        }
    }
    let json = std::fs::read_to_string(dir.path().join("drills.json")).unwrap();
    let doc: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(&doc["figures"]["records"][0], line, "the record as read");
    doc["figures"]["drills"][0]["bounds_met"] == 1
}

pub fn gap_figures(g: &Gap) -> serde_json::Value {
    serde_json::json!({
        "fault_tick": (g.fault_tick * 10.0).round() / 10.0,
        "ticks_fault_to_failsafe": (g.to_failsafe() * 10.0).round() / 10.0,
        "failsafe_ticks": g.last_failsafe - g.first_failsafe + 1,
        "repair_to_control_s": (g.repair_to_control_s() * 100.0).round() / 100.0,
        "realtime_records_in_bag": g.records,
    })
}

/// Messages the publishers reported that the bag does not hold, per topic.
pub fn lost_messages(bag: &Bag) -> (u64, Vec<String>) {
    let counts = bag.topics();
    let reports = bag.decode(&topics::REPORT).unwrap();
    let mut lost = (0, Vec::new());
    for r in &reports {
        for (topic, reported) in r.entries() {
            let recorded = counts.get(topic).copied().unwrap_or(0) as u64;
            if recorded < reported {
                lost.0 += reported - recorded;
                lost.1.push(format!("{topic}: {recorded} of {reported}"));
            }
        }
    }
    lost
}

#[test]
fn drill_killed_controller_means_hover_then_its_restart_takes_over() {
    let Some(engine) = engine() else { return };
    let f = Flight::start(Project::new(engine, "kill"));
    f.wait_for_tick(40.0);
    let controller = f.p.container("controller");
    docker(&["kill", &controller]);
    let fault = f.tick_at(unix_now());
    f.wait_for_tick(fault + 20.0);
    let repair = f.tick_at(unix_now());
    docker(&["start", &controller]);
    assert_eq!(f.exit_code("plant"), 0, "the plant flies through the gap");
    assert_eq!(f.exit_code("logger"), 0, "the bag is complete");
    let (_, d) = f.realtime();
    let g = failsafe_gap(&f, &d, fault, repair);
    let drill = "controller killed, restarted 2 s later";
    let met = record(drill, gap_figures(&g), gap_bounds(0.0));
    assert_gap_bounds(&g, &d, 0.0);
    assert!(met, "the renderer finds the bounds met");
}

#[test]
fn drill_controller_cut_off_for_two_seconds() {
    let Some(engine) = engine() else { return };
    let f = Flight::start(Project::new(engine, "cut"));
    f.wait_for_tick(40.0);
    let (net, controller) = (f.p.network("ground"), f.p.container("controller"));
    docker(&["network", "disconnect", &net, &controller]);
    let fault = f.tick_at(unix_now());
    f.wait_for_tick(fault + 20.0);
    let repair = f.tick_at(unix_now());
    docker(&["network", "connect", &net, &controller]);
    assert_eq!(f.exit_code("plant"), 0, "the plant flies through the cut");
    let logger = f.exit_code("logger");
    let (bag, d) = f.realtime();
    let g = failsafe_gap(&f, &d, fault, repair);
    let (lost, which) = lost_messages(&bag);
    let mut figures = gap_figures(&g);
    figures["messages_lost"] = lost.into();
    figures["logger_exit"] = logger.into();
    let drill = "controller cut off its network for 2 s";
    let met = record(drill, figures, gap_bounds(0.0));
    assert_gap_bounds(&g, &d, 0.0);
    assert!(met, "the renderer finds the bounds met");
    // Only what crosses the cut link can be lost: the controller's own topics.
    let controllers = [
        "/controller/command",
        "/controller/diagnostics",
        "/diag/timing",
    ];
    assert!(
        which
            .iter()
            .all(|w| controllers.iter().any(|c| w.starts_with(&format!("{c}:")))),
        "lost beyond the controller's topics: {which:?}"
    );
}

#[test]
fn drill_router_restarted_mid_flight() {
    let Some(engine) = engine() else { return };
    let f = Flight::start(Project::new(engine, "router"));
    let services = [
        "plant",
        "estimator",
        "reference",
        "shaper",
        "controller",
        "logger",
    ];
    let started: Vec<String> = services
        .iter()
        .map(|s| f.p.inspect(s, "{{.State.StartedAt}}"))
        .collect();
    f.wait_for_tick(40.0);
    let fault = f.tick_at(unix_now());
    docker(&["restart", "-t", "2", &f.p.container("router")]);
    let repair = f.tick_at(unix_now());
    // The fault is noted when the restart is issued; the router stops on SIGTERM up to a
    // tick later, and commands pass until then.
    let slack = 1.0;
    assert_eq!(f.exit_code("plant"), 0, "the flight goes on");
    let logger = f.exit_code("logger");
    for (s, at) in services.iter().zip(&started) {
        assert_eq!(
            &f.p.inspect(s, "{{.State.StartedAt}}"),
            at,
            "{s} was not restarted"
        );
    }
    let (bag, d) = f.realtime();
    let g = failsafe_gap(&f, &d, fault, repair);
    let (lost, which) = lost_messages(&bag);
    let mut figures = gap_figures(&g);
    figures["messages_lost"] = lost.into();
    figures["logger_exit"] = logger.into();
    figures["lost_per_topic"] = which.into();
    let met = record("router restarted", figures, no_loss_bounds(slack));
    assert_gap_bounds(&g, &d, slack);
    assert_eq!((lost, logger), (0, 0), "the logger recovered every message");
    assert!(met, "the renderer finds the bounds met");
}

#[test]
fn drill_killed_logger_leaves_a_bag_readable_up_to_its_last_flush() {
    let Some(engine) = engine() else { return };
    let f = Flight::start(Project::new(engine, "logger"));
    f.wait_for_tick(60.0);
    docker(&["kill", &f.p.container("logger")]);
    let kill_tick = f.tick_at(unix_now());
    assert_eq!(
        f.exit_code("plant"),
        0,
        "the flight goes on without its logger"
    );
    assert_eq!(f.exit_code("logger"), 137, "SIGKILL");
    let path = f.p.bag("compose");
    let bag = Bag::open(&path).expect("flatflow reads the cut bag");
    assert!(bag.truncated, "the bag was cut");
    let analyze = std::process::Command::new(env!("CARGO_BIN_EXE_flatflow"))
        .arg("analyze")
        .arg(&path)
        .output()
        .unwrap();
    assert!(
        analyze.status.success(),
        "flatflow analyze reads the cut bag"
    );
    // The pipeline publishes the same messages every tick (ten measurements, one clock, ...):
    // what it published up to the kill, estimated from the rate in the bag.
    let recorded = pipeline_messages(&bag);
    let per_tick = recorded as f64 / (last_stamp_s(&bag) / PERIOD_S + 1.0);
    let published = per_tick * (kill_tick + 1.0);
    let lost = (published - recorded as f64).max(0.0);
    let public = public_reader_count(&path);
    // The logger flushes every 2 s of log time (the bag writer's default): at most that many
    // ticks' messages are lost, and what was on its way (3 ticks).
    let flush_ticks = BagWriterOptions::default().flush_every_ns as f64 * 1e-9 / PERIOD_S;
    let bound = (flush_ticks + 3.0) * per_tick;
    let met = record(
        "logger killed (SIGKILL)",
        serde_json::json!({
            "kill_tick": (kill_tick * 10.0).round() / 10.0,
            "messages_recorded": recorded,
            "messages_in_bag": bag.messages.len(),
            "messages_lost_estimate": lost.round(),
            "public_reader_messages": public,
        }),
        // Rounded as the estimate is: the rounded estimate is within it when the estimate
        // is within the exact bound.
        serde_json::json!({"messages_lost_estimate": {"max": bound.round()}}),
    );
    assert!(
        lost <= bound,
        "lost {lost} messages, more than a flush interval ({flush_ticks} ticks)"
    );
    assert!(met, "the renderer finds the bound met");
    if let Some(n) = public {
        assert_eq!(
            n,
            bag.messages.len(),
            "the public reader reads what flatflow reads"
        );
    }
}

fn pipeline_messages(bag: &Bag) -> usize {
    let pipeline: Vec<&str> = topics::ALL.iter().map(|t| t.name).collect();
    bag.messages
        .iter()
        .filter(|m| pipeline.contains(&m.topic.as_str()))
        .count()
}

fn last_stamp_s(bag: &Bag) -> f64 {
    bag.messages
        .iter()
        .map(|m| m.log_time_ns)
        .max()
        .unwrap_or(0) as f64
        * 1e-9
}

/// Messages the reference Python MCAP library reads from a cut bag, chunk by chunk until the
/// cut (`mcap recover` behaviour); `None` (said loudly) without FLATFLOW_PYTHON, except
/// under CI=true.
fn public_reader_count(bag: &std::path::Path) -> Option<usize> {
    let Ok(python) = std::env::var("FLATFLOW_PYTHON") else {
        assert!(
            std::env::var("CI").as_deref() != Ok("true"),
            "CI=true needs FLATFLOW_PYTHON (scripts/test sets it)"
        );
        eprintln!("*** SKIPPED: public MCAP reader check (no FLATFLOW_PYTHON) ***");
        return None;
    };
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/oracles/mcap_count.py");
    let out = std::process::Command::new(python)
        .arg(script)
        .arg(bag)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    Some(String::from_utf8_lossy(&out.stdout).trim().parse().unwrap())
}
