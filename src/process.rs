//! One service as its own process, on a real transport: the start-up handshake, readiness,
//! and the end-of-run report. `flatflow service <name>` calls [`run_service`].
//!
//! Start-up: each service creates its endpoints, prints `READY <name>` on stdout (for a
//! launcher), and announces itself with a `Hello` every 5 ms that lists whom it has heard
//! from. A hello travels behind its sender's subscriptions (zenoh declares them on the same
//! link, before any data), so once X has heard Y, X's publications reach Y. The plant (which
//! greets too) waits until every expected service has heard every other one, sends its `go`
//! hello (which ends the greetings), waits `startup_grace` (default 0), then runs.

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
use flatflow_reference::ReferenceService;
use flatflow_service::{ServiceOptions, PUBLISHING_SERVICES};
use flatflow_shaper::ShaperService;
use std::collections::BTreeMap;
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

    /// Its bit in [`Hello::heard`].
    pub fn bit(self) -> u8 {
        flatflow_msgs::service_bit(self.name())
    }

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
            let s = ReferenceService::for_trajectory(bus, cfg, traj()?, window, opts)?;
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
    let mut greet = bus.publisher(topics::HELLO)?;
    ready(ServiceKind::Plant);
    let limit = o.service.timeout.max(Duration::from_secs(30));
    let heard = wait_for_peers(&mut hellos, &mut greet, &o.expect, limit)?;
    // Nobody reads hellos during the run: a late greeter (a restarted service) must not fill
    // this queue and, on a blocking transport, stall the plant.
    drop(hellos);
    greet.publish(Hello {
        heard,
        go: 1,
        ..Hello::from("plant")
    })?;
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

/// Period of the start-up hellos.
const HELLO_PERIOD: Duration = Duration::from_millis(5);
/// A greeter that has not seen the plant's go this long (a service started after the run
/// began) slows down to [`LATE_HELLO_PERIOD`].
const HELLO_FAST_FOR: Duration = Duration::from_secs(1);
/// Period of a late greeter's hellos.
const LATE_HELLO_PERIOD: Duration = Duration::from_millis(100);

/// Greets as the plant until every expected service (and the plant) has heard every other
/// one; returns whom the plant has heard. Fails after `limit` naming who is missing.
fn wait_for_peers<S: Subscriber<Hello>, P: Publisher<Hello>>(
    hellos: &mut S,
    greet: &mut P,
    expect: &[ServiceKind],
    limit: Duration,
) -> Result<u8> {
    let all = expect
        .iter()
        .fold(ServiceKind::Plant.bit(), |m, &k| m | k.bit());
    let mut heard = 0u8;
    let mut theirs: BTreeMap<ServiceKind, u8> = BTreeMap::new();
    let deadline = Instant::now() + limit;
    // Whether hearing its own hellos or not, a service needs to hear all the others.
    let covers = |mask: u8, k: ServiceKind| (mask | k.bit()) & all == all;
    let done = |heard: u8, theirs: &BTreeMap<ServiceKind, u8>| {
        covers(heard, ServiceKind::Plant)
            && expect
                .iter()
                .all(|&k| theirs.get(&k).is_some_and(|&m| covers(m, k)))
    };
    let mut next_greeting = Instant::now();
    while !done(heard, &theirs) {
        let now = Instant::now();
        if now >= deadline {
            bail!("plant: {} within {limit:?}; is every service running on this transport and namespace?", unheard(expect, heard, &theirs, all));
        }
        if now >= next_greeting {
            greet.publish(Hello {
                heard,
                ..Hello::from("plant")
            })?;
            next_greeting = now + HELLO_PERIOD;
        }
        let wait = next_greeting.saturating_duration_since(Instant::now());
        if let Some(h) = hellos.recv_timeout(wait)? {
            if let Ok(k) = h.service().parse::<ServiceKind>() {
                heard |= k.bit();
                theirs.insert(k, h.heard);
            }
        }
    }
    Ok(heard)
}

/// What the handshake still lacks: services never heard, and who has not heard whom.
fn unheard(
    expect: &[ServiceKind],
    heard: u8,
    theirs: &BTreeMap<ServiceKind, u8>,
    all: u8,
) -> String {
    let names = |mask: u8| -> Vec<&str> {
        flatflow_msgs::SERVICE_NAMES
            .into_iter()
            .filter(|n| mask & flatflow_msgs::service_bit(n) != 0)
            .collect()
    };
    let silent: Vec<&str> = expect
        .iter()
        .filter(|k| !theirs.contains_key(k))
        .map(|k| k.name())
        .collect();
    let mut lacks: Vec<String> = expect
        .iter()
        .filter_map(|k| {
            let missing = all & !k.bit() & !theirs.get(k)?;
            (missing != 0).then(|| format!("{} has not heard {:?}", k.name(), names(missing)))
        })
        .collect();
    let plant_missing = all & !ServiceKind::Plant.bit() & !heard;
    if plant_missing != 0 && silent.is_empty() {
        lacks.push(format!("plant has not heard {:?}", names(plant_missing)));
    }
    if silent.is_empty() {
        format!(
            "the services do not all hear each other ({})",
            lacks.join("; ")
        )
    } else {
        format!("no hello from {silent:?}")
    }
}

/// Publishes this service's hello, with whom it has heard from, every [`HELLO_PERIOD`] and
/// whenever it hears someone new, until the plant says go or the service is stopped.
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
            let mut heard = 0u8;
            let started = Instant::now();
            while !flag.load(Ordering::SeqCst) {
                let hello = Hello {
                    heard,
                    ..Hello::from(name)
                };
                if let Err(e) = publ.publish(hello) {
                    tracing::warn!("{name}: hello failed: {e}");
                    return;
                }
                // Until the next period, or at once when someone new was heard.
                let period = if started.elapsed() < HELLO_FAST_FOR {
                    HELLO_PERIOD
                } else {
                    LATE_HELLO_PERIOD
                };
                let deadline = Instant::now() + period;
                while let Some(left) = deadline.checked_duration_since(Instant::now()) {
                    match answers.recv_timeout(left) {
                        Ok(Some(h)) if h.service() == "plant" && h.go == 1 => return,
                        Ok(Some(h)) => {
                            let before = heard;
                            heard |= flatflow_msgs::service_bit(h.service());
                            if heard != before {
                                break;
                            }
                        }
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

#[cfg(test)]
mod tests {
    use super::*;
    use flatflow_bus::inproc::InProcBus;

    fn plant_waits(bus: &InProcBus, expect: &[ServiceKind], limit_ms: u64) -> Result<u8> {
        let mut hellos = bus.subscriber(topics::HELLO)?;
        let mut greet = bus.publisher(topics::HELLO)?;
        wait_for_peers(
            &mut hellos,
            &mut greet,
            expect,
            Duration::from_millis(limit_ms),
        )
    }

    #[test]
    fn every_service_has_a_bit_of_its_own() {
        let bits: Vec<u8> = ServiceKind::ALL.iter().map(|k| k.bit()).collect();
        assert!(bits.iter().all(|&b| b != 0), "{bits:?}");
        assert_eq!(
            bits.iter().fold(0, |m, b| m | b).count_ones(),
            6,
            "{bits:?}"
        );
    }

    #[test]
    fn the_handshake_ends_once_everyone_has_heard_everyone() {
        let bus = InProcBus::new();
        let expect = [ServiceKind::Estimator, ServiceKind::Controller];
        let greeters: Vec<Greeter> = expect
            .iter()
            .map(|k| Greeter::start(&bus, k.name()).unwrap())
            .collect();
        let heard = plant_waits(&bus, &expect, 5_000).unwrap();
        for k in expect {
            assert_ne!(heard & k.bit(), 0, "{k:?}");
        }
        greeters.into_iter().for_each(Greeter::stop);
    }

    #[test]
    fn a_missing_service_or_one_that_hears_nobody_is_named() {
        let bus = InProcBus::new();
        let expect = [ServiceKind::Estimator, ServiceKind::Controller];
        let estimator = Greeter::start(&bus, "estimator").unwrap();
        let err = plant_waits(&bus, &expect, 300).unwrap_err().to_string();
        assert!(err.contains(r#"no hello from ["controller"]"#), "{err}");

        // A controller that greets but never hears anyone: present, yet not ready.
        let mut deaf = bus.publisher(topics::HELLO).unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let handle = std::thread::spawn(move || {
            while !flag.load(Ordering::SeqCst) {
                deaf.publish(Hello::from("controller")).unwrap();
                std::thread::sleep(HELLO_PERIOD);
            }
        });
        let err = plant_waits(&bus, &expect, 300).unwrap_err().to_string();
        assert!(err.contains("controller has not heard"), "{err}");
        stop.store(true, Ordering::SeqCst);
        handle.join().unwrap();
        estimator.stop();
    }
}
