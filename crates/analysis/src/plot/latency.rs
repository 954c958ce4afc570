//! Real-time runs: the distribution (empirical CDF) of each hop of the way from a tick's
//! measurement to its applied command, and of the whole path.

use super::{
    draw_legend, method_colour, render, Area, DrawResult, LegendEntry, Swatch, DESC_PT, FONT,
    LEGEND_W, PLOT_SIZE, TICK_PT, TITLE_PT,
};
use crate::realtime::HOPS;
use crate::AnalysisError;
use plotters::prelude::*;
use std::path::Path;

/// Draws one CDF per hop of [`HOPS`] from per-tick hop durations (ms).
pub fn draw_latency_cdf(path: &Path, title: &str, ticks: &[[f64; 6]]) -> Result<(), AnalysisError> {
    render(path, |root| {
        let (plot, legend) = root.split_horizontally(PLOT_SIZE.0 - LEGEND_W);
        draw_cdfs(&plot.titled(title, (FONT, TITLE_PT))?, ticks)?;
        let entries: Vec<LegendEntry> = HOPS
            .iter()
            .enumerate()
            .map(|(i, h)| LegendEntry {
                label: h.to_string(),
                colour: method_colour(i),
                swatch: Swatch::Line(3),
            })
            .collect();
        draw_legend(&legend, "Hop", &entries)
    })
}

fn draw_cdfs(area: &Area, ticks: &[[f64; 6]]) -> DrawResult {
    let top = ticks.iter().flatten().copied().fold(0.0, f64::max);
    let x_max = if top > 0.0 { top * 1.05 } else { 1.0 };
    let mut chart = ChartBuilder::on(area)
        .margin(20)
        .x_label_area_size(70)
        .y_label_area_size(90)
        .build_cartesian_2d(0.0..x_max, 0.0..1.0)?;
    chart
        .configure_mesh()
        .x_desc("duration [ms]")
        .y_desc("fraction of ticks at or below")
        .label_style((FONT, TICK_PT))
        .axis_desc_style((FONT, DESC_PT))
        .max_light_lines(1)
        .light_line_style(RGBColor(240, 240, 240))
        .draw()?;
    for i in 0..HOPS.len() {
        let mut v: Vec<f64> = ticks.iter().map(|h| h[i]).collect();
        v.sort_by(f64::total_cmp);
        let n = v.len() as f64;
        let steps = v
            .iter()
            .enumerate()
            .flat_map(|(k, &x)| [(x, k as f64 / n), (x, (k + 1) as f64 / n)]);
        chart.draw_series(LineSeries::new(steps, method_colour(i).stroke_width(3)))?;
    }
    Ok(())
}
