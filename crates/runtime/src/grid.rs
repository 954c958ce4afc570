//! The comparison grid `flatflow experiment` flies: methods x trajectories x trials, the
//! shaped methods once more per extra model set.

use crate::flight::{bag_name, fly, Flying, Progress};
use crate::setup::{build, RunChoice};
use crate::{Result, RuntimeError};
use flatflow_core::config::{ControllerKind, ShaperKind};
use std::path::{Path, PathBuf};

/// The paper's findings, the notes of the experiment's report.
pub const PAPER_NOTES: &str = "The paper reports (Section 5.3): FMPC about 35 % better than PD on average; \
PD and FMPC unable to track trajectory 3 (inputs beyond the vehicle's limits); FMPC+DNN and FMPC+DenseNet \
59 % and 62 % better than PD and 37 % and 41 % better than FMPC on trajectories 1-2; DenseNet 3-4 % better \
than the DNN on trajectories 1-2 and about 11 % on trajectory 3.";

/// A method of the comparison: a controller, with or without input limits, and a shaper.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Method {
    /// The controller.
    pub controller: ControllerKind,
    /// FMPC with input limits.
    pub constrained: bool,
    /// The reference shaper.
    pub shaper: ShaperKind,
}

/// One flight of the grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    /// What flies.
    pub method: Method,
    /// The shaper's models, if not the setup's.
    pub models: Option<PathBuf>,
    /// The trajectory (number, name or file).
    pub trajectory: String,
    /// The noise seed.
    pub seed: u64,
}

/// Every flight: per trajectory, per method (shaped ones once per model set), per trial
/// (noise seeds 1..=trials).
pub fn cells(
    methods: &[Method],
    trajectories: &[String],
    trials: u64,
    extra_models: &[PathBuf],
) -> Vec<Cell> {
    let mut cells = Vec::new();
    for trajectory in trajectories {
        for &method in methods {
            let sets: Vec<Option<&PathBuf>> = match method.shaper {
                ShaperKind::None => vec![None],
                _ => std::iter::once(None)
                    .chain(extra_models.iter().map(Some))
                    .collect(),
            };
            for models in sets {
                for seed in 1..=trials {
                    cells.push(Cell {
                        method,
                        models: models.cloned(),
                        trajectory: trajectory.clone(),
                        seed,
                    });
                }
            }
        }
    }
    cells
}

/// Flies `cells` from `base`, each into `bags`; returns the bags in run order.
pub fn fly_grid(
    base: &RunChoice,
    cells: &[Cell],
    bags: &Path,
    how: &Flying<'_>,
    progress: &mut dyn Progress,
) -> Result<Vec<PathBuf>> {
    progress.start(cells.len());
    let mut flown = Vec::new();
    for c in cells {
        let mut choice = base.clone();
        choice.controller = Some(c.method.controller);
        choice.constrained = Some(c.method.constrained);
        choice.shaper = c.method.shaper;
        choice.trajectory = c.trajectory.clone();
        choice.seed = c.seed;
        if let Some(dir) = &c.models {
            choice.models_dir = Some(dir.clone());
        }
        let cfg = build(&choice)?;
        let (label, trajectory) = (&cfg.label, &cfg.trajectory.name);
        progress.flying(&format!("{label} on {trajectory} seed {}", c.seed));
        let bag = bags.join(bag_name(trajectory, label, c.seed));
        fly(&cfg, &bag, how).map_err(|e| RuntimeError::Flight {
            what: format!("{label} on {trajectory}"),
            source: Box::new(e),
        })?;
        flown.push(bag);
        progress.flown();
    }
    progress.finish();
    Ok(flown)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shaped_methods_fly_once_more_per_extra_model_set() {
        let plain = Method {
            controller: ControllerKind::Pd,
            constrained: false,
            shaper: ShaperKind::None,
        };
        let shaped = Method {
            controller: ControllerKind::Fmpc,
            shaper: ShaperKind::Dnn,
            ..plain
        };
        let extra = [PathBuf::from("models/broad")];
        let grid = cells(&[plain, shaped], &["1".into(), "2".into()], 2, &extra);
        assert_eq!(grid.len(), 2 * (1 + 2) * 2);
        let broad = grid.iter().filter(|c| c.models.is_some()).count();
        assert_eq!(broad, 2 * 2, "the shaped method, per trajectory and trial");
    }
}
