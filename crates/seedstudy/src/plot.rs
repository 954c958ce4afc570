//! One SVG per trajectory: every method's RMS, the individual training seeds (or, for an
//! unshaped method, flight seeds) as points, the mean as a bar and its 95 % interval.

use crate::analysis::Group;
use crate::StudyError;
use plotters::prelude::*;
use std::path::Path;

/// Draws `groups` (one trajectory's, in report order) to `path`.
pub fn trajectory(path: &Path, title: &str, groups: &[&Group]) -> Result<(), StudyError> {
    draw(path, title, groups).map_err(|e| StudyError::Plot {
        path: path.to_owned(),
        reason: e.to_string(),
    })
}

fn draw(path: &Path, title: &str, groups: &[&Group]) -> Result<(), Box<dyn std::error::Error>> {
    let values = groups
        .iter()
        .flat_map(|g| g.points.iter().map(|p| p.1).chain([g.ci.lo, g.ci.hi]))
        .filter(|v| *v > 0.0);
    let (lo, hi) = values.fold((f64::INFINITY, 0f64), |(a, b), v| (a.min(v), b.max(v)));
    if groups.is_empty() || !lo.is_finite() {
        return Err("nothing positive to plot".into());
    }
    let n = groups.len();
    let root = SVGBackend::new(path, (960, 520)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(-0.5f64..n as f64 - 0.5, (lo / 1.2..hi * 1.2).log_scale())?;
    let labels: Vec<String> = groups.iter().map(|g| g.method.label()).collect();
    let name = |x: &f64| {
        let i = x.round();
        if (x - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < n {
            labels[i as usize].clone()
        } else {
            String::new()
        }
    };
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(2 * n + 1)
        .x_label_formatter(&name)
        .y_labels(12)
        .y_label_formatter(&|v| format!("{v:.3}"))
        .y_desc("RMS error (eq. 32, 7 Hz), m, log scale")
        .draw()?;
    for (i, g) in groups.iter().enumerate() {
        let x = i as f64;
        let colour = if g.method.shaper.is_some() { BLUE } else { RED };
        let k = g.points.len().max(1) as f64;
        // spread the points sideways so that equal values stay visible
        chart.draw_series(g.points.iter().enumerate().map(|(j, p)| {
            let dx = 0.3 * (j as f64 / k - 0.5);
            Circle::new((x + dx, p.1), 3, colour.mix(0.5).filled())
        }))?;
        if g.ci.n < 2 {
            continue; // one value: no interval to draw
        }
        let bar =
            |y: f64, w: f64| PathElement::new(vec![(x - w, y), (x + w, y)], BLACK.stroke_width(2));
        chart.draw_series([
            PathElement::new(
                vec![(x, g.ci.lo.max(lo / 1.2)), (x, g.ci.hi)],
                BLACK.stroke_width(1),
            ),
            bar(g.ci.mean, 0.22),
            bar(g.ci.lo.max(lo / 1.2), 0.08),
            bar(g.ci.hi, 0.08),
        ])?;
    }
    root.present()?;
    Ok(())
}
