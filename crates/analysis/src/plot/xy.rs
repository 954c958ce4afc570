//! Figures 5-7: the desired path and the flown paths in the x-y plane, equal aspect.

use super::{
    draw_legend, method_colour, render, thin, Area, DrawResult, LegendEntry, Swatch, DESC_PT,
    DESIRED, FONT, LEGEND_W, PLOT_SIZE, TICK_PT, TITLE_PT,
};
use crate::AnalysisError;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;

/// Most points drawn per series (longer ones are thinned).
const MAX_POINTS: usize = 2000;
/// Chart margin and label-area sizes, px (they fix the plotting area for equal aspect).
const MARGIN: u32 = 20;
const X_LABEL_AREA: u32 = 60;
const Y_LABEL_AREA: u32 = 80;
/// Length of the direction arrows, px.
const ARROW_PX: f64 = 22.0;
/// Where along the desired path the direction arrows sit (fractions of its length).
const ARROWS_AT: [f64; 4] = [0.125, 0.375, 0.625, 0.875];

/// What a series of an x-y plot is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum XyKind {
    /// The desired trajectory (drawn dark, with direction arrows and a start marker).
    Desired,
    /// A flown path (solid, in its method's colour).
    Flown,
    /// A shaped reference (dashed, in its method's colour).
    Shaped,
}

/// One path of an x-y plot.
#[derive(Debug, Clone, PartialEq)]
pub struct XySeries {
    /// Legend text.
    pub label: String,
    /// Points (x, y), m.
    pub points: Vec<[f64; 2]>,
    /// Index of the method's colour (ignored for the desired path).
    pub colour: usize,
    /// What it is.
    pub kind: XyKind,
}

/// An x-y plot: a title and its series, drawn in order.
#[derive(Debug, Clone, PartialEq)]
pub struct XyPlot {
    /// Title.
    pub title: String,
    /// Series, drawn in order (later ones on top).
    pub series: Vec<XySeries>,
}

/// Draws the plot to an SVG file, axes in metres at equal scale.
pub fn draw_xy_paths(path: &Path, plot: &XyPlot) -> Result<(), AnalysisError> {
    render(path, |root| {
        let (area, legend) = root.split_horizontally(PLOT_SIZE.0 - LEGEND_W);
        draw_paths(&area.titled(&plot.title, (FONT, TITLE_PT))?, plot)?;
        draw_legend(&legend, "Path", &xy_legend(plot))
    })
}

fn colour_of(s: &XySeries) -> RGBColor {
    match s.kind {
        XyKind::Desired => DESIRED,
        _ => method_colour(s.colour),
    }
}

fn xy_legend(plot: &XyPlot) -> Vec<LegendEntry> {
    let swatch = |k: XyKind| match k {
        XyKind::Desired => Swatch::Line(4),
        XyKind::Flown => Swatch::Line(2),
        XyKind::Shaped => Swatch::Dashed,
    };
    plot.series
        .iter()
        .map(|s| LegendEntry {
            label: s.label.clone(),
            colour: colour_of(s),
            swatch: swatch(s.kind),
        })
        .collect()
}

/// Axis ranges with equal metres per pixel on both axes, and that scale.
struct Frame {
    x: std::ops::Range<f64>,
    y: std::ops::Range<f64>,
    m_per_px: f64,
}

fn frame(plot: &XyPlot, (w, h): (u32, u32)) -> Frame {
    let pts = plot.series.iter().flat_map(|s| s.points.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in pts.filter(|p| p[0].is_finite() && p[1].is_finite()) {
        (x0, x1, y0, y1) = (x0.min(p[0]), x1.max(p[0]), y0.min(p[1]), y1.max(p[1]));
    }
    if x0 > x1 {
        (x0, x1, y0, y1) = (-1.0, 1.0, -1.0, 1.0);
    }
    let pad = 0.08 * (x1 - x0).max(y1 - y0).max(0.5);
    let pw = f64::from(w.saturating_sub(2 * MARGIN + Y_LABEL_AREA).max(1));
    let ph = f64::from(h.saturating_sub(2 * MARGIN + X_LABEL_AREA).max(1));
    let m_per_px = ((x1 - x0 + 2.0 * pad) / pw).max((y1 - y0 + 2.0 * pad) / ph);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let (hx, hy) = (m_per_px * pw / 2.0, m_per_px * ph / 2.0);
    Frame {
        x: cx - hx..cx + hx,
        y: cy - hy..cy + hy,
        m_per_px,
    }
}

/// The chart the paths are drawn on.
type XyChart<'a, 'b> =
    ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

fn draw_paths(area: &Area, plot: &XyPlot) -> DrawResult {
    let f = frame(plot, area.dim_in_pixel());
    let mut chart = ChartBuilder::on(area)
        .margin(MARGIN)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(f.x.clone(), f.y.clone())?;
    chart
        .configure_mesh()
        .x_desc("x [m]")
        .y_desc("y [m]")
        .label_style((FONT, TICK_PT))
        .axis_desc_style((FONT, DESC_PT))
        .max_light_lines(1)
        .light_line_style(RGBColor(240, 240, 240))
        .draw()?;
    for s in &plot.series {
        draw_series(&mut chart, s)?;
    }
    let desired = plot.series.iter().filter(|s| s.kind == XyKind::Desired);
    for s in desired {
        draw_direction(&mut chart, &s.points, f.m_per_px)?;
    }
    Ok(())
}

fn draw_series(chart: &mut XyChart, s: &XySeries) -> DrawResult {
    let points = thin(&s.points, MAX_POINTS);
    let colour = colour_of(s);
    match s.kind {
        XyKind::Desired => {
            chart.draw_series(LineSeries::new(points, colour.stroke_width(4)))?;
        }
        XyKind::Flown => {
            chart.draw_series(LineSeries::new(points, colour.stroke_width(2)))?;
        }
        XyKind::Shaped => {
            let style = colour.stroke_width(2);
            chart.draw_series(DashedLineSeries::new(points, 8, 6, style))?;
        }
    }
    Ok(())
}

/// A start marker and arrows along the path showing the direction of flight.
fn draw_direction(chart: &mut XyChart, points: &[[f64; 2]], m_per_px: f64) -> DrawResult {
    let Some(&[x, y]) = points.first() else {
        return Ok(());
    };
    chart.draw_series(std::iter::once(Circle::new((x, y), 7, DESIRED.filled())))?;
    let label_style =
        TextStyle::from((FONT, TICK_PT).into_font()).pos(Pos::new(HPos::Left, VPos::Bottom));
    let offset = 10.0 * m_per_px;
    chart.draw_series(std::iter::once(Text::new(
        "start",
        (x + offset, y + offset),
        label_style,
    )))?;
    let len = ARROW_PX * m_per_px;
    let arrows = arrow_poses(points).into_iter().map(|(p, d)| {
        let n = [-d[1], d[0]];
        let tip = (p[0] + d[0] * len / 2.0, p[1] + d[1] * len / 2.0);
        let back = |side: f64| {
            let b = [p[0] - d[0] * len / 2.0, p[1] - d[1] * len / 2.0];
            (
                b[0] + side * n[0] * len * 0.4,
                b[1] + side * n[1] * len * 0.4,
            )
        };
        Polygon::new(vec![tip, back(1.0), back(-1.0)], DESIRED.filled())
    });
    chart.draw_series(arrows)?;
    Ok(())
}

/// Points at [`ARROWS_AT`] of the path's length, with the unit direction of travel there.
fn arrow_poses(points: &[[f64; 2]]) -> Vec<([f64; 2], [f64; 2])> {
    let seg = |w: &[[f64; 2]]| ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt();
    let total: f64 = points.windows(2).map(seg).sum();
    let mut out = Vec::new();
    let (mut walked, mut next) = (0.0, 0);
    for w in points.windows(2) {
        let l = seg(w);
        while next < ARROWS_AT.len() && l > 0.0 && walked + l >= ARROWS_AT[next] * total {
            let f = (ARROWS_AT[next] * total - walked) / l;
            let p = [
                w[0][0] + f * (w[1][0] - w[0][0]),
                w[0][1] + f * (w[1][1] - w[0][1]),
            ];
            out.push((p, [(w[1][0] - w[0][0]) / l, (w[1][1] - w[0][1]) / l]));
            next += 1;
        }
        walked += l;
    }
    out
}
