//! The launcher: every service as a child process of `flatflow run --transport ...`.
//!
//! It writes the run configuration to a file every child reads and starts the services in the
//! registry's order (on zenoh the logger first, which the others connect to, then the rest
//! one at a time; on iceoryx2 all at once), waiting for each group's `READY`s; the plant holds its
//! first tick until the start-up handshake says everyone hears everyone. It forwards Ctrl-C / SIGTERM to the children, reports which
//! child failed and why (its exit status and the end of its stderr), and ends every child it
//! started, whatever happens.

use crate::process::{ServiceKind, Transport};
use crate::{Interruption, Result, RuntimeError};
use flatflow_core::config::RunConfig;
use flatflow_service::ServiceOptions;
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

/// What a multi-process run produced.
#[derive(Debug, Clone)]
pub struct LaunchSummary {
    /// The bag.
    pub bag: PathBuf,
    /// Transport used.
    pub transport: Transport,
    /// Wall time, s.
    pub wall_s: f64,
}

/// Launcher settings.
#[derive(Debug, Clone)]
pub struct LaunchOptions {
    /// Transport (iceoryx2 or zenoh).
    pub transport: Transport,
    /// Lock-step timeouts, passed to every service.
    pub service: ServiceOptions,
    /// Namespace; default: unique per run.
    pub namespace: Option<String>,
    /// How long a child may take to print READY.
    pub ready_timeout: Duration,
    /// The `flatflow` binary to start the services with (default: this executable).
    pub exe: Option<PathBuf>,
    /// Where each service's stderr is kept (`<service>.stderr`); default: the run's
    /// temporary directory, removed when the run ends.
    pub logs: Option<PathBuf>,
}

struct Running {
    kind: ServiceKind,
    child: Child,
    stderr: PathBuf,
}

/// Where a listener finds a launched flight's bus.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FlightBus {
    /// iceoryx2 or zenoh.
    pub transport: Transport,
    /// The run's namespace.
    pub namespace: String,
    /// zenoh: the endpoint the logger listens on (a listener connects to it).
    pub zenoh_endpoint: Option<String>,
}

/// Runs one flight with every service in its own process.
pub fn run_processes(
    cfg: &RunConfig,
    bag: &Path,
    o: &LaunchOptions,
    interrupted: Arc<AtomicBool>,
) -> Result<LaunchSummary> {
    run_processes_watched(cfg, bag, o, interrupted, |_| Ok(()))
}

/// [`run_processes`], calling `attach` with the flight's bus before the plant can start (on
/// iceoryx2 before any service, on zenoh once the logger listens). On iceoryx2 a listener
/// attached there hears the flight from its first tick; on zenoh nothing makes the plant wait
/// for it (it is not in the handshake), so it may miss the first messages.
pub fn run_processes_watched(
    cfg: &RunConfig,
    bag: &Path,
    o: &LaunchOptions,
    interrupted: Arc<AtomicBool>,
    attach: impl FnOnce(&FlightBus) -> Result<()>,
) -> Result<LaunchSummary> {
    if o.transport == Transport::Inproc {
        return Err(RuntimeError::LaunchInproc);
    }
    cfg.validate()?;
    let dir = tempfile::Builder::new()
        .prefix("flatflow-run-")
        .tempdir()
        .map_err(RuntimeError::TempDir)?;
    let config = dir.path().join("run.toml");
    std::fs::write(&config, cfg.to_toml()).map_err(|source| RuntimeError::WriteRunConfig {
        path: config.clone(),
        source,
    })?;
    if let Some(parent) = bag.parent() {
        create_dir(parent)?;
    }
    let logs = o.logs.as_deref().unwrap_or(dir.path());
    create_dir(logs)?;
    let namespace = o.namespace.clone().unwrap_or_else(unique_namespace);
    let exe = match &o.exe {
        Some(e) => e.clone(),
        None => std::env::current_exe().map_err(RuntimeError::CurrentExe)?,
    };
    let started = Instant::now();
    let mut children: Vec<Running> = Vec::new();
    let result = (|| {
        // On iceoryx2 everyone at once: the plant's handshake holds the first tick until
        // every service hears every other. On zenoh the logger first (it listens, the others
        // connect to it), then the others one at a time, each once the one before is READY:
        // sessions joining the mesh together left now and then a link of the logger's that
        // never carried hellos (fleets of 8 and more; BENCHMARKS.md, Fleets): most likely the
        // greeter deadlock mended in flatflow_service::handshake, kept as it costs little.
        let zenoh = o.transport == Transport::Zenoh;
        let (first, rest) = ServiceKind::ALL.split_at(usize::from(zenoh));
        let mut group = |kinds: &[ServiceKind], port: u16| -> Result<()> {
            let start = children.len();
            for &kind in kinds {
                let args = child_args(kind, &config, bag, o, &namespace, port);
                children.push(spawn(&exe, kind, &args, logs)?);
            }
            let ready = children[start..]
                .iter_mut()
                .try_for_each(|child| wait_ready(child, o.ready_timeout, &interrupted));
            if ready.as_ref().is_err_and(port_taken) {
                // The logger exited: forget it, so that it can be started again.
                children.truncate(start);
            }
            ready
        };
        let port = on_a_free_port(free_port, |port| group(first, port))?;
        attach(&FlightBus {
            transport: o.transport,
            namespace: namespace.clone(),
            zenoh_endpoint: zenoh.then(|| logger_endpoint(port)),
        })?;
        match zenoh {
            true => rest.chunks(1).try_for_each(|k| group(k, port))?,
            false => group(rest, port)?,
        }
        supervise(&mut children, &interrupted, o.service.timeout)
    })();
    stop_all(&mut children);
    result?;
    Ok(LaunchSummary {
        bag: bag.to_path_buf(),
        transport: o.transport,
        wall_s: started.elapsed().as_secs_f64(),
    })
}

/// `path` and its parents, or the error naming it.
pub(crate) fn create_dir(path: &Path) -> Result<()> {
    std::fs::create_dir_all(path).map_err(|source| RuntimeError::Create {
        path: path.to_path_buf(),
        source,
    })
}

fn unique_namespace() -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    format!("run{}x{nanos:x}", std::process::id())
}

/// How many ports the launcher tries for the logger before it gives up.
const LISTEN_ATTEMPTS: u32 = 3;

/// Whether a service failed because its listening port was taken: between [`free_port`]
/// and the logger's bind another socket may take the port (zenoh peers listen on ports the
/// system picks, and so do outgoing connections); seen once in a fleet of 12.
fn port_taken(e: &RuntimeError) -> bool {
    flatflow_service::error_chain(e).contains("Address already in use")
}

/// Runs `start` (the logger's group) with a port from `pick`, and again with another while
/// the port was taken, [`LISTEN_ATTEMPTS`] times in all; gives the port it started on.
fn on_a_free_port(
    mut pick: impl FnMut() -> Result<u16>,
    mut start: impl FnMut(u16) -> Result<()>,
) -> Result<u16> {
    let mut attempt = 1;
    loop {
        let port = pick()?;
        match start(port) {
            Err(e) if attempt < LISTEN_ATTEMPTS && port_taken(&e) => {
                tracing::warn!("the logger's port {port} was taken; trying another");
                attempt += 1;
            }
            done => return done.map(|()| port),
        }
    }
}

/// A free TCP port on the loopback (the logger listens on it for zenoh peers).
fn free_port() -> Result<u16> {
    let l = std::net::TcpListener::bind("127.0.0.1:0").map_err(RuntimeError::FreePort)?;
    Ok(l.local_addr().map_err(RuntimeError::FreePort)?.port())
}

/// Where the logger of a zenoh flight listens.
fn logger_endpoint(port: u16) -> String {
    format!("tcp/127.0.0.1:{port}")
}

fn child_args(
    kind: ServiceKind,
    config: &Path,
    bag: &Path,
    o: &LaunchOptions,
    ns: &str,
    port: u16,
) -> Vec<String> {
    let mut a = vec![
        "service".into(),
        kind.name().into(),
        "--config".into(),
        config.display().to_string(),
        "--transport".into(),
        o.transport.name().into(),
        "--namespace".into(),
        ns.into(),
        "--timeout".into(),
        format!("{}", o.service.timeout.as_secs_f64()),
    ];
    if let Some(rt) = o.service.realtime {
        a.extend([
            "--realtime".into(),
            "--speed".into(),
            rt.speed.to_string(),
            "--max-command-age".into(),
            rt.max_command_age_ticks.to_string(),
        ]);
        // Each service takes its own rank from P (`flatflow_service::priority_for`).
        if let Some(p) = rt.priority {
            a.extend(["--rt-priority".into(), p.to_string()]);
        }
    }
    if o.transport == Transport::Zenoh {
        // The logger starts first and listens; the others connect to it and find each other
        // through gossip: no multicast needed.
        let endpoint = logger_endpoint(port);
        a.extend([
            if kind == ServiceKind::Logger {
                "--listen"
            } else {
                "--connect"
            }
            .into(),
            endpoint,
        ]);
    }
    if kind == ServiceKind::Logger {
        a.extend(["--bag".into(), bag.display().to_string()]);
    }
    a
}

fn spawn(exe: &Path, kind: ServiceKind, args: &[String], dir: &Path) -> Result<Running> {
    let stderr = dir.join(format!("{}.stderr", kind.name()));
    let file = std::fs::File::create(&stderr).map_err(|source| RuntimeError::Create {
        path: stderr.clone(),
        source,
    })?;
    let child = Command::new(exe)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::from(file))
        .spawn()
        .map_err(|source| RuntimeError::Spawn {
            service: kind.name(),
            exe: exe.to_path_buf(),
            source,
        })?;
    Ok(Running {
        kind,
        child,
        stderr,
    })
}

/// Reads the child's stdout until `READY <name>`, within `limit`.
fn wait_ready(r: &mut Running, limit: Duration, interrupted: &AtomicBool) -> Result<()> {
    let service = r.kind.name();
    let stdout = (r.child.stdout.take()).ok_or(RuntimeError::NoStdout { service })?;
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines() {
            let Ok(line) = line else { break };
            if line.starts_with("READY") {
                let _ = tx.send(());
            }
        }
    });
    let deadline = Instant::now() + limit;
    loop {
        if rx.recv_timeout(Duration::from_millis(50)).is_ok() {
            return Ok(());
        }
        if interrupted.load(Ordering::SeqCst) {
            return Err(RuntimeError::Interrupted {
                while_: Interruption::Starting(service),
            });
        }
        if let Some(status) = try_wait(r)? {
            return Err(failure(r, status));
        }
        if Instant::now() > deadline {
            return Err(RuntimeError::NotReady {
                service,
                limit,
                stderr: stderr_tail(&r.stderr),
            });
        }
    }
}

/// Waits for the plant to finish and every other child after it; fails on the first child
/// that exits unsuccessfully, on interruption, or when children outlive the plant too long.
fn supervise(children: &mut [Running], interrupted: &AtomicBool, timeout: Duration) -> Result<()> {
    let mut plant_done: Option<Instant> = None;
    loop {
        if interrupted.load(Ordering::SeqCst) {
            return Err(RuntimeError::Interrupted {
                while_: Interruption::Flying,
            });
        }
        let mut all_done = true;
        for r in children.iter_mut() {
            match try_wait(r)? {
                Some(status) if !status.success() => return Err(failure(r, status)),
                Some(_) if r.kind == ServiceKind::Plant => {
                    plant_done.get_or_insert_with(Instant::now);
                }
                Some(_) => {}
                None => all_done = false,
            }
        }
        if all_done {
            return Ok(());
        }
        let limit = timeout + Duration::from_secs(5);
        if plant_done.is_some_and(|t| t.elapsed() > limit) {
            // What the ones still running said last: why they wait is the question.
            let mut left = String::new();
            for r in children.iter_mut() {
                if matches!(r.child.try_wait(), Ok(None)) {
                    left += &format!("\n  {}{}", r.kind.name(), stderr_tail(&r.stderr));
                }
            }
            return Err(RuntimeError::ServicesDidNotEnd { limit, left });
        }
        std::thread::sleep(SUPERVISE_PERIOD);
    }
}

/// How often the launcher looks at its children (a run ends at most this late).
const SUPERVISE_PERIOD: Duration = Duration::from_millis(5);

fn try_wait(r: &mut Running) -> Result<Option<ExitStatus>> {
    r.child.try_wait().map_err(|source| RuntimeError::Wait {
        service: r.kind.name(),
        source,
    })
}

fn failure(r: &Running, status: ExitStatus) -> RuntimeError {
    RuntimeError::ServiceFailed {
        service: r.kind.name(),
        status,
        stderr: stderr_tail(&r.stderr),
    }
}

fn stderr_tail(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let lines: Vec<&str> = text.lines().rev().take(8).collect();
    if lines.is_empty() {
        String::new()
    } else {
        let tail: Vec<&str> = lines.into_iter().rev().collect();
        format!(":\n    {}", tail.join("\n    "))
    }
}

/// SIGTERM to every child still running, then SIGKILL after a grace period; reaps them all.
fn stop_all(children: &mut [Running]) {
    for r in children.iter_mut() {
        if matches!(r.child.try_wait(), Ok(None)) {
            let _ = kill(Pid::from_raw(r.child.id() as i32), Signal::SIGTERM);
        }
    }
    let deadline = Instant::now() + Duration::from_secs(3);
    for r in children.iter_mut() {
        while matches!(r.child.try_wait(), Ok(None)) && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(20));
        }
        if matches!(r.child.try_wait(), Ok(None)) {
            let _ = r.child.kill();
        }
        let _ = r.child.wait();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use std::os::unix::process::ExitStatusExt;

    /// The logger process exited with `stderr` as the end of what it said.
    fn logger_failed(stderr: &str) -> RuntimeError {
        RuntimeError::ServiceFailed {
            service: "logger",
            status: ExitStatus::from_raw(1 << 8),
            stderr: format!(":\n    error: {stderr}"),
        }
    }

    /// A bind refused as zenoh says it, its OS error as the cause.
    fn bind_refused() -> RuntimeError {
        let os = std::io::Error::from_raw_os_error(98);
        let what = "open: Can not create a new TCP listener bound to tcp/127.0.0.1:39639";
        RuntimeError::Bus(flatflow_bus::BusError::backend("zenoh", what, os))
    }

    #[test]
    fn a_logger_whose_port_was_taken_is_told_from_other_failures() {
        let taken = logger_failed("zenoh bus: open: Can not create a new TCP listener bound to tcp/127.0.0.1:39639: [127.0.0.1:39639: Address already in use (os error 98)]");
        assert!(port_taken(&taken));
        assert!(port_taken(&bind_refused()), "{}", bind_refused());
        assert!(!port_taken(&logger_failed("the logger needs --bag")));
    }

    #[test]
    fn a_taken_port_is_replaced_twice_at_most() {
        let fly = |taken_times: usize| {
            let (mut picked, mut tried) = (40_000, Vec::new());
            let pick = || {
                picked += 1;
                Ok(picked)
            };
            let got = on_a_free_port(pick, |p| {
                tried.push(p);
                match tried.len() <= taken_times {
                    true => Err(logger_failed("Address already in use (os error 98)")),
                    false => Ok(()),
                }
            });
            (got.map_err(|e| flatflow_service::error_chain(&e)), tried)
        };
        assert_eq!(fly(0), (Ok(40_001), vec![40_001]));
        assert_eq!(fly(2), (Ok(40_003), vec![40_001, 40_002, 40_003]));
        let (gave_up, tried) = fly(3);
        assert!(gave_up.unwrap_err().contains("Address already in use"));
        assert_eq!(tried.len(), LISTEN_ATTEMPTS as usize);
        // Any other failure is not retried.
        let mut tries = 0;
        let other = on_a_free_port(
            || Ok(1),
            |_| {
                tries += 1;
                Err(RuntimeError::LoggerNeedsBag)
            },
        );
        assert!(other.is_err());
        assert_eq!(tries, 1);
    }
}
