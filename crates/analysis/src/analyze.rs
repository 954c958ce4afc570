//! One bag in, one [`RunAnalysis`] out: the tracking error of eq. 32 and the series to plot.

use crate::diag::{controller_summary, solve_time, SolveTime};
use crate::realtime::{hop_durations, realtime_summary, RealtimeSummary};
use crate::track::{distance, errors_at, errors_of_samples, sample_times, ErrorStats, Track};
use crate::AnalysisError;
use flatflow_bag::{Bag, BagError};
use flatflow_core::config::RunConfig;
use flatflow_core::trajectory::Trajectory;
use flatflow_msgs::{topics, Message, RealtimeDiag, ReferenceWindow, Topic};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// Metadata key of the run configuration (TOML) in every bag.
pub const RUN_CONFIG_KEY: &str = "run_config";
/// Rate at which the desired path is sampled for plots, Hz.
pub const DESIRED_PLOT_HZ: f64 = 20.0;

/// How to analyze a bag.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AnalyzeOptions {
    /// Rate of the instants at which eq. 32 compares flown and desired positions, Hz.
    /// Default 7 Hz, the paper's.
    pub sample_hz: f64,
}

impl Default for AnalyzeOptions {
    fn default() -> Self {
        Self { sample_hz: 7.0 }
    }
}

impl AnalyzeOptions {
    /// Checks that the sample rate is positive and finite.
    pub fn validate(&self) -> Result<(), AnalysisError> {
        let hz = self.sample_hz;
        if hz > 0.0 && hz.is_finite() {
            Ok(())
        } else {
            Err(AnalysisError::BadOption {
                name: "sample_hz",
                value: hz,
                why: "must be a positive, finite rate in Hz",
            })
        }
    }
}

/// The numbers of one run (what reports and JSON carry). Distances in metres.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunMetrics {
    /// The bag analyzed.
    pub bag: String,
    /// Method: the run config's label.
    pub label: String,
    /// Trajectory name.
    pub trajectory: String,
    /// Noise and wind seed.
    pub seed: u64,
    /// Rate of the sampled RMS, Hz.
    pub sample_hz: f64,
    /// RMS error of eq. 32 at `sample_hz` (7 Hz unless the options said otherwise), m.
    pub rms_7hz: f64,
    /// RMS error over every true-state sample in the evaluated interval, m.
    pub rms_all: f64,
    /// Largest error at any sampled instant or true-state sample, m.
    pub max_error: f64,
    /// Instants of the sampled RMS (N of eq. 32).
    pub samples: usize,
    /// True-state samples of the all-samples RMS.
    pub all_samples: usize,
    /// Duration of the desired trajectory, s.
    pub duration_s: f64,
    /// End of the evaluated interval: the duration, or the last true state if earlier, s.
    pub evaluated_s: f64,
    /// The bag was cut short (a recorder killed mid-write).
    pub truncated: bool,
    /// Controller fallbacks in the run (the last diagnostics' running count).
    pub fallbacks: u32,
    /// Controller diagnostics recorded (one per control tick).
    pub controller_ticks: usize,
    /// Diagnostics per controller status name.
    pub status_counts: BTreeMap<String, u64>,
    /// Reference windows changed by a learned shaper.
    pub shaped_windows: usize,
    /// Reference windows where the shaper fell back to the raw reference.
    pub shaper_fallbacks: usize,
    /// Controller solve time, when timing was recorded.
    pub solve_time: Option<SolveTime>,
    /// Real-time runs: failsafe and the time per hop from measurement to applied command.
    pub realtime: Option<RealtimeSummary>,
}

impl RunMetrics {
    /// True when the true states end before the trajectory does.
    pub fn incomplete(&self) -> bool {
        self.evaluated_s + 1e-9 < self.duration_s
    }
}

/// Everything a report needs about one run: its metrics and the series to plot.
#[derive(Debug, Clone)]
pub struct RunAnalysis {
    /// The numbers.
    pub metrics: RunMetrics,
    /// The run configuration stored in the bag.
    pub config: RunConfig,
    /// Desired path (x, y), m, sampled at [`DESIRED_PLOT_HZ`].
    pub desired_xy: Vec<[f64; 2]>,
    /// Flown path (x, y), m: every true state of the bag.
    pub flown_xy: Vec<[f64; 2]>,
    /// Shaped reference (x, y), m: point 0 of every window a learned shaper changed.
    pub shaped_xy: Vec<[f64; 2]>,
    /// Error over time (t s, error m) at the sampled instants.
    pub error_series: Vec<[f64; 2]>,
    /// Real-time runs: per measured tick, the hop durations of [`crate::HOPS`], ms.
    pub hop_ms: Vec<[f64; 6]>,
}

/// Reads a bag and analyzes it; see [`analyze`].
pub fn analyze_bag(path: &Path, opts: &AnalyzeOptions) -> Result<RunAnalysis, AnalysisError> {
    opts.validate()?;
    let bag = Bag::open(path).map_err(|source| match source {
        BagError::NotFound { path } => AnalysisError::MissingBag { path },
        source => AnalysisError::Open(source),
    })?;
    analyze(&bag, path, opts)
}

/// Analyzes a bag already read; `path` names it in errors and metrics.
pub fn analyze(
    bag: &Bag,
    path: &Path,
    opts: &AnalyzeOptions,
) -> Result<RunAnalysis, AnalysisError> {
    opts.validate()?;
    let config = run_config(bag, path)?;
    let traj = desired(&config, path)?;
    let track = true_track(bag, path)?;
    let errors = tracking_errors(&track, &traj, opts.sample_hz, path)?;
    let windows = decode(bag, path, topics::REFERENCE_SHAPED)?;
    let realtime = decode(bag, path, topics::REALTIME)?;
    let metrics = metrics(bag, path, &config, opts, &errors, (&windows, &realtime))?;
    Ok(RunAnalysis {
        metrics,
        config,
        desired_xy: desired_xy(&traj),
        flown_xy: track.samples().map(|(_, p)| [p[0], p[1]]).collect(),
        shaped_xy: shaped(&windows).map(|w| xy(w.points[0].pos_m)).collect(),
        error_series: errors.series,
        hop_ms: realtime.iter().filter_map(hop_durations).collect(),
    })
}

/// The tracking error of eq. 32 at every true state of the bag while the trajectory runs:
/// (stamp ns, distance from the desired position m), the series a viewer plots.
pub fn error_over_time(bag: &Bag, path: &Path) -> Result<Vec<(u64, f64)>, AnalysisError> {
    let config = run_config(bag, path)?;
    let traj = desired(&config, path)?;
    let duration_s = traj.duration_s();
    let states = decode(bag, path, topics::TRUE_STATE)?;
    let during = states.iter().filter(|s| s.header.t_s() <= duration_s);
    Ok(during
        .map(|s| {
            let error = distance(s.pos_m, traj.sample(s.header.t_s()).pos);
            (s.header.stamp_ns, error)
        })
        .collect())
}

/// The trajectory the run configuration flies.
fn desired(config: &RunConfig, path: &Path) -> Result<Trajectory, AnalysisError> {
    Trajectory::generate(&config.trajectory, &config.trajectory_options).map_err(|source| {
        AnalysisError::Trajectory {
            path: path.to_owned(),
            source,
        }
    })
}

/// The run configuration stored under [`RUN_CONFIG_KEY`].
pub fn run_config(bag: &Bag, path: &Path) -> Result<RunConfig, AnalysisError> {
    let text = bag
        .metadata
        .get(RUN_CONFIG_KEY)
        .ok_or_else(|| AnalysisError::NoRunConfig {
            path: path.to_owned(),
            key: RUN_CONFIG_KEY,
            present: bag.metadata.keys().cloned().collect(),
        })?;
    let origin = format!("{}:{RUN_CONFIG_KEY}", path.display());
    RunConfig::from_toml(text, &origin).map_err(|source| AnalysisError::BadConfig {
        path: path.to_owned(),
        source,
    })
}

pub(crate) fn decode<M: Message>(
    bag: &Bag,
    path: &Path,
    topic: Topic<M>,
) -> Result<Vec<M>, AnalysisError> {
    bag.decode(&topic).map_err(|source| AnalysisError::Bag {
        path: path.to_owned(),
        source,
    })
}

fn true_track(bag: &Bag, path: &Path) -> Result<Track, AnalysisError> {
    let states = decode(bag, path, topics::TRUE_STATE)?;
    if states.is_empty() {
        return Err(AnalysisError::NoTrueStates {
            path: path.to_owned(),
            topic: topics::TRUE_STATE.name,
            truncated: bag.truncated,
        });
    }
    Ok(Track::new(
        states.iter().map(|s| (s.header.t_s(), s.pos_m)).collect(),
    ))
}

/// The errors of eq. 32 over the evaluated interval.
struct TrackingErrors {
    sampled: ErrorStats,
    all: ErrorStats,
    series: Vec<[f64; 2]>,
    duration_s: f64,
    end_s: f64,
}

fn tracking_errors(
    track: &Track,
    traj: &Trajectory,
    hz: f64,
    path: &Path,
) -> Result<TrackingErrors, AnalysisError> {
    let duration_s = traj.duration_s();
    let (first_s, last_s) = track.span().unwrap_or((0.0, 0.0));
    let (start, end) = (first_s.max(0.0), last_s.min(duration_s));
    let desired = |t: f64| traj.sample(t).pos;
    let times = sample_times(hz, start, end);
    let series: Vec<[f64; 2]> = errors_at(track, &desired, &times)
        .map(|(t, e)| [t, e])
        .collect();
    if start > end || series.is_empty() {
        return Err(AnalysisError::NoOverlap {
            path: path.to_owned(),
            first_s,
            last_s,
            duration_s,
        });
    }
    Ok(TrackingErrors {
        sampled: ErrorStats::of(series.iter().map(|p| p[1])),
        all: ErrorStats::of(errors_of_samples(track, &desired, start, end)),
        series,
        duration_s,
        end_s: end,
    })
}

fn xy(p: [f64; 3]) -> [f64; 2] {
    [p[0], p[1]]
}

/// The windows a learned shaper changed (and that have a point 0).
fn shaped(windows: &[ReferenceWindow]) -> impl Iterator<Item = &ReferenceWindow> {
    windows.iter().filter(|w| w.shaped == 1 && w.len > 0)
}

/// The desired path at [`DESIRED_PLOT_HZ`], its end point included.
fn desired_xy(traj: &Trajectory) -> Vec<[f64; 2]> {
    let duration = traj.duration_s();
    let mut times = sample_times(DESIRED_PLOT_HZ, 0.0, duration);
    if times.last().is_some_and(|&t| t < duration) {
        times.push(duration);
    }
    times.iter().map(|&t| xy(traj.sample(t).pos)).collect()
}

fn metrics(
    bag: &Bag,
    path: &Path,
    config: &RunConfig,
    opts: &AnalyzeOptions,
    e: &TrackingErrors,
    (windows, realtime): (&[ReferenceWindow], &[RealtimeDiag]),
) -> Result<RunMetrics, AnalysisError> {
    let controller = controller_summary(&decode(bag, path, topics::CONTROLLER_DIAG)?);
    Ok(RunMetrics {
        bag: path.display().to_string(),
        label: config.label.clone(),
        trajectory: config.trajectory.name.clone(),
        seed: config.seed,
        sample_hz: opts.sample_hz,
        rms_7hz: e.sampled.rms_m,
        rms_all: e.all.rms_m,
        max_error: e.sampled.max_m.max(e.all.max_m),
        samples: e.sampled.count,
        all_samples: e.all.count,
        duration_s: e.duration_s,
        evaluated_s: e.end_s,
        truncated: bag.truncated,
        fallbacks: controller.fallbacks,
        controller_ticks: controller.ticks,
        status_counts: controller.status_counts,
        shaped_windows: shaped(windows).count(),
        shaper_fallbacks: windows.iter().filter(|w| w.fallback == 1).count(),
        solve_time: solve_time(&decode(bag, path, topics::TIMING)?),
        realtime: realtime_summary(realtime),
    })
}
