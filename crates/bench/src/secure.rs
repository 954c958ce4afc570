//! Mutual TLS with access control against plain TCP, in lock-step through a zenoh router:
//! the six services as `flatflow service` processes, clients of one `flatflow router` (TLS:
//! the router enforcing the topic table's policy), fly test-1 with constrained FMPC for a
//! number of loops; the variants alternate run by run. The factor is simulated
//! seconds (the bag's last `/plant/clock`) per wall second from the services' start to the
//! last one's exit, start-up and handshake included.

use crate::judge::spread;
use crate::output::{group, point_chart};
use crate::run::{failed, flatflow, log_file, log_tail, output, spawn, Guard, STDERR_LINES};
use crate::{BenchError, Context, Outcome, Result};
use flatflow_analysis::table::Table;
use flatflow_bag::Bag;
use flatflow_msgs::ServiceKind;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// How long a router may take to say READY.
const READY_LIMIT: Duration = Duration::from_secs(30);

/// `flatflow bench secure`.
#[derive(Debug, Clone, clap::Args)]
pub struct Options {
    /// Flights per variant; --quick: 1.
    #[arg(long, default_value_t = 5)]
    pub runs: usize,
    /// Loops of test-1 per flight; --quick: 1.
    #[arg(long, default_value_t = 10)]
    pub loops: u32,
}

/// The two ways to the router.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
enum Variant {
    /// Plain TCP, no access control.
    Plain,
    /// Mutual TLS, the router enforcing the access-control policy.
    Tls,
}

impl Variant {
    fn label(self) -> &'static str {
        match self {
            Variant::Plain => "plain TCP",
            Variant::Tls => "mutual TLS + ACL",
        }
    }
}

/// One variant's flights.
#[derive(Debug, Clone, serde::Serialize)]
struct Series {
    variant: Variant,
    factors: Vec<f64>,
    wall_s: Vec<f64>,
    simulated_s: Vec<f64>,
}

/// Where the identities and the run file are.
struct Setup {
    certs: PathBuf,
    run_file: PathBuf,
}

/// Flies the runs and tabulates min / median / max factor per variant.
pub fn run(ctx: &mut Context<'_>, o: &Options) -> Result<Outcome> {
    let (runs, loops) = if ctx.quick { (1, 1) } else { (o.runs, o.loops) };
    if runs == 0 || loops == 0 {
        return Err(BenchError::Options(
            "--runs and --loops must be at least 1".into(),
        ));
    }
    let setup = setup(&ctx.exe, &ctx.scratch, loops)?;
    let mut series = [Variant::Plain, Variant::Tls].map(|variant| Series {
        variant,
        factors: Vec::new(),
        wall_s: Vec::new(),
        simulated_s: Vec::new(),
    });
    ctx.progress.start(runs * series.len());
    for i in 1..=runs {
        for s in series.iter_mut() {
            ctx.progress
                .flying(&format!("{}, run {i}", s.variant.label()));
            let (wall, simulated) = fly(ctx, s.variant, &setup, i)?;
            s.wall_s.push(wall);
            s.simulated_s.push(simulated);
            s.factors.push(simulated / wall);
            ctx.progress.flown();
        }
    }
    ctx.progress.finish();
    Ok(outcome(runs, loops, &series))
}

/// `flatflow certs` and `flatflow config`, under `dir`.
fn setup(exe: &Path, dir: &Path, loops: u32) -> Result<Setup> {
    std::fs::create_dir_all(dir).map_err(|e| BenchError::io(dir.display().to_string(), e))?;
    let certs = dir.join("certs");
    output(flatflow(exe, ["certs"]).arg(&certs), "`flatflow certs`")?;
    let run_file = dir.join("run.toml");
    let mut config = flatflow(
        exe,
        ["config", "--trajectory", "1", "--constrained", "--loops"],
    );
    config.arg(loops.to_string()).arg("--out").arg(&run_file);
    output(&mut config, "`flatflow config`")?;
    Ok(Setup { certs, run_file })
}

/// A free TCP port on the loopback interface (the OS's pick, released at once).
fn free_port() -> Result<u16> {
    let listener = std::net::TcpListener::bind("127.0.0.1:0")
        .map_err(|e| BenchError::io("a free port on 127.0.0.1", e))?;
    let port = listener
        .local_addr()
        .map_err(|e| BenchError::io("a free port on 127.0.0.1", e))?
        .port();
    Ok(port)
}

/// Where a flight's processes meet: the router's endpoint, the namespace, the identities
/// (with TLS).
struct Link<'a> {
    endpoint: String,
    namespace: String,
    certs: Option<&'a Path>,
}

/// One flight: (wall seconds, simulated seconds).
fn fly(ctx: &Context<'_>, variant: Variant, setup: &Setup, i: usize) -> Result<(f64, f64)> {
    let exe = &ctx.exe;
    let tls = variant == Variant::Tls;
    let scheme = if tls { "tls" } else { "tcp" };
    let link = Link {
        endpoint: format!("{scheme}/127.0.0.1:{}", free_port()?),
        namespace: format!("bench{variant:?}{i}x{}", std::process::id()).to_lowercase(),
        certs: tls.then_some(setup.certs.as_path()),
    };
    let mut processes = Guard::default();
    start_router(exe, &link, &ctx.scratch, &mut processes)?;
    let bag = ctx.scratch.join(format!("{scheme}.mcap"));
    let start = Instant::now();
    for kind in ServiceKind::ALL {
        let name = kind.name();
        let mut cmd = flatflow(
            exe,
            ["service", name, "--transport", "zenoh", "--mode", "client"],
        );
        cmd.args(["--connect", &link.endpoint, "--namespace", &link.namespace]);
        if let Some(certs) = link.certs {
            cmd.arg("--tls").arg(certs);
        }
        cmd.arg("--config").arg(&setup.run_file);
        if kind == ServiceKind::Logger {
            cmd.arg("--bag").arg(&bag);
        }
        let err = log_file(&ctx.scratch.join(format!("{name}.err")))?;
        cmd.stdout(Stdio::null()).stderr(err);
        let child = spawn(&mut cmd, &format!("`flatflow service {name}`"))?;
        processes.0.push(child);
    }
    let which = format!("{}, run {i}", variant.label());
    wait_services(&mut processes, &ctx.scratch, &which)?;
    let wall = start.elapsed().as_secs_f64();
    drop(processes);
    Ok((wall, simulated_s(&bag)?))
}

/// Waits for the services (after the router), which end on their own (lock-step and start-up
/// timeouts); the first that fails is the error.
fn wait_services(processes: &mut Guard, logs: &Path, which: &str) -> Result<()> {
    for (kind, child) in ServiceKind::ALL.iter().zip(processes.0.iter_mut().skip(1)) {
        let name = kind.name();
        let status = child
            .wait()
            .map_err(|e| BenchError::io(format!("waiting for the {name}"), e))?;
        if !status.success() {
            let what = format!("`flatflow service {name}` ({which})");
            let stderr = log_tail(&logs.join(format!("{name}.err")), STDERR_LINES);
            return Err(failed(&what, status, &stderr));
        }
    }
    Ok(())
}

/// Starts the router into `processes` and waits for its READY line (its stdout is read to
/// its end by a thread, so that it never blocks on a full pipe).
fn start_router(exe: &Path, link: &Link, logs: &Path, processes: &mut Guard) -> Result<()> {
    let what = "`flatflow router`";
    let mut cmd = flatflow(exe, ["router", "--listen", &link.endpoint]);
    if let Some(certs) = link.certs {
        cmd.args(["--namespace", &link.namespace, "--tls"])
            .arg(certs);
    }
    cmd.stdout(Stdio::piped())
        .stderr(log_file(&logs.join("router.err"))?);
    let mut child = spawn(&mut cmd, what)?;
    let stdout = child.stdout.take().expect("stdout is piped");
    processes.0.push(child);
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if line.trim() == "READY router" {
                let _ = tx.send(());
            }
        }
    });
    rx.recv_timeout(READY_LIMIT).map_err(|_| {
        let stderr = log_tail(&logs.join("router.err"), STDERR_LINES);
        BenchError::output(
            what,
            format!("no READY within {READY_LIMIT:?}; its stderr:\n{stderr}"),
        )
    })
}

/// Simulated seconds of a flight: the log time of the bag's last `/plant/clock`.
fn simulated_s(bag: &Path) -> Result<f64> {
    let what = bag.display().to_string();
    let b = Bag::open(bag).map_err(|e| BenchError::output(&what, e.to_string()))?;
    let last = b
        .on(flatflow_msgs::topics::CLOCK.name)
        .map(|m| m.log_time_ns)
        .max();
    match last {
        Some(ns) if ns > 0 => Ok(ns as f64 * 1e-9),
        _ => Err(BenchError::output(what, "no /plant/clock after time 0")),
    }
}

/// What mutual TLS + ACL costs, % of plain TCP's median factor (negative: it was faster).
fn cost_pct(plain_median: f64, tls_median: f64) -> f64 {
    (plain_median - tls_median) / plain_median * 100.0
}

fn outcome(runs: usize, loops: u32, series: &[Series]) -> Outcome {
    let mut table = Table::numeric("variant", ["min", "median", "max", "wall s of each run"]);
    let mut groups = Vec::new();
    for (k, s) in series.iter().enumerate() {
        let label = s.variant.label().to_owned();
        let (lo, mid, hi) = spread(&s.factors);
        let walls: Vec<String> = s.wall_s.iter().map(|w| format!("{w:.2}")).collect();
        table.row([
            label.clone(),
            format!("{lo:.1}x"),
            format!("{mid:.1}x"),
            format!("{hi:.1}x"),
            walls.join(", "),
        ]);
        groups.push(group(label, k % 2, s.factors.clone()));
    }
    let title = format!("Lock-step through a zenoh router, test-1 x {loops}, constrained FMPC");
    let legend = [Variant::Plain.label(), Variant::Tls.label()];
    Outcome {
        command: format!("flatflow bench secure --runs {runs} --loops {loops}"),
        figures: serde_json::json!({ "runs": runs, "loops": loops, "series": series }),
        table: table.finish(),
        verdict: verdict(&series[0].factors, &series[1].factors),
        chart: point_chart(&title, "simulated s per wall s", groups, &legend),
    }
}

/// No target (BENCHMARKS.md, "Security"): the cost of TLS + ACL at the median, said as it is.
fn verdict(plain: &[f64], tls: &[f64]) -> String {
    let (p, t) = (spread(plain).1, spread(tls).1);
    let cost = cost_pct(p, t);
    match cost >= 0.0 {
        true => format!(
            "no target; mutual TLS + ACL costs {cost:.1} % of plain TCP's median factor \
             ({t:.1}x against {p:.1}x)."
        ),
        false => format!(
            "no target; no cost measured: the median factor of mutual TLS + ACL is {:.1} % \
             above plain TCP's ({t:.1}x against {p:.1}x).",
            -cost
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cost_is_the_share_of_the_plain_median_lost() {
        assert!((cost_pct(100.0, 97.0) - 3.0).abs() < 1e-12);
        assert!((cost_pct(80.0, 84.0) + 5.0).abs() < 1e-12);
        assert_eq!(
            verdict(&[90.0, 100.0, 110.0], &[95.0, 80.0, 90.0]),
            "no target; mutual TLS + ACL costs 10.0 % of plain TCP's median factor (90.0x against 100.0x)."
        );
        assert_eq!(
            verdict(&[80.0], &[84.0]),
            "no target; no cost measured: the median factor of mutual TLS + ACL is 5.0 % above \
             plain TCP's (84.0x against 80.0x)."
        );
    }

    #[test]
    fn a_free_port_is_free_to_bind() {
        let port = free_port().unwrap();
        assert!(port > 0);
        std::net::TcpListener::bind(("127.0.0.1", port)).unwrap();
    }
}
