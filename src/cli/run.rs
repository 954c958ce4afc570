//! `flatflow run`.

use super::service::{TimingArgs, TransportArg};
use anyhow::Result;
use clap::{Args, ValueEnum};
use flatflow_core::config::RunConfig;
use flatflow_core::config::{ControllerKind, ShaperKind};
use flatflow_core::trajectory::TrajectoryOptions;
use flatflow_runtime::flight::{default_bag, Flying};
use flatflow_runtime::flown::fly_and_report;
use flatflow_runtime::setup::{build, write_config, RunChoice};
use flatflow_runtime::watching::Live;
use flatflow_service::ServiceOptions;
use std::net::SocketAddr;
use std::path::PathBuf;

/// Controller choice on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ControllerArg {
    /// PD with feedback linearization (the paper's baseline).
    Pd,
    /// Flatness-based MPC with feedforward linearization.
    Fmpc,
}

impl From<ControllerArg> for ControllerKind {
    fn from(c: ControllerArg) -> Self {
        match c {
            ControllerArg::Pd => ControllerKind::Pd,
            ControllerArg::Fmpc => ControllerKind::Fmpc,
        }
    }
}

/// Shaper choice on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ShaperArg {
    /// Pass the reference through unchanged.
    None,
    /// The plain 5x30 DNN (models/dnn.onnx).
    Dnn,
    /// The 5x30 DenseNet (models/densenet.onnx).
    Densenet,
}

impl From<ShaperArg> for ShaperKind {
    fn from(s: ShaperArg) -> Self {
        match s {
            ShaperArg::None => ShaperKind::None,
            ShaperArg::Dnn => ShaperKind::Dnn,
            ShaperArg::Densenet => ShaperKind::Densenet,
        }
    }
}

/// Where configs come from and how the flight is set: part of the run configuration.
#[derive(Debug, Clone, Args)]
pub struct SetupArgs {
    /// Config directory (vehicles/, trajectories/, model.toml, controller.toml).
    #[arg(long, value_name = "DIR")]
    pub config_dir: Option<PathBuf>,
    /// Vehicle file [default: CONFIG/vehicles/ardrone.toml].
    #[arg(long, value_name = "FILE")]
    pub vehicle: Option<PathBuf>,
    /// Controller model file (written by `flatflow identify`) [default: CONFIG/model.toml].
    #[arg(long, value_name = "FILE")]
    pub model: Option<PathBuf>,
    /// FMPC horizon in control periods [default: from controller.toml, 20].
    #[arg(long)]
    pub horizon: Option<usize>,
    /// Control rate, Hz [default: from controller.toml, 10].
    #[arg(long)]
    pub rate: Option<f64>,
    /// Seconds of hover after the trajectory ends.
    #[arg(long, default_value_t = 2.0)]
    pub settle: f64,
    /// Steady wind "x,y,z" in m/s.
    #[arg(long, value_parser = parse_vec3)]
    pub wind: Option<[f64; 3]>,
    /// Gust standard deviation, m/s.
    #[arg(long)]
    pub gusts: Option<f64>,
    /// Physics (RK4) rate, Hz [default: the vehicle file's, 400]. In real time a command is
    /// applied from the instant it arrives whatever the rate; the rate sets how often a
    /// measurement's state is integrated (every committed result is at 400 Hz).
    #[arg(long, value_name = "HZ")]
    pub physics_hz: Option<f64>,
    /// Directory holding dnn.onnx / densenet.onnx for the learned shapers [default: models/].
    #[arg(long, value_name = "DIR")]
    pub models: Option<PathBuf>,
}

/// Options shared by the commands that fly: the setup and the timing.
#[derive(Debug, Clone, Args)]
pub struct FlightArgs {
    #[command(flatten)]
    pub setup: SetupArgs,
    #[command(flatten)]
    pub timing: TimingArgs,
}

impl FlightArgs {
    /// A run choice with these settings.
    pub fn choice(&self) -> RunChoice {
        self.setup.choice()
    }

    /// Service options; an out-of-range --timeout or --speed is an error.
    pub fn service_options(&self) -> Result<ServiceOptions> {
        self.timing.options()
    }

    /// How a flight with these settings flies over `transport`.
    pub fn flying(&self, transport: TransportArg) -> Result<Flying<'static>> {
        Ok(Flying::new(transport.into(), self.timing.options()?))
    }
}

impl SetupArgs {
    /// A run choice with these settings.
    pub fn choice(&self) -> RunChoice {
        let mut c = RunChoice {
            settle_s: self.settle,
            horizon: self.horizon,
            rate_hz: self.rate,
            wind: self.wind,
            gusts: self.gusts,
            physics_hz: self.physics_hz,
            models_dir: self.models.clone(),
            ..Default::default()
        };
        if let Some(d) = &self.config_dir {
            c.config_dir = d.clone();
        }
        c.vehicle = self.vehicle.clone();
        c.model = self.model.clone();
        c
    }
}

fn parse_vec3(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("{e} in {s:?}"))?;
    v.try_into()
        .map_err(|_| format!("expected three comma-separated numbers, got {s:?}"))
}

/// What the run configuration is made of (`flatflow config` prints it; `flatflow run`
/// flies it).
#[derive(Debug, Clone, Args)]
pub struct ChoiceArgs {
    /// Controller.
    #[arg(long, value_enum, env = "FLATFLOW_CONTROLLER", default_value_t = ControllerArg::Fmpc)]
    pub controller: ControllerArg,
    /// Input limits in the FMPC (beyond the paper).
    #[arg(long, env = "FLATFLOW_CONSTRAINED")]
    pub constrained: bool,
    /// Test trajectory number (1, 2, 3), a name in CONFIG/trajectories (train-1) or a file.
    #[arg(long, env = "FLATFLOW_TRAJECTORY", default_value = "1")]
    pub trajectory: String,
    /// Loops of a closed trajectory [default: the file's].
    #[arg(long)]
    pub loops: Option<u32>,
    /// Fly the trajectory in reverse.
    #[arg(long)]
    pub reverse: bool,
    /// Multiply segment times (> 1 is slower).
    #[arg(long, default_value_t = 1.0)]
    pub time_scale: f64,
    /// Reference shaper.
    #[arg(long, value_enum, env = "FLATFLOW_SHAPER", default_value_t = ShaperArg::None)]
    pub shaper: ShaperArg,
    /// Noise and gust seed.
    #[arg(long, env = "FLATFLOW_SEED", default_value_t = 1)]
    pub seed: u64,
    #[command(flatten)]
    pub setup: SetupArgs,
}

/// `flatflow run`: one flight.
#[derive(Debug, Clone, Args)]
pub struct RunArgs {
    #[command(flatten)]
    pub choice: ChoiceArgs,
    /// How the services talk: separate processes over iceoryx2 (one host) or zenoh, or
    /// threads of this process (inproc).
    #[arg(long, value_enum, default_value_t = TransportArg::Iceoryx2)]
    pub transport: TransportArg,
    /// Output bag [default: bags/<trajectory>-<method>-s<seed>.mcap].
    #[arg(long, value_name = "FILE")]
    pub bag: Option<PathBuf>,
    /// Where the RMS report (report.md, plots) goes [default: next to the bag, <bag>-report/].
    #[arg(long, value_name = "DIR")]
    pub report: Option<PathBuf>,
    /// Print a JSON summary instead of text (and no live status line).
    #[arg(long)]
    pub json: bool,
    /// Serve a Foxglove live view of the flight on this address (e.g. 127.0.0.1:8765; open
    /// ws://127.0.0.1:8765 in Foxglove). Best with --realtime: lock-step is over in seconds.
    #[arg(long, value_name = "HOST:PORT")]
    pub foxglove: Option<SocketAddr>,
    /// With --foxglove: start the flight once a Foxglove client has subscribed to a channel.
    #[arg(long, requires = "foxglove")]
    pub wait_viewer: bool,
    /// With --realtime: the live status as `status {JSON}` lines on stderr, twice a second,
    /// even with --json (what `flatflow fleet` reads from its vehicles).
    #[arg(long, hide = true)]
    pub status_json: bool,
    /// Keep every service's stderr in this directory, as <service>.stderr (separate
    /// processes only; by default it goes with the run's temporary directory).
    #[arg(long)]
    pub logs: Option<PathBuf>,
    /// Separate processes: the namespace of the flight's services (what the topic tools'
    /// and view's --namespace take) [default: one unique to the flight]. `run` prints it on
    /// stderr as the flight starts, over zenoh with the endpoint the services use.
    #[arg(long)]
    pub namespace: Option<String>,
    #[command(flatten)]
    pub timing: TimingArgs,
}

/// The run configuration these arguments describe.
pub fn config_of(a: &ChoiceArgs) -> Result<RunConfig> {
    let mut choice = a.setup.choice();
    choice.controller = Some(a.controller.into());
    choice.constrained = Some(a.constrained);
    choice.trajectory = a.trajectory.clone();
    choice.options = TrajectoryOptions {
        loops: a.loops,
        reverse: a.reverse,
        time_scale: a.time_scale,
    };
    choice.shaper = a.shaper.into();
    choice.seed = a.seed;
    Ok(build(&choice)?)
}

/// `flatflow config`.
#[derive(Debug, Clone, Args)]
pub struct ConfigArgs {
    #[command(flatten)]
    pub choice: ChoiceArgs,
    /// Write the run file here instead of printing it (compose's setup service).
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
}

/// `flatflow config`: prints or writes the run configuration (what `service --config` reads).
pub fn print_config(a: ConfigArgs) -> Result<()> {
    let cfg = config_of(&a.choice)?;
    match &a.out {
        None => print!("{}", cfg.to_toml()),
        Some(path) => {
            write_config(&cfg, path)?;
            println!("run configuration written to {}", path.display());
        }
    }
    Ok(())
}

/// Runs one flight and prints its summary.
pub fn main(a: RunArgs) -> Result<()> {
    let cfg = config_of(&a.choice)?;
    let bag = a
        .bag
        .clone()
        .unwrap_or_else(|| default_bag(&cfg.trajectory.name, &cfg.label, a.choice.seed));
    let live = Live {
        foxglove: a.foxglove,
        wait_viewer: a.wait_viewer,
        status_line: a.timing.realtime && !a.json,
        status_json: a.status_json && a.timing.realtime,
        run: Some(flatflow_runtime::services::run_facts(&cfg)?),
    };
    let how = Flying {
        logs: a.logs.as_deref(),
        namespace: a.namespace.as_deref(),
        announce: true,
        ..Flying::new(a.transport.into(), a.timing.options()?)
    };
    let flown = fly_and_report(&cfg, &bag, &how, &live, a.report.as_deref())?;
    match a.json {
        true => println!("{}", serde_json::to_string_pretty(&flown.json())?),
        false => print!("{flown}"),
    }
    Ok(())
}
