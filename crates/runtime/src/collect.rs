//! The learning data set (`flatflow collect`): FMPC flown on the training trajectories,
//! forward and reversed, and the tuples extracted from their bags.

use crate::flight::Progress;
use crate::launch::create_dir;
use crate::pipeline::run_inproc;
use crate::setup::{build, RunChoice};
use crate::{Result, RuntimeError};
use flatflow_bag::Bag;
use flatflow_core::config::ControllerKind;
use flatflow_core::trajectory::TrajectoryOptions;
use flatflow_learn::dataset::{Dataset, StateSource};
use flatflow_service::ServiceOptions;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What to fly and where the bags go.
#[derive(Debug, Clone)]
pub struct Collection {
    /// Training trajectories (names in CONFIG/trajectories).
    pub trajectories: Vec<String>,
    /// Loops per direction [default: the trajectory file's].
    pub loops: Option<u32>,
    /// Directory of the training bags.
    pub bags: PathBuf,
    /// Fly the constrained FMPC instead of the paper's unconstrained one.
    pub constrained: bool,
    /// The setup the flights start from.
    pub choice: RunChoice,
    /// The services' timeouts.
    pub service: ServiceOptions,
}

/// How many tuples one bag gave.
#[derive(Debug, Clone)]
pub struct Extracted {
    /// The bag.
    pub bag: PathBuf,
    /// Tuples taken.
    pub tuples: usize,
    /// Ticks skipped.
    pub skipped: usize,
}

impl Collection {
    /// The paper's: train-1..3 flown with the default setup into bags/train.
    pub fn paper() -> Self {
        Self {
            trajectories: ["train-1", "train-2", "train-3"].map(String::from).into(),
            loops: None,
            bags: PathBuf::from("bags/train"),
            constrained: false,
            choice: RunChoice::default(),
            service: ServiceOptions::default(),
        }
    }

    /// Every flight: each trajectory forward, then reversed.
    pub fn flights(&self) -> Vec<(String, bool)> {
        let both = |t: &String| [(t.clone(), false), (t.clone(), true)];
        self.trajectories.iter().flat_map(both).collect()
    }

    /// The bag of one training flight.
    pub fn bag_path(&self, trajectory: &str, reverse: bool) -> PathBuf {
        let dir_name = if reverse { "rev" } else { "fwd" };
        self.bags.join(format!("{trajectory}-{dir_name}.mcap"))
    }

    /// Flies every flight in-process into [`Self::bags`].
    pub fn fly_all(&self, progress: &mut dyn Progress) -> Result<()> {
        create_dir(&self.bags)?;
        let flights = self.flights();
        progress.start(flights.len());
        for (i, (traj, reverse)) in flights.iter().enumerate() {
            let mut choice = self.choice.clone();
            choice.controller = Some(ControllerKind::Fmpc);
            choice.constrained = Some(self.constrained);
            choice.trajectory = traj.clone();
            choice.options = TrajectoryOptions {
                loops: self.loops,
                reverse: *reverse,
                ..Default::default()
            };
            choice.seed = 1 + i as u64;
            let cfg = build(&choice)?;
            let bag = self.bag_path(traj, *reverse);
            progress.flying(&bag.display().to_string());
            let s = run_inproc(&cfg, &bag, self.service).map_err(|e| RuntimeError::Flight {
                what: format!("flying {}", bag.display()),
                source: Box::new(e),
            })?;
            let line = format!("{}: {} ticks in {:.1} s", bag.display(), s.ticks, s.wall_s);
            progress.note(&line);
            progress.flown();
        }
        progress.finish();
        Ok(())
    }

    /// The data set of the flights' bags, with the reached states from `source`; `each` is
    /// told what every bag gave.
    pub fn extract(
        &self,
        source: StateSource,
        each: &mut dyn FnMut(&Extracted),
    ) -> Result<Dataset> {
        let mut ds = Dataset::default();
        for (traj, reverse) in self.flights() {
            let path = self.bag_path(&traj, reverse);
            let bag = Bag::open(&path).map_err(|source| RuntimeError::ReadBag {
                path: path.clone(),
                source,
            })?;
            let ex = ds.extend_from_bag(&bag, source)?;
            each(&Extracted {
                bag: path,
                tuples: ex.tuples,
                skipped: ex.skipped,
            });
        }
        Ok(ds)
    }
}

/// Tuples of the paper's data set (Section 5.2).
pub const PAPER_TUPLES: usize = 12_332;

impl Collection {
    /// Flies every flight when given a `progress` to tell, extracts the data set from the
    /// bags into `out`, and `say`s what each bag gave and the total next to the paper's.
    pub fn collect(
        &self,
        source: StateSource,
        out: &Path,
        progress: Option<&mut dyn Progress>,
        say: &mut dyn FnMut(&str),
    ) -> Result<Dataset> {
        let start = Instant::now();
        if let Some(p) = progress {
            self.fly_all(p)?;
        }
        let fly_s = start.elapsed().as_secs_f64();
        let ds = self.extract(source, &mut |ex| say(&ex.to_string()))?;
        write_dataset(&ds, out)?;
        say(&format!(
            "{} tuples -> {} (paper: {PAPER_TUPLES}); flights {fly_s:.1} s, total {:.1} s",
            ds.len(),
            out.display(),
            start.elapsed().as_secs_f64()
        ));
        Ok(ds)
    }
}

/// What one bag gave, in a line: the bag, its tuples and the ticks skipped.
impl std::fmt::Display for Extracted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let bag = self.bag.display();
        write!(
            f,
            "{bag:<40} {:>6} tuples  {:>3} ticks skipped",
            self.tuples, self.skipped
        )
    }
}

/// Writes `ds` to `out` (CSV), creating its directory.
pub fn write_dataset(ds: &Dataset, out: &Path) -> Result<()> {
    if let Some(dir) = out.parent() {
        create_dir(dir)?;
    }
    Ok(ds.write_csv(out)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bag_s_yield_is_one_aligned_line() {
        let ex = Extracted {
            bag: PathBuf::from("bags/train/train-1-fwd.mcap"),
            tuples: 1234,
            skipped: 5,
        };
        let line = ex.to_string();
        assert_eq!(
            &line[..40],
            format!("{:<40}", "bags/train/train-1-fwd.mcap")
        );
        assert_eq!(&line[40..], "   1234 tuples    5 ticks skipped");
    }

    #[test]
    fn collecting_without_flying_extracts_what_the_bags_hold() {
        let dir = tempfile::tempdir().unwrap();
        let c = Collection {
            trajectories: Vec::new(),
            bags: dir.path().to_owned(),
            ..Collection::paper()
        };
        let mut said = Vec::new();
        let out = dir.path().join("d/dataset.csv");
        let ds = c
            .collect(StateSource::True, &out, None, &mut |l| {
                said.push(l.to_string())
            })
            .unwrap();
        assert_eq!(ds.len(), 0);
        assert!(out.exists());
        assert_eq!(said.len(), 1);
        assert!(said[0].starts_with("0 tuples -> ") && said[0].contains("(paper: 12332)"));
    }
}
