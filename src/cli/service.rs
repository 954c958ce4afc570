//! `flatflow service <name>`: one service as its own process (what the launcher starts, and
//! what a user starts by hand on any machine).

use anyhow::Result;
use clap::{Args, ValueEnum};
use flatflow_bus_zenoh::{Mode, ZenohOptions};
use flatflow_runtime::endpoint::Endpoint;
use flatflow_runtime::process::{ServiceKind, Transport};
use flatflow_runtime::service::{serve, tls_of, Serving, Timing};
use flatflow_service::ServiceOptions;
use std::path::PathBuf;
use std::time::Duration;

/// Transport on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TransportArg {
    /// Threads of one process (only for `flatflow run`).
    Inproc,
    /// Zero-copy shared memory, one host.
    Iceoryx2,
    /// zenoh over TCP, any number of machines.
    Zenoh,
}

impl From<TransportArg> for Transport {
    fn from(t: TransportArg) -> Self {
        match t {
            TransportArg::Inproc => Transport::Inproc,
            TransportArg::Iceoryx2 => Transport::Iceoryx2,
            TransportArg::Zenoh => Transport::Zenoh,
        }
    }
}

/// zenoh session role.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ModeArg {
    /// Peer (one host; connect to one peer, gossip finds the rest).
    Peer,
    /// Client of a router (several machines).
    Client,
}

/// Bus arguments shared by every service process.
#[derive(Debug, Clone, Args)]
pub struct BusArgs {
    /// Transport.
    #[arg(long, value_enum, env = "FLATFLOW_TRANSPORT", default_value_t = TransportArg::Iceoryx2)]
    pub transport: TransportArg,
    /// Namespace: every service of one run must use the same [default: `default`; the topic
    /// tools and view: the one live flight's].
    #[arg(long, env = "FLATFLOW_NAMESPACE")]
    pub namespace: Option<String>,
    /// zenoh: peer or client.
    #[arg(long, value_enum, default_value_t = ModeArg::Peer)]
    pub mode: ModeArg,
    /// zenoh: endpoints to connect to (e.g. tcp/10.0.0.1:7447); repeatable.
    #[arg(long)]
    pub connect: Vec<String>,
    /// zenoh: endpoints to listen on; repeatable.
    #[arg(long)]
    pub listen: Vec<String>,
    /// zenoh: UDP multicast scouting (off: Docker and many networks drop multicast).
    #[arg(long)]
    pub multicast_scouting: bool,
    /// zenoh: mutual TLS with an identity made by `flatflow certs DIR` (a service uses
    /// DIR/<its name>/); every endpoint is then tls/host:port, and only a router and its
    /// clients (--mode client) are secure.
    #[arg(long, value_name = "DIR")]
    pub tls: Option<PathBuf>,
}

impl BusArgs {
    /// The zenoh options these arguments describe, with `identity`'s certificate under
    /// `--tls` (no liveliness token).
    pub fn zenoh(&self, identity: &str) -> Result<ZenohOptions> {
        Ok(ZenohOptions {
            mode: match self.mode {
                ModeArg::Peer => Mode::Peer,
                ModeArg::Client => Mode::Client,
            },
            connect: self.connect.clone(),
            listen: self.listen.clone(),
            multicast_scouting: self.multicast_scouting,
            namespace: self.namespace(),
            tls: self
                .tls
                .as_deref()
                .map(|d| tls_of(d, identity))
                .transpose()?,
            ..Default::default()
        })
    }

    /// The namespace given, else `default`.
    pub fn namespace(&self) -> String {
        self.namespace.clone().unwrap_or_else(|| "default".into())
    }

    /// The bus a player or listener presenting `identity` opens.
    pub fn endpoint(&self, identity: &str) -> Result<Endpoint> {
        Ok(match self.transport {
            TransportArg::Inproc => Endpoint::Inproc,
            TransportArg::Iceoryx2 => Endpoint::Iceoryx2 {
                namespace: self.namespace(),
            },
            TransportArg::Zenoh => Endpoint::Zenoh(self.zenoh(identity)?),
        })
    }
}

/// Lock-step timeout and real-time mode, shared by `run` and `service`.
#[derive(Debug, Clone, Args)]
pub struct TimingArgs {
    /// Seconds a lock-step wait may last before the run fails, naming the silent service (a
    /// service's first input, before the plant's go, may take the start-up handshake's limit,
    /// 30 s or this if longer, on top).
    #[arg(long, default_value_t = 10.0)]
    pub timeout: f64,
    /// Real-time mode: the plant follows the wall clock and never waits for a command; it
    /// holds hover when commands stop and resumes when they return.
    #[arg(long, env = "FLATFLOW_REALTIME")]
    pub realtime: bool,
    /// Real time: simulated seconds per wall second.
    #[arg(long, env = "FLATFLOW_SPEED", default_value_t = 1.0)]
    pub speed: f64,
    /// Real time: hold hover once the newest command is this many ticks old.
    #[arg(long, env = "FLATFLOW_MAX_COMMAND_AGE", default_value_t = 3)]
    pub max_command_age: u32,
    /// Real time: the control path's SCHED_FIFO priority (1-99; needs root or CAP_SYS_NICE).
    /// Each service takes its rank from it: plant, estimator and controller P, reference and
    /// shaper P - 1, the logger 1 (none, the default policy, if P < 3); in one process
    /// (inproc) all threads P.
    #[arg(long, env = "FLATFLOW_RT_PRIORITY", requires = "realtime",
          value_parser = clap::value_parser!(u8).range(1..=99))]
    pub rt_priority: Option<u8>,
}

impl TimingArgs {
    /// The service options these arguments describe.
    pub fn options(&self) -> Result<ServiceOptions> {
        let timing = Timing {
            timeout_s: self.timeout,
            realtime: self.realtime,
            speed: self.speed,
            max_command_age_ticks: self.max_command_age,
            priority: self.rt_priority,
        };
        Ok(timing.options()?)
    }
}

/// `flatflow service`.
#[derive(Debug, Clone, Args)]
pub struct ServiceArgs {
    /// plant, estimator, reference, shaper, controller or logger.
    pub name: ServiceKind,
    /// Run configuration (TOML, as stored in every bag's metadata).
    #[arg(long, value_name = "FILE")]
    pub config: PathBuf,
    #[command(flatten)]
    pub bus: BusArgs,
    #[command(flatten)]
    pub timing: TimingArgs,
    /// Logger: the bag to write (the swarm stack sets it per vehicle in the environment).
    #[arg(long, value_name = "FILE", env = "FLATFLOW_BAG_PATH")]
    pub bag: Option<PathBuf>,
    /// Logger: give the bag the owner and group of the directory it is written in (a
    /// container runs as root; the bag then belongs to whoever owns the mounted ./bags).
    #[arg(long)]
    pub match_dir_owner: bool,
    /// Plant: services to wait for before the first tick [default: all five others].
    #[arg(long, value_delimiter = ',')]
    pub expect: Option<Vec<ServiceKind>>,
    /// Plant: pause after the handshake before the first tick, ms. Not needed on either
    /// transport: the handshake ends only once every service has heard every other one.
    #[arg(long, default_value_t = 0)]
    pub startup_grace_ms: u64,
}

/// Runs the service until the end of the run.
pub fn main(a: ServiceArgs) -> Result<()> {
    let serving = Serving {
        transport: a.bus.transport.into(),
        zenoh: a.bus.zenoh(a.name.name())?,
        service: a.timing.options()?,
        bag: a.bag.clone(),
        match_dir_owner: a.match_dir_owner,
        expect: a.expect.clone(),
        startup_grace: Duration::from_millis(a.startup_grace_ms),
    };
    Ok(serve(a.name, &a.config, serving)?)
}
