//! Helpers shared by the end-to-end tests.
#![allow(dead_code)]

pub mod foxglove;

use flatflow_core::config::{ControllerKind, RunConfig};
use flatflow_runtime::setup::{build, RunChoice};
use std::path::PathBuf;

/// The short fixture trajectory.
pub fn short_trajectory() -> String {
    format!("{}/tests/fixtures/short.toml", env!("CARGO_MANIFEST_DIR"))
}

/// A run config on the short trajectory.
pub fn short_config(kind: ControllerKind, constrained: bool, seed: u64) -> RunConfig {
    let choice = RunChoice {
        controller: Some(kind),
        constrained: Some(constrained),
        trajectory: short_trajectory(),
        seed,
        settle_s: 1.0,
        ..Default::default()
    };
    build(&choice).expect("fixture config builds")
}

/// Reads a started service's first stdout line and checks it is its `READY`; returns the
/// child (its stdout is consumed).
pub fn ready(mut c: std::process::Child, what: &str) -> std::process::Child {
    use std::io::BufRead;
    let mut line = String::new();
    std::io::BufReader::new(c.stdout.take().expect("stdout piped"))
        .read_line(&mut line)
        .expect("READY line");
    assert!(line.starts_with("READY"), "{what}: {line:?}");
    c
}

/// Runs `program` with `args`; panics with its stderr if it fails; returns its stdout, trimmed.
pub fn run_ok(program: &str, args: &[&str]) -> String {
    let out = std::process::Command::new(program)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("{program} runs: {e}"));
    assert!(
        out.status.success(),
        "{program} {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).trim().to_string()
}

/// The Python client's virtual environment (made or checked by scripts/python_env): its
/// python.
pub fn python() -> PathBuf {
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/python_env");
    PathBuf::from(run_ok(script.to_str().expect("UTF-8 path"), &[]))
}

/// A free TCP port on the loopback (for a zenoh endpoint).
pub fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").expect("a free port");
    l.local_addr().expect("its address").port()
}

/// A fresh temporary directory.
pub fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().expect("temp dir")
}

/// The run file of `cfg` (what `flatflow service --config` reads), written into `dir`.
pub fn run_file(dir: &tempfile::TempDir, cfg: &RunConfig) -> PathBuf {
    let path = dir.path().join("run.toml");
    std::fs::write(&path, cfg.to_toml()).expect("run file written");
    path
}

/// Path of a bag in `dir`.
pub fn bag_in(dir: &tempfile::TempDir, name: &str) -> PathBuf {
    dir.path().join(name)
}

/// Every recorded message per topic, wall-clock topics aside, canonically ordered
/// (`flatflow_bag::compare`); the bag must be complete.
pub fn bag_content(bag: &std::path::Path) -> flatflow_bag::compare::Content {
    let bag = flatflow_bag::Bag::open(bag).expect("bag opens");
    assert!(!bag.truncated, "bag is complete");
    flatflow_bag::compare::content(&bag)
}

/// Asserts two bags hold the same messages per topic.
pub fn assert_same_bags(a: &std::path::Path, b: &std::path::Path, what: &str) {
    let open = |p: &std::path::Path| flatflow_bag::Bag::open(p).expect("bag opens");
    let d = flatflow_bag::compare::differences(&open(a), &open(b));
    assert!(d.is_empty(), "{what}: {}", d.join("; "));
}

/// The pipeline's services as `flatflow service` processes of one namespace on one
/// transport: on zenoh the logger listens and the others connect to it.
pub struct Processes {
    /// zenoh or iceoryx2.
    pub transport: &'static str,
    /// The run file every service reads.
    pub config: PathBuf,
    /// The namespace (unique per test).
    pub ns: String,
    /// The logger's zenoh endpoint.
    pub endpoint: String,
    /// Real-time mode.
    pub realtime: bool,
}

impl Processes {
    /// Services of namespace `<tag><pid>` reading `config`.
    pub fn new(transport: &'static str, config: PathBuf, tag: &str, realtime: bool) -> Self {
        Self {
            transport,
            config,
            ns: format!("{tag}{transport}{}", std::process::id()),
            endpoint: format!("tcp/127.0.0.1:{}", free_port()),
            realtime,
        }
    }

    /// Starts service `name` with `extra` arguments; returns once it printed READY.
    pub fn start(&self, name: &str, extra: &[&str]) -> std::process::Child {
        let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_flatflow"));
        c.args(["service", name, "--transport", self.transport])
            .args(["--namespace", &self.ns, "--config"])
            .arg(&self.config)
            .args(extra)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::inherit());
        if self.realtime {
            c.arg("--realtime");
        }
        ready(c.spawn().expect("service starts"), name)
    }

    /// zenoh: the others connect to the logger's endpoint; iceoryx2 needs no address.
    pub fn connect(&self) -> Vec<&str> {
        self.endpoint_args("--connect")
    }

    /// `flag endpoint` on zenoh, nothing on iceoryx2.
    pub fn endpoint_args(&self, flag: &'static str) -> Vec<&str> {
        match self.transport {
            "zenoh" => vec![flag, &self.endpoint],
            _ => Vec::new(),
        }
    }

    /// Starts the logger recording to `bag` (on zenoh it listens: start it first).
    pub fn start_logger(&self, bag: &std::path::Path) -> std::process::Child {
        let mut args = self.endpoint_args("--listen");
        args.extend(["--bag", bag.to_str().expect("UTF-8 path")]);
        self.start("logger", &args)
    }

    /// Starts `names` in order, each connected to the logger (end with the plant: its clock
    /// starts the run).
    pub fn start_services(&self, names: &[&str]) -> Vec<std::process::Child> {
        names
            .iter()
            .map(|n| self.start(n, &self.connect()))
            .collect()
    }
}

/// Every service but the logger, in start order (the plant last).
pub const AFTER_LOGGER: [&str; 5] = ["estimator", "reference", "shaper", "controller", "plant"];

/// Waits for every child; panics unless each exited successfully.
pub fn wait_all_ok(children: Vec<std::process::Child>) {
    for mut c in children {
        let status = c.wait().expect("wait");
        assert!(status.success(), "a service failed: {status}");
    }
}

/// `SCHED_FIFO` as /proc/PID/stat gives it (field 41).
pub const SCHED_FIFO: u32 = 1;

/// (parent pid, SCHED policy, real-time priority) of a process, from /proc/PID/stat
/// (fields 4, 41 and 40; counted after the command name, which may hold spaces).
pub fn sched_of(pid: u32) -> Option<(u32, u32, u32)> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let rest: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    let field = |n: usize| rest.get(n - 3)?.parse::<u32>().ok();
    Some((field(4)?, field(41)?, field(40)?))
}
