//! The experiment report: `report.md`, its SVG figures and `metrics.json`.

use crate::plot::{draw_latency_cdf, draw_rms_bars, draw_xy_paths, XyKind, XyPlot, XySeries};
use crate::summary::Summary;
use crate::{markdown, AnalysisError, RunAnalysis, RunMetrics};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// File name of the report in its directory.
pub const REPORT_FILE: &str = "report.md";
/// File name of the Figure 4 style bar chart.
pub const BARS_FILE: &str = "rms_bars.svg";
/// File name of the metrics written next to the report.
pub const METRICS_FILE: &str = "metrics.json";

/// What [`write_json`] writes: every run and every (method, trajectory) group.
#[derive(Debug, Clone, Serialize)]
pub struct MetricsFile<'a> {
    /// The runs, in the order given.
    pub runs: Vec<&'a RunMetrics>,
    /// The runs grouped by method and trajectory.
    pub summary: Summary,
}

/// Writes the metrics of the runs (and their grouping) as pretty JSON.
pub fn write_json(runs: &[RunAnalysis], path: &Path) -> Result<(), AnalysisError> {
    let metrics: Vec<&RunMetrics> = runs.iter().map(|r| &r.metrics).collect();
    let file = MetricsFile {
        summary: Summary::of(&metrics),
        runs: metrics,
    };
    let text = serde_json::to_string_pretty(&file).map_err(|source| AnalysisError::Json {
        path: path.to_owned(),
        source,
    })?;
    write_file(path, &(text + "\n"))
}

fn write_file(path: &Path, text: &str) -> Result<(), AnalysisError> {
    std::fs::write(path, text).map_err(|source| AnalysisError::Write {
        path: path.to_owned(),
        source,
    })
}

/// What a report draws besides its tables and the bar chart.
#[derive(Debug, Clone, Default)]
pub struct ReportOptions {
    /// Leave out the x-y path plots (large SVGs; a study of many conditions skips them).
    pub no_xy_plots: bool,
    /// Methods (labels) the figures (bar chart, x-y plots) show; empty, or none of them
    /// flown: every method. The tables always list every method.
    pub figure_methods: Vec<String>,
}

/// Writes `out_dir/report.md` with its figures (`rms_bars.svg`, one `xy_*.svg` per
/// trajectory) and `metrics.json` next to it; returns the report's path.
pub fn write_report(
    runs: &[RunAnalysis],
    out_dir: &Path,
    title: &str,
    notes: &str,
) -> Result<PathBuf, AnalysisError> {
    write_report_with(runs, out_dir, title, notes, &ReportOptions::default())
}

/// [`write_report`] with options.
pub fn write_report_with(
    runs: &[RunAnalysis],
    out_dir: &Path,
    title: &str,
    notes: &str,
    opts: &ReportOptions,
) -> Result<PathBuf, AnalysisError> {
    if runs.is_empty() {
        return Err(AnalysisError::NoRuns);
    }
    std::fs::create_dir_all(out_dir).map_err(|source| AnalysisError::Write {
        path: out_dir.to_owned(),
        source,
    })?;
    let metrics: Vec<&RunMetrics> = runs.iter().map(|r| &r.metrics).collect();
    let summary = Summary::of(&metrics);
    let shown = figure_runs(&metrics, &opts.figure_methods);
    let figure_summary = Summary::of(&shown);
    let bars_title = "RMS tracking error (eq. 32), mean over trials";
    draw_rms_bars(
        &out_dir.join(BARS_FILE),
        bars_title,
        &figure_summary,
        &shown,
    )?;
    let mut figures = vec![(bars_title.to_owned(), BARS_FILE.to_owned())];
    let trajectories = if opts.no_xy_plots {
        &[][..]
    } else {
        &summary.trajectories[..]
    };
    for (i, trajectory) in trajectories.iter().enumerate() {
        let file = format!("xy_{}_{}.svg", i + 1, slug(trajectory));
        let plot = xy_plot(runs, &figure_summary, trajectory);
        draw_xy_paths(&out_dir.join(&file), &plot)?;
        figures.push((plot.title, file));
    }
    for (i, run) in runs
        .iter()
        .enumerate()
        .filter(|(_, r)| !r.hop_ms.is_empty())
    {
        let file = format!("latency_{}.svg", i + 1);
        let m = &run.metrics;
        let title = format!(
            "Real-time latency per hop: {} on {} (seed {})",
            m.label, m.trajectory, m.seed
        );
        draw_latency_cdf(&out_dir.join(&file), &title, &run.hop_ms)?;
        figures.push((title, file));
    }
    write_json(runs, &out_dir.join(METRICS_FILE))?;
    let text = markdown::report(title, notes, &summary, &metrics, &figures);
    let path = out_dir.join(REPORT_FILE);
    write_file(&path, &text)?;
    Ok(path)
}

/// A file-name-safe version of a name.
fn slug(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| match c {
            'a'..='z' | 'A'..='Z' | '0'..='9' | '-' => c.to_ascii_lowercase(),
            _ => '_',
        })
        .collect();
    if s.is_empty() {
        "trajectory".into()
    } else {
        s
    }
}

/// The runs the figures show: those of `methods`, or every run when none of them flew.
fn figure_runs<'a>(metrics: &[&'a RunMetrics], methods: &[String]) -> Vec<&'a RunMetrics> {
    let chosen: Vec<&RunMetrics> = metrics
        .iter()
        .copied()
        .filter(|m| methods.contains(&m.label))
        .collect();
    if chosen.is_empty() {
        metrics.to_vec()
    } else {
        chosen
    }
}

/// The x-y plot of one trajectory: the desired path, then per method of `summary` its first
/// trial's flown path and shaped reference.
fn xy_plot(runs: &[RunAnalysis], summary: &Summary, trajectory: &str) -> XyPlot {
    let on_traj = |r: &&RunAnalysis| r.metrics.trajectory == trajectory;
    let mut series = Vec::new();
    if let Some(first) = runs.iter().find(on_traj) {
        series.push(XySeries {
            label: "desired".into(),
            points: first.desired_xy.clone(),
            colour: 0,
            kind: XyKind::Desired,
        });
    }
    for (colour, method) in summary.methods.iter().enumerate() {
        let Some(run) = runs
            .iter()
            .filter(on_traj)
            .find(|r| &r.metrics.label == method)
        else {
            continue;
        };
        if !run.shaped_xy.is_empty() {
            series.push(XySeries {
                label: format!("{method} shaped ref"),
                points: run.shaped_xy.clone(),
                colour,
                kind: XyKind::Shaped,
            });
        }
        series.push(XySeries {
            label: format!("{method} flown"),
            points: run.flown_xy.clone(),
            colour,
            kind: XyKind::Flown,
        });
    }
    XyPlot {
        title: format!("{trajectory}: desired and flown paths (first trial)"),
        series,
    }
}
