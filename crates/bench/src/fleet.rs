//! Real-time vehicles per host: fleets of N = MIN..MAX vehicles flown at once by `flatflow
//! fleet N -- --realtime --transport T --trajectory 1 --constrained` (FMPC-c at 10 Hz, each
//! vehicle six processes of its own in a namespace of its own), transports interleaved case
//! by case, each case flown `--repeat` times. A fleet that fails is a row, not an abort: its
//! first error lines are kept, and its directory (bags, every service's stderr) under
//! `--keep`. Per case: the fleet's failsafe ticks, its worst vehicle's p99 to the plant and to
//! the applied command, its worst RMS, and the CPU time the hypervisor stole meanwhile;
//! judged by the real-time targets of [`crate::judge`] with no failsafe tick.

use crate::judge::{met, ms, target_ms, within_target};
use crate::machine::stolen_cpu_s;
use crate::output::{group, point_chart, CommandLine};
use crate::run::{capture, flatflow, RunArgs};
use crate::{BenchError, Context, Outcome, Result};
use flatflow_analysis::table::{escape_cell, Align, Table};
use flatflow_analysis::PointChart;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Logging of a kept run's services: the logger says why it ended.
const KEEP_LOG: &str = "warn,flatflow_logger=info,flatflow=info";

/// Characters of a failed run's reason the table shows.
const REASON_CHARS: usize = 300;

/// The transports flown unless told otherwise.
const TRANSPORTS: &str = "iceoryx2,zenoh";

/// `flatflow bench fleet`.
#[derive(Debug, Clone, clap::Args)]
pub struct Options {
    /// Smallest fleet: fleets of MIN..MAX vehicles (MIN = MAX: one size, flown --repeat times).
    #[arg(long, default_value_t = 1)]
    pub min: usize,
    /// Largest fleet; --quick: fleets of 1 and 2, each over the next transport.
    #[arg(long, default_value_t = 4)]
    pub max: usize,
    /// Flights of each case (failed ones counted, with their first error line); --quick: 1.
    #[arg(long, default_value_t = 1)]
    pub repeat: usize,
    /// Transports, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = TRANSPORTS,
          value_parser = ["inproc", "iceoryx2", "zenoh"])]
    pub transports: Vec<String>,
    /// Keep each failed run's directory (bags, fleet.err, every service's stderr) under DIR
    /// as TRANSPORT-N-RUN (and log the logger's reasons there); successful runs are removed.
    #[arg(long, value_name = "DIR")]
    pub keep: Option<PathBuf>,
    /// Every vehicle's `flatflow run` options.
    #[command(flatten)]
    pub vehicle: RunArgs,
}

/// One flight of a fleet.
#[derive(Debug, Clone, PartialEq, Serialize)]
struct Flight {
    /// The fleet's report, if it flew.
    report: Option<Report>,
    /// Why it failed: the first lines of its stderr that say "error".
    error: Option<String>,
    /// Where its directory was kept, if it failed and --keep was given.
    kept: Option<PathBuf>,
    /// Wall seconds of the whole fleet.
    wall_s: f64,
    /// CPU seconds the hypervisor stole while it flew.
    stolen_cpu_s: f64,
}

/// What `flatflow fleet --json` says (`flatflow_runtime::fleet::FleetReport`), as read here.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Report {
    failsafe_ticks: u64,
    worst_rms_m: f64,
    worst_to_plant_p99_ms: Option<f64>,
    worst_end_to_end_p99_ms: Option<f64>,
    vehicles: Vec<serde_json::Value>,
}

/// A fleet size over a transport, and its flights.
#[derive(Debug, Clone, Serialize)]
struct Case {
    vehicles: usize,
    transport: String,
    flights: Vec<Flight>,
}

/// A case's flights taken together: failures counted, the worst figures of the runs flown.
#[derive(Debug, Clone, PartialEq, Serialize)]
struct Summary {
    ok: usize,
    failed: usize,
    failsafe_ticks: u64,
    to_plant_p99_ms: Option<f64>,
    applied_p99_ms: Option<f64>,
    worst_rms_m: Option<f64>,
    stolen_cpu_s: f64,
    errors: Vec<String>,
}

/// Flies every case and tabulates it.
pub fn run(ctx: &mut Context<'_>, o: &Options) -> Result<Outcome> {
    check(o)?;
    let repeat = if ctx.quick { 1 } else { o.repeat };
    let mut cases: Vec<Case> = plan(o.min..=o.max, &o.transports, ctx.quick)
        .into_iter()
        .map(|(vehicles, transport)| Case {
            vehicles,
            transport,
            flights: Vec::new(),
        })
        .collect();
    ctx.progress.start(repeat * cases.len());
    for k in 1..=repeat {
        for case in cases.iter_mut() {
            let what = format!(
                "{} vehicles over {}, run {k}",
                case.vehicles, case.transport
            );
            ctx.progress.flying(&what);
            let flight = fly(ctx, o, case, k)?;
            case.flights.push(flight);
            ctx.progress.flown();
        }
    }
    ctx.progress.finish();
    Ok(outcome(o, ctx.quick, repeat, &cases))
}

fn check(o: &Options) -> Result<()> {
    match o.min == 0 || o.repeat == 0 || o.min > o.max || o.transports.is_empty() {
        true => Err(BenchError::Options(
            "--min and --repeat must be at least 1, --max at least --min, and --transports \
             name one"
                .into(),
        )),
        false => Ok(()),
    }
}

/// The cases, in the order flown: every N of `sizes` over every transport, transports
/// interleaved; quick: N = 1 and 2, each over the next transport.
fn plan(
    sizes: std::ops::RangeInclusive<usize>,
    transports: &[String],
    quick: bool,
) -> Vec<(usize, String)> {
    match quick {
        true => (1..=2)
            .map(|n| (n, transports[(n - 1) % transports.len()].clone()))
            .collect(),
        false => sizes
            .flat_map(|n| transports.iter().map(move |t| (n, t.clone())))
            .collect(),
    }
}

/// One flight of the case's fleet; its directory removed unless it failed under --keep.
fn fly(ctx: &Context<'_>, o: &Options, case: &Case, k: usize) -> Result<Flight> {
    let name = format!("{}-{}-{k}", case.transport, case.vehicles);
    let dir = o.keep.as_deref().unwrap_or(&ctx.scratch).join(name);
    remove_dir(&dir)?;
    std::fs::create_dir_all(&dir).map_err(|e| BenchError::io(dir.display().to_string(), e))?;
    let mut cmd = fleet_command(&ctx.exe, o, case, &dir);
    if o.keep.is_some() && std::env::var_os("RUST_LOG").is_none() {
        cmd.env("RUST_LOG", KEEP_LOG);
    }
    let (stolen, start) = (stolen_cpu_s(), Instant::now());
    let out = capture(&mut cmd, "`flatflow fleet`")?;
    let (wall_s, stolen_cpu_s) = (start.elapsed().as_secs_f64(), stolen_cpu_s() - stolen);
    let stderr = String::from_utf8_lossy(&out.stderr);
    let parsed = match out.status.success() {
        true => serde_json::from_slice::<Report>(&out.stdout)
            .map_err(|e| format!("unreadable report: {e}"))
            .and_then(|r| complete(r, case.vehicles)),
        false => Err(reason(&stderr, &out.status.to_string())),
    };
    let kept = match (&parsed, &o.keep) {
        (Err(_), Some(_)) => {
            let err = dir.join("fleet.err");
            std::fs::write(&err, stderr.as_bytes())
                .map_err(|e| BenchError::io(err.display().to_string(), e))?;
            Some(dir)
        }
        _ => remove_dir(&dir).map(|()| None)?,
    };
    let (report, error) = match parsed {
        Ok(r) => (Some(r), None),
        Err(e) => (None, Some(e)),
    };
    Ok(Flight {
        report,
        error,
        kept,
        wall_s,
        stolen_cpu_s,
    })
}

/// Removes `dir` and what it holds, if it is there.
fn remove_dir(dir: &Path) -> Result<()> {
    match std::fs::remove_dir_all(dir) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            Err(BenchError::io(dir.display().to_string(), e))
        }
        _ => Ok(()),
    }
}

fn fleet_command(exe: &Path, o: &Options, case: &Case, dir: &Path) -> std::process::Command {
    let n = case.vehicles.to_string();
    let mut cmd = flatflow(exe, ["fleet", &n, "--json", "--out"]);
    cmd.arg(dir.join("fleet"))
        .arg("--")
        .args(["--realtime", "--transport", &case.transport])
        .args(["--trajectory", "1", "--constrained"]);
    o.vehicle.apply(&mut cmd);
    cmd
}

/// The report, if it has a vehicle for each one flown.
fn complete(r: Report, vehicles: usize) -> Result<Report, String> {
    match r.vehicles.len() == vehicles {
        true => Ok(r),
        false => Err(format!(
            "the report has {} vehicles of {vehicles}",
            r.vehicles.len()
        )),
    }
}

/// Why a run failed: the first two lines of its stderr that say "error", else its last
/// line, else its exit status; at most [`REASON_CHARS`] characters.
fn reason(stderr: &str, status: &str) -> String {
    let lines: Vec<&str> = stderr
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect();
    let errors: Vec<&str> = lines
        .iter()
        .copied()
        .filter(|l| l.to_lowercase().contains("error"))
        .take(2)
        .collect();
    let why = match (errors.is_empty(), lines.last()) {
        (false, _) => errors.join(" / "),
        (true, Some(last)) => last.to_string(),
        (true, None) => format!("{status}, nothing on stderr"),
    };
    why.chars().take(REASON_CHARS).collect()
}

fn summary(flights: &[Flight]) -> Summary {
    let reports: Vec<&Report> = flights.iter().filter_map(|f| f.report.as_ref()).collect();
    let worst =
        |f: fn(&Report) -> Option<f64>| reports.iter().filter_map(|r| f(r)).reduce(f64::max);
    let mut errors: Vec<String> = Vec::new();
    for e in flights.iter().filter_map(|f| f.error.as_ref()) {
        if !errors.contains(e) {
            errors.push(e.clone());
        }
    }
    Summary {
        ok: reports.len(),
        failed: flights.len() - reports.len(),
        failsafe_ticks: reports.iter().map(|r| r.failsafe_ticks).sum(),
        to_plant_p99_ms: worst(|r| r.worst_to_plant_p99_ms),
        applied_p99_ms: worst(|r| r.worst_end_to_end_p99_ms),
        worst_rms_m: worst(|r| Some(r.worst_rms_m)),
        stolen_cpu_s: flights.iter().map(|f| f.stolen_cpu_s).sum(),
        errors,
    }
}

/// Every run flown, no failsafe tick, the worst p99 to the plant within the transport's
/// target; `None` for a transport without one.
fn meets(transport: &str, s: &Summary) -> Option<bool> {
    let p99 = within_target(transport, s.to_plant_p99_ms)?;
    Some(p99 && s.failed == 0 && s.ok > 0 && s.failsafe_ticks == 0)
}

/// What a case measured against the target: its worst p99, its failsafe ticks and failures.
fn measured(s: &Summary) -> String {
    let p99 = s.to_plant_p99_ms.map(|p| format!("{p:.3} ms"));
    let mut what = vec![p99.unwrap_or_else(|| "no p99".into())];
    if s.failsafe_ticks > 0 {
        what.push(format!("{} failsafe ticks", s.failsafe_ticks));
    }
    if s.failed > 0 {
        what.push(format!("{} of {} runs failed", s.failed, s.failed + s.ok));
    }
    what.join(", ")
}

/// One transport's part of the verdict: the fleet sizes that met the target and those that
/// missed it, each with what it measured.
fn verdict_of(transport: &str, cases: &[(usize, &Summary)]) -> String {
    let Some(target) = target_ms(transport) else {
        return format!("{transport}: no target");
    };
    let (hits, misses): (Vec<_>, Vec<_>) =
        (cases.iter()).partition(|(_, s)| meets(transport, s) == Some(true));
    let list = |c: &[&(usize, &Summary)]| -> String {
        let each: Vec<String> = (c.iter())
            .map(|(n, s)| format!("{n} ({})", measured(s)))
            .collect();
        each.join(", ")
    };
    let mut parts = Vec::new();
    if !hits.is_empty() {
        parts.push(format!("{} at N = {}", met(true), list(&hits)));
    }
    if !misses.is_empty() {
        parts.push(format!("{} at N = {}", met(false), list(&misses)));
    }
    format!("{transport} under {target} ms: {}", parts.join("; "))
}

fn outcome(o: &Options, quick: bool, repeat: usize, cases: &[Case]) -> Outcome {
    let summaries: Vec<Summary> = cases.iter().map(|c| summary(&c.flights)).collect();
    let verdicts: Vec<String> = (o.transports.iter())
        .map(|t| {
            let of_t: Vec<(usize, &Summary)> = (cases.iter().zip(&summaries))
                .filter(|(c, _)| c.transport == *t)
                .map(|(c, s)| (c.vehicles, s))
                .collect();
            verdict_of(t, &of_t)
        })
        .collect();
    let figures: Vec<serde_json::Value> = (cases.iter().zip(&summaries))
        .map(|(c, s)| serde_json::json!({ "case": c, "summary": s }))
        .collect();
    Outcome {
        command: command_line(o, quick, repeat),
        figures: serde_json::json!({
            "min": o.min,
            "max": o.max,
            "repeat": repeat,
            "transports": o.transports,
            "vehicle": o.vehicle,
            "cases": figures,
        }),
        table: table(cases, &summaries),
        verdict: format!(
            "the worst vehicle's p99 to the plant under the target with no failsafe tick and \
             every run flown, per fleet size: {}.",
            verdicts.join("; ")
        ),
        chart: chart(o, cases),
    }
}

fn table(cases: &[Case], summaries: &[Summary]) -> String {
    let mut table = Table::new([
        ("N", Align::Right),
        ("transport", Align::Left),
        ("runs ok / failed", Align::Right),
        ("failsafe ticks", Align::Right),
        ("worst p99 to the plant, ms", Align::Right),
        ("worst p99 applied, ms", Align::Right),
        ("worst RMS, m", Align::Right),
        ("stolen CPU-s", Align::Right),
        ("failures", Align::Left),
    ]);
    for (c, s) in cases.iter().zip(summaries) {
        let failures = match s.errors.is_empty() {
            true => "-".into(),
            false => escape_cell(&s.errors.join("; ")),
        };
        table.row([
            c.vehicles.to_string(),
            c.transport.clone(),
            format!("{} / {}", s.ok, s.failed),
            s.failsafe_ticks.to_string(),
            ms(s.to_plant_p99_ms),
            ms(s.applied_p99_ms),
            s.worst_rms_m.map_or("-".into(), |v| format!("{v:.4}")),
            format!("{:.2}", s.stolen_cpu_s),
            failures,
        ]);
    }
    table.finish()
}

/// Worst p99 to the plant of every flight flown, per (transport, N); none if nothing flew.
fn chart(o: &Options, cases: &[Case]) -> Option<PointChart> {
    let colour = |t: &str| o.transports.iter().position(|x| x == t).unwrap_or(0);
    let mut sorted: Vec<&Case> = cases.iter().collect();
    sorted.sort_by_key(|c| (colour(&c.transport), c.vehicles));
    let groups = (sorted.iter())
        .map(|c| {
            let label = format!("{} N={}", c.transport, c.vehicles);
            let values = (c.flights.iter())
                .filter_map(|f| f.report.as_ref()?.worst_to_plant_p99_ms)
                .collect();
            group(label, colour(&c.transport), values)
        })
        .collect();
    let legend: Vec<&str> = o.transports.iter().map(String::as_str).collect();
    let title = "Worst vehicle's p99, measurement to command at the plant, per fleet";
    point_chart(title, "p99 [ms]", groups, &legend)
}

/// The command; quick fleets (N = 1 and 2, one run) are `--quick`'s own.
fn command_line(o: &Options, quick: bool, repeat: usize) -> String {
    let line = match quick {
        true => CommandLine::new("fleet").flag("--quick"),
        false => CommandLine::new("fleet")
            .opt("--min", (o.min != 1).then_some(o.min))
            .arg("--max", o.max)
            .arg("--repeat", repeat),
    };
    let transports = o.transports.join(",");
    line.opt(
        "--transports",
        (transports != TRANSPORTS).then_some(transports),
    )
    .opt("--keep", o.keep.as_ref().map(|k| k.display()))
    .run_args(&o.vehicle)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn summary_of(ok: usize, failed: usize, failsafe: u64, p99: Option<f64>) -> Summary {
        Summary {
            ok,
            failed,
            failsafe_ticks: failsafe,
            to_plant_p99_ms: p99,
            applied_p99_ms: p99,
            worst_rms_m: Some(0.17),
            stolen_cpu_s: 0.0,
            errors: Vec::new(),
        }
    }

    #[test]
    fn the_cases_interleave_transports_and_quick_flies_two() {
        let t = vec!["iceoryx2".to_string(), "zenoh".to_string()];
        let full = plan(1..=2, &t, false);
        let names: Vec<(usize, &str)> = full.iter().map(|(n, t)| (*n, t.as_str())).collect();
        assert_eq!(
            names,
            [(1, "iceoryx2"), (1, "zenoh"), (2, "iceoryx2"), (2, "zenoh")]
        );
        assert_eq!(plan(12..=12, &t[1..], false), [(12, "zenoh".to_string())]);
        assert_eq!(
            plan(1..=8, &t, true),
            [(1, "iceoryx2".to_string()), (2, "zenoh".to_string())]
        );
        assert_eq!(plan(1..=8, &t[1..], true)[1], (2, "zenoh".to_string()));
    }

    #[test]
    fn each_fleet_size_is_judged_by_its_worst_vehicle_failsafe_and_failures() {
        let (a, b, c, d) = (
            summary_of(1, 0, 0, Some(0.4)),
            summary_of(1, 0, 0, Some(0.45)),
            summary_of(1, 0, 3, Some(0.3)),
            summary_of(1, 1, 0, Some(0.2)),
        );
        let cases = [(1, &a), (2, &b), (3, &c), (4, &d)];
        assert_eq!(
            verdict_of("iceoryx2", &cases),
            "iceoryx2 under 0.5 ms: **met** at N = 1 (0.400 ms), 2 (0.450 ms); **missed** at N \
             = 3 (0.300 ms, 3 failsafe ticks), 4 (0.200 ms, 1 of 2 runs failed)"
        );
        let slow = summary_of(1, 0, 0, Some(1.6));
        assert_eq!(
            verdict_of("zenoh", &[(1, &slow)]),
            "zenoh under 1.5 ms: **missed** at N = 1 (1.600 ms)"
        );
        let none = summary_of(0, 1, 0, None);
        assert_eq!(
            verdict_of("zenoh", &[(1, &none)]),
            "zenoh under 1.5 ms: **missed** at N = 1 (no p99, 1 of 1 runs failed)"
        );
        assert_eq!(verdict_of("inproc", &[(1, &a)]), "inproc: no target");
    }

    fn flight(report: Option<Report>, error: Option<&str>) -> Flight {
        Flight {
            report,
            error: error.map(str::to_owned),
            kept: None,
            wall_s: 20.0,
            stolen_cpu_s: 0.25,
        }
    }

    fn report(failsafe: u64, p99: f64, rms: f64) -> Report {
        Report {
            failsafe_ticks: failsafe,
            worst_rms_m: rms,
            worst_to_plant_p99_ms: Some(p99),
            worst_end_to_end_p99_ms: Some(p99 + 0.1),
            vehicles: vec![serde_json::Value::Null],
        }
    }

    #[test]
    fn a_case_counts_its_failures_and_keeps_the_worst_of_its_runs() {
        let flights = [
            flight(Some(report(1, 0.7, 0.16)), None),
            flight(None, Some("vehicle 2: flatflow run failed")),
            flight(Some(report(2, 0.5, 0.17)), None),
            flight(None, Some("vehicle 2: flatflow run failed")),
        ];
        let s = summary(&flights);
        assert_eq!((s.ok, s.failed, s.failsafe_ticks), (2, 2, 3));
        assert_eq!((s.to_plant_p99_ms, s.worst_rms_m), (Some(0.7), Some(0.17)));
        assert!((s.applied_p99_ms.unwrap() - 0.8).abs() < 1e-12);
        assert_eq!(s.errors, ["vehicle 2: flatflow run failed"]);
        assert!((s.stolen_cpu_s - 1.0).abs() < 1e-12);
        assert_eq!(
            complete(report(0, 0.1, 0.1), 1).map(|r| r.failsafe_ticks),
            Ok(0)
        );
        assert!(complete(report(0, 0.1, 0.1), 2).is_err());
    }

    #[test]
    fn a_failure_is_told_by_its_error_lines() {
        let stderr = "starting\nERROR logger: no data\nerror: vehicle 3: flatflow run failed\nerror: third\n";
        assert_eq!(
            reason(stderr, "exit status: 1"),
            "ERROR logger: no data / error: vehicle 3: flatflow run failed"
        );
        assert_eq!(reason("a\nkilled\n\n", "signal: 9"), "killed");
        assert_eq!(
            reason("", "exit status: 2"),
            "exit status: 2, nothing on stderr"
        );
        assert_eq!(
            reason(&"error ".repeat(100), "").chars().count(),
            REASON_CHARS
        );
    }

    #[derive(clap::Parser)]
    struct Cli {
        #[command(flatten)]
        o: Options,
    }

    #[test]
    fn options_parse_as_typed_and_bad_ones_are_refused() {
        use clap::Parser;
        let parse = |args: &[&str]| Cli::try_parse_from([&["fleet"], args].concat()).map(|c| c.o);
        let mut o = parse(&["--max", "2", "--repeat", "3", "--transports", "zenoh"]).unwrap();
        assert!(check(&o).is_ok());
        assert!(parse(&["--transports", "zenoh,udp"]).is_err());
        o.vehicle = parse(&["--rt-priority", "50", "--", "--physics-hz", "800"])
            .unwrap()
            .vehicle;
        assert_eq!(o.vehicle.run, ["--physics-hz", "800"]);
        assert_eq!(
            command_line(&o, false, 3),
            "flatflow bench fleet --max 2 --repeat 3 --transports zenoh --rt-priority 50 -- \
             --physics-hz 800"
        );
        assert_eq!(
            command_line(&o, true, 1),
            "flatflow bench fleet --quick --transports zenoh --rt-priority 50 -- \
             --physics-hz 800"
        );
        o.repeat = 0;
        assert!(check(&o).is_err());
        o.repeat = 3;
        o.min = 3;
        assert!(check(&o).is_err(), "--min over --max");
    }
}
