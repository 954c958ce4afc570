//! Real-time latency per hop: test-1 with constrained FMPC flown in real time by `flatflow run
//! --realtime --transport T` (services as processes) over iceoryx2 and zenoh, at 10 Hz
//! (horizon 20) and 100 Hz (horizon 100, 1 s), the transports interleaved run by run, plus
//! one lock-step flight per rate for the RMS comparison. Each bag is read back with
//! flatflow-analysis (its real-time summary: p50 / p99 / max per hop, failsafe ticks, each
//! hop's mean over the slowest 1 %; its RMS), beside the CPU time the hypervisor stole during
//! the flight. Targets: p99 to the plant ([`crate::judge`]), RMS within 2 % of lock-step at
//! 10 Hz, no failsafe tick at 100 Hz.

use crate::judge::{hop, latency, met_in, range, targets_text, within_target};
use crate::judge::{END_TO_END, TO_THE_PLANT};
use crate::machine::stolen_cpu_s;
use crate::output::{group, point_chart, CommandLine};
use crate::run::{flatflow, output, RunArgs};
use crate::{BenchError, Context, Outcome, Result};
use flatflow_analysis::table::Table;
use flatflow_analysis::{analyze_bag, AnalyzeOptions, PointChart};
use flatflow_analysis::{RealtimeSummary, RunMetrics, HOPS};
use serde::Serialize;

/// The transports flown in real time.
const TRANSPORTS: [&str; 2] = ["iceoryx2", "zenoh"];

/// A 10 Hz real-time flight's RMS within this fraction of its lock-step flight's.
const RMS_TOLERANCE: f64 = 0.02;

/// `flatflow bench realtime`.
#[derive(Debug, Clone, clap::Args)]
pub struct Options {
    /// Real-time flights per rate and transport, interleaved; --quick: 1.
    #[arg(long, default_value_t = 2)]
    pub runs: usize,
    /// Control rates, Hz, comma-separated: 10 (horizon 20) and 100 (horizon 100); --quick: 10.
    #[arg(long, value_delimiter = ',', default_value = "10,100")]
    pub rates: Vec<u32>,
    /// Loops of test-1 per flight [default: the trajectory file's].
    #[arg(long)]
    pub loops: Option<u32>,
    /// The real-time flights' `flatflow run` options.
    #[command(flatten)]
    pub flights: RunArgs,
}

/// One real-time flight, read back from its bag.
#[derive(Debug, Clone, PartialEq, Serialize)]
struct Flight {
    realtime: RealtimeSummary,
    rms_7hz_m: f64,
    stolen_cpu_s: f64,
}

impl Flight {
    /// p99 to the plant, ms, if a tick was measured.
    fn p99_ms(&self) -> Option<f64> {
        hop(&self.realtime, TO_THE_PLANT).map(|h| h.p99_ms)
    }

    /// The hop (of the four, not their sums) with the largest mean over the slowest 1 %.
    fn tail_hop(&self) -> Option<(&str, f64)> {
        (self.realtime.hops.iter())
            .filter(|(name, _)| HOPS[..4].contains(&name.as_str()))
            .map(|(name, h)| (name.as_str(), h.slowest_mean_ms))
            .max_by(|a, b| a.1.total_cmp(&b.1))
    }
}

/// A rate and transport, and its flights.
#[derive(Debug, Clone, Serialize)]
struct Case {
    rate_hz: u32,
    transport: String,
    flights: Vec<Flight>,
}

/// A rate's lock-step flight.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
struct LockStep {
    rate_hz: u32,
    rms_7hz_m: f64,
}

/// Flies the lock-step flight and the real-time runs of each rate, and tabulates them.
pub fn run(ctx: &mut Context<'_>, o: &Options) -> Result<Outcome> {
    check(o)?;
    let (runs, rates) = match ctx.quick {
        true => (1, vec![10]),
        false => (o.runs, o.rates.clone()),
    };
    ctx.progress
        .start(rates.len() * (1 + runs * TRANSPORTS.len()));
    let (mut lock_steps, mut cases) = (Vec::new(), Vec::new());
    for &rate in &rates {
        ctx.progress.flying(&format!("{rate} Hz lock-step"));
        let rms_7hz_m = lock_step(ctx, o, rate)?.rms_7hz;
        lock_steps.push(LockStep {
            rate_hz: rate,
            rms_7hz_m,
        });
        ctx.progress.flown();
        let first = cases.len();
        cases.extend(TRANSPORTS.map(|t| Case {
            rate_hz: rate,
            transport: t.to_owned(),
            flights: Vec::new(),
        }));
        for k in 1..=runs {
            for case in cases[first..].iter_mut() {
                ctx.progress
                    .flying(&format!("{rate} Hz over {}, run {k}", case.transport));
                case.flights.push(fly(ctx, o, case)?);
                ctx.progress.flown();
            }
        }
    }
    ctx.progress.finish();
    Ok(outcome(o, runs, &rates, &cases, &lock_steps))
}

fn check(o: &Options) -> Result<()> {
    if o.runs == 0 || o.loops == Some(0) {
        return Err(BenchError::Options(
            "--runs and --loops must be at least 1".into(),
        ));
    }
    if o.rates.is_empty() || o.rates.iter().any(|r| horizon(*r).is_none()) {
        return Err(BenchError::Options(format!(
            "--rates takes 10 and 100 (Hz; horizons 20 and 100), not {:?}",
            o.rates
        )));
    }
    Ok(())
}

/// The FMPC horizon flown at `rate_hz`: 2 s at 10 Hz (the default), 1 s at 100 Hz.
fn horizon(rate_hz: u32) -> Option<u32> {
    match rate_hz {
        10 => Some(20),
        100 => Some(100),
        _ => None,
    }
}

/// `flatflow run` of test-1 with FMPC-c at `rate_hz` over `transport`, into the scratch bag.
fn flight_command(
    ctx: &Context<'_>,
    o: &Options,
    rate_hz: u32,
    transport: &str,
) -> std::process::Command {
    let h = horizon(rate_hz).expect("rates are checked").to_string();
    let mut cmd = flatflow(
        &ctx.exe,
        ["run", "--transport", transport, "--trajectory", "1"],
    );
    cmd.args(["--constrained", "--rate", &rate_hz.to_string()])
        .args(["--horizon", &h, "--json", "--bag"])
        .arg(ctx.scratch.join("flight.mcap"))
        .arg("--report")
        .arg(ctx.scratch.join("report"));
    if let Some(loops) = o.loops {
        cmd.args(["--loops", &loops.to_string()]);
    }
    cmd
}

fn lock_step(ctx: &Context<'_>, o: &Options, rate_hz: u32) -> Result<RunMetrics> {
    let what = format!("the {rate_hz} Hz lock-step `flatflow run --transport inproc`");
    output(&mut flight_command(ctx, o, rate_hz, "inproc"), &what)?;
    let bag = ctx.scratch.join("flight.mcap");
    Ok(analyze_bag(&bag, &AnalyzeOptions::default())?.metrics)
}

fn fly(ctx: &Context<'_>, o: &Options, case: &Case) -> Result<Flight> {
    let what = format!(
        "`flatflow run --realtime --transport {}` at {} Hz",
        case.transport, case.rate_hz
    );
    let mut cmd = flight_command(ctx, o, case.rate_hz, &case.transport);
    cmd.arg("--realtime");
    o.flights.apply(&mut cmd);
    let stolen = stolen_cpu_s();
    output(&mut cmd, &what)?;
    let stolen_cpu_s = stolen_cpu_s() - stolen;
    let bag = ctx.scratch.join("flight.mcap");
    let m = analyze_bag(&bag, &AnalyzeOptions::default())?.metrics;
    let realtime = m
        .realtime
        .ok_or_else(|| BenchError::output(&what, "its bag has no /plant/realtime records"))?;
    Ok(Flight {
        realtime,
        rms_7hz_m: m.rms_7hz,
        stolen_cpu_s,
    })
}

fn outcome(
    o: &Options,
    runs: usize,
    rates: &[u32],
    cases: &[Case],
    lock_steps: &[LockStep],
) -> Outcome {
    Outcome {
        command: command_line(o, runs, rates),
        figures: serde_json::json!({
            "runs": runs,
            "rates_hz": rates,
            "loops": o.loops,
            "flights": o.flights,
            "lock_step": lock_steps,
            "cases": cases,
        }),
        table: table(cases, lock_steps),
        verdict: verdict(cases, lock_steps),
        chart: chart(cases),
    }
}

/// One row per case, each cell listing the runs in order.
fn table(cases: &[Case], lock_steps: &[LockStep]) -> String {
    let mut table = Table::numeric(
        "case",
        [
            "to the plant p50 / p99 / max (ms)",
            "end to end p50 / p99 / max (ms)",
            "failsafe ticks",
            "RMS (m)",
            "stolen CPU-s",
            "slowest 1 % mostly in (mean ms)",
        ],
    );
    for c in cases {
        let cells = |f: &dyn Fn(&Flight) -> String| -> String {
            c.flights.iter().map(f).collect::<Vec<_>>().join("; ")
        };
        let lock = lock_steps.iter().find(|l| l.rate_hz == c.rate_hz);
        let rms = cells(&|f| format!("{:.4}", f.rms_7hz_m))
            + &lock.map_or(String::new(), |l| {
                format!(" (lock-step {:.4})", l.rms_7hz_m)
            });
        let tail = |f: &Flight| {
            f.tail_hop()
                .map_or("-".into(), |(h, ms)| format!("{h} {ms:.3}"))
        };
        table.row([
            format!("{} Hz {}", c.rate_hz, c.transport),
            cells(&|f| latency(hop(&f.realtime, TO_THE_PLANT))),
            cells(&|f| latency(hop(&f.realtime, END_TO_END))),
            cells(&|f| format!("{} of {}", f.realtime.failsafe_ticks, f.realtime.ticks)),
            rms,
            cells(&|f| format!("{:.2}", f.stolen_cpu_s)),
            cells(&tail),
        ]);
    }
    table.finish()
}

/// The three targets, each met in how many flights, with what was measured.
fn verdict(cases: &[Case], lock_steps: &[LockStep]) -> String {
    [
        latency_verdict(cases),
        rms_verdict(cases, lock_steps),
        failsafe_verdict(cases),
    ]
    .join("; ")
        + "."
}

fn latency_verdict(cases: &[Case]) -> String {
    let (mut met, mut flown, mut ranges) = (0, 0, Vec::new());
    for t in TRANSPORTS {
        let p99: Vec<Option<f64>> = flights_over(cases, |c| c.transport == t)
            .map(Flight::p99_ms)
            .collect();
        flown += p99.len();
        met += (p99.iter())
            .filter(|p| within_target(t, **p) == Some(true))
            .count();
        let measured: Vec<f64> = p99.iter().flatten().copied().collect();
        if !measured.is_empty() {
            ranges.push(format!("{t} {} ms", range(&measured, 3)));
        }
    }
    if ranges.is_empty() {
        ranges.push("no tick measured".into());
    }
    format!(
        "{}: {} ({})",
        targets_text(TRANSPORTS),
        met_in(met, flown, "flights"),
        ranges.join(", ")
    )
}

fn rms_verdict(cases: &[Case], lock_steps: &[LockStep]) -> String {
    let what = "RMS within 2 % of lock-step at 10 Hz";
    let Some(lock) = lock_steps.iter().find(|l| l.rate_hz == 10) else {
        return format!("{what}: not flown");
    };
    let rms: Vec<f64> = flights_over(cases, |c| c.rate_hz == 10)
        .map(|f| f.rms_7hz_m)
        .collect();
    let met = rms
        .iter()
        .filter(|r| (*r / lock.rms_7hz_m - 1.0).abs() <= RMS_TOLERANCE)
        .count();
    format!(
        "{what}: {} ({} against {:.4} m)",
        met_in(met, rms.len(), "flights"),
        range(&rms, 4),
        lock.rms_7hz_m
    )
}

fn failsafe_verdict(cases: &[Case]) -> String {
    let ticks: Vec<usize> = flights_over(cases, |c| c.rate_hz == 100)
        .map(|f| f.realtime.failsafe_ticks)
        .collect();
    if ticks.is_empty() {
        return "no failsafe at 100 Hz: not flown".into();
    }
    let met = ticks.iter().filter(|t| **t == 0).count();
    let most = ticks.iter().max().copied().unwrap_or(0);
    format!(
        "no failsafe at 100 Hz: {} (at most {most} failsafe ticks in a flight)",
        met_in(met, ticks.len(), "flights")
    )
}

fn flights_over<'a>(
    cases: &'a [Case],
    which: impl Fn(&Case) -> bool + 'a,
) -> impl Iterator<Item = &'a Flight> + 'a {
    cases
        .iter()
        .filter(move |c| which(c))
        .flat_map(|c| &c.flights)
}

/// p99 to the plant per case, a point per run; none when no flight measured a tick.
fn chart(cases: &[Case]) -> Option<PointChart> {
    let groups = (cases.iter())
        .map(|c| {
            let colour = TRANSPORTS.iter().position(|t| *t == c.transport);
            let values = c.flights.iter().filter_map(Flight::p99_ms).collect();
            let label = format!("{} Hz {}", c.rate_hz, c.transport);
            group(label, colour.unwrap_or(0), values)
        })
        .collect();
    let title = "Real time: p99 measurement to command at the plant, test-1, FMPC-c";
    point_chart(title, "ms", groups, &TRANSPORTS)
}

fn command_line(o: &Options, runs: usize, rates: &[u32]) -> String {
    let rates: Vec<String> = rates.iter().map(u32::to_string).collect();
    let rates = rates.join(",");
    CommandLine::new("realtime")
        .arg("--runs", runs)
        .opt("--rates", (rates != "10,100").then_some(rates))
        .opt("--loops", o.loops)
        .run_args(&o.flights)
}

#[cfg(test)]
mod tests {
    use super::*;
    use flatflow_analysis::HopStats;

    /// A summary whose every hop has this p99 (none measured for `None`), the slowest 1 %
    /// mostly in the transport.
    fn summary(p99_ms: Option<f64>, failsafe_ticks: usize) -> RealtimeSummary {
        let stats = |i: usize, p99_ms: f64| HopStats {
            p50_ms: p99_ms / 2.0,
            p99_ms,
            max_ms: p99_ms * 2.0,
            slowest_mean_ms: if i == 2 { 0.4 } else { 0.1 },
        };
        let hops = (HOPS.iter().enumerate())
            .filter_map(|(i, h)| Some((h.to_string(), stats(i, p99_ms?))))
            .collect();
        RealtimeSummary {
            ticks: 176,
            measured_ticks: 176 - failsafe_ticks,
            failsafe_ticks,
            hops,
            jitter_p99_ms: 0.0,
        }
    }

    fn flight(p99_ms: Option<f64>, rms_7hz_m: f64, failsafe_ticks: usize) -> Flight {
        Flight {
            realtime: summary(p99_ms, failsafe_ticks),
            rms_7hz_m,
            stolen_cpu_s: 0.01,
        }
    }

    fn case(rate_hz: u32, transport: &str, flights: Vec<Flight>) -> Case {
        Case {
            rate_hz,
            transport: transport.into(),
            flights,
        }
    }

    fn lock(rate_hz: u32, rms_7hz_m: f64) -> LockStep {
        LockStep { rate_hz, rms_7hz_m }
    }

    #[test]
    fn the_verdict_counts_the_flights_that_meet_each_target() {
        let cases = [
            case(
                10,
                "iceoryx2",
                vec![flight(Some(0.35), 0.166, 0), flight(Some(0.6), 0.17, 0)],
            ),
            case(
                10,
                "zenoh",
                vec![flight(Some(1.3), 0.1661, 0), flight(None, 0.2, 3)],
            ),
            case(100, "iceoryx2", vec![flight(Some(0.4), 0.084, 0)]),
            case(100, "zenoh", vec![flight(Some(1.0), 0.084, 2)]),
        ];
        let v = verdict(&cases, &[lock(10, 0.166), lock(100, 0.0844)]);
        assert_eq!(
            v,
            "p99 to the plant under 0.5 ms over iceoryx2 and 1.5 ms over zenoh: **met in 4 of \
             6 flights** (iceoryx2 0.350-0.600 ms, zenoh 1.000-1.300 ms); RMS within 2 % of \
             lock-step at 10 Hz: **met in 2 of 4 flights** (0.1660-0.2000 against 0.1660 m); \
             no failsafe at 100 Hz: **met in 1 of 2 flights** (at most 2 failsafe ticks in a \
             flight)."
        );
    }

    #[test]
    fn a_rate_not_flown_is_said_so_and_all_missed_is_not_met() {
        let cases = [case(10, "iceoryx2", vec![flight(Some(0.9), 0.166, 0)])];
        let v = verdict(&cases, &[lock(10, 0.166)]);
        assert!(
            v.starts_with(
                "p99 to the plant under 0.5 ms over iceoryx2 and 1.5 ms over zenoh: **missed \
                 in 1 of 1 flights** (iceoryx2 0.900 ms)"
            ),
            "{v}"
        );
        assert!(v.ends_with("; no failsafe at 100 Hz: not flown."), "{v}");
        let none = [case(100, "zenoh", vec![flight(None, 0.1, 9)])];
        let v = verdict(&none, &[lock(100, 0.1)]);
        assert!(
            v.contains("**missed in 1 of 1 flights** (no tick measured)"),
            "{v}"
        );
        assert!(v.contains("at 10 Hz: not flown"), "{v}");
    }

    #[test]
    fn the_table_lists_each_cases_runs_and_its_lock_step() {
        let cases = [case(
            10,
            "zenoh",
            vec![flight(Some(1.0), 0.166, 0), flight(None, 0.17, 4)],
        )];
        let t = table(&cases, &[lock(10, 0.1655)]);
        let row = t.lines().nth(2).unwrap();
        assert_eq!(
            row,
            "| 10 Hz zenoh | 0.500 / 1.000 / 2.000; - | 0.500 / 1.000 / 2.000; - | 0 of 176; 4 \
             of 176 | 0.1660; 0.1700 (lock-step 0.1655) | 0.01; 0.01 | transport 0.400; - |"
        );
    }

    #[test]
    fn the_command_line_regenerates_the_run() {
        let mut o = Options {
            runs: 2,
            rates: vec![10, 100],
            loops: None,
            flights: RunArgs::default(),
        };
        assert_eq!(
            command_line(&o, 2, &[10, 100]),
            "flatflow bench realtime --runs 2"
        );
        o.loops = Some(5);
        o.flights = RunArgs {
            rt_priority: Some(50),
            run: vec!["--physics-hz".into(), "4000".into()],
        };
        assert_eq!(
            command_line(&o, 1, &[10]),
            "flatflow bench realtime --runs 1 --rates 10 --loops 5 --rt-priority 50 -- \
             --physics-hz 4000"
        );
        o.rates = vec![10, 50];
        assert!(check(&o)
            .unwrap_err()
            .to_string()
            .contains("--rates takes 10 and 100"));
    }
}
