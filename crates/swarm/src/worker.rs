//! A second Docker engine on this machine, in a network namespace of its own, to join a swarm
//! as a worker: a multi-node swarm on one host, for the swarm benchmark and drills. It has
//! its own data root, exec root, socket and containerd namespaces (its containers and images
//! are its own), no bridge and no iptables rules (the swarm's overlay is all it needs), and
//! reaches this host's engine over a veth pair and nothing else: without a default route a
//! pull fails at once instead of waiting on a resolver. `nsenter --net` changes only the
//! network namespace; `ip netns exec` would also remount /sys and hide the cgroups dockerd
//! needs. Needs root, iproute2, nsenter and dockerd.

use crate::docker::Docker;
use crate::SwarmError;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// How long a fresh engine may take to answer.
const START_LIMIT: Duration = Duration::from_secs(60);
/// How long it may take to stop before it is killed.
const STOP_LIMIT: Duration = Duration::from_secs(20);

/// Where the worker lives.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WorkerOptions {
    /// The network namespace and the stem of the veth ends' names (at most 12 characters).
    pub name: String,
    /// This host's end of the veth pair.
    pub host_addr: String,
    /// The worker's end.
    pub worker_addr: String,
    /// Prefix length of the pair's subnet.
    pub prefix: u8,
}

impl Default for WorkerOptions {
    fn default() -> Self {
        WorkerOptions {
            name: "ffworker".into(),
            host_addr: "10.231.0.1".into(),
            worker_addr: "10.231.0.2".into(),
            prefix: 24,
        }
    }
}

/// A running worker engine: stopped, and its namespace, veth pair and directory removed,
/// when dropped.
#[derive(Debug)]
pub struct Worker {
    /// Where it lives.
    pub options: WorkerOptions,
    /// Its engine.
    pub docker: Docker,
    dir: tempfile::TempDir,
    dockerd: Option<Child>,
    netns: bool,
}

fn ip(args: &[&str]) -> Result<(), SwarmError> {
    let out = Command::new("ip").args(args).output();
    let command = format!("ip {}", args.join(" "));
    match out {
        Ok(o) if o.status.success() => Ok(()),
        Ok(o) => Err(SwarmError::Worker(format!(
            "`{command}`: {}",
            String::from_utf8_lossy(&o.stderr).trim()
        ))),
        Err(e) => Err(SwarmError::Worker(format!("`{command}`: {e}"))),
    }
}

impl Worker {
    /// Makes the namespace and the veth pair, starts the engine in it and waits until it
    /// answers. `like` is this host's engine: the worker takes its storage driver.
    pub fn start(o: &WorkerOptions, like: &Docker) -> Result<Worker, SwarmError> {
        let dir = tempfile::Builder::new()
            .prefix("flatflow-worker-")
            .tempdir()
            .map_err(|e| SwarmError::Worker(format!("a directory for the engine: {e}")))?;
        let mut w = Worker {
            options: o.clone(),
            docker: Docker::at(&dir.path().join("docker.sock")),
            dir,
            dockerd: None,
            netns: false,
        };
        w.network().map_err(|e| match e {
            SwarmError::Worker(why) => SwarmError::Worker(format!(
                "{why} (a namespace {} left by an earlier run? `ip netns del {}`)",
                o.name, o.name
            )),
            e => e,
        })?;
        let driver = like.run(&["info", "--format", "{{.Driver}}"])?;
        w.dockerd = Some(w.spawn_dockerd(driver.trim())?);
        w.wait_ready()?;
        Ok(w)
    }

    /// The namespace, and the veth pair between it and this host.
    fn network(&mut self) -> Result<(), SwarmError> {
        let o = &self.options;
        let (host, inner) = (format!("{}-h", o.name), format!("{}-w", o.name));
        ip(&["netns", "add", &o.name])?;
        self.netns = true;
        ip(&["link", "add", &host, "type", "veth", "peer", "name", &inner])?;
        ip(&["link", "set", &inner, "netns", &o.name])?;
        ip(&[
            "addr",
            "add",
            &format!("{}/{}", o.host_addr, o.prefix),
            "dev",
            &host,
        ])?;
        ip(&["link", "set", &host, "up"])?;
        let inside = |args: &[&str]| {
            let mut all = vec!["-n", o.name.as_str()];
            all.extend(args);
            ip(&all)
        };
        inside(&[
            "addr",
            "add",
            &format!("{}/{}", o.worker_addr, o.prefix),
            "dev",
            &inner,
        ])?;
        inside(&["link", "set", &inner, "up"])?;
        inside(&["link", "set", "lo", "up"])
    }

    fn spawn_dockerd(&self, driver: &str) -> Result<Child, SwarmError> {
        let d = self.dir.path();
        let config = d.join("daemon.json");
        let text = format!("{{\"storage-driver\": \"{driver}\", \"log-driver\": \"json-file\"}}\n");
        std::fs::write(&config, text)
            .map_err(|e| SwarmError::Worker(format!("{}: {e}", config.display())))?;
        let log = std::fs::File::create(d.join("dockerd.log"))
            .map_err(|e| SwarmError::Worker(format!("the engine's log: {e}")))?;
        let path = |p: PathBuf| p.display().to_string();
        let name = &self.options.name;
        Command::new("nsenter")
            .arg(format!("--net=/var/run/netns/{name}"))
            .arg("dockerd")
            .args(["--config-file", &path(config)])
            .args(["--data-root", &path(d.join("data"))])
            .args(["--exec-root", &path(d.join("exec"))])
            .args(["--pidfile", &path(d.join("docker.pid"))])
            .args(["-H", &format!("unix://{}", path(d.join("docker.sock")))])
            .args(["--containerd-namespace", name])
            .args(["--containerd-plugins-namespace", &format!("{name}-plugins")])
            .args(["--bridge", "none", "--iptables=false"])
            .stdin(Stdio::null())
            .stdout(
                log.try_clone()
                    .map_err(|e| SwarmError::Worker(e.to_string()))?,
            )
            .stderr(log)
            .spawn()
            .map_err(|e| SwarmError::Worker(format!("nsenter ... dockerd: {e}")))
    }

    fn wait_ready(&mut self) -> Result<(), SwarmError> {
        let start = Instant::now();
        while self
            .docker
            .run(&["info", "--format", "{{.ServerVersion}}"])
            .is_err()
        {
            let exited = self
                .dockerd
                .as_mut()
                .and_then(|c| c.try_wait().ok().flatten());
            if exited.is_some() || start.elapsed() > START_LIMIT {
                return Err(SwarmError::Worker(format!(
                    "the engine did not come up ({}); its log ends: {}",
                    exited.map_or("no answer".into(), |s| s.to_string()),
                    self.log_tail(5)
                )));
            }
            std::thread::sleep(Duration::from_millis(200));
        }
        Ok(())
    }

    /// The last `n` lines dockerd logged.
    pub fn log_tail(&self, n: usize) -> String {
        let text = std::fs::read_to_string(self.dir.path().join("dockerd.log")).unwrap_or_default();
        let lines: Vec<&str> = text.lines().collect();
        lines[lines.len().saturating_sub(n)..].join("\n")
    }

    /// Copies `image` from `from` into the worker (`docker save | docker load`: there is no
    /// registry to pull it from).
    pub fn load_image(&self, from: &Docker, image: &str) -> Result<(), SwarmError> {
        let tar = self.dir.path().join("image.tar");
        let file = tar.display().to_string();
        from.run(&["save", "-o", &file, image])?;
        let loaded = self.docker.run(&["load", "-i", &file]);
        let _ = std::fs::remove_file(&tar);
        loaded.map(|_| ())
    }

    /// Takes this host's end of the veth pair down (`up` false) or up again: the network
    /// between the engines cut, or repaired.
    pub fn set_link(&self, up: bool) -> Result<(), SwarmError> {
        let end = format!("{}-h", self.options.name);
        ip(&["link", "set", &end, if up { "up" } else { "down" }])
    }

    /// The engine's socket.
    pub fn socket(&self) -> PathBuf {
        self.dir.path().join("docker.sock")
    }

    /// Stops the engine (SIGTERM, then SIGKILL after [`STOP_LIMIT`]). nsenter execs
    /// dockerd, so the child is the engine.
    fn stop(&mut self) {
        let Some(mut child) = self.dockerd.take() else {
            return;
        };
        let _ = Command::new("kill")
            .args(["-TERM", &child.id().to_string()])
            .status();
        let start = Instant::now();
        while child.try_wait().ok().flatten().is_none() {
            if start.elapsed() > STOP_LIMIT {
                let _ = child.kill();
                let _ = child.wait();
                break;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        self.stop();
        if self.netns {
            // Deleting the namespace deletes the veth end in it, and with it the pair.
            let _ = ip(&["netns", "del", &self.options.name]);
            let _ = ip(&["link", "del", &format!("{}-h", self.options.name)]);
        }
    }
}
