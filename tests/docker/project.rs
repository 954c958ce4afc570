//! One compose project per test: the repository's compose.yaml copied unchanged into a
//! temporary directory (its `./bags` is then the test's), a project name of its own, and
//! `down -v` when the test ends, so that no container, network or volume is left behind.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::{Mutex, MutexGuard, OnceLock};
use std::time::{Duration, Instant};

/// The longest one compose command may take: a lock-step flight is about 5 s, a real-time
/// one 20 s, plus container start-up.
const COMPOSE_LIMIT: Duration = Duration::from_secs(180);

/// The variables compose.yaml reads; a test sets them explicitly, never inherits them.
pub const VARIABLES: [&str; 14] = [
    "FLATFLOW_CONTROLLER",
    "FLATFLOW_SHAPER",
    "FLATFLOW_CONSTRAINED",
    "FLATFLOW_TRAJECTORY",
    "FLATFLOW_SEED",
    "FLATFLOW_REALTIME",
    "FLATFLOW_TRANSPORT",
    "FLATFLOW_BAG",
    "FLATFLOW_SPEED",
    "FLATFLOW_MAX_COMMAND_AGE",
    "FLATFLOW_RT_PRIORITY",
    "FLATFLOW_CPU_RT_RUNTIME",
    "FLATFLOW_DOCKER_RT_RUNTIME",
    "RUST_LOG",
];

pub fn clear_variables(c: &mut Command) {
    for v in VARIABLES {
        c.env_remove(v);
    }
}

/// The repository's compose files a project gets (compose.yaml and its overrides).
const COMPOSE_FILES: [&str; 3] = [
    "compose.yaml",
    "compose.replay.yaml",
    "compose.realtime.yaml",
];

/// A Docker engine, the compose command that drives it, and the image built once.
pub struct Engine {
    compose: Vec<String>,
}

/// One container test at a time: the machine has two cores and the drills run in real time.
static SERIAL: Mutex<()> = Mutex::new(());

fn succeeds(argv: &[&str]) -> bool {
    Command::new(argv[0])
        .args(&argv[1..])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

fn find_engine() -> Result<Engine, String> {
    if !succeeds(&["docker", "info"]) {
        return Err("no Docker engine answers (`docker info` failed)".into());
    }
    let compose = if succeeds(&["docker", "compose", "version"]) {
        vec!["docker".into(), "compose".into()]
    } else if succeeds(&["docker-compose", "version"]) {
        vec!["docker-compose".into()]
    } else {
        return Err(
            "a Docker engine answers but neither `docker compose` nor `docker-compose` runs".into(),
        );
    };
    let out = Command::new(concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/images"))
        .env("FLATFLOW_BIN", env!("CARGO_BIN_EXE_flatflow"))
        .output()
        .map_err(|e| format!("scripts/images: {e}"))?;
    let text =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    if !out.status.success() {
        panic!("scripts/images failed (the image cannot be built):\n{text}");
    }
    eprintln!("{}", text.trim());
    Ok(Engine { compose })
}

/// The engine, or `None` after saying loudly why these tests are skipped; under CI=true a
/// missing engine is a failure.
pub fn engine() -> Option<(&'static Engine, MutexGuard<'static, ()>)> {
    static ENGINE: OnceLock<Result<Engine, String>> = OnceLock::new();
    let guard = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    match ENGINE.get_or_init(find_engine) {
        Ok(e) => Some((e, guard)),
        Err(why) => {
            skip(why);
            None
        }
    }
}

/// Says why a container test does not run; under CI=true fails it instead (CI runs them all).
pub fn skip(why: &str) {
    if std::env::var("CI").as_deref() == Ok("true") {
        panic!("CI=true and the container tests cannot run: {why}")
    }
    eprintln!("\n*** SKIPPED: container test not run: {why} ***\n");
}

/// What `up` printed and whether it succeeded.
pub struct Up {
    pub ok: bool,
    pub text: String,
}

/// A compose project in its own directory.
pub struct Project {
    engine: &'static Engine,
    pub name: String,
    pub dir: tempfile::TempDir,
    _serial: MutexGuard<'static, ()>,
}

impl Project {
    pub fn new((engine, serial): (&'static Engine, MutexGuard<'static, ()>), tag: &str) -> Self {
        let dir = tempfile::tempdir().unwrap();
        for f in COMPOSE_FILES {
            let from = Path::new(env!("CARGO_MANIFEST_DIR")).join(f);
            std::fs::copy(&from, dir.path().join(f)).unwrap();
        }
        std::fs::create_dir(dir.path().join("bags")).unwrap();
        Self {
            engine,
            name: format!("fftest{}{tag}", std::process::id()),
            dir,
            _serial: serial,
        }
    }

    /// `docker compose -p NAME -f DIR/compose.yaml ARGS` with exactly these variables.
    pub fn compose(&self, vars: &[(&str, &str)], args: &[&str]) -> Command {
        self.compose_files(&["compose.yaml"], vars, args)
    }

    /// The same with these compose files (an override after compose.yaml).
    pub fn compose_files(&self, files: &[&str], vars: &[(&str, &str)], args: &[&str]) -> Command {
        let mut c = Command::new(&self.engine.compose[0]);
        c.args(&self.engine.compose[1..]).args(["-p", &self.name]);
        for f in files {
            c.arg("-f").arg(self.dir.path().join(f));
        }
        c.args(args)
            .current_dir(self.dir.path())
            .stdin(Stdio::null());
        clear_variables(&mut c);
        c.envs(vars.iter().copied());
        c
    }

    /// `scripts/compose_realtime -p NAME ARGS` in the project's directory, as a user runs it
    /// (compose.yaml with compose.realtime.yaml), with exactly these variables.
    pub fn compose_realtime(&self, vars: &[(&str, &str)], args: &[&str]) -> Command {
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/compose_realtime");
        let mut c = Command::new(script);
        c.args(["-p", &self.name])
            .args(args)
            .current_dir(self.dir.path())
            .stdin(Stdio::null());
        clear_variables(&mut c);
        c.envs(vars.iter().copied());
        c
    }

    pub fn run(&self, vars: &[(&str, &str)], args: &[&str]) -> Up {
        self.run_files(&["compose.yaml"], vars, args)
    }

    /// Runs compose to its end, or kills it after [`COMPOSE_LIMIT`]: a hung flight must not
    /// hang the test suite.
    pub fn run_files(&self, files: &[&str], vars: &[(&str, &str)], args: &[&str]) -> Up {
        let log = self.dir.path().join("compose.log");
        let file = std::fs::File::create(&log).unwrap();
        let mut child = self
            .compose_files(files, vars, args)
            .stdout(file.try_clone().unwrap())
            .stderr(file)
            .spawn()
            .expect("compose runs");
        let deadline = Instant::now() + COMPOSE_LIMIT;
        let status = loop {
            if let Some(status) = child.try_wait().unwrap() {
                break Some(status);
            }
            if Instant::now() > deadline {
                let _ = child.kill();
                let _ = child.wait();
                break None;
            }
            std::thread::sleep(Duration::from_millis(100));
        };
        let mut text = std::fs::read_to_string(&log).unwrap_or_default();
        if status.is_none() {
            text += &format!("\n*** compose {args:?} killed after {COMPOSE_LIMIT:?} ***");
        }
        Up {
            ok: status.is_some_and(|s| s.success()),
            text,
        }
    }

    /// `docker compose up` in the foreground, as a user runs it; on failure the text ends
    /// with every container's last log lines.
    pub fn up(&self, vars: &[(&str, &str)]) -> Up {
        let mut up = self.run(vars, &["up"]);
        if !up.ok {
            let logs = self
                .compose(vars, &["logs", "--no-color", "--tail", "8"])
                .output();
            up.text += &logs.map_or(String::new(), |o| String::from_utf8_lossy(&o.stdout).into());
        }
        up
    }

    pub fn bag(&self, name: &str) -> PathBuf {
        self.dir.path().join("bags").join(format!("{name}.mcap"))
    }

    /// As root, hands ./bags to another user, so that "owned like ./bags" is not trivially
    /// root; returns the owner ./bags has.
    pub fn give_bags_to_another_user(&self) -> u32 {
        let bags = self.dir.path().join("bags");
        let _ = std::os::unix::fs::chown(&bags, Some(4321), Some(4321));
        owner(&bags)
    }

    /// The id of the service's container.
    pub fn container(&self, service: &str) -> String {
        let out = Command::new("docker")
            .args(["ps", "-a", "-q", "--filter"])
            .arg(format!("label=com.docker.compose.project={}", self.name))
            .arg("--filter")
            .arg(format!("label=com.docker.compose.service={service}"))
            .output()
            .unwrap();
        let id = String::from_utf8_lossy(&out.stdout).trim().to_string();
        assert!(
            !id.is_empty() && !id.contains('\n'),
            "one {service} container: {id:?}"
        );
        id
    }

    /// (compose service, host pid of its main process) of each running container; empty
    /// when there is none or docker fails (it is polled while the project starts).
    pub fn running(&self) -> Vec<(String, u32)> {
        let label = format!("label=com.docker.compose.project={}", self.name);
        let ps = Command::new("docker")
            .args(["ps", "-q", "--filter", &label])
            .output();
        let ids = ps.map_or(String::new(), |o| {
            String::from_utf8_lossy(&o.stdout).into_owned()
        });
        if ids.trim().is_empty() {
            return Vec::new();
        }
        let format = r#"{{index .Config.Labels "com.docker.compose.service"}} {{.State.Pid}}"#;
        let out = Command::new("docker")
            .args(["inspect", "-f", format])
            .args(ids.split_whitespace())
            .output();
        let text = out.map_or(String::new(), |o| {
            String::from_utf8_lossy(&o.stdout).into_owned()
        });
        text.lines()
            .filter_map(|line| {
                let (service, pid) = line.split_once(' ')?;
                let pid = pid.trim().parse().ok().filter(|&p| p > 0)?;
                Some((service.to_string(), pid))
            })
            .collect()
    }

    pub fn inspect(&self, service: &str, format: &str) -> String {
        docker(&["inspect", "-f", format, &self.container(service)])
    }

    /// The compose networks the service's container is on, without the project prefix.
    pub fn networks(&self, service: &str) -> Vec<String> {
        let names = self.inspect(
            service,
            "{{range $k, $v := .NetworkSettings.Networks}}{{$k}} {{end}}",
        );
        let prefix = format!("{}_", self.name);
        let mut v: Vec<String> = names
            .split_whitespace()
            .map(|n| n.trim_start_matches(&prefix).to_string())
            .collect();
        v.sort();
        v
    }

    pub fn network(&self, name: &str) -> String {
        format!("{}_{name}", self.name)
    }
}

impl Drop for Project {
    fn drop(&mut self) {
        let out = self
            .compose_files(
                &COMPOSE_FILES,
                &[],
                &[
                    "--profile",
                    "live",
                    "down",
                    "-v",
                    "--remove-orphans",
                    "-t",
                    "1",
                ],
            )
            .output();
        if !out.is_ok_and(|o| o.status.success()) {
            eprintln!("warning: `compose down` failed for project {}", self.name);
        }
    }
}

/// Runs docker with these arguments; panics with its output if it fails.
pub fn docker(args: &[&str]) -> String {
    super::common::run_ok("docker", args)
}

pub fn owner(path: &Path) -> u32 {
    use std::os::unix::fs::MetadataExt;
    std::fs::metadata(path).unwrap().uid()
}
