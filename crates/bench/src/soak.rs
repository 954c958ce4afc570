//! A long real-time flight: test-1 looped for `--minutes` of wall clock with FMPC-c at 10 Hz
//! (or what the run arguments say), services as processes over iceoryx2 or zenoh. While it
//! flies, every service process (a child of `flatflow run`) is read from /proc: its memory
//! and open files some seconds in and at its last reading. Afterwards: the flight must end
//! well (the logger fails the run on any message lost against the publishers' reports, which
//! are checked again here from the bag), and `/plant/realtime` gives per 5 minutes of flight
//! time the p50 / p99 / max to the plant and end to end, the failsafe ticks and the CPU time
//! the hypervisor stole.

mod procs;
mod windows;

use crate::judge::{latency, met, met_in, range, target_ms, within_target};
use crate::machine::stolen_cpu_s;
use crate::output::{group, point_chart, CommandLine};
use crate::run::{failed, flatflow, log_file, log_tail, number, parse_json, spawn};
use crate::run::{Guard, RunArgs, STDERR_LINES};
use crate::{BenchError, Context, Outcome, Result};
use flatflow_analysis::table::Table;
use flatflow_analysis::{AnalysisError, PointChart};
use flatflow_bag::Bag;
use flatflow_msgs::topics;
use procs::Services;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, ExitStatus};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};
use windows::{failsafe_ticks, windows, Failsafe, Window};

/// A service's memory may grow this much from its first reading to its last, %.
const RSS_GROWTH_PCT: f64 = 5.0;

/// Flight time per latency window, s.
const WINDOW_S: f64 = 300.0;

/// Failsafe ticks listed (each with its command's age).
const FAILSAFE_SHOWN: usize = 20;

/// How often the flight is looked at while it flies.
const POLL: Duration = Duration::from_millis(100);

/// Seconds of wall clock a loop of test-1 adds, and the rest of a flight (take-off,
/// settling, start and end of the services).
const LOOP_S: f64 = 15.5;
const START_S: f64 = 2.5;

/// `flatflow bench soak`.
#[derive(Debug, Clone, clap::Args)]
pub struct Options {
    /// Minutes of wall clock to fly (test-1 looped; a loop adds about 15.5 s).
    #[arg(long, default_value_t = 30)]
    pub minutes: u32,
    /// Loops of test-1 instead of --minutes; --quick: 1 (about 18 s).
    #[arg(long)]
    pub loops: Option<u32>,
    /// Transport between the service processes.
    #[arg(long, default_value = "iceoryx2", value_parser = ["iceoryx2", "zenoh"])]
    pub transport: String,
    /// Copy the flight's bag into this directory as soak.mcap (also when the flight fails).
    #[arg(long, value_name = "DIR")]
    pub keep: Option<PathBuf>,
    /// The flight's `flatflow run` options (e.g. `-- --rate 100 --horizon 100`).
    #[command(flatten)]
    pub flight: RunArgs,
}

/// When the services are read: every `every_s` from the start, the first reading kept the
/// one at or after `first_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Sampling {
    first_s: f64,
    every_s: f64,
}

/// Every 10 s, the first reading 20 s in (the services started and settled); for a flight of
/// under 80 s, a quarter and an eighth of it, so that a short flight is read too.
fn sampling(loops: u32) -> Sampling {
    let flight_s = LOOP_S * f64::from(loops) + START_S;
    Sampling {
        first_s: (flight_s / 4.0).min(20.0),
        every_s: (flight_s / 8.0).min(10.0),
    }
}

/// A reported topic: published as its publishers said, recorded in the bag.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
struct TopicMessages {
    topic: String,
    published: u64,
    recorded: u64,
}

/// What the flight gave.
#[derive(Debug, Clone, Serialize)]
struct Soak {
    loops: u32,
    wall_s: f64,
    ticks: usize,
    failsafe_ticks: usize,
    messages: Vec<TopicMessages>,
    lost: u64,
    services: Services,
    windows: Vec<Window>,
    failsafe: Vec<Failsafe>,
}

/// Flies the soak and tabulates it.
pub fn run(ctx: &mut Context<'_>, o: &Options) -> Result<Outcome> {
    if o.minutes == 0 || o.loops == Some(0) {
        return Err(BenchError::Options(
            "--minutes and --loops must be at least 1".into(),
        ));
    }
    let loops = match (ctx.quick, o.loops) {
        (true, _) => 1,
        (false, Some(l)) => l,
        (false, None) => loops_for(o.minutes),
    };
    ctx.progress.start(1);
    ctx.progress.flying(&format!(
        "test-1 x {loops} in real time over {}",
        o.transport
    ));
    let bag = ctx.scratch.join("soak.mcap");
    let mut steal = vec![steal_sample()];
    let flown = fly(ctx, o, loops, &mut steal);
    steal.push(steal_sample());
    // A failed flight's bag is kept too, and its error is the one said.
    let kept = o.keep.as_deref().map_or(Ok(()), |dir| keep(&bag, dir));
    let (summary, services) = flown?;
    kept?;
    ctx.progress.flown();
    ctx.progress.finish();
    let soak = read_bag(&bag, loops, &summary, services, &steal)?;
    Ok(outcome(o, &soak))
}

/// Loops of test-1 for `minutes` of wall clock, a loop adding [`LOOP_S`] (15.5 s), rounded up.
fn loops_for(minutes: u32) -> u32 {
    // Enough whole loops to last the minutes, at least one (2 loops per 31 s).
    (minutes * 120).div_ceil(31).max(1)
}

/// (Unix ns, CPU-s stolen since boot) now.
fn steal_sample() -> (u64, f64) {
    let now = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap_or_default();
    (now.as_nanos() as u64, stolen_cpu_s())
}

/// Flies `flatflow run`, reading its services while it lives; its JSON summary and the
/// services' readings, or the error of a flight that failed.
fn fly(
    ctx: &Context<'_>,
    o: &Options,
    loops: u32,
    steal: &mut Vec<(u64, f64)>,
) -> Result<(serde_json::Value, Services)> {
    let what = format!("the soak flight over {} (test-1 x {loops})", o.transport);
    let (stdout, stderr) = (ctx.scratch.join("run.json"), ctx.scratch.join("run.err"));
    let mut cmd = flatflow(
        &ctx.exe,
        [
            "run",
            "--realtime",
            "--transport",
            &o.transport,
            "--trajectory",
            "1",
        ],
    );
    cmd.args(["--constrained", "--loops", &loops.to_string(), "--json"])
        .arg("--bag")
        .arg(ctx.scratch.join("soak.mcap"))
        .arg("--report")
        .arg(ctx.scratch.join("report"));
    o.flight.apply(&mut cmd);
    cmd.stdout(log_file(&stdout)?).stderr(log_file(&stderr)?);
    let mut flight = Guard(vec![spawn(&mut cmd, &what)?]);
    let (status, services) = watch(&mut flight.0[0], sampling(loops), steal)?;
    if !status.success() {
        let what = format!("{what} (its logger fails it on any message lost)");
        return Err(failed(&what, status, &log_tail(&stderr, STDERR_LINES)));
    }
    let text =
        std::fs::read(&stdout).map_err(|e| BenchError::io(stdout.display().to_string(), e))?;
    Ok((parse_json(&text, &what)?, services))
}

/// Reads the services of the flight `child` every `sampling.every_s` (and the steal with
/// them) until it ends; how it ended and what was read.
fn watch(
    child: &mut Child,
    sampling: Sampling,
    steal: &mut Vec<(u64, f64)>,
) -> Result<(ExitStatus, Services)> {
    let started = Instant::now();
    let mut services = Services::new(sampling.first_s);
    let mut next_s = 0.0;
    loop {
        let ended = child
            .try_wait()
            .map_err(|e| BenchError::io("waiting for the soak flight", e))?;
        if let Some(status) = ended {
            return Ok((status, services));
        }
        let t_s = started.elapsed().as_secs_f64();
        if t_s >= next_s {
            steal.push(steal_sample());
            for (name, reading) in procs::services_of(child.id(), t_s) {
                services.add(&name, reading);
            }
            next_s += sampling.every_s;
        }
        std::thread::sleep(POLL);
    }
}

fn keep(bag: &Path, dir: &Path) -> Result<()> {
    if !bag.exists() {
        return Ok(());
    }
    let to = dir.join("soak.mcap");
    std::fs::create_dir_all(dir)
        .and_then(|()| std::fs::copy(bag, &to))
        .map(drop)
        .map_err(|e| BenchError::io(to.display().to_string(), e))
}

/// The bag's real-time records and message counts, with what was read while it flew.
fn read_bag(
    path: &Path,
    loops: u32,
    summary: &serde_json::Value,
    services: Services,
    steal: &[(u64, f64)],
) -> Result<Soak> {
    let bag = Bag::open(path).map_err(AnalysisError::Open)?;
    let decode_err = |source| AnalysisError::Bag {
        path: path.to_owned(),
        source,
    };
    let diags = bag.decode(&topics::REALTIME).map_err(decode_err)?;
    let reports = bag.decode(&topics::REPORT).map_err(decode_err)?;
    if diags.is_empty() {
        return Err(BenchError::output(
            path.display().to_string(),
            "the bag has no /plant/realtime records",
        ));
    }
    let published = reports.iter().flat_map(|r| r.entries());
    let messages = messages(published, &bag.topics());
    Ok(Soak {
        loops,
        wall_s: number(summary, "/wall_s", "the soak flight's summary")?,
        ticks: diags.len(),
        failsafe_ticks: diags.iter().filter(|d| d.failsafe == 1).count(),
        lost: messages
            .iter()
            .map(|m| m.published.saturating_sub(m.recorded))
            .sum(),
        messages,
        services,
        windows: windows(&diags, WINDOW_S, steal),
        failsafe: failsafe_ticks(&diags, FAILSAFE_SHOWN),
    })
}

/// Per reported topic, what its publishers said they published (summed) against what the
/// bag holds: the logger's own check, made again from the bag.
fn messages<'a>(
    published: impl Iterator<Item = (&'a str, u64)>,
    recorded: &BTreeMap<String, usize>,
) -> Vec<TopicMessages> {
    let mut by_topic: BTreeMap<&str, u64> = BTreeMap::new();
    for (topic, n) in published {
        *by_topic.entry(topic).or_default() += n;
    }
    by_topic
        .into_iter()
        .map(|(topic, published)| TopicMessages {
            topic: topic.to_owned(),
            published,
            recorded: recorded.get(topic).copied().unwrap_or(0) as u64,
        })
        .collect()
}

fn outcome(o: &Options, s: &Soak) -> Outcome {
    Outcome {
        command: command_line(o, s.loops),
        figures: serde_json::json!({
            "transport": o.transport,
            "window_s": WINDOW_S,
            "flight": o.flight,
            "soak": s,
        }),
        table: format!(
            "{}\n{}{}",
            services_table(&s.services),
            windows_table(&s.windows),
            failsafe_line(&s.failsafe)
        ),
        verdict: verdict(&o.transport, s),
        chart: chart(&s.windows),
    }
}

fn services_table(services: &Services) -> String {
    let mut t = Table::numeric(
        "service",
        [
            "RSS first -> last (KiB)",
            "change",
            "open files first -> last",
        ],
    );
    for (name, first, last) in services.pairs() {
        t.row([
            name.to_owned(),
            format!("{} -> {}", first.rss_kib, last.rss_kib),
            format!("{:+.1} %", growth_pct(first.rss_kib, last.rss_kib)),
            format!("{} -> {}", first.open_files, last.open_files),
        ]);
    }
    t.finish()
}

fn windows_table(windows: &[Window]) -> String {
    let mut t = Table::numeric(
        "window (min)",
        [
            "ticks",
            "to the plant p50 / p99 / max (ms)",
            "end to end p50 / p99 / max (ms)",
            "failsafe ticks",
            "stolen CPU-s",
        ],
    );
    for w in windows {
        t.row([
            w.label(),
            w.ticks.to_string(),
            latency(w.to_the_plant),
            latency(w.end_to_end),
            w.failsafe_ticks.to_string(),
            format!("{:.2}", w.stolen_cpu_s),
        ]);
    }
    t.finish()
}

/// The first failsafe ticks, each with its command's age (nothing when there was none).
fn failsafe_line(failsafe: &[Failsafe]) -> String {
    if failsafe.is_empty() {
        return String::new();
    }
    let ticks: Vec<String> = failsafe
        .iter()
        .map(|f| format!("{} ({} ticks old)", f.tick, f.command_age_ticks))
        .collect();
    format!(
        "\nThe first {} failsafe ticks, with their command's age: {}.\n",
        ticks.len(),
        ticks.join(", ")
    )
}

/// Growth from `first` to `last`, % of `first` (0 for nothing to grow from).
fn growth_pct(first: u64, last: u64) -> f64 {
    if first == 0 {
        return 0.0;
    }
    (last as f64 - first as f64) / first as f64 * 100.0
}

/// Losses, failsafe, memory and files, and latency per window, each met or missed with the
/// measured values.
fn verdict(transport: &str, s: &Soak) -> String {
    let published: u64 = s.messages.iter().map(|m| m.published).sum();
    let loss = match s.lost {
        0 => format!("({published} of {published} recorded)"),
        n => format!("({n} of {published} lost)"),
    };
    [
        format!("{:.1} min flown, test-1 x {}", s.wall_s / 60.0, s.loops),
        format!("no message lost: {} {loss}", met(s.lost == 0)),
        format!(
            "no failsafe: {} ({} of {} ticks)",
            met(s.failsafe_ticks == 0),
            s.failsafe_ticks,
            s.ticks
        ),
        memory_verdict(&s.services),
        window_verdict(transport, &s.windows),
    ]
    .join("; ")
        + "."
}

fn memory_verdict(services: &Services) -> String {
    let pairs = services.pairs();
    let growth = |p: &(&str, procs::Reading, procs::Reading)| growth_pct(p.1.rss_kib, p.2.rss_kib);
    let Some(most) = pairs.iter().max_by(|a, b| growth(a).total_cmp(&growth(b))) else {
        return "RSS growth: no service was read".into();
    };
    let grown: Vec<String> = pairs
        .iter()
        .filter(|p| p.2.open_files > p.1.open_files)
        .map(|p| format!("{} {} -> {}", p.0, p.1.open_files, p.2.open_files))
        .collect();
    let files = match grown.len() {
        0 => "no service's open files grew".to_owned(),
        _ => format!("open files grew: {}", grown.join(", ")),
    };
    format!(
        "RSS growth under {RSS_GROWTH_PCT} % in each of {} services: {} (most: {} {:+.1} %); \
         {files}",
        pairs.len(),
        met(growth(most) < RSS_GROWTH_PCT),
        most.0,
        growth(most)
    )
}

fn window_verdict(transport: &str, windows: &[Window]) -> String {
    let p99 = |w: &Window| w.to_the_plant.map(|l| l.p99_ms);
    let met = windows
        .iter()
        .filter(|w| within_target(transport, p99(w)) == Some(true))
        .count();
    let measured: Vec<f64> = windows.iter().filter_map(p99).collect();
    let measured = match measured.is_empty() {
        true => "no tick measured".to_owned(),
        false => format!("{} ms", range(&measured, 3)),
    };
    let target = target_ms(transport).expect("the soak's transports have targets");
    format!(
        "p99 to the plant under {target} ms over {transport}: {} ({measured})",
        met_in(met, windows.len(), "windows")
    )
}

/// p99 to the plant per window.
fn chart(windows: &[Window]) -> Option<PointChart> {
    let groups = (windows.iter())
        .map(|w| {
            group(
                w.label(),
                0,
                w.to_the_plant.map(|l| l.p99_ms).into_iter().collect(),
            )
        })
        .collect();
    let title = "Soak: p99 measurement to command at the plant, per 5 min";
    point_chart(title, "ms", groups, &[])
}

/// The command, with `--minutes` when the loops are what it makes of them, else `--loops`.
fn command_line(o: &Options, loops: u32) -> String {
    let line = match loops_for(o.minutes) == loops {
        true => CommandLine::new("soak").arg("--minutes", o.minutes),
        false => CommandLine::new("soak").arg("--loops", loops),
    };
    line.arg("--transport", &o.transport)
        .opt("--keep", o.keep.as_ref().map(|k| k.display()))
        .run_args(&o.flight)
}

#[cfg(test)]
mod tests {
    use super::procs::Reading;
    use super::*;
    use flatflow_analysis::HopStats;

    fn options() -> Options {
        Options {
            minutes: 30,
            loops: None,
            transport: "iceoryx2".into(),
            keep: None,
            flight: RunArgs::default(),
        }
    }

    fn window(p99_ms: Option<f64>) -> Window {
        let l = p99_ms.map(|p| HopStats {
            p50_ms: p / 2.0,
            p99_ms: p,
            max_ms: p * 3.0,
            slowest_mean_ms: p * 2.0,
        });
        Window {
            from_min: 0.0,
            to_min: 5.0,
            flown_s: 299.9,
            partial: false,
            ticks: 3000,
            measured_ticks: 3000,
            failsafe_ticks: 0,
            to_the_plant: l,
            end_to_end: l,
            stolen_cpu_s: 0.1,
        }
    }

    fn soak(lost: u64, failsafe_ticks: usize, windows: Vec<Window>) -> Soak {
        let mut services = Services::new(20.0);
        for (name, first, last, files) in [("logger", 1000, 1030, 20), ("plant", 2000, 2000, 12)] {
            let at = |t_s, rss_kib, open_files| Reading {
                t_s,
                rss_kib,
                open_files,
            };
            services.add(name, at(20.0, first, 12));
            services.add(name, at(1800.0, last, files));
        }
        Soak {
            loops: 117,
            wall_s: 1830.0,
            ticks: 18_000,
            failsafe_ticks,
            messages: vec![TopicMessages {
                topic: "/plant/clock".into(),
                published: 18_000,
                recorded: 18_000 - lost,
            }],
            lost,
            services,
            windows,
            failsafe: Vec::new(),
        }
    }

    #[test]
    fn the_verdict_says_each_target_met_or_missed_with_what_was_measured() {
        let s = soak(
            0,
            0,
            vec![window(Some(0.4)), window(Some(0.6)), window(None)],
        );
        assert_eq!(
            verdict("iceoryx2", &s),
            "30.5 min flown, test-1 x 117; no message lost: **met** (18000 of 18000 recorded); \
             no failsafe: **met** (0 of 18000 ticks); RSS growth under 5 % in each of 2 \
             services: **met** (most: logger +3.0 %); open files grew: logger 12 -> 20; p99 to \
             the plant under 0.5 ms over iceoryx2: **met in 1 of 3 windows** (0.400-0.600 ms)."
        );
        let s = soak(7, 2, vec![window(Some(2.0))]);
        let v = verdict("zenoh", &s);
        assert!(
            v.contains("no message lost: **missed** (7 of 18000 lost)"),
            "{v}"
        );
        assert!(
            v.contains("no failsafe: **missed** (2 of 18000 ticks)"),
            "{v}"
        );
        assert!(
            v.contains("under 1.5 ms over zenoh: **missed in 1 of 1 windows** (2.000 ms)"),
            "{v}"
        );
    }

    #[test]
    fn memory_beyond_the_bound_is_a_miss_and_unchanged_files_are_said_so() {
        let mut services = Services::new(0.0);
        let at = |t_s, rss_kib| Reading {
            t_s,
            rss_kib,
            open_files: 9,
        };
        services.add("controller", at(0.0, 1000));
        services.add("controller", at(9.0, 1100));
        assert_eq!(
            memory_verdict(&services),
            "RSS growth under 5 % in each of 1 services: **missed** (most: controller +10.0 %); \
             no service's open files grew"
        );
        assert_eq!(
            memory_verdict(&Services::new(0.0)),
            "RSS growth: no service was read"
        );
    }

    #[test]
    fn messages_are_summed_per_reported_topic_against_the_bag() {
        let recorded = BTreeMap::from([("/a".to_owned(), 10), ("/tf".to_owned(), 99)]);
        let published = [("/a", 6), ("/b", 3), ("/a", 4)];
        let m = messages(published.into_iter(), &recorded);
        let got: Vec<(&str, u64, u64)> = m
            .iter()
            .map(|m| (m.topic.as_str(), m.published, m.recorded))
            .collect();
        assert_eq!(got, [("/a", 10, 10), ("/b", 3, 0)]);
    }

    #[test]
    fn minutes_become_loops_and_the_command_says_which_was_asked() {
        assert_eq!(loops_for(30), 117);
        assert_eq!(loops_for(1), 4);
        let mut o = options();
        assert_eq!(
            command_line(&o, 117),
            "flatflow bench soak --minutes 30 --transport iceoryx2"
        );
        o.flight = RunArgs {
            rt_priority: Some(50),
            run: vec!["--rate".into(), "100".into()],
        };
        o.keep = Some("/tmp/kept".into());
        assert_eq!(
            command_line(&o, 1),
            "flatflow bench soak --loops 1 --transport iceoryx2 --keep /tmp/kept --rt-priority \
             50 -- --rate 100"
        );
    }

    #[test]
    fn a_long_flight_is_read_every_10_s_from_20_s_in_and_a_short_one_sooner() {
        let long = sampling(117);
        assert_eq!((long.first_s, long.every_s), (20.0, 10.0));
        let short = sampling(1);
        assert_eq!((short.first_s, short.every_s), (4.5, 2.25));
    }
}
