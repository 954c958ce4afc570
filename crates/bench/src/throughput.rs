//! Lock-step throughput per transport: test-1 with constrained FMPC (horizon 20) flown by
//! `flatflow run --transport T` for a number of loops, transports (and binaries) interleaved
//! run by run so that the machine's drift hits each alike. The factor is simulated seconds
//! per wall second of the flight as `run` reports it. Beside it, where a tick's wall time
//! goes in each service, from the services' own stage times ([`crate::stages`]).

use crate::judge::{met, spread};
use crate::output::{group, point_chart, CommandLine};
use crate::run::{flatflow, number, output, parse_json};
use crate::stages::{StageTimes, RUST_LOG};
use crate::{BenchError, Context, Outcome, Result};
use flatflow_analysis::table::Table;
use std::path::{Path, PathBuf};

/// Targets: at least 1000x over iceoryx2, 300x over zenoh (none for in-process threads).
const TARGETS: [(&str, f64); 2] = [("iceoryx2", 1000.0), ("zenoh", 300.0)];

/// The transports flown unless told otherwise.
const TRANSPORTS: &str = "inproc,iceoryx2,zenoh";

/// `flatflow bench throughput`.
#[derive(Debug, Clone, clap::Args)]
pub struct Options {
    /// Flights per transport (and binary); --quick: 1.
    #[arg(long, default_value_t = 8)]
    pub runs: usize,
    /// Loops of test-1 per flight; --quick: 1.
    #[arg(long, default_value_t = 20)]
    pub loops: u32,
    /// Transports, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = TRANSPORTS,
          value_parser = ["inproc", "iceoryx2", "zenoh"])]
    pub transports: Vec<String>,
    /// Other flatflow binaries to fly beside this one (e.g. an older checkout's), interleaved.
    #[arg(long = "also", value_name = "BINARY")]
    pub also: Vec<PathBuf>,
}

/// One binary's factors over one transport.
#[derive(Debug, Clone, serde::Serialize)]
struct Series {
    binary: String,
    transport: String,
    factors: Vec<f64>,
    stages: StageTimes,
}

/// Flies the runs and tabulates min / median / max per transport and binary.
pub fn run(ctx: &mut Context<'_>, o: &Options) -> Result<Outcome> {
    let (runs, loops) = if ctx.quick { (1, 1) } else { (o.runs, o.loops) };
    if runs == 0 || loops == 0 || o.transports.is_empty() {
        return Err(BenchError::Options(
            "--runs and --loops must be at least 1, and --transports name one".into(),
        ));
    }
    let mut bins = vec![ctx.exe.clone()];
    bins.extend(o.also.iter().cloned());
    let mut series: Vec<Series> = bins
        .iter()
        .flat_map(|b| {
            o.transports.iter().map(move |t| Series {
                binary: b.display().to_string(),
                transport: t.clone(),
                factors: Vec::new(),
                stages: StageTimes::default(),
            })
        })
        .collect();
    ctx.progress.start(runs * series.len());
    for _ in 0..runs {
        for s in series.iter_mut() {
            ctx.progress
                .flying(&format!("{} over {}", s.binary, s.transport));
            let factor = fly(ctx, s, loops)?;
            s.factors.push(factor);
            ctx.progress.flown();
        }
    }
    ctx.progress.finish();
    Ok(outcome(o, runs, loops, &series, bins.len() > 1))
}

/// Flies once; the factor, and the services' stage times added to the series'.
fn fly(ctx: &Context<'_>, s: &mut Series, loops: u32) -> Result<f64> {
    let what = format!("`flatflow run --transport {}` ({})", s.transport, s.binary);
    let loops = loops.to_string();
    let mut cmd = flatflow(
        Path::new(&s.binary),
        ["run", "--transport", &s.transport, "--trajectory", "1"],
    );
    cmd.args(["--constrained", "--loops", &loops, "--json", "--bag"])
        .arg(ctx.scratch.join(format!("{}.mcap", s.transport)))
        .arg("--report")
        .arg(ctx.scratch.join("report"))
        .env("RUST_LOG", RUST_LOG);
    let logs = ctx.scratch.join(format!("logs-{}", s.transport));
    if s.transport != "inproc" {
        cmd.arg("--logs").arg(&logs);
    }
    let out = output(&mut cmd, &what)?;
    let doc = parse_json(&out.stdout, &what)?;
    let ticks = number(&doc, "/metrics/controller_ticks", &what)? as u64;
    let mut log = String::from_utf8_lossy(&out.stderr).into_owned();
    for entry in std::fs::read_dir(&logs).into_iter().flatten().flatten() {
        log += &std::fs::read_to_string(entry.path()).unwrap_or_default();
    }
    s.stages.add(&log, ticks);
    let _ = std::fs::remove_dir_all(&logs);
    number(&doc, "/realtime_factor", &what)
}

fn target(transport: &str) -> Option<f64> {
    TARGETS.iter().find(|(t, _)| *t == transport).map(|t| t.1)
}

fn outcome(o: &Options, runs: usize, loops: u32, series: &[Series], several: bool) -> Outcome {
    let mut table = Table::numeric("transport", ["min", "median", "max", "target", "every run"]);
    let mut groups = Vec::new();
    for (i, s) in series.iter().enumerate() {
        let label = match several {
            true => format!("{} ({})", s.transport, s.binary),
            false => s.transport.clone(),
        };
        let (lo, mid, hi) = spread(&s.factors);
        let every: Vec<String> = s.factors.iter().map(|f| format!("{f:.0}")).collect();
        table.row([
            label.clone(),
            format!("{lo:.0}x"),
            format!("{mid:.0}x"),
            format!("{hi:.0}x"),
            target(&s.transport).map_or("-".into(), |t| format!("at least {t:.0}x")),
            every.join(", "),
        ]);
        groups.push(group(label, i % o.transports.len(), s.factors.clone()));
    }
    let title = format!("Lock-step throughput, test-1 x {loops}, constrained FMPC");
    Outcome {
        command: command_line(o, runs, loops),
        figures: serde_json::json!({ "runs": runs, "loops": loops, "series": series }),
        table: format!(
            "{}{}",
            table.finish(),
            stage_tables(&series[..o.transports.len()])
        ),
        verdict: verdict(&series[..o.transports.len()]),
        chart: point_chart(&title, "simulated s per wall s", groups, &[]),
    }
}

/// Per transport of this binary, where a tick's wall time goes in each service (µs per
/// tick; the services run side by side, so their stages overlap).
fn stage_tables(series: &[Series]) -> String {
    let rows: Vec<Vec<String>> = series
        .iter()
        .flat_map(|s| s.stages.rows(&s.transport))
        .collect();
    match rows.is_empty() {
        true => String::new(),
        false => format!("\n{}", crate::stages::table(rows)),
    }
}

fn command_line(o: &Options, runs: usize, loops: u32) -> String {
    let line = CommandLine::new("throughput")
        .arg("--runs", runs)
        .arg("--loops", loops);
    let transports = o.transports.join(",");
    let line = line.opt(
        "--transports",
        (transports != TRANSPORTS).then_some(transports),
    );
    let line = o
        .also
        .iter()
        .fold(line, |l, b| l.arg("--also", b.display()));
    line.finish()
}

/// This binary's median factor per transport against the transport's target.
fn verdict(series: &[Series]) -> String {
    let each: Vec<String> = series
        .iter()
        .filter_map(|s| {
            let t = target(&s.transport)?;
            let mid = spread(&s.factors).1;
            let word = met(mid >= t);
            Some(format!(
                "{} {word} ({mid:.0}x against {t:.0}x)",
                s.transport
            ))
        })
        .collect();
    match each.is_empty() {
        true => "no target for the transports flown (iceoryx2 and zenoh have one).".into(),
        false => format!("median factor at least the target: {}.", each.join("; ")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn series(transport: &str, factors: &[f64]) -> Series {
        Series {
            binary: "flatflow".into(),
            transport: transport.into(),
            factors: factors.to_vec(),
            stages: StageTimes::default(),
        }
    }

    #[test]
    fn the_verdict_judges_the_median_of_each_transport_with_a_target() {
        let s = [
            series("inproc", &[900.0]),
            series("iceoryx2", &[900.0, 1200.0, 1100.0]),
            series("zenoh", &[250.0, 310.0]),
        ];
        assert_eq!(
            verdict(&s),
            "median factor at least the target: iceoryx2 **met** (1100x against 1000x); zenoh \
             **missed** (280x against 300x)."
        );
        assert!(verdict(&s[..1]).starts_with("no target"));
    }

    #[test]
    fn the_command_names_the_sizes_flown_and_what_differs_from_the_defaults() {
        let mut o = Options {
            runs: 8,
            loops: 20,
            transports: vec!["zenoh".into()],
            also: vec!["/old build/flatflow".into()],
        };
        assert_eq!(
            command_line(&o, 1, 1),
            "flatflow bench throughput --runs 1 --loops 1 --transports zenoh --also \
             '/old build/flatflow'"
        );
        o.transports = TRANSPORTS.split(',').map(str::to_owned).collect();
        o.also.clear();
        assert_eq!(
            command_line(&o, 8, 20),
            "flatflow bench throughput --runs 8 --loops 20"
        );
    }
}
