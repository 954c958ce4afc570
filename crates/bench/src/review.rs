//! Reviewing bags in Foxglove: how long `flatflow replay --foxglove` takes to serve a bag,
//! how long a seek takes as a protocol client sees it (from a pause with nothing in flight,
//! the request to its answer and to the first message at the stamp: the client
//! `clients/python/examples/foxglove_playback.py seeks`, run from the repository's root), and how long `flatflow review` takes to fly a what-if and
//! serve both flights; on a flight of test trajectory 1 (one loop, 15.6 s) and a 30-minute
//! one (its loops), with each server's peak memory.

use crate::output::CommandLine;
use crate::run::{flatflow, output, project_python, spawn, Guard};
use crate::{BenchError, Context, Outcome, Result};
use flatflow_analysis::percentile;
use flatflow_analysis::table::Table;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Stdio};
use std::time::Instant;

/// The protocol client, relative to the repository's root.
const CLIENT: &str = "clients/python/examples/foxglove_playback.py";
/// How long a server may take to say it serves (a 30-minute what-if takes tens of seconds).
const SERVE_WITHIN: std::time::Duration = std::time::Duration::from_secs(600);

/// `flatflow bench review`.
#[derive(Debug, Clone, clap::Args)]
pub struct Options {
    /// Loops of test trajectory 1 in the long bag (116: 30 minutes); --quick: no long bag.
    #[arg(long, default_value_t = 116)]
    pub long_loops: u32,
    /// Seeks timed per bag; --quick: 3.
    #[arg(long, default_value_t = 20)]
    pub seeks: usize,
}

/// One bag's figures.
#[derive(Debug, Clone, serde::Serialize)]
struct Row {
    loops: u32,
    simulated_s: f64,
    bag_mb: f64,
    messages: u64,
    served_after_s: f64,
    seek_ms: Vec<f64>,
    answer_ms: Vec<f64>,
    server_peak_mb: f64,
    whatif_ready_s: f64,
    whatif_peak_mb: f64,
}

/// Flies the bags, serves each, times the seeks and the what-if.
pub fn run(ctx: &mut Context<'_>, o: &Options) -> Result<Outcome> {
    if !Path::new(CLIENT).is_file() {
        return Err(BenchError::Options(format!(
            "{CLIENT} not found: run this benchmark from the repository's root"
        )));
    }
    let seeks = if ctx.quick { 3 } else { o.seeks.max(1) };
    let sizes = if ctx.quick {
        vec![1]
    } else {
        vec![1, o.long_loops.max(1)]
    };
    let python = project_python()?;
    ctx.progress.start(sizes.len());
    let mut rows = Vec::new();
    for loops in sizes {
        ctx.progress
            .flying(&format!("{loops} loop(s) of test trajectory 1"));
        rows.push(measure(ctx, &python, loops, seeks)?);
        ctx.progress.flown();
    }
    ctx.progress.finish();
    Ok(outcome(o, ctx.quick, seeks, &rows))
}

fn measure(ctx: &Context<'_>, python: &Path, loops: u32, seeks: usize) -> Result<Row> {
    let bag = ctx.scratch.join(format!("loops-{loops}.mcap"));
    let report = ctx.scratch.join(format!("report-{loops}"));
    let mut fly = flatflow(
        &ctx.exe,
        ["run", "--transport", "inproc", "--trajectory", "1"],
    );
    fly.args(["--loops", &loops.to_string(), "--bag"])
        .arg(&bag)
        .arg("--report")
        .arg(&report);
    output(&mut fly, "the flight to review")?;
    let bag_mb = std::fs::metadata(&bag)
        .map(|m| m.len() as f64 / 1e6)
        .unwrap_or(f64::NAN);

    let replay = [
        "replay",
        bag.to_str().unwrap_or_default(),
        "--transport",
        "inproc",
    ];
    let (served_after_s, server) = serve(ctx, &replay)?;
    let timed = time_seeks(python, &server.url, seeks)?;
    let (seek_ms, answer_ms, range_ns) = (timed.latencies_ms, timed.answer_ms, timed.range_ns);
    let messages = server.messages;
    let server_peak_mb = server.stop();

    let review = [
        "review",
        bag.to_str().unwrap_or_default(),
        "--controller",
        "pd",
    ];
    let (whatif_ready_s, whatif) = serve(ctx, &[&review[..], &["--paused"]].concat())?;
    let whatif_peak_mb = whatif.stop();
    Ok(Row {
        loops,
        simulated_s: range_ns.1.saturating_sub(range_ns.0) as f64 * 1e-9,
        bag_mb,
        messages,
        served_after_s,
        seek_ms,
        answer_ms,
        server_peak_mb,
        whatif_ready_s,
        whatif_peak_mb,
    })
}

/// A Foxglove server of ours, serving.
struct Server {
    guard: Guard,
    url: String,
    messages: u64,
}

impl Server {
    /// Stops it (SIGTERM); its peak resident memory, MB.
    fn stop(mut self) -> f64 {
        let pid = self.guard.0.first().map(Child::id).unwrap_or_default();
        let peak = peak_rss_mb(pid);
        drop(std::mem::take(&mut self.guard));
        peak
    }
}

/// Starts `flatflow ARGS --foxglove 127.0.0.1:0`; the seconds until it says it serves.
fn serve(ctx: &Context<'_>, args: &[&str]) -> Result<(f64, Server)> {
    let what = format!("flatflow {}", args[0]);
    let mut cmd = flatflow(&ctx.exe, args);
    cmd.args(["--foxglove", "127.0.0.1:0"])
        .stderr(Stdio::piped());
    let started = Instant::now();
    let mut child = spawn(&mut cmd, &what)?;
    let stderr = child.stderr.take().expect("stderr piped");
    let guard = Guard(vec![child]);
    // Its stderr is read on a thread to the end, so that it never blocks on a full pipe.
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for l in BufReader::new(stderr)
            .lines()
            .map_while(std::result::Result::ok)
        {
            let _ = tx.send(l); // after serving starts nobody listens, but the pipe drains
        }
    });
    let mut seen = Vec::new();
    let line = loop {
        match rx.recv_timeout(SERVE_WITHIN) {
            Ok(l) if l.starts_with("Foxglove review: ") => break l,
            Ok(l) => seen.push(l),
            Err(_) => {
                let why = format!("not serving after {SERVE_WITHIN:?}: {seen:?}");
                return Err(BenchError::output(&what, why));
            }
        }
    };
    let after = started.elapsed().as_secs_f64();
    let url = line
        .split_whitespace()
        .nth(2)
        .unwrap_or_default()
        .to_owned();
    let messages = (line.split(", ").nth(1))
        .and_then(|t| t.split_whitespace().next()?.parse().ok())
        .unwrap_or_default();
    Ok((
        after,
        Server {
            guard,
            url,
            messages,
        },
    ))
}

/// What the client's `seeks` prints: per seek, ms to the first message at the stamp and to
/// the answer; the served range.
#[derive(Debug, serde::Deserialize)]
struct Seeks {
    latencies_ms: Vec<f64>,
    answer_ms: Vec<f64>,
    range_ns: (u64, u64),
}

fn time_seeks(python: &Path, url: &str, seeks: usize) -> Result<Seeks> {
    let what = "the playback client's seeks";
    let mut cmd = crate::run::command(python, [CLIENT, "seeks", url]);
    cmd.args(["--count", &seeks.to_string()]);
    let doc = crate::run::json(&mut cmd, what)?;
    serde_json::from_value(doc).map_err(|e| BenchError::output(what, e.to_string()))
}

/// VmHWM of a process, MB (NaN where /proc does not say).
fn peak_rss_mb(pid: u32) -> f64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    (status.lines())
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
        .map_or(f64::NAN, |kb| kb / 1e3)
}

fn outcome(o: &Options, quick: bool, seeks: usize, rows: &[Row]) -> Outcome {
    let mut table = Table::numeric(
        "bag (test trajectory 1)",
        [
            "messages",
            "file",
            "served after",
            "answer median",
            "seek median",
            "p90",
            "max",
        ],
    );
    let mut memory = Table::numeric(
        "bag (test trajectory 1)",
        [
            "replay server peak",
            "what-if ready after",
            "review server peak",
        ],
    );
    for r in rows {
        let p = |q: f64| percentile(&r.seek_ms, q).unwrap_or(f64::NAN);
        let name = format!("{} loop(s), {:.1} s", r.loops, r.simulated_s);
        table.row([
            name.clone(),
            r.messages.to_string(),
            format!("{:.1} MB", r.bag_mb),
            format!("{:.2} s", r.served_after_s),
            format!(
                "{:.1} ms",
                percentile(&r.answer_ms, 50.0).unwrap_or(f64::NAN)
            ),
            format!("{:.1} ms", p(50.0)),
            format!("{:.1} ms", p(90.0)),
            format!("{:.1} ms", p(100.0)),
        ]);
        memory.row([
            name,
            format!("{:.0} MB", r.server_peak_mb),
            format!("{:.2} s", r.whatif_ready_s),
            format!("{:.0} MB", r.whatif_peak_mb),
        ]);
    }
    let last = rows.last();
    let verdict = format!(
        "no target; the longest bag ({:.0} s simulated) served after {:.2} s, its median seek \
         took {:.1} ms from request to the first message at the stamp ({seeks} seeks), and its \
         what-if (the PD controller) was ready after {:.2} s.",
        last.map_or(0.0, |r| r.simulated_s),
        last.map_or(f64::NAN, |r| r.served_after_s),
        last.and_then(|r| percentile(&r.seek_ms, 50.0))
            .unwrap_or(f64::NAN),
        last.map_or(f64::NAN, |r| r.whatif_ready_s),
    );
    Outcome {
        command: match quick {
            true => CommandLine::new("review").flag("--quick").finish(),
            false => (CommandLine::new("review").arg("--long-loops", o.long_loops))
                .arg("--seeks", seeks)
                .finish(),
        },
        figures: serde_json::json!({ "seeks": seeks, "bags": rows }),
        table: format!("{}\n{}", table.finish(), memory.finish()),
        verdict,
        chart: None,
    }
}
