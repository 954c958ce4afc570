//! A study file (`flatflow study FILE`): the experiment grid repeated under several
//! conditions (wind, other vehicles); a condition applied to a run's choice
//! ([`Condition::apply`]) is what `grid::fly_grid` then flies.

use crate::flight::{Flying, Progress};
use crate::grid::{fly_grid, Cell};
use crate::setup::RunChoice;
use crate::{Result, RuntimeError};
use flatflow_analysis::StudyHeading;
use flatflow_analysis::{report_runs, write_study_summary, ConditionRuns, ReportOptions};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// The study file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyFile {
    /// What the study is about (the summary's title).
    pub description: String,
    /// Method names, as `flatflow experiment --methods` takes them.
    pub methods: Vec<String>,
    /// Model directories the shaped methods are flown again with.
    #[serde(default)]
    pub extra_models: Vec<PathBuf>,
    /// Trajectories (numbers, names or files).
    pub trajectories: Vec<String>,
    /// Trials per cell.
    pub trials: u64,
    /// The conditions, each a grid.
    pub conditions: Vec<Condition>,
}

/// One condition: what differs from the nominal run.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Condition {
    /// Its name (a directory of bags and of the report).
    pub name: String,
    /// What differs, in words.
    pub note: String,
    /// Steady wind, m/s.
    pub wind_mps: Option<[f64; 3]>,
    /// Gust standard deviation, m/s.
    pub gust_std_mps: Option<f64>,
    /// Vehicle file, relative to the config directory.
    pub vehicle: Option<PathBuf>,
}

impl StudyFile {
    /// Reads and checks a study file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|source| RuntimeError::ReadStudy {
            path: path.to_owned(),
            source,
        })?;
        let f: Self = toml::from_str(&text).map_err(|source| RuntimeError::ParseStudy {
            path: path.to_owned(),
            source,
        })?;
        if f.conditions.is_empty() || f.methods.is_empty() || f.trajectories.is_empty() {
            return Err(RuntimeError::EmptyStudy {
                path: path.to_owned(),
            });
        }
        Ok(f)
    }

    /// The conditions named in `only` (every one when empty), in the file's order; a name
    /// the file (`path`) lacks is an error.
    pub fn chosen(&self, only: &[String], path: &Path) -> Result<Vec<&Condition>> {
        if let Some(unknown) = only
            .iter()
            .find(|n| !self.conditions.iter().any(|c| &c.name == *n))
        {
            let names: Vec<&str> = self.conditions.iter().map(|c| c.name.as_str()).collect();
            return Err(RuntimeError::NoSuchCondition {
                name: unknown.clone(),
                file: path.to_owned(),
                has: names.join(", "),
            });
        }
        let wanted = |c: &&Condition| only.is_empty() || only.contains(&c.name);
        Ok(self.conditions.iter().filter(wanted).collect())
    }
}

impl Condition {
    /// `base` under this condition: its wind, gusts and vehicle where it sets them.
    pub fn apply(&self, base: &RunChoice) -> RunChoice {
        let mut choice = base.clone();
        choice.wind = self.wind_mps.or(base.wind);
        choice.gusts = self.gust_std_mps.or(base.gusts);
        if let Some(v) = &self.vehicle {
            choice.vehicle = Some(base.config_dir.join(v));
        }
        choice
    }
}

/// A study being flown: every condition flies the same cells from the same setup.
#[derive(Debug, Clone)]
pub struct Study<'a> {
    /// The study file.
    pub file: &'a StudyFile,
    /// The flights of each condition.
    pub cells: Vec<Cell>,
    /// The setup the conditions change.
    pub base: RunChoice,
    /// How the flights fly.
    pub how: Flying<'a>,
    /// Where the bags go (a directory per condition).
    pub bags: PathBuf,
    /// Where the reports go (a directory per condition, summary.md on top).
    pub out: PathBuf,
    /// Draw the x-y path plots of every condition too.
    pub xy_plots: bool,
}

impl Study<'_> {
    /// Flies condition `c` and writes its report; returns its runs and the report.
    pub fn fly(
        &self,
        c: &Condition,
        progress: &mut dyn Progress,
    ) -> Result<(ConditionRuns, PathBuf)> {
        let bags = fly_grid(
            &c.apply(&self.base),
            &self.cells,
            &self.bags.join(&c.name),
            &self.how,
            progress,
        )?;
        let title = format!("{}: {}", c.name, self.file.description);
        let opts = ReportOptions {
            no_xy_plots: !self.xy_plots,
            figure_methods: Vec::new(),
        };
        let (runs, report) = report_runs(&bags, &self.out.join(&c.name), &title, &c.note, &opts)?;
        let runs = ConditionRuns {
            name: c.name.clone(),
            note: c.note.clone(),
            runs: runs.into_iter().map(|r| r.metrics).collect(),
        };
        Ok((runs, report))
    }

    /// Writes the summary of the conditions `done` (OUT/summary.md), saying that `command`
    /// made it; returns its path.
    pub fn summary(&self, done: &[ConditionRuns], command: &str) -> Result<PathBuf> {
        let path = self.out.join("summary.md");
        let heading = StudyHeading {
            description: &self.file.description,
            command,
            transport: &format!("{:?}", self.how.transport),
        };
        write_study_summary(&path, &heading, done)?;
        Ok(path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_committed_study_loads_and_an_unknown_condition_is_named() {
        let path = crate::setup::default_config_dir().join("studies/robustness.toml");
        let f = StudyFile::load(&path).unwrap();
        assert_eq!(f.chosen(&[], &path).unwrap().len(), f.conditions.len());
        let e = f.chosen(&["nope".into()], &path).unwrap_err().to_string();
        assert!(e.starts_with("--only \"nope\": no such condition"), "{e}");
    }

    #[test]
    fn a_study_flies_each_condition_into_its_report_and_sums_them_up() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let short = root.join("tests/fixtures/short.toml").display().to_string();
        let text = format!(
            "description = \"calm and windy\"\nmethods = [\"pd\"]\ntrajectories = [\"{short}\"]\ntrials = 1\n\
             [[conditions]]\nname = \"windy\"\nnote = \"1 m/s\"\nwind_mps = [1.0, 0.0, 0.0]\n"
        );
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("study.toml");
        std::fs::write(&path, text).unwrap();
        let file = StudyFile::load(&path).unwrap();
        let pd = crate::grid::Method {
            controller: flatflow_core::config::ControllerKind::Pd,
            constrained: false,
            shaper: flatflow_core::config::ShaperKind::None,
        };
        let study = Study {
            file: &file,
            cells: crate::grid::cells(&[pd], &file.trajectories, 1, &[]),
            base: RunChoice::default(),
            how: Flying::new(crate::process::Transport::Inproc, Default::default()),
            bags: dir.path().join("bags"),
            out: dir.path().join("out"),
            xy_plots: false,
        };
        let (runs, report) = study.fly(&file.conditions[0], &mut ()).unwrap();
        assert_eq!((runs.name.as_str(), runs.runs.len()), ("windy", 1));
        assert_eq!(report, dir.path().join("out/windy/report.md"));
        let summary = study.summary(&[runs], "flatflow study study.toml").unwrap();
        let text = std::fs::read_to_string(summary).unwrap();
        assert!(
            text.contains("calm and windy") && text.contains("windy"),
            "{text}"
        );
        assert!(
            text.contains("flatflow study study.toml") && text.contains("Inproc"),
            "{text}"
        );
    }

    #[test]
    fn a_condition_sets_only_what_it_names() {
        let base = RunChoice {
            gusts: Some(0.5),
            ..Default::default()
        };
        let c = Condition {
            name: "wind".into(),
            note: String::new(),
            wind_mps: Some([1.0, 0.0, 0.0]),
            gust_std_mps: None,
            vehicle: Some("vehicles/heavy.toml".into()),
        };
        let choice = c.apply(&base);
        assert_eq!(choice.wind, Some([1.0, 0.0, 0.0]));
        assert_eq!(choice.gusts, Some(0.5));
        assert_eq!(
            choice.vehicle,
            Some(base.config_dir.join("vehicles/heavy.toml"))
        );
    }
}
