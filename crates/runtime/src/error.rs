//! The runtime's errors: those of the crates below, passed on as they are, and what the
//! runtime itself finds wrong, each with what it was about.

use flatflow_bag::BagError;
use flatflow_bus::BusError;
use flatflow_core::params::ConfigError;
use flatflow_core::trajectory::TrajectoryError;
use flatflow_learn::LearnError;
use flatflow_liveview::ViewError;
use flatflow_logger::{LoggerError, RecorderError, Shortfall};
use flatflow_msgs::MsgError;
use flatflow_secure::SecureError;
use flatflow_service::{HandshakeError, ServiceError};
use flatflow_shaper::ShaperError;
use std::fmt;
use std::io;
use std::path::PathBuf;
use std::process::ExitStatus;
use std::time::Duration;

/// A result of the runtime.
pub type Result<T, E = RuntimeError> = std::result::Result<T, E>;

/// Why something the runtime runs failed: a flight, a service process, the router, a replay,
/// a resim, a watcher, a study or its lab work.
#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    /// A configuration is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The bus failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// A service failed.
    #[error(transparent)]
    Service(#[from] ServiceError),
    /// The start-up handshake failed.
    #[error(transparent)]
    Handshake(#[from] HandshakeError),
    /// The logger failed.
    #[error(transparent)]
    Logger(#[from] LoggerError),
    /// The shaper could not be built.
    #[error(transparent)]
    Shaper(#[from] ShaperError),
    /// The live view could not start.
    #[error(transparent)]
    View(#[from] ViewError),
    /// The identities for TLS are unusable.
    #[error(transparent)]
    Secure(#[from] SecureError),
    /// The data set could not be extracted or written, or a model trained.
    #[error(transparent)]
    Learn(#[from] LearnError),
    /// Something could not be written as JSON.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    /// A flight's bag could not be analysed, or its report written.
    #[error(transparent)]
    Analysis(#[from] flatflow_analysis::AnalysisError),
    /// A config file (or a value given for it) is unusable.
    #[error("{what}")]
    ConfigFile {
        /// Which file or option.
        what: String,
        /// Why.
        #[source]
        source: ConfigError,
    },
    /// A trajectory file is unusable.
    #[error("trajectory {}", path.display())]
    TrajectoryFile {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: TrajectoryError,
    },
    /// `--loops` was asked of an open trajectory.
    #[error("--loops needs a closed trajectory; {trajectory} is open")]
    OpenTrajectory {
        /// The trajectory's name.
        trajectory: String,
    },
    /// The learned shaper's model file from `--models` is not there.
    #[error("shaper model {} (from --models)", path.display())]
    ShaperModel {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        #[source]
        source: io::Error,
    },
    /// The trajectory of a run configuration could not be generated.
    #[error("trajectory")]
    Trajectory(#[source] TrajectoryError),
    /// A trajectory to check could not be loaded, generated or fitted.
    #[error(transparent)]
    TrajectoryCheck(TrajectoryError),
    /// The logger was asked of the publishing services' builder.
    #[error("the logger records a bag: build it with services::logger")]
    LoggerIsNotPublishing,
    /// The logger's bag could not be created.
    #[error("creating bag {}", path.display())]
    CreateBag {
        /// The bag.
        path: PathBuf,
        /// Why.
        #[source]
        source: RecorderError,
    },
    /// A thread of the runtime panicked.
    #[error("the {thread} thread panicked")]
    Panicked {
        /// The thread (a service's name, "logger", "watch").
        thread: String,
    },
    /// A service of the in-process pipeline handed back nothing.
    #[error("the {service} did not run")]
    DidNotRun {
        /// The service.
        service: &'static str,
    },
    /// Recorded bytes did not decode as their topic's type.
    #[error("{topic}")]
    Decode {
        /// The topic.
        topic: &'static str,
        /// Why.
        #[source]
        source: MsgError,
    },
    /// A topic of the registry has no message type.
    #[error("no type for topic {topic}")]
    NoType {
        /// The topic.
        topic: &'static str,
    },
    /// A recorded topic is not one of the registry's.
    #[error("no publisher for topic {topic}")]
    NoPublisher {
        /// The topic.
        topic: String,
    },
    /// A bag could not be opened.
    #[error("opening {}", path.display())]
    OpenBag {
        /// The bag.
        path: PathBuf,
        /// Why.
        #[source]
        source: BagError,
    },
    /// A bag holds no run configuration.
    #[error("{} has no run_config metadata", path.display())]
    NoRunConfig {
        /// The bag.
        path: PathBuf,
    },
    /// A resim expected to reproduce the recording did not.
    #[error("the resimulated {service} differs from the recording")]
    ResimDiffers {
        /// The service re-run.
        service: String,
    },
    /// The logger was asked to be re-simulated.
    #[error("the logger has no outputs to compare; resim another service")]
    ResimLogger,
    /// The launcher was asked for the in-process transport.
    #[error("run_processes needs iceoryx2 or zenoh")]
    LaunchInproc,
    /// A service process was asked for the in-process transport.
    #[error("the inproc transport joins threads of one process; a service process needs iceoryx2 or zenoh")]
    ServeInproc,
    /// A watcher was asked to attach to an in-process flight.
    #[error("an in-process flight is watched through its own bus")]
    WatchInproc,
    /// The logger process was started without a bag.
    #[error("the logger needs --bag")]
    LoggerNeedsBag,
    /// The logger's bag lacks what the services reported publishing.
    #[error(
        "bag {} is incomplete: silent services {silent:?}, missing messages {shortfalls:?}",
        bag.display()
    )]
    IncompleteBag {
        /// The bag.
        bag: PathBuf,
        /// Services that sent no report.
        silent: Vec<String>,
        /// Topics recorded short of their reported counts.
        shortfalls: Vec<Shortfall>,
    },
    /// The run's temporary directory could not be created.
    #[error("temporary directory")]
    TempDir(#[source] io::Error),
    /// The run configuration could not be written for the service processes.
    #[error("writing the run configuration {}", path.display())]
    WriteRunConfig {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        #[source]
        source: io::Error,
    },
    /// A directory or file could not be created.
    #[error("creating {}", path.display())]
    Create {
        /// The directory or file.
        path: PathBuf,
        /// What the OS said.
        #[source]
        source: io::Error,
    },
    /// This executable could not be found to start the services with.
    #[error("locating the flatflow executable")]
    CurrentExe(#[source] io::Error),
    /// No free port for the logger.
    #[error("finding a free port")]
    FreePort(#[source] io::Error),
    /// A service process could not be started.
    #[error("starting the {service} service ({})", exe.display())]
    Spawn {
        /// The service.
        service: &'static str,
        /// The executable.
        exe: PathBuf,
        /// What the OS said.
        #[source]
        source: io::Error,
    },
    /// A thread could not be started.
    #[error("starting the {thread} thread")]
    SpawnThread {
        /// The thread.
        thread: &'static str,
        /// What the OS said.
        #[source]
        source: io::Error,
    },
    /// A service process's stdout was not piped.
    #[error("the {service} service has no stdout")]
    NoStdout {
        /// The service.
        service: &'static str,
    },
    /// Whether a service process still runs could not be told.
    #[error("waiting for the {service} service")]
    Wait {
        /// The service.
        service: &'static str,
        /// What the OS said.
        #[source]
        source: io::Error,
    },
    /// Ctrl-C or SIGTERM.
    #[error("interrupted{while_}")]
    Interrupted {
        /// What was under way.
        while_: Interruption,
    },
    /// A service process exited unsuccessfully.
    #[error("the {service} service failed ({status}){stderr}")]
    ServiceFailed {
        /// The service.
        service: &'static str,
        /// How it exited.
        status: ExitStatus,
        /// The end of its stderr (empty, or `:` and its indented lines).
        stderr: String,
    },
    /// A service process did not print `READY` in time.
    #[error("the {service} service did not become ready within {limit:?}{stderr}")]
    NotReady {
        /// The service.
        service: &'static str,
        /// How long it was given.
        limit: Duration,
        /// The end of its stderr (empty, or `:` and its indented lines).
        stderr: String,
    },
    /// Services still ran long after the plant finished.
    #[error("the plant finished but these did not end within {limit:?}:{left}")]
    ServicesDidNotEnd {
        /// How long they were given.
        limit: Duration,
        /// Each one still running, with the end of its stderr.
        left: String,
    },
    /// The signal handler could not be installed.
    #[error("installing the signal handler")]
    Signals(#[source] io::Error),
    /// `--logs` was asked of the in-process transport.
    #[error("--logs needs the services as processes (iceoryx2 or zenoh): inproc runs them as threads of this process, which logs to its own stderr")]
    LogsInproc,
    /// One flight of several failed.
    #[error("{what}")]
    Flight {
        /// Which flight.
        what: String,
        /// Why.
        #[source]
        source: Box<RuntimeError>,
    },
    /// A service process failed.
    #[error("{service} service")]
    ServiceProcess {
        /// The service.
        service: &'static str,
        /// Why.
        #[source]
        source: Box<RuntimeError>,
    },
    /// A file could not be read.
    #[error("cannot read {}", path.display())]
    ReadFile {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        #[source]
        source: io::Error,
    },
    /// A model file could not be written.
    #[error("writing {}", path.display())]
    WriteModel {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        #[source]
        source: io::Error,
    },
    /// A model could not be written as TOML.
    #[error(transparent)]
    ModelToml(#[from] toml::ser::Error),
    /// A file could not be written.
    #[error("cannot write {}", path.display())]
    WriteFile {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        #[source]
        source: io::Error,
    },
    /// A file could not be created.
    #[error("cannot create {}", path.display())]
    CreateFile {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        #[source]
        source: io::Error,
    },
    /// The logger's bag could not be given its directory's owner.
    #[error("cannot give {} the owner of {} (uid {uid}, gid {gid})", file.display(), dir.display())]
    Chown {
        /// The bag.
        file: PathBuf,
        /// Its directory.
        dir: PathBuf,
        /// The directory's owner.
        uid: u32,
        /// The directory's group.
        gid: u32,
        /// What the OS said.
        #[source]
        source: io::Error,
    },
    /// A file could not be removed.
    #[error("removing {}", path.display())]
    Remove {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        #[source]
        source: io::Error,
    },
    /// The router's session could not be opened.
    #[error("opening the zenoh router")]
    OpenRouter(#[source] BusError),
    /// The router could not watch the services' liveliness.
    #[error("watching the services")]
    WatchServices(#[source] BusError),
    /// The router's `READY` line could not be written.
    #[error("writing READY to stdout")]
    Ready(#[source] io::Error),
    /// A number given for an option is outside its range (or not a number).
    #[error("{what} must be between {lo} and {hi}, not {value}")]
    OutOfRange {
        /// The option.
        what: &'static str,
        /// Its smallest value.
        lo: f64,
        /// Its largest value.
        hi: f64,
        /// The value given.
        value: f64,
    },
    /// A replay speed that is negative or not finite.
    #[error("--speed must be a finite number >= 0, not {speed}")]
    ReplaySpeed {
        /// The speed given.
        speed: f64,
    },
    /// A topic to replay that is not the registry's.
    #[error("unknown topic {topic:?}; recorded topics are {known:?}")]
    UnknownTopic {
        /// The topic given.
        topic: String,
        /// The registry's topics.
        known: Vec<&'static str>,
    },
    /// Nothing of the bag was chosen to replay.
    #[error("nothing to replay")]
    NothingToReplay,
    /// A playback speed the player does not take.
    #[error("--speed: {0}")]
    PlaybackSpeed(String),
    /// Several bags served under one prefix.
    #[error(
        "two recordings would be served under the prefix {prefix:?}: give each its own --prefix"
    )]
    SamePrefix {
        /// The prefix.
        prefix: String,
    },
    /// A prefix that is not a topic path (`/name`, no trailing slash).
    #[error(
        "prefix {prefix:?}: a prefix starts with / and names a path (e.g. /fmpc), no empty part"
    )]
    BadPrefix {
        /// The prefix given.
        prefix: String,
    },
    /// Several bags, or a prefixed one, replayed onto a bus (topics there are the registry's).
    #[error("several bags, or a bag under --prefix, are served to Foxglove only: give --transport inproc")]
    SeveralOntoBus,
    /// A what-if change that is not `KEY=VALUE` of the recorded configuration.
    #[error("what-if change {change:?}: {why}")]
    WhatIf {
        /// The change given.
        change: String,
        /// What is wrong with it.
        why: String,
    },
    /// A replay onto a bus no other process hears, with nothing watching.
    #[error("replay needs a transport other processes can hear (iceoryx2, zenoh) or --foxglove")]
    ReplayInproc,
    /// A listener given no namespace found no live flight to attach to.
    #[error("no live flight over {transport}{hint}")]
    NoLiveFlight {
        /// The transport listened on.
        transport: &'static str,
        /// What to give instead (starts with a space).
        hint: &'static str,
    },
    /// A listener given no namespace found several live flights.
    #[error("{count} live flights over {transport}: {names}; choose one with --namespace")]
    SeveralLiveFlights {
        /// How many.
        count: usize,
        /// The transport listened on.
        transport: &'static str,
        /// Their namespaces, comma-separated.
        names: String,
    },
    /// A viewer's linger that is negative or not finite.
    #[error("--linger must be a finite number of seconds >= 0")]
    Linger,
    /// A viewer was asked to listen in-process.
    #[error("the viewer listens on iceoryx2 or zenoh")]
    ViewInproc,
    /// A bag could not be read.
    #[error("reading {}", path.display())]
    ReadBag {
        /// The bag.
        path: PathBuf,
        /// Why.
        #[source]
        source: BagError,
    },
    /// A study file could not be read.
    #[error("reading {}", path.display())]
    ReadStudy {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        #[source]
        source: io::Error,
    },
    /// A study file is not valid TOML of a study.
    #[error("parsing {}", path.display())]
    ParseStudy {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: toml::de::Error,
    },
    /// A study file without a condition, method or trajectory.
    #[error("{}: needs at least one condition, method and trajectory", path.display())]
    EmptyStudy {
        /// The file.
        path: PathBuf,
    },
    /// `--only` named a condition the study file lacks.
    #[error("--only {name:?}: no such condition in {} (has: {has})", file.display())]
    NoSuchCondition {
        /// The name given.
        name: String,
        /// The study file.
        file: PathBuf,
        /// Its conditions' names, comma-separated.
        has: String,
    },
    /// A data set file could not be read.
    #[error("reading {}", path.display())]
    ReadDataset {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: LearnError,
    },
    /// A flight's bag could not be analysed.
    #[cfg(feature = "lab")]
    #[error("analysing its bag")]
    AnalyseBag(#[source] flatflow_analysis::AnalysisError),
    /// The seed study's data or report could not be read or written.
    #[cfg(feature = "lab")]
    #[error(transparent)]
    SeedStudy(#[from] flatflow_seedstudy::StudyError),
    /// Flights of the seed study failed.
    #[cfg(feature = "lab")]
    #[error(
        "{failed} of {of} flights failed (their errors are in {}; the report leaves them out)",
        json.display()
    )]
    FlightsFailed {
        /// Flights that failed.
        failed: usize,
        /// Flights flown.
        of: usize,
        /// The study.json holding their errors.
        json: PathBuf,
    },
}

/// What an interruption stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interruption {
    /// Starting the named service: every service is stopped.
    Starting(&'static str),
    /// The flight: every service is stopped.
    Flying,
    /// Waiting for a Foxglove client to subscribe.
    WaitingForViewer,
    /// A replay, after `sent` of `of` messages.
    Replaying {
        /// Messages published.
        sent: usize,
        /// Messages to publish.
        of: usize,
    },
}

impl fmt::Display for Interruption {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Interruption::Starting(s) => write!(f, " while starting the {s} service"),
            Interruption::Flying => f.write_str(": stopping every service"),
            Interruption::WaitingForViewer => f.write_str(" while waiting for a Foxglove client"),
            Interruption::Replaying { sent, of } => write!(f, " after {sent} of {of} messages"),
        }
    }
}
