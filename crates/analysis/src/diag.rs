//! Controller diagnostics and timing of a run, summarized.

use crate::stats::{median, percentile};
use flatflow_msgs::{
    ControllerDiag, Timing, STATUS_ALMOST_SOLVED, STATUS_CLOSED_FORM, STATUS_FAILED, STATUS_PD,
    STATUS_SOLVED,
};
use serde::Serialize;
use std::collections::BTreeMap;

/// What the controller diagnostics of a run say.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ControllerSummary {
    /// Diagnostics messages (control ticks).
    pub ticks: usize,
    /// Fallbacks used in the run: the largest running count reported.
    pub fallbacks: u32,
    /// Messages per status name (see [`status_name`]).
    pub status_counts: BTreeMap<String, u64>,
}

/// The name of a `STATUS_*` constant of `flatflow_msgs`, e.g. `solved`.
pub fn status_name(status: u8) -> String {
    match status {
        STATUS_SOLVED => "solved".into(),
        STATUS_ALMOST_SOLVED => "almost_solved".into(),
        STATUS_FAILED => "failed".into(),
        STATUS_CLOSED_FORM => "closed_form".into(),
        STATUS_PD => "pd".into(),
        other => format!("unknown_{other}"),
    }
}

/// Summarizes the diagnostics of a run.
pub fn controller_summary(diags: &[ControllerDiag]) -> ControllerSummary {
    let mut status_counts = BTreeMap::new();
    for d in diags {
        *status_counts.entry(status_name(d.status)).or_insert(0) += 1;
    }
    ControllerSummary {
        ticks: diags.len(),
        fallbacks: diags.iter().map(|d| d.fallback_count).max().unwrap_or(0),
        status_counts,
    }
}

/// Controller compute time over a run (wall clock, so it varies between identical runs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SolveTime {
    /// Timing messages.
    pub ticks: usize,
    /// Median, ms.
    pub median_ms: f64,
    /// 99th percentile (nearest rank), ms.
    pub p99_ms: f64,
    /// Largest, ms.
    pub max_ms: f64,
}

/// Solve-time statistics; `None` when no timing was recorded.
pub fn solve_time(timing: &[Timing]) -> Option<SolveTime> {
    let ms: Vec<f64> = timing
        .iter()
        .map(|t| t.solve_time_ns as f64 * 1e-6)
        .collect();
    Some(SolveTime {
        ticks: ms.len(),
        median_ms: median(&ms)?,
        p99_ms: percentile(&ms, 99.0)?,
        max_ms: percentile(&ms, 100.0)?,
    })
}
