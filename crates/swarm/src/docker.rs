//! The Docker CLI, driven as a user would drive it: a swarm joined and left, nodes labelled,
//! a stack deployed, its tasks watched until they are done, and removed with everything it
//! made. The test suite's swarm flight and the swarm benchmark share this.

use crate::stack::Role;
use crate::SwarmError;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

/// One Docker engine, by its socket (`None`: the default one).
#[derive(Debug, Clone, Default)]
pub struct Docker {
    host: Option<String>,
}

impl Docker {
    /// The engine `docker` talks to by default.
    pub fn local() -> Self {
        Docker::default()
    }

    /// The engine listening on this unix socket.
    pub fn at(socket: &Path) -> Self {
        Docker {
            host: Some(format!("unix://{}", socket.display())),
        }
    }

    /// Runs `docker ARGS` on this engine; its stdout, or what it said when it failed.
    pub fn run(&self, args: &[&str]) -> Result<String, SwarmError> {
        self.run_with(args, &[])
    }

    /// [`Docker::run`] with `env` added to the command's environment.
    pub fn run_with(&self, args: &[&str], env: &[(&str, &str)]) -> Result<String, SwarmError> {
        self.output(args, env).map(|(stdout, _)| stdout)
    }

    /// Runs `docker ARGS` with `env`; its stdout and stderr, or what it said when it failed.
    fn output(&self, args: &[&str], env: &[(&str, &str)]) -> Result<(String, String), SwarmError> {
        let mut c = Command::new("docker");
        c.envs(env.iter().copied());
        if let Some(h) = &self.host {
            c.args(["-H", h]);
        }
        let command = format!("docker {}", args.join(" "));
        let out = c.args(args).output().map_err(|e| SwarmError::Docker {
            command: command.clone(),
            output: e.to_string(),
        })?;
        let text = String::from_utf8_lossy(&out.stdout).into_owned();
        let err = String::from_utf8_lossy(&out.stderr).into_owned();
        match out.status.success() {
            true => Ok((text, err)),
            false => Err(SwarmError::Docker {
                command,
                output: text + &err,
            }),
        }
    }

    /// `inactive`, `active`, `pending`, ... of this engine's swarm membership.
    pub fn swarm_state(&self) -> Result<String, SwarmError> {
        let state = self.run(&["info", "--format", "{{.Swarm.LocalNodeState}}"])?;
        Ok(state.trim().to_string())
    }

    /// This engine's node id in its swarm.
    pub fn node_id(&self) -> Result<String, SwarmError> {
        Ok(self
            .run(&["info", "--format", "{{.Swarm.NodeID}}"])?
            .trim()
            .to_string())
    }
}

/// A swarm this process made: left by every engine when dropped (and the manager's
/// `docker_gwbridge` network removed, unless it was there before: swarm makes it and keeps it).
#[derive(Debug)]
pub struct Swarm {
    /// The manager.
    pub manager: Docker,
    /// Engines joined as workers.
    pub workers: Vec<Docker>,
    /// The manager had a `docker_gwbridge` before the swarm.
    gwbridge_before: bool,
}

impl Swarm {
    /// Makes `manager` the manager of a new swarm, advertised on `addr`. Refuses an engine
    /// that is already in a swarm: leaving it afterwards would break someone else's.
    pub fn init(manager: Docker, addr: &str) -> Result<Swarm, SwarmError> {
        let state = manager.swarm_state()?;
        if state != "inactive" {
            return Err(SwarmError::InSwarm(state));
        }
        let gwbridge_before = manager.run(&["network", "inspect", GWBRIDGE]).is_ok();
        manager.run(&["swarm", "init", "--advertise-addr", addr])?;
        Ok(Swarm {
            manager,
            workers: Vec::new(),
            gwbridge_before,
        })
    }

    /// Joins `worker` (advertised on `addr`) to the swarm whose manager listens on `manager_addr`.
    pub fn join(
        &mut self,
        worker: Docker,
        addr: &str,
        manager_addr: &str,
    ) -> Result<(), SwarmError> {
        let token = self.manager.run(&["swarm", "join-token", "-q", "worker"])?;
        let remote = format!("{manager_addr}:2377");
        let args = [
            "swarm",
            "join",
            "--token",
            token.trim(),
            "--advertise-addr",
            addr,
            &remote,
        ];
        worker.run(&args)?;
        self.workers.push(worker);
        Ok(())
    }

    /// Gives node `id` the label of each role (`flatflow.vehicle=true`, ...), and takes away
    /// those of the others.
    pub fn label(&self, id: &str, roles: &[Role]) -> Result<(), SwarmError> {
        for role in [Role::Vehicle, Role::Ground] {
            let label = format!("flatflow.{}", role.name());
            let wanted = roles.contains(&role);
            let change = match wanted {
                true => ["--label-add".to_string(), format!("{label}=true")],
                false => ["--label-rm".to_string(), label],
            };
            // Removing a label a node does not carry fails; that is the state wanted.
            match self
                .manager
                .run(&["node", "update", &change[0], &change[1], id])
            {
                Err(e) if wanted => return Err(e),
                _ => {}
            }
        }
        Ok(())
    }
}

impl Drop for Swarm {
    fn drop(&mut self) {
        for w in &self.workers {
            let _ = w.run(&["swarm", "leave", "--force"]);
        }
        let _ = self.manager.run(&["swarm", "leave", "--force"]);
        if !self.gwbridge_before {
            let _ = self.manager.run(&["network", "rm", GWBRIDGE]);
        }
    }
}

/// The bridge a swarm's engine makes for its containers' way out of overlay networks.
const GWBRIDGE: &str = "docker_gwbridge";

/// One task of a stack, as `docker stack ps` tells it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Task {
    /// Its id.
    pub id: String,
    /// `<stack>_<service>.<slot>`.
    pub name: String,
    /// What swarm wants of it (`Running`, `Shutdown`).
    pub desired: String,
    /// What it is (`Running 3 seconds ago`, `Complete 1 second ago`, `Failed ...`).
    pub current: String,
    /// Why it failed, if it did.
    pub error: String,
}

impl Task {
    /// Its service, without the stack's prefix and the slot.
    pub fn service(&self, stack: &str) -> &str {
        let s = self
            .name
            .strip_prefix(&format!("{stack}_"))
            .unwrap_or(&self.name);
        s.rsplit_once('.').map_or(s, |(service, _)| service)
    }

    /// It ran and exited 0.
    pub fn complete(&self) -> bool {
        self.current.starts_with("Complete")
    }

    /// It is not running and will not: complete, failed, rejected or shut down.
    pub fn over(&self) -> bool {
        [
            "Complete", "Failed", "Rejected", "Shutdown", "Orphaned", "Remove",
        ]
        .iter()
        .any(|s| self.current.starts_with(s))
    }
}

/// How long the tasks of a service must all have been over, none complete, before it counts
/// as given up: longer than the stack's restart delay (`flatflow_swarm::stack`).
const SETTLE: Duration = Duration::from_secs(10);

/// A deployed stack: removed, with its networks, secrets and configs, when dropped.
#[derive(Debug)]
pub struct Stack {
    /// The stack's name.
    pub name: String,
    manager: Docker,
    removed: bool,
}

impl Stack {
    /// `docker stack deploy --resolve-image never -c FILE NAME` with `env` added to the
    /// variables the stack file's `${...}` read (images are local: there is no registry to
    /// resolve them in).
    pub fn deploy(
        manager: &Docker,
        file: &Path,
        name: &str,
        env: &[(&str, &str)],
    ) -> Result<Stack, SwarmError> {
        let file = file.display().to_string();
        let args = [
            "stack",
            "deploy",
            "--resolve-image",
            "never",
            "-c",
            &file,
            name,
        ];
        manager.run_with(&args, env)?;
        Ok(Stack {
            name: name.to_string(),
            manager: manager.clone(),
            removed: false,
        })
    }

    /// Every task the stack has had.
    pub fn tasks(&self) -> Result<Vec<Task>, SwarmError> {
        let format = "{{.ID}}\t{{.Name}}\t{{.DesiredState}}\t{{.CurrentState}}\t{{.Error}}";
        let out =
            self.manager
                .run(&["stack", "ps", "--no-trunc", "--format", format, &self.name])?;
        Ok(out
            .lines()
            .filter_map(|l| {
                let f: Vec<&str> = l.split('\t').collect();
                (f.len() == 5).then(|| Task {
                    id: f[0].into(),
                    // `docker stack ps` indents a slot's earlier tasks with `\\_`.
                    name: f[1]
                        .trim_start()
                        .trim_start_matches("\\_")
                        .trim_start()
                        .into(),
                    desired: f[2].into(),
                    current: f[3].into(),
                    error: f[4].into(),
                })
            })
            .collect())
    }

    /// Waits until every task slot of `services` (of every service, if empty) has completed,
    /// or their tasks have all been over for [`SETTLE`] without (a restart that failed for
    /// good), or `limit` passes: the stack's tasks then.
    pub fn wait_over(&self, services: &[&str], limit: Duration) -> Result<Vec<Task>, SwarmError> {
        let start = Instant::now();
        let mut idle_since = None::<Instant>;
        loop {
            let tasks = self.tasks()?;
            let of = |t: &&Task| services.is_empty() || services.contains(&t.service(&self.name));
            let watched: Vec<&Task> = tasks.iter().filter(of).collect();
            let done = |name: &str| watched.iter().any(|t| t.name == name && t.complete());
            if !watched.is_empty() && watched.iter().all(|t| done(&t.name)) {
                return Ok(tasks);
            }
            match !watched.is_empty() && watched.iter().all(|t| t.over()) {
                true => {
                    if idle_since.get_or_insert_with(Instant::now).elapsed() >= SETTLE {
                        return Ok(tasks);
                    }
                }
                false => idle_since = None,
            }
            if start.elapsed() > limit {
                return Err(SwarmError::Timeout {
                    what: format!("the tasks of {services:?} to end"),
                    tasks: tasks.iter().map(|t| format!("{t:?}")).collect(),
                });
            }
            std::thread::sleep(Duration::from_millis(500));
        }
    }

    /// The node a task ran on.
    pub fn node_of(&self, task: &Task) -> Result<String, SwarmError> {
        let id = self
            .manager
            .run(&["inspect", "--format", "{{.NodeID}}", &task.id])?;
        Ok(id.trim().to_string())
    }

    /// The logs of a service: what its tasks printed on stdout, then on stderr (`docker
    /// service logs` keeps the two streams apart).
    pub fn logs(&self, service: &str) -> String {
        let name = format!("{}_{service}", self.name);
        let out = self
            .manager
            .output(&["service", "logs", "--raw", &name], &[]);
        out.map_or_else(|e| e.to_string(), |(stdout, stderr)| stdout + &stderr)
    }

    /// What of the stack is still there: services, networks, secrets, configs.
    pub fn leftovers(&self) -> Result<Vec<String>, SwarmError> {
        let label = format!("label=com.docker.stack.namespace={}", self.name);
        let mut left = Vec::new();
        for kind in ["service", "network", "secret", "config"] {
            let out = self.manager.run(&[kind, "ls", "-q", "--filter", &label])?;
            left.extend(out.lines().map(|id| format!("{kind} {id}")));
        }
        Ok(left)
    }

    /// `docker stack rm`, then waits (up to 30 s) until nothing of it is left.
    pub fn remove(&mut self) -> Result<(), SwarmError> {
        self.removed = true;
        self.manager.run(&["stack", "rm", &self.name])?;
        let start = Instant::now();
        loop {
            let left = self.leftovers()?;
            if left.is_empty() {
                return Ok(());
            }
            if start.elapsed() > Duration::from_secs(30) {
                return Err(SwarmError::Timeout {
                    what: format!("stack {} to be removed", self.name),
                    tasks: left,
                });
            }
            std::thread::sleep(Duration::from_millis(500));
        }
    }
}

impl Drop for Stack {
    fn drop(&mut self) {
        if !self.removed {
            let _ = self.remove();
        }
    }
}
