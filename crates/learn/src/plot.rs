//! Loss-curve SVG (train and validation RMSE per epoch, log scale).

use crate::train::EpochStats;
use crate::LearnError;
use plotters::prelude::*;
use std::path::Path;

/// Draws the training and validation RMSE of `history` to an SVG at `path`.
pub fn loss_curve(path: &Path, title: &str, history: &[EpochStats]) -> Result<(), LearnError> {
    draw(path, title, history).map_err(|e| LearnError::Plot {
        path: path.to_owned(),
        reason: e.to_string(),
    })
}

fn draw(
    path: &Path,
    title: &str,
    history: &[EpochStats],
) -> Result<(), Box<dyn std::error::Error>> {
    let root = SVGBackend::new(path, (720, 420)).into_drawing_area();
    root.fill(&WHITE)?;
    let values = history.iter().flat_map(|h| [h.train_rmse, h.val_rmse]);
    let hi = values.clone().fold(f32::MIN, f32::max).max(1e-3) * 1.2;
    let lo = values.fold(f32::MAX, f32::min).max(1e-4) * 0.8;
    let epochs = history.len().max(2) as f32;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(56)
        .build_cartesian_2d(1f32..epochs, (lo..hi).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("epoch")
        .y_desc("RMSE (normalized labels)")
        .draw()?;
    let series = [("train", BLUE), ("validation", RED)];
    for (i, (name, color)) in series.into_iter().enumerate() {
        let pts = history.iter().map(move |h| {
            let v = if i == 0 { h.train_rmse } else { h.val_rmse };
            (h.epoch as f32, v)
        });
        chart
            .draw_series(LineSeries::new(pts, color.stroke_width(2)))?
            .label(name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
    }
    chart
        .configure_series_labels()
        .border_style(BLACK)
        .background_style(WHITE.mix(0.8))
        .draw()?;
    root.present()?;
    Ok(())
}
