//! Analysis of flatflow runs: the tracking error of a bag and the experiment report.
//!
//! [`analyze_bag`] reads one MCAP bag, regenerates the desired minimum-snap trajectory from
//! the run configuration stored in it, and compares it with the flown one (the plant's true
//! states) as the paper's eq. 32 does:
//!
//! ```text
//! E(T_c, T_d) = sqrt( 1/N * sum_{t=1..N} || P_c,t - P_d,t ||^2 )
//! ```
//!
//! with `P_c,t` the flown position, linearly interpolated in time, and `P_d,t` the desired
//! one, at the N instants `k / sample_hz` (7 Hz by default) in [0, trajectory duration]; the
//! "all samples" variant takes every true state in that interval instead. A bag cut short is
//! analyzed over the time its true states cover, and flagged.
//!
//! [`write_report`] groups runs by method (the config's `label`) and trajectory (the spec's
//! `name`) and writes `report.md` with Figure 4 and Figures 5-7 style SVG plots next to it.
#![deny(missing_docs)]

mod analyze;
mod diag;
mod error;
mod flights;
mod markdown;
mod plot;
mod realtime;
mod report;
mod stats;
mod summary;
pub mod table;
mod text;
mod track;

pub use analyze::{
    analyze, analyze_bag, error_over_time, run_config, AnalyzeOptions, RunAnalysis, RunMetrics,
    DESIRED_PLOT_HZ, RUN_CONFIG_KEY,
};
pub use diag::{controller_summary, solve_time, status_name, ControllerSummary, SolveTime};
pub use error::AnalysisError;
pub use flights::{
    report_run, report_runs, study_summary, write_study_summary, ConditionRuns, StudyHeading,
};
pub use plot::{draw_point_chart, Interval, PointChart, PointGroup};
pub use realtime::{hop_durations, realtime_summary, HopStats, RealtimeSummary, HOPS};
pub use report::{
    write_json, write_report, write_report_with, MetricsFile, ReportOptions, BARS_FILE,
    METRICS_FILE, REPORT_FILE,
};
pub use stats::{improvement_pct, median, percentile, Spread};
pub use summary::{GroupSummary, Summary, BASELINES};
pub use text::{metrics_table, realtime_table};
pub use track::{distance, sample_times, ErrorStats, Track};
