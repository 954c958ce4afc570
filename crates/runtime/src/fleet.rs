//! A fleet: `N` vehicles flown at once, each its own pipeline (a `flatflow run` process with
//! its services, in a namespace of its own, so the pipelines share the transport but not a
//! topic), one bag per vehicle, and a summary: per vehicle the RMS, the failsafe ticks and the
//! latency percentiles of its `/plant/realtime`, and the worst of each over the fleet.
//!
//! The fleet drives the `flatflow` executable it is given rather than [`crate::launch`] in
//! this process: each vehicle is then a `flatflow run` of its own, with its own services,
//! stderr and exit status, as a vehicle flown alone.

use serde::Serialize;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

/// Why a fleet could not fly.
#[derive(Debug, thiserror::Error)]
pub enum FleetError {
    /// No vehicle asked for.
    #[error("a fleet needs at least one vehicle")]
    Empty,
    /// A run argument the fleet sets itself.
    #[error("{0} is set by the fleet per vehicle; leave it out of the run arguments")]
    Reserved(String),
    /// The output directory could not be made.
    #[error("cannot create {path}: {source}")]
    Create {
        /// The directory.
        path: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
    /// A vehicle's `flatflow run` did not start.
    #[error("vehicle {vehicle}: cannot start {exe}: {source}")]
    Spawn {
        /// Vehicle index, from 1.
        vehicle: usize,
        /// The executable.
        exe: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
    /// A vehicle's flight failed.
    #[error("vehicle {vehicle}: flatflow run failed ({status}): {stderr}")]
    Failed {
        /// Vehicle index, from 1.
        vehicle: usize,
        /// Its exit status.
        status: String,
        /// The end of what it printed on stderr.
        stderr: String,
    },
    /// A vehicle's summary was not the JSON `flatflow run --json` prints.
    #[error("vehicle {vehicle}: unreadable summary: {reason}")]
    Summary {
        /// Vehicle index, from 1.
        vehicle: usize,
        /// What was wrong.
        reason: String,
    },
}

/// What to fly.
#[derive(Debug, Clone)]
pub struct FleetOptions {
    /// The `flatflow` executable.
    pub exe: PathBuf,
    /// Vehicles, at least 1.
    pub vehicles: usize,
    /// Arguments of `flatflow run` for every vehicle (not `--bag`, `--report`, `--logs`,
    /// `--json`).
    pub run_args: Vec<String>,
    /// Where the bags go: `vehicle-<i>.mcap` (and `vehicle-<i>-report/`, and the services'
    /// stderr in `vehicle-<i>-logs/`).
    pub out_dir: PathBuf,
}

/// One vehicle's flight.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Vehicle {
    /// Index, from 1.
    pub index: usize,
    /// Its bag.
    pub bag: PathBuf,
    /// RMS tracking error at 7 Hz, m.
    pub rms_m: f64,
    /// Real time: ticks flown on the failsafe hover (0 in lock-step).
    pub failsafe_ticks: u64,
    /// Real time: p99 from the measurement to the command received, ms.
    pub to_plant_p99_ms: Option<f64>,
    /// Real time: p99 from the measurement to the command applied, ms.
    pub end_to_end_p99_ms: Option<f64>,
}

/// The fleet's flights and their worst figures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FleetReport {
    /// Per vehicle.
    pub vehicles: Vec<Vehicle>,
    /// Failsafe ticks over the fleet.
    pub failsafe_ticks: u64,
    /// Largest RMS, m.
    pub worst_rms_m: f64,
    /// Largest p99 measurement -> command received, ms.
    pub worst_to_plant_p99_ms: Option<f64>,
    /// Largest p99 measurement -> command applied, ms.
    pub worst_end_to_end_p99_ms: Option<f64>,
}

/// Arguments the fleet sets per vehicle.
const RESERVED: [&str; 5] = ["--bag", "--report", "--logs", "--json", STATUS_FLAG];

/// What every vehicle's `flatflow run` is given: in real time it then prints its live
/// status, as lines [`STATUS_PREFIX`] + JSON on stderr.
pub const STATUS_FLAG: &str = "--status-json";
/// How such a line starts.
pub const STATUS_PREFIX: &str = "status ";

/// The newest live status of each vehicle (index - 1), as its JSON; `None` before its first.
pub type LiveStatus = [Option<serde_json::Value>];

/// Flies the fleet: starts every vehicle's `flatflow run` at once, waits for all, reads
/// their summaries.
pub fn fly(o: &FleetOptions) -> Result<FleetReport, FleetError> {
    fly_watched(o, |_| {})
}

/// [`fly`], calling `status` with the vehicles' live status twice a second while they fly
/// (real-time flights report one; lock-step ones do not).
pub fn fly_watched(
    o: &FleetOptions,
    mut status: impl FnMut(&LiveStatus),
) -> Result<FleetReport, FleetError> {
    if o.vehicles == 0 {
        return Err(FleetError::Empty);
    }
    if let Some(a) = o
        .run_args
        .iter()
        .find(|a| RESERVED.contains(&a.split('=').next().unwrap_or("")))
    {
        return Err(FleetError::Reserved(a.clone()));
    }
    std::fs::create_dir_all(&o.out_dir).map_err(|source| FleetError::Create {
        path: o.out_dir.clone(),
        source,
    })?;
    let live = Arc::new(Mutex::new(vec![None; o.vehicles]));
    let mut children: Vec<Running> = (1..=o.vehicles)
        .map(|i| start(o, i, &live))
        .collect::<Result<_, FleetError>>()?;
    while children
        .iter_mut()
        .any(|r| matches!(r.child.try_wait(), Ok(None)))
    {
        std::thread::sleep(Duration::from_millis(500));
        status(&live.lock().unwrap_or_else(|e| e.into_inner()));
    }
    let vehicles = children
        .into_iter()
        .map(|r| finish(r, &o.out_dir))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(report(vehicles))
}

/// A vehicle's `flatflow run` and the thread reading its stderr.
struct Running {
    index: usize,
    child: Child,
    /// Returns the end of its stderr (status lines aside).
    stderr: JoinHandle<Vec<String>>,
}

fn bag_of(dir: &Path, i: usize) -> PathBuf {
    dir.join(format!("vehicle-{i}.mcap"))
}

fn start(
    o: &FleetOptions,
    i: usize,
    live: &Arc<Mutex<Vec<Option<serde_json::Value>>>>,
) -> Result<Running, FleetError> {
    let bag = bag_of(&o.out_dir, i);
    let mut child = Command::new(&o.exe)
        .arg("run")
        .args(&o.run_args)
        .arg("--bag")
        .arg(&bag)
        .arg("--report")
        .arg(o.out_dir.join(format!("vehicle-{i}-report")))
        .args(logs_args(&o.run_args, &o.out_dir, i))
        .arg("--json")
        .arg(STATUS_FLAG)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|source| FleetError::Spawn {
            vehicle: i,
            exe: o.exe.clone(),
            source,
        })?;
    let stderr = child.stderr.take().expect("stderr is piped");
    let live = live.clone();
    let stderr = std::thread::spawn(move || read_stderr(stderr, &live, i - 1));
    Ok(Running {
        index: i,
        child,
        stderr,
    })
}

/// Lines of a failed vehicle's stderr quoted in its error: the launcher's account of up to
/// two stuck services (a header, then per service its name and its last 8 lines), or more
/// of whatever else it said last.
const TAIL_LINES: usize = 24;

/// `--logs DIR/vehicle-<i>-logs` for a vehicle whose services are processes; none for
/// `--transport inproc` (threads of one process, which `flatflow run` refuses `--logs` for).
fn logs_args(run_args: &[String], dir: &Path, i: usize) -> Vec<std::ffi::OsString> {
    let inproc = run_args
        .windows(2)
        .any(|w| w[0] == "--transport" && w[1] == "inproc")
        || run_args.iter().any(|a| a == "--transport=inproc");
    match inproc {
        true => Vec::new(),
        false => vec![
            "--logs".into(),
            dir.join(format!("vehicle-{i}-logs")).into_os_string(),
        ],
    }
}

/// Keeps a vehicle's newest status line in `live[slot]`; returns the last [`TAIL_LINES`]
/// other lines.
fn read_stderr(
    stderr: impl std::io::Read,
    live: &Mutex<Vec<Option<serde_json::Value>>>,
    slot: usize,
) -> Vec<String> {
    let mut tail = std::collections::VecDeque::new();
    let mut reader = BufReader::new(stderr);
    let mut bytes = Vec::new();
    // Lossily: a line that is not UTF-8 must not stop the reading (the child would then
    // die of a closed pipe).
    while reader.read_until(b'\n', &mut bytes).is_ok_and(|n| n > 0) {
        let line = String::from_utf8_lossy(&bytes)
            .trim_end_matches('\n')
            .to_owned();
        bytes.clear();
        let status = line.strip_prefix(STATUS_PREFIX);
        match status.and_then(|json| serde_json::from_str(json).ok()) {
            Some(v) => live.lock().unwrap_or_else(|e| e.into_inner())[slot] = Some(v),
            None => {
                tail.push_back(line);
                if tail.len() > TAIL_LINES {
                    tail.pop_front();
                }
            }
        }
    }
    tail.into()
}

fn finish(r: Running, out_dir: &Path) -> Result<Vehicle, FleetError> {
    let i = r.index;
    let out = r.child.wait_with_output().map_err(|e| FleetError::Failed {
        vehicle: i,
        status: "not waited for".into(),
        stderr: e.to_string(),
    })?;
    let tail = r.stderr.join().unwrap_or_default();
    if !out.status.success() {
        return Err(FleetError::Failed {
            vehicle: i,
            status: out.status.to_string(),
            stderr: tail.join("\n"),
        });
    }
    vehicle(i, &bag_of(out_dir, i), &out.stdout)
}

/// A vehicle from its `flatflow run --json` summary.
fn vehicle(index: usize, bag: &Path, json: &[u8]) -> Result<Vehicle, FleetError> {
    let bad = |reason: String| FleetError::Summary {
        vehicle: index,
        reason,
    };
    let v: serde_json::Value = serde_json::from_slice(json).map_err(|e| bad(e.to_string()))?;
    let m = &v["metrics"];
    let rms_m = m["rms_7hz"]
        .as_f64()
        .ok_or_else(|| bad("no metrics.rms_7hz".into()))?;
    let rt = &m["realtime"];
    let hop_p99 =
        |name: &str| rt["hops"].as_array()?.iter().find(|h| h[0] == name)?[1]["p99_ms"].as_f64();
    Ok(Vehicle {
        index,
        bag: bag.to_owned(),
        rms_m,
        failsafe_ticks: rt["failsafe_ticks"].as_u64().unwrap_or(0),
        to_plant_p99_ms: hop_p99("to the plant"),
        end_to_end_p99_ms: hop_p99("end to end"),
    })
}

/// The report of a fleet flown elsewhere (a swarm's replicas), from its bags in order: what
/// each vehicle's `flatflow run --json` would have said, read back from what it recorded.
pub fn report_of_bags(bags: &[PathBuf]) -> Result<FleetReport, FleetError> {
    if bags.is_empty() {
        return Err(FleetError::Empty);
    }
    let opts = flatflow_analysis::AnalyzeOptions::default();
    let one = |(i, bag): (usize, &PathBuf)| {
        let run = flatflow_analysis::analyze_bag(bag, &opts).map_err(|e| FleetError::Summary {
            vehicle: i + 1,
            reason: format!("{}: {e}", bag.display()),
        })?;
        let summary = serde_json::json!({ "metrics": run.metrics }).to_string();
        vehicle(i + 1, bag, summary.as_bytes())
    };
    let vehicles = bags.iter().enumerate().map(one).collect::<Result<_, _>>()?;
    Ok(report(vehicles))
}

fn report(vehicles: Vec<Vehicle>) -> FleetReport {
    let worst = |f: fn(&Vehicle) -> Option<f64>| vehicles.iter().filter_map(f).reduce(f64::max);
    FleetReport {
        failsafe_ticks: vehicles.iter().map(|v| v.failsafe_ticks).sum(),
        worst_rms_m: worst(|v| Some(v.rms_m)).unwrap_or(0.0),
        worst_to_plant_p99_ms: worst(|v| v.to_plant_p99_ms),
        worst_end_to_end_p99_ms: worst(|v| v.end_to_end_p99_ms),
        vehicles,
    }
}

/// Per vehicle: tick, failsafe ticks, latency p99 so far (from its `run --status-json`),
/// on one line.
pub fn status_line(live: &LiveStatus) -> String {
    let one = |(i, s): (usize, &Option<serde_json::Value>)| match s {
        None => format!("#{} -", i + 1),
        Some(s) => {
            let p99 = s["latency_p99_ms"]
                .as_f64()
                .map_or("-".into(), |v| format!("{v:.2}"));
            format!(
                "#{} tick {} failsafe {} p99 {p99} ms",
                i + 1,
                s["tick"],
                s["failsafe_ticks"]
            )
        }
    };
    live.iter()
        .enumerate()
        .map(one)
        .collect::<Vec<_>>()
        .join(" | ")
}

/// The fleet's live status on stderr as it flies: one updated line on a terminal, a line
/// every [`flatflow_liveview::QUIET_EVERY`] updates elsewhere; nothing if `quiet`.
#[derive(Debug)]
pub struct StatusPrinter {
    tty: bool,
    quiet: bool,
    calls: u64,
}

impl StatusPrinter {
    /// A printer for this process's stderr.
    pub fn new(quiet: bool) -> Self {
        Self {
            tty: std::io::IsTerminal::is_terminal(&std::io::stderr()),
            quiet,
            calls: 0,
        }
    }

    /// The line to print for this update, if any (once a vehicle has said something).
    pub fn line(&mut self, live: &LiveStatus) -> Option<String> {
        self.calls += 1;
        let due = self.tty || self.calls.is_multiple_of(flatflow_liveview::QUIET_EVERY);
        (!self.quiet && due && live.iter().any(Option::is_some)).then(|| status_line(live))
    }

    /// Prints this update's line, if any.
    pub fn show(&mut self, live: &LiveStatus) {
        match (self.line(live), self.tty) {
            (Some(line), true) => eprint!("\r\x1b[K{line}"),
            (Some(line), false) => eprintln!("{line}"),
            (None, _) => {}
        }
    }

    /// Ends the updated line on a terminal.
    pub fn end(&self) {
        if self.tty && !self.quiet {
            eprintln!();
        }
    }
}

impl FleetReport {
    /// The report as a table: a header, a row per vehicle and the fleet's worst figures.
    pub fn table(&self) -> Vec<String> {
        let ms = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.3}"));
        let mut lines = vec![format!(
            "{:<8} {:>10} {:>10} {:>18} {:>18}  bag",
            "vehicle", "rms (m)", "failsafe", "to plant p99 (ms)", "applied p99 (ms)"
        )];
        lines.extend(self.vehicles.iter().map(|v| {
            format!(
                "{:<8} {:>10.4} {:>10} {:>18} {:>18}  {}",
                v.index,
                v.rms_m,
                v.failsafe_ticks,
                ms(v.to_plant_p99_ms),
                ms(v.end_to_end_p99_ms),
                v.bag.display()
            )
        }));
        lines.push(format!(
            "fleet of {}: {} failsafe ticks, worst RMS {:.4} m, worst p99 to the plant {} ms, applied {} ms",
            self.vehicles.len(),
            self.failsafe_ticks,
            self.worst_rms_m,
            ms(self.worst_to_plant_p99_ms),
            ms(self.worst_end_to_end_p99_ms)
        ));
        lines
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn off_a_terminal_the_status_is_a_line_every_few_updates_once_a_vehicle_speaks() {
        let mut p = StatusPrinter {
            tty: false,
            quiet: false,
            calls: 0,
        };
        let silent = [None, None];
        let live = [
            Some(serde_json::json!({ "tick": 5, "failsafe_ticks": 0 })),
            None,
        ];
        let every = flatflow_liveview::QUIET_EVERY as usize;
        let lines: Vec<Option<String>> = (0..2 * every).map(|_| p.line(&live)).collect();
        let printed: Vec<usize> = (0..lines.len()).filter(|&i| lines[i].is_some()).collect();
        assert_eq!(printed, [every - 1, 2 * every - 1]);
        assert_eq!(
            lines[every - 1].as_deref(),
            Some("#1 tick 5 failsafe 0 p99 - ms | #2 -")
        );
        p.calls = 0;
        assert!((0..every).all(|_| p.line(&silent).is_none()));
        let mut quiet = StatusPrinter {
            tty: true,
            quiet: true,
            calls: 0,
        };
        assert_eq!(quiet.line(&live), None);
    }

    const SUMMARY: &str = r#"{"metrics": {"rms_7hz": 0.17, "realtime": {"failsafe_ticks": 2,
        "hops": [["to the plant", {"p50_ms": 0.3, "p99_ms": 1.2, "max_ms": 1.6}],
                 ["end to end", {"p50_ms": 2.5, "p99_ms": 2.6, "max_ms": 2.7}]]}}}"#;

    #[test]
    fn summaries_are_read_and_the_worst_vehicle_found() {
        let a = vehicle(1, Path::new("a.mcap"), SUMMARY.as_bytes()).unwrap();
        assert_eq!(
            (a.failsafe_ticks, a.to_plant_p99_ms, a.end_to_end_p99_ms),
            (2, Some(1.2), Some(2.6))
        );
        let lockstep =
            vehicle(2, Path::new("b.mcap"), br#"{"metrics": {"rms_7hz": 0.2}}"#).unwrap();
        assert_eq!(
            (lockstep.failsafe_ticks, lockstep.to_plant_p99_ms),
            (0, None)
        );
        let r = report(vec![a, lockstep]);
        assert_eq!(
            (r.failsafe_ticks, r.worst_rms_m, r.worst_to_plant_p99_ms),
            (2, 0.2, Some(1.2))
        );
        assert!(matches!(
            vehicle(3, Path::new("c"), b"not json"),
            Err(FleetError::Summary { vehicle: 3, .. })
        ));
    }

    #[test]
    fn status_lines_are_kept_and_the_rest_is_the_tail() {
        let live = Mutex::new(vec![None, None]);
        let text = b"warning a\nstatus {\"tick\": 3}\nb\xff\nstatus {\"tick\": 4}\nstatus not json";
        let tail = read_stderr(&text[..], &live, 1);
        assert_eq!(tail, ["warning a", "b\u{fffd}", "status not json"]);
        let live = live.into_inner().unwrap();
        assert_eq!(live[0], None);
        assert_eq!(live[1].as_ref().unwrap()["tick"], 4);
        let long: String = (0..40).map(|n| format!("line {n}\n")).collect();
        let tail = read_stderr(long.as_bytes(), &Mutex::new(vec![None]), 0);
        assert_eq!(tail.len(), TAIL_LINES);
        assert_eq!(tail.last().map(String::as_str), Some("line 39"));
    }

    #[test]
    fn services_logs_are_kept_unless_they_are_threads_of_one_process() {
        let args = |a: &[&str]| a.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        let logs = logs_args(&args(&["--transport", "zenoh"]), Path::new("d"), 2);
        let logs: Vec<_> = logs.iter().map(|a| a.to_string_lossy()).collect();
        assert_eq!(logs, ["--logs", "d/vehicle-2-logs"]);
        assert_eq!(logs_args(&args(&[]), Path::new("d"), 1).len(), 2);
        for inproc in [&["--transport", "inproc"][..], &["--transport=inproc"]] {
            assert!(logs_args(&args(inproc), Path::new("d"), 1).is_empty());
        }
    }

    #[test]
    fn bad_options_are_errors_before_anything_runs() {
        let dir = tempfile::tempdir().unwrap();
        let o = |vehicles, run_args: &[&str]| FleetOptions {
            exe: PathBuf::from("/nonexistent/flatflow"),
            vehicles,
            run_args: run_args.iter().map(|s| s.to_string()).collect(),
            out_dir: dir.path().to_owned(),
        };
        assert!(matches!(fly(&o(0, &[])), Err(FleetError::Empty)));
        assert!(matches!(
            fly(&o(2, &["--bag=x.mcap"])),
            Err(FleetError::Reserved(_))
        ));
        assert!(matches!(
            fly(&o(2, &["--logs", "x"])),
            Err(FleetError::Reserved(_))
        ));
        assert!(matches!(
            fly(&o(1, &[])),
            Err(FleetError::Spawn { vehicle: 1, .. })
        ));
    }
}
