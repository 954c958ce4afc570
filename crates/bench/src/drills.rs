//! The container fault drills (tests/docker/drills.rs: real time, real containers, the
//! docker commands a user types) run N times by `cargo test` from the repository's root,
//! each drill's figures and bounds appended as a JSON line to `$FLATFLOW_DRILL_OUT`; the
//! records rendered into docs/faults.md (per drill, every figure of every run) and tabulated
//! here (per drill, the runs that met its bounds). `--figures FILE` renders records already
//! written, without running cargo: what each drill test does with its own record. The drills
//! fly the `flatflow` binary their cargo test builds, not the one running this.

mod faults;

use crate::output::{write_file, CommandLine};
use crate::run::{capture, command, project_python, tail};
use crate::{BenchError, Context, Machine, Outcome, Result};
use faults::Record;
use flatflow_analysis::table::{escape_cell, Align, Table};
use std::path::{Path, PathBuf};

/// Where the fault report goes unless told otherwise.
const FAULTS: &str = "docs/faults.md";
/// Lines of a failed run's output kept in the figures.
const FAILED_LINES: usize = 40;

/// `flatflow bench drills`.
#[derive(Debug, Clone, clap::Args)]
pub struct Options {
    /// Times the drills run (one `cargo test` of them each, every drill once); --quick: 1.
    #[arg(long, default_value_t = 3)]
    pub runs: usize,
    /// Render these records (JSON lines, as the drill tests append them to
    /// $FLATFLOW_DRILL_OUT) instead of running the drills.
    #[arg(long, value_name = "FILE")]
    pub figures: Option<PathBuf>,
    /// The fault report to write [default: docs/faults.md]; --quick writes one only when
    /// this is given.
    #[arg(long, value_name = "PATH")]
    pub faults: Option<PathBuf>,
}

/// A run of the drills whose `cargo test` failed.
#[derive(Debug, Clone, serde::Serialize)]
struct FailedRun {
    run: usize,
    /// The tests cargo names as failed (none when it failed before testing).
    tests: Vec<String>,
    /// The end of its output.
    output: String,
}

/// Runs the drills (or reads their records), writes the fault report, tabulates the bounds.
pub fn run(ctx: &mut Context<'_>, o: &Options) -> Result<Outcome> {
    let runs = if ctx.quick { 1 } else { o.runs };
    let (text, source, failed) = match &o.figures {
        Some(path) => (read(path)?, path.display().to_string(), Vec::new()),
        None => {
            let (text, failed) = run_drills(ctx, runs)?;
            (text, "the drills' records".to_owned(), failed)
        }
    };
    let records = faults::parse(&text).map_err(|e| BenchError::output(&source, e))?;
    if records.is_empty() {
        return Err(nothing_recorded(&source, &failed));
    }
    let command = command_line(o, ctx.quick);
    let report = o
        .faults
        .clone()
        .or_else(|| (!ctx.quick).then(|| PathBuf::from(FAULTS)));
    if let Some(path) = &report {
        let text = faults::report(&command, &Machine::this().to_string(), &records);
        write_file(path, &text)?;
    }
    let cargo_runs = o.figures.is_none().then_some(runs);
    Ok(outcome(command, cargo_runs, &records, &failed, report))
}

/// `cargo test` of the drills `runs` times with $FLATFLOW_DRILL_OUT in scratch; the records
/// they wrote and the runs that failed.
fn run_drills(ctx: &mut Context<'_>, runs: usize) -> Result<(String, Vec<FailedRun>)> {
    for needed in ["Cargo.toml", "tests/docker"] {
        if !Path::new(needed).exists() {
            return Err(BenchError::Options(format!(
                "{needed} not found: `flatflow bench drills` runs the drills with cargo test \
                 from the repository's root (or pass --figures FILE)"
            )));
        }
    }
    // The logger-kill drill reads its cut bag with the reference Python MCAP reader too.
    let python = match std::env::var_os("FLATFLOW_PYTHON") {
        Some(p) => PathBuf::from(p),
        None => project_python()?,
    };
    let out = ctx.scratch.join("drills.jsonl");
    let mut failed = Vec::new();
    ctx.progress.start(runs);
    for run in 1..=runs {
        ctx.progress
            .flying(&format!("the fault drills, run {run} of {runs}"));
        let mut cmd = command(
            Path::new("cargo"),
            ["test", "--quiet", "--locked", "--test", "docker", "drill_"],
        );
        // Ignored drills too: those that miss their bounds, kept out of the test command
        // until they meet them, still have their figures recorded here.
        cmd.args(["--", "--test-threads", "1", "--include-ignored"])
            .env("FLATFLOW_DRILL_OUT", &out)
            .env("FLATFLOW_PYTHON", &python);
        let result = capture(&mut cmd, "cargo test of the drills")?;
        if !result.status.success() {
            let stdout = String::from_utf8_lossy(&result.stdout);
            let all = format!("{}\n{stdout}", String::from_utf8_lossy(&result.stderr));
            let tests = failed_tests(&stdout);
            ctx.progress
                .note(&format!("run {run}: cargo test failed {tests:?}"));
            let output = tail(&all, FAILED_LINES);
            failed.push(FailedRun { run, tests, output });
        }
        ctx.progress.flown();
    }
    ctx.progress.finish();
    let text = match std::fs::read_to_string(&out) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
        other => other.map_err(|e| BenchError::io(out.display().to_string(), e))?,
    };
    Ok((text, failed))
}

/// The tests cargo test lists under its last `failures:` heading.
fn failed_tests(stdout: &str) -> Vec<String> {
    let lines: Vec<&str> = stdout.lines().collect();
    let Some(at) = lines.iter().rposition(|l| *l == "failures:") else {
        return Vec::new();
    };
    lines[at + 1..]
        .iter()
        .skip_while(|l| l.trim().is_empty())
        .take_while(|l| l.starts_with("    ") && !l.trim().is_empty())
        .map(|l| l.trim().to_owned())
        .collect()
}

fn nothing_recorded(source: &str, failed: &[FailedRun]) -> BenchError {
    let message = match failed.last() {
        Some(f) => format!("cargo test failed; the end of its output:\n{}", f.output),
        None => "no drill ran: is a Docker engine running? (without one the drills pass \
                 without flying)"
            .to_owned(),
    };
    BenchError::output(source, format!("no drill records: {message}"))
}

fn read(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| BenchError::io(path.display().to_string(), e))
}

/// The command; quick, `--quick` itself, which also leaves the fault report unwritten
/// unless --faults names one.
fn command_line(o: &Options, quick: bool) -> String {
    let line = match (&o.figures, quick) {
        (Some(f), _) => CommandLine::new("drills").arg("--figures", f.display()),
        (None, false) => CommandLine::new("drills").arg("--runs", o.runs),
        (None, true) => CommandLine::new("drills"),
    };
    let line = if quick { line.flag("--quick") } else { line };
    let faults = o.faults.as_ref().filter(|p| *p != Path::new(FAULTS));
    line.opt("--faults", faults.map(|p| p.display())).finish()
}

fn outcome(
    command: String,
    cargo_runs: Option<usize>,
    records: &[Record],
    failed: &[FailedRun],
    report: Option<PathBuf>,
) -> Outcome {
    let mut table = Table::new([
        ("drill", Align::Left),
        ("runs", Align::Right),
        ("bounds met", Align::Right),
        ("bounds", Align::Left),
    ]);
    let (mut drills, mut missed) = (Vec::new(), Vec::new());
    for (drill, runs) in faults::by_drill(records) {
        let (met, bounds, miss) = judged(drill, &runs);
        table.row([
            escape_cell(drill),
            runs.len().to_string(),
            format!("{met} of {}", runs.len()),
            escape_cell(&bounds),
        ]);
        missed.extend(miss);
        drills.push(serde_json::json!({
            "drill": drill, "runs": runs.len(), "bounds_met": met, "bounds": runs[0].bounds,
        }));
    }
    Outcome {
        command,
        figures: serde_json::json!({
            "runs": cargo_runs,
            "faults": report,
            "drills": drills,
            "failed_runs": failed,
            "records": records,
        }),
        table: table.finish(),
        verdict: verdict(drills.len(), cargo_runs, &missed, failed),
        chart: None,
    }
}

/// A drill's runs against its bounds: how many met them all, the bounds in words, and the
/// misses (of the first run that missed) in words.
fn judged(drill: &str, runs: &[&Record]) -> (usize, String, Option<String>) {
    let misses: Vec<Vec<String>> = runs.iter().map(|r| r.missed()).collect();
    let met = misses.iter().filter(|m| m.is_empty()).count();
    let bounds: Vec<String> = (runs[0].bounds.iter())
        .map(|(k, b)| format!("{} {}", faults::figure_name(k), b.text()))
        .collect();
    let missed = misses.iter().find(|m| !m.is_empty()).map(|m| {
        let n = runs.len();
        format!("{drill} in {} of {n} runs ({})", n - met, m.join("; "))
    });
    (met, bounds.join("; "), missed)
}

fn verdict(
    drills: usize,
    cargo_runs: Option<usize>,
    missed: &[String],
    failed: &[FailedRun],
) -> String {
    let runs = cargo_runs.map_or(String::new(), |n| match n {
        1 => " (1 run)".to_owned(),
        n => format!(" ({n} runs)"),
    });
    let mut text = match missed.is_empty() {
        true => format!(
            "**met**: each of the {drills} drills within its bounds in every run \
                         recorded{runs}"
        ),
        false => format!("**missed**: {}{runs}", missed.join("; ")),
    };
    if !failed.is_empty() {
        let which: Vec<String> = (failed.iter())
            .map(|f| match f.tests.is_empty() {
                true => format!("run {} (before testing)", f.run),
                false => format!("run {} ({})", f.run, f.tests.join(", ")),
            })
            .collect();
        text += &format!("; cargo test FAILED in {}", which.join(", "));
    }
    text + "."
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_failed_tests_are_read_from_cargo_tests_summary() {
        let stdout = "running 2 tests\n.F\nfailures:\n\n---- drill_a stdout ----\npanicked\n\n\
                      failures:\n    drill_a\n    drill_b\n\ntest result: FAILED. 0 passed; 2 failed\n";
        assert_eq!(failed_tests(stdout), ["drill_a", "drill_b"]);
        assert!(failed_tests("error[E0425]: cannot find value\n").is_empty());
    }

    #[test]
    fn the_verdict_names_what_missed_and_what_failed() {
        let ok = verdict(4, Some(3), &[], &[]);
        assert_eq!(
            ok,
            "**met**: each of the 4 drills within its bounds in every run recorded (3 runs)."
        );
        let failed = FailedRun {
            run: 2,
            tests: vec!["drill_a".into()],
            output: String::new(),
        };
        let bad = verdict(
            4,
            None,
            &["router restarted in 1 of 3 runs (x)".into()],
            &[failed],
        );
        assert_eq!(
            bad,
            "**missed**: router restarted in 1 of 3 runs (x); cargo test FAILED in run 2 (drill_a)."
        );
    }

    #[test]
    fn the_command_line_says_where_the_records_and_the_report_come_from() {
        let o = Options {
            runs: 3,
            figures: None,
            faults: Some(FAULTS.into()),
        };
        assert_eq!(command_line(&o, false), "flatflow bench drills --runs 3");
        assert_eq!(command_line(&o, true), "flatflow bench drills --quick");
        let o = Options {
            runs: 3,
            figures: Some("r.jsonl".into()),
            faults: Some("f.md".into()),
        };
        assert_eq!(
            command_line(&o, true),
            "flatflow bench drills --figures r.jsonl --quick --faults f.md"
        );
    }
}
