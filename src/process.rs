//! One service as its own process, on a real transport: the start-up handshake, readiness,
//! and the end-of-run report. `flatflow service <name>` calls [`run_service`].
//!
//! Start-up: each service creates its endpoints, prints `READY <name>` on stdout (for a
//! launcher), and announces itself with a `Hello` every 100 ms. The plant waits until every
//! expected service has said hello, answers with its own `Hello` (which ends the greetings),
//! waits `startup_grace` for subscriptions to spread through the transport, then runs.

use crate::pipeline::bag_metadata;
use anyhow::{anyhow, bail, Context, Result};
use flatflow_bus::{Bus, Publisher, Subscriber};
use flatflow_bus_iceoryx2::{IceoryxBus, IceoryxOptions};
use flatflow_bus_zenoh::{ZenohBus, ZenohOptions};
use flatflow_controller::ControllerService;
use flatflow_core::config::RunConfig;
use flatflow_core::trajectory::Trajectory;
use flatflow_estimator::EstimatorService;
use flatflow_logger::{LoggerService, Recorder};
use flatflow_msgs::{topics, Hello};
use flatflow_plant::Plant;
use flatflow_service::{ServiceOptions, PUBLISHING_SERVICES};
use flatflow_shaper::ShaperService;
use std::collections::BTreeSet;
use std::io::Write;
use std::path::PathBuf;
use std::str::FromStr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How the services of a run talk to each other.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transport {
    /// Threads of one process, in-memory queues.
    Inproc,
    /// Processes of one host, zero-copy shared memory.
    Iceoryx2,
    /// Processes anywhere, zenoh over TCP.
    Zenoh,
}

impl Transport {
    /// Name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Transport::Inproc => "inproc",
            Transport::Iceoryx2 => "iceoryx2",
            Transport::Zenoh => "zenoh",
        }
    }
}

/// A service of the pipeline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum ServiceKind {
    /// Simulated vehicle and clock.
    Plant,
    /// Estimator / flat mapper.
    Estimator,
    /// Reference generator.
    Reference,
    /// Reference shaper.
    Shaper,
    /// Controller.
    Controller,
    /// Logger.
    Logger,
}

impl ServiceKind {
    /// Every service, in start order (the plant last).
    pub const ALL: [ServiceKind; 6] = [
        Self::Logger,
        Self::Estimator,
        Self::Reference,
        Self::Shaper,
        Self::Controller,
        Self::Plant,
    ];

    /// Its name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Plant => "plant",
            Self::Estimator => "estimator",
            Self::Reference => "reference",
            Self::Shaper => "shaper",
            Self::Controller => "controller",
            Self::Logger => "logger",
        }
    }
}

impl FromStr for ServiceKind {
    type Err = anyhow::Error;
    fn from_str(s: &str) -> Result<Self> {
        Self::ALL.into_iter().find(|k| k.name() == s).ok_or_else(|| anyhow!("unknown service {s:?} (plant, estimator, reference, shaper, controller, logger)"))
    }
}

/// Everything a service process needs besides the run configuration.
#[derive(Debug, Clone)]
pub struct ProcessOptions {
    /// Transport.
    pub transport: Transport,
    /// zenoh settings (namespace included); the namespace also names iceoryx2 services.
    pub zenoh: ZenohOptions,
    /// Lock-step timeouts.
    pub service: ServiceOptions,
    /// The logger's bag.
    pub bag: Option<PathBuf>,
    /// Services the plant waits for (default: all others).
    pub expect: Vec<ServiceKind>,
    /// Pause between the last hello and the first tick.
    pub startup_grace: Duration,
}

/// Runs one service until the end of the run (or `stop`, for the logger).
pub fn run_service(
    kind: ServiceKind,
    cfg: &RunConfig,
    o: &ProcessOptions,
    stop: &AtomicBool,
) -> Result<()> {
    match o.transport {
        Transport::Iceoryx2 => {
            let bus = IceoryxBus::with_options(IceoryxOptions {
                namespace: o.zenoh.namespace.clone(),
                // Real time: a stalled consumer must not stall the wall-clock plant.
                drop_when_full: o.service.realtime.is_some(),
                ..Default::default()
            })?;
            let served = serve(&bus, kind, cfg, o, stop);
            if bus.dropped() > 0 {
                tracing::warn!(
                    dropped = bus.dropped(),
                    "iceoryx2: messages dropped for full subscriber queues"
                );
            }
            served
        }
        Transport::Zenoh => serve(&ZenohBus::open(&o.zenoh)?, kind, cfg, o, stop),
        Transport::Inproc => bail!("the inproc transport joins threads of one process; a service process needs iceoryx2 or zenoh"),
    }
}

fn serve<B: Bus>(
    bus: &B,
    kind: ServiceKind,
    cfg: &RunConfig,
    o: &ProcessOptions,
    stop: &AtomicBool,
) -> Result<()> {
    let opts = o.service;
    match kind {
        ServiceKind::Plant => return plant(bus, cfg, o),
        ServiceKind::Logger => return logger(bus, cfg, o, stop),
        _ => {}
    }
    let traj =
        || Trajectory::generate(&cfg.trajectory, &cfg.trajectory_options).context("trajectory");
    let run: Box<dyn FnOnce() -> Result<()>> = match kind {
        ServiceKind::Estimator => {
            let s = EstimatorService::new(bus, cfg, opts)?;
            Box::new(move || s.run().map(drop).map_err(Into::into))
        }
        ServiceKind::Reference => {
            let window = flatflow_controller::Law::from_config(cfg)?.window_len();
            let s = crate::pipeline::reference_service(bus, cfg, traj()?, window, opts)?;
            Box::new(move || s.run().map(drop).map_err(Into::into))
        }
        ServiceKind::Shaper => {
            let s = ShaperService::new(
                bus,
                flatflow_shaper::build(cfg.shaper, cfg.shaper_model.as_deref())?,
                opts,
            )?;
            Box::new(move || s.run().map(drop).map_err(Into::into))
        }
        _ => {
            let s = ControllerService::new(bus, cfg, opts)?;
            Box::new(move || s.run().map(drop).map_err(Into::into))
        }
    };
    let greeter = Greeter::start(bus, kind.name())?;
    ready(kind);
    let result = run();
    greeter.stop();
    result
}

fn plant<B: Bus>(bus: &B, cfg: &RunConfig, o: &ProcessOptions) -> Result<()> {
    let traj =
        Trajectory::generate(&cfg.trajectory, &cfg.trajectory_options).context("trajectory")?;
    let plant = Plant::for_trajectory(bus, cfg, &traj, o.service)?;
    let mut hellos = bus.subscriber(topics::HELLO)?;
    let mut answer = bus.publisher(topics::HELLO)?;
    ready(ServiceKind::Plant);
    wait_for_peers(
        &mut hellos,
        &o.expect,
        o.service.timeout.max(Duration::from_secs(30)),
    )?;
    answer.publish(Hello::from("plant"))?;
    std::thread::sleep(o.startup_grace);
    plant.run()?;
    Ok(())
}

fn logger<B: Bus>(bus: &B, cfg: &RunConfig, o: &ProcessOptions, stop: &AtomicBool) -> Result<()> {
    let bag = o
        .bag
        .clone()
        .ok_or_else(|| anyhow!("the logger needs --bag"))?;
    let recorder = Recorder::create(&bag, &bag_metadata(cfg, bus.backend()), Default::default())
        .with_context(|| format!("creating {}", bag.display()))?;
    let service = LoggerService::new(bus, recorder)?;
    let greeter = Greeter::start(bus, "logger")?;
    ready(ServiceKind::Logger);
    let outcome = service.run(&PUBLISHING_SERVICES, stop)?;
    greeter.stop();
    if !outcome.complete() {
        bail!(
            "bag {} is incomplete: silent services {:?}, missing messages {:?}",
            bag.display(),
            outcome.silent,
            outcome.shortfalls
        );
    }
    Ok(())
}

fn ready(kind: ServiceKind) {
    let mut out = std::io::stdout().lock();
    // A launcher reads this line; nothing else is printed on stdout by a service.
    let _ = writeln!(out, "READY {}", kind.name());
    let _ = out.flush();
}

/// Waits until every expected service has said hello.
fn wait_for_peers<S: Subscriber<Hello>>(
    hellos: &mut S,
    expect: &[ServiceKind],
    limit: Duration,
) -> Result<()> {
    let want: BTreeSet<String> = expect.iter().map(|k| k.name().to_string()).collect();
    let mut seen: BTreeSet<String> = BTreeSet::new();
    let deadline = Instant::now() + limit;
    while !want.is_subset(&seen) {
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            let missing: Vec<_> = want.difference(&seen).collect();
            bail!("plant: no hello from {missing:?} within {limit:?}; is the service running on this transport and namespace?");
        }
        if let Some(h) = hellos.recv_timeout(left.min(Duration::from_millis(200)))? {
            seen.insert(h.service().to_string());
        }
    }
    Ok(())
}

/// Publishes this service's hello every 100 ms until the plant answers or it is stopped.
struct Greeter {
    stop: Arc<AtomicBool>,
    handle: std::thread::JoinHandle<()>,
}

impl Greeter {
    fn start<B: Bus>(bus: &B, name: &'static str) -> Result<Self> {
        let mut publ = bus.publisher(topics::HELLO)?;
        let mut answers = bus.subscriber(topics::HELLO)?;
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let handle = std::thread::spawn(move || {
            while !flag.load(Ordering::SeqCst) {
                if let Err(e) = publ.publish(Hello::from(name)) {
                    tracing::warn!("{name}: hello failed: {e}");
                    return;
                }
                let deadline = Instant::now() + Duration::from_millis(100);
                while let Some(left) = deadline.checked_duration_since(Instant::now()) {
                    match answers.recv_timeout(left) {
                        Ok(Some(h)) if h.service() == "plant" => return,
                        Ok(Some(_)) => {}
                        Ok(None) | Err(_) => break,
                    }
                }
            }
        });
        Ok(Self { stop, handle })
    }

    fn stop(self) {
        self.stop.store(true, Ordering::SeqCst);
        let _ = self.handle.join();
    }
}
