//! The pipeline inside one process: every service on its own thread, talking only through
//! the in-memory bus, in lock-step with the plant's clock.

use anyhow::{anyhow, Context, Result};
use flatflow_bus::inproc::InProcBus;
use flatflow_bus::Bus;
use flatflow_controller::ControllerService;
use flatflow_core::config::RunConfig;
use flatflow_core::trajectory::Trajectory;
use flatflow_estimator::{EstimatorService, EstimatorStats};
use flatflow_logger::{LoggerOutcome, LoggerService, Recorder};
use flatflow_plant::{Plant, PlantStats};
use flatflow_reference::ReferenceService;
use flatflow_service::{ServiceError, ServiceOptions, PUBLISHING_SERVICES};
use flatflow_shaper::ShaperService;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// What a run produced.
#[derive(Debug, Clone)]
pub struct RunSummary {
    /// The bag.
    pub bag: PathBuf,
    /// Control ticks.
    pub ticks: u64,
    /// Simulated duration, s.
    pub sim_s: f64,
    /// Wall time, s.
    pub wall_s: f64,
    /// Plant statistics.
    pub plant: PlantStats,
    /// Estimator statistics.
    pub estimator: EstimatorStats,
    /// What the logger recorded, and whether it is everything the services published.
    pub recorded: LoggerOutcome,
}

/// Metadata stored in every bag.
pub fn bag_metadata(cfg: &RunConfig, transport: &str) -> BTreeMap<String, String> {
    BTreeMap::from([
        ("run_config".to_string(), cfg.to_toml()),
        (
            "flatflow_version".to_string(),
            env!("CARGO_PKG_VERSION").to_string(),
        ),
        ("transport".to_string(), transport.to_string()),
    ])
}

/// Runs one flight in-process and records it to `bag`.
pub fn run_inproc(cfg: &RunConfig, bag: &Path, opts: ServiceOptions) -> Result<RunSummary> {
    cfg.validate()?;
    let traj =
        Trajectory::generate(&cfg.trajectory, &cfg.trajectory_options).context("trajectory")?;
    let bus = InProcBus::new();
    // Every endpoint exists before any thread starts: nobody misses the first message.
    let recorder = Recorder::create(bag, &bag_metadata(cfg, bus.backend()), Default::default())
        .with_context(|| format!("creating bag {}", bag.display()))?;
    let logger = LoggerService::new(&bus, recorder)?;
    let controller = ControllerService::new(&bus, cfg, opts)?;
    let window = controller.window_len();
    let plant = Plant::for_trajectory(&bus, cfg, &traj, opts)?;
    let reference = ReferenceService::for_trajectory(&bus, cfg, traj, window, opts)?;
    let shaper = ShaperService::new(
        &bus,
        flatflow_shaper::build(cfg.shaper, cfg.shaper_model.as_deref())?,
        opts,
    )?;
    let estimator = EstimatorService::new(&bus, cfg, opts)?;
    let stop = AtomicBool::new(false);
    let wall = Instant::now();
    let (plant_r, est_r, rest, rec_r) = std::thread::scope(|s| {
        let logger = s.spawn(|| logger.run(&PUBLISHING_SERVICES, &stop));
        let c = s.spawn(move || controller.run().map(|_| ()));
        let r = s.spawn(move || reference.run().map(|_| ()));
        let sh = s.spawn(move || shaper.run().map(|_| ()));
        let e = s.spawn(move || estimator.run());
        let p = plant.run();
        let rest: Vec<Result<(), ServiceError>> = [c, r, sh].into_iter().map(join).collect();
        let e = join(e);
        stop.store(true, Ordering::SeqCst);
        (p, e, rest, join_any(logger))
    });
    let plant = first_error(plant_r, est_r.as_ref().err(), &rest)?;
    let estimator = est_r?;
    let recorded = rec_r?;
    Ok(RunSummary {
        bag: bag.to_path_buf(),
        ticks: plant.ticks,
        sim_s: plant.ticks as f64 / cfg.controller.rate_hz,
        wall_s: wall.elapsed().as_secs_f64(),
        plant,
        estimator,
        recorded,
    })
}

fn join<T>(
    h: std::thread::ScopedJoinHandle<'_, Result<T, ServiceError>>,
) -> Result<T, ServiceError> {
    h.join().unwrap_or_else(|_| {
        Err(ServiceError::Config {
            service: "pipeline",
            what: "a service thread panicked".into(),
        })
    })
}

fn join_any<T, E: Into<anyhow::Error>>(
    h: std::thread::ScopedJoinHandle<'_, Result<T, E>>,
) -> Result<T> {
    h.join()
        .map_err(|_| anyhow!("the logger thread panicked"))?
        .map_err(Into::into)
}

/// The plant's result, unless another service failed first: a timeout in the plant is
/// usually the consequence, so the other service's error is the one worth reporting.
fn first_error(
    plant: Result<PlantStats, ServiceError>,
    est: Option<&ServiceError>,
    rest: &[Result<(), ServiceError>],
) -> Result<PlantStats> {
    let root = rest
        .iter()
        .filter_map(|r| r.as_ref().err())
        .chain(est)
        .find(|e| !matches!(e, ServiceError::Timeout { .. }));
    match (plant, root) {
        (Ok(p), None) => Ok(p),
        (_, Some(e)) => Err(anyhow!("{e}")),
        (Err(e), None) => Err(e.into()),
    }
}
