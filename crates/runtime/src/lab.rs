//! Lab work that needs training (candle, the `lab` feature): a shaper trained and saved
//! (`flatflow train`), and the training-seed study's models and flights (`flatflow seeds`).

use crate::flight::{fly, Flying, Progress};
use crate::launch::create_dir;
use crate::process::Transport;
use crate::setup::{build, RunChoice};
use crate::{Result, RuntimeError};
use flatflow_analysis::{analyze_bag, AnalyzeOptions, RunMetrics};
use flatflow_core::config::{ControllerKind, RunConfig, ShaperKind};
use flatflow_learn::artifact::{self, ModelInfo, Provenance, Saved};
use flatflow_learn::{train, Arch, Dataset, EpochStats, TrainConfig, TrainOutcome};
use flatflow_seedstudy::{report, Cell, Controller, Flight, Model, Plan, Shaper, StudyData};
use flatflow_service::ServiceOptions;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// A model trained and saved.
#[derive(Debug)]
pub struct Trained {
    /// What training gave.
    pub outcome: TrainOutcome,
    /// The files written.
    pub saved: Saved,
    /// Seconds spent training.
    pub seconds: f64,
}

/// Reads a data set written by `flatflow collect`.
pub fn read_dataset(path: &Path) -> Result<Dataset> {
    Dataset::read_csv(path).map_err(|source| RuntimeError::ReadDataset {
        path: path.to_owned(),
        source,
    })
}

/// Trains on `ds` (read from `data`), exports to ONNX (checked with tract) into `out` with the
/// metadata and loss plot; `command` is the line that reproduces it.
pub fn train_and_save(
    ds: &Dataset,
    data: &Path,
    cfg: &TrainConfig,
    out: &Path,
    command: &str,
    on_epoch: &mut dyn FnMut(&EpochStats),
) -> Result<Trained> {
    let start = Instant::now();
    let outcome = train(&ds.samples, cfg, on_epoch)?;
    let seconds = start.elapsed().as_secs_f64();
    let provenance = Provenance {
        dataset: (ds, data),
        command,
        train_seconds: seconds,
    };
    let saved = artifact::save(out, cfg, &outcome, provenance)?;
    Ok(Trained {
        outcome,
        saved,
        seconds,
    })
}

/// The `flatflow train` command line that trains `cfg` on `data` (stored in the model).
pub fn train_command(cfg: &TrainConfig, data: &Path) -> String {
    let split = cfg
        .split_seed
        .map_or(String::new(), |s| format!(" --split-seed {s}"));
    format!(
        "flatflow train --arch {} --data {} --epochs {} --batch {} --lr {} --seed {}{split} --val-fraction {}",
        cfg.arch.name(), data.display(), cfg.epochs, cfg.batch, cfg.lr, cfg.seed, cfg.val_fraction
    )
}

/// [`train_and_save`] with [`train_command`], its epochs drawn as a bar on stderr.
pub fn train_drawn(ds: &Dataset, data: &Path, cfg: &TrainConfig, out: &Path) -> Result<Trained> {
    let bar = indicatif::ProgressBar::new(cfg.epochs as u64).with_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} epoch {pos}/{len}  {msg}  [{elapsed_precise}]",
        )
        .expect("static template"),
    );
    let t = train_and_save(ds, data, cfg, out, &train_command(cfg, data), &mut |e| {
        bar.set_message(format!("train {:.4}  val {:.4}", e.train_rmse, e.val_rmse));
        bar.inc(1);
    })?;
    bar.finish();
    Ok(t)
}

/// What training gave and where it went, in two lines.
impl std::fmt::Display for Trained {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (out, saved, info) = (&self.outcome, &self.saved, &self.saved.info);
        write!(
            f,
            "{}: {} train / {} val tuples, {:.1} s; final RMSE train {:.4}, val {:.4} (normalized), val {:.4} m; tract vs candle max |diff| {:.2e}\n  -> {}, {}, {}",
            info.arch, out.train_len, out.val.len(), self.seconds, info.final_train_rmse, info.final_val_rmse, out.val_rmse_m,
            info.tract_vs_candle_max_abs, saved.onnx.display(), saved.json.display(), saved.svg.display()
        )
    }
}

/// Marks the models whose weights are those of `dir`'s.
pub fn mark_committed(models: &mut [Model], dir: &Path) {
    for shaper in Shaper::ALL {
        let json = dir.join(format!("{}.json", shaper.file_stem()));
        let hash = artifact::read_info(&json).ok().map(|i| i.weights_fnv1a);
        for m in models.iter_mut().filter(|m| m.shaper == shaper) {
            m.committed = hash.as_ref() == Some(&m.weights_fnv1a);
        }
    }
}

/// Rewrites the seed study's report into `out` from its `study.json`, the models marked
/// against `committed`; returns the report's path.
pub fn rewrite_report(json: &Path, committed: &Path, out: &Path) -> Result<PathBuf> {
    let mut data = StudyData::read(json)?;
    mark_committed(&mut data.models, committed);
    Ok(report::write(&data, out)?)
}

/// Writes the study's flights to `json` and its report into `out`; returns the report's
/// path.
pub fn write_study(data: &StudyData, json: &Path, out: &Path) -> Result<PathBuf> {
    create_dir(out)?;
    data.write(json)?;
    Ok(report::write(data, out)?)
}

/// Failed flights fail the study, once its outputs are written (the report leaves them out).
pub fn check_flights(data: &StudyData, json: &Path) -> Result<()> {
    let failed = data.flights.iter().filter(|f| f.error.is_some()).count();
    match failed {
        0 => Ok(()),
        _ => Err(RuntimeError::FlightsFailed {
            failed,
            of: data.flights.len(),
            json: json.to_owned(),
        }),
    }
}

/// The training-seed study's settings: how models are trained and flights flown.
#[derive(Debug, Clone)]
pub struct SeedStudy {
    /// The data set file (named in each model's provenance).
    pub data: PathBuf,
    /// Training epochs.
    pub epochs: usize,
    /// Seed of the validation split every model shares.
    pub split_seed: u64,
    /// Where the models (models/seed-NN/) and flights go.
    pub work: PathBuf,
    /// Keep every flight's bag.
    pub keep_bags: bool,
    /// The setup every flight starts from.
    pub choice: RunChoice,
    /// The services' timeouts and real-time mode.
    pub service: ServiceOptions,
}

impl SeedStudy {
    /// Every trajectory loads, before hours of training are spent.
    pub fn check_trajectories(&self, plan: &Plan) -> Result<()> {
        for t in plan.test.iter().chain(&plan.unseen) {
            let cell = Cell {
                trajectory: t.clone(),
                method: flatflow_seedstudy::Method {
                    controller: Controller::Fmpc,
                    shaper: None,
                },
                training_seed: None,
                flight_seed: 1,
            };
            build(&self.choice(&cell)).map_err(|e| RuntimeError::Flight {
                what: format!("trajectory {t:?}"),
                source: Box::new(e),
            })?;
        }
        Ok(())
    }

    fn models_dir(&self, seed: u64) -> PathBuf {
        self.work.join("models").join(format!("seed-{seed:02}"))
    }

    /// Trains (or reuses) every model; returns them and the seconds spent training.
    pub fn train_all(
        &self,
        ds: &Dataset,
        plan: &Plan,
        progress: &mut dyn Progress,
    ) -> Result<(Vec<Model>, f64)> {
        let mut models = Vec::new();
        let mut trained_s = 0.0;
        for shaper in Shaper::ALL {
            for &seed in &plan.training_seeds {
                let (info, secs) = self.train_one(ds, shaper, seed, progress)?;
                trained_s += secs;
                models.push(Model {
                    shaper,
                    seed,
                    val_rmse_m: f64::from(info.val_rmse_m),
                    train_seconds: info.train_seconds,
                    weights_fnv1a: info.weights_fnv1a,
                    committed: false,
                });
            }
        }
        Ok((models, trained_s))
    }

    /// One model: reused when its metadata says the same configuration and data size, else
    /// trained and saved; returns its metadata and the seconds spent training (0 when reused).
    fn train_one(
        &self,
        ds: &Dataset,
        shaper: Shaper,
        seed: u64,
        progress: &mut dyn Progress,
    ) -> Result<(ModelInfo, f64)> {
        let arch = match shaper {
            Shaper::Dnn => Arch::Dnn,
            Shaper::Densenet => Arch::Densenet,
        };
        let cfg = TrainConfig {
            seed,
            split_seed: Some(self.split_seed),
            epochs: self.epochs,
            ..TrainConfig::paper(arch)
        };
        let dir = self.models_dir(seed);
        let stem = shaper.file_stem();
        let json = dir.join(format!("{stem}.json"));
        let reusable = artifact::read_info(&json)
            .ok()
            .filter(|i| i.config == cfg && i.dataset_tuples == ds.len())
            .filter(|_| dir.join(format!("{stem}.onnx")).exists());
        if let Some(info) = reusable {
            progress.note(&format!(
                "{} seed {seed}: reusing {}",
                shaper.label(),
                json.display()
            ));
            return Ok((info, 0.0));
        }
        let command = format!(
            "flatflow train --arch {stem} --data {} --epochs {} --seed {seed} --split-seed {}",
            self.data.display(),
            self.epochs,
            self.split_seed
        );
        let t = train_and_save(ds, &self.data, &cfg, &dir, &command, &mut |_| {})?;
        let (secs, rmse) = (t.seconds, t.saved.info.val_rmse_m);
        progress.note(&format!(
            "{} seed {seed}: {secs:.1} s, val RMSE {rmse:.5} m",
            shaper.label()
        ));
        Ok((t.saved.info, secs))
    }
}

impl SeedStudy {
    /// Flies every cell of the plan in-process and analyses its bag. A flight that fails is
    /// recorded with its error (and no RMS) and the study goes on: one crash does not cost the
    /// other flights. A cell whose run configuration cannot be built stops the study.
    pub fn fly_all(&self, plan: &Plan, progress: &mut dyn Progress) -> Result<Vec<Flight>> {
        let cells = plan.cells();
        progress.start(cells.len());
        let bags = self.work.join("flights");
        create_dir(&bags)?;
        let mut flights = Vec::with_capacity(cells.len());
        for c in &cells {
            let cfg = build(&self.choice(c))?;
            let what = format!("{} on {} seed {}", cfg.label, c.trajectory, c.flight_seed);
            progress.flying(&what);
            let mut flight = Flight {
                trajectory: c.trajectory.clone(),
                method: c.method,
                training_seed: c.training_seed,
                flight_seed: c.flight_seed,
                rms_m: None,
                shaped_windows: 0,
                shaper_fallbacks: 0,
                incomplete: false,
                error: None,
            };
            match self.fly_one(&cfg, &bags.join(bag_name(c))) {
                Ok(m) => {
                    flight.rms_m = Some(m.rms_7hz).filter(|r| r.is_finite());
                    flight.shaped_windows = m.shaped_windows;
                    flight.shaper_fallbacks = m.shaper_fallbacks;
                    flight.incomplete = m.incomplete();
                }
                Err(e) => {
                    let e = flatflow_service::error_chain(&e);
                    progress.note(&format!("{what}: {e}"));
                    flight.error = Some(e);
                }
            }
            flights.push(flight);
            progress.flown();
        }
        progress.finish();
        Ok(flights)
    }

    /// One flight and the metrics of its bag (removed unless `keep_bags`).
    fn fly_one(&self, cfg: &RunConfig, bag: &Path) -> Result<RunMetrics> {
        fly(cfg, bag, &Flying::new(Transport::Inproc, self.service))?;
        let m = analyze_bag(bag, &AnalyzeOptions::default()).map_err(RuntimeError::AnalyseBag)?;
        if !self.keep_bags {
            std::fs::remove_file(bag).map_err(|source| RuntimeError::Remove {
                path: bag.to_owned(),
                source,
            })?;
        }
        Ok(m.metrics)
    }

    /// The run choice of one cell.
    fn choice(&self, c: &Cell) -> RunChoice {
        let mut choice = self.choice.clone();
        let (kind, constrained) = match c.method.controller {
            Controller::Pd => (ControllerKind::Pd, false),
            Controller::Fmpc => (ControllerKind::Fmpc, false),
            Controller::FmpcC => (ControllerKind::Fmpc, true),
        };
        choice.controller = Some(kind);
        choice.constrained = Some(constrained);
        choice.trajectory = c.trajectory.clone();
        choice.seed = c.flight_seed;
        choice.shaper = match c.method.shaper {
            None => ShaperKind::None,
            Some(Shaper::Dnn) => ShaperKind::Dnn,
            Some(Shaper::Densenet) => ShaperKind::Densenet,
        };
        if let Some(seed) = c.training_seed {
            choice.models_dir = Some(self.models_dir(seed));
        }
        choice
    }
}

fn bag_name(c: &Cell) -> String {
    format!(
        "{}-{}-t{}-f{}.mcap",
        c.trajectory,
        c.method.label().replace('+', "-"),
        c.training_seed.unwrap_or(0),
        c.flight_seed
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_train_command_says_every_setting_and_the_split_seed_only_when_given() {
        let cfg = TrainConfig {
            seed: 3,
            ..TrainConfig::paper(Arch::Densenet)
        };
        let line = train_command(&cfg, Path::new("d.csv"));
        assert!(
            line.starts_with("flatflow train --arch densenet --data d.csv --epochs "),
            "{line}"
        );
        assert!(line.contains(" --seed 3 --val-fraction ") && !line.contains("--split-seed"));
        let split = TrainConfig {
            split_seed: Some(1),
            ..cfg
        };
        assert!(
            train_command(&split, Path::new("d.csv")).contains(" --seed 3 --split-seed 1 --val")
        );
    }
}
