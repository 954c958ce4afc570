//! The training-seed study end to end (`flatflow seeds`, the `lab` feature): the data set
//! collected if missing, every model trained, every flight flown, then the study's flights
//! and report written ([`crate::lab`] does each step).

use crate::collect::Collection;
use crate::lab::{check_flights, mark_committed, read_dataset, write_study, SeedStudy};
use crate::progress::{Bar, Lines};
use crate::Result;
use flatflow_learn::StateSource;
use flatflow_seedstudy::{Plan, StudyData, Timing};
use std::path::PathBuf;
use std::time::Instant;

/// A seed study to run: how models are trained and flights flown, what is flown, and where
/// its outputs go.
#[derive(Debug, Clone)]
pub struct SeedsRun {
    /// Training and flying.
    pub study: SeedStudy,
    /// The models and flights.
    pub plan: Plan,
    /// Where study.json, the report and the plots go.
    pub out: PathBuf,
    /// The committed models (to say which seed they are).
    pub committed: PathBuf,
}

/// The paper's test trajectories, the study's default.
pub const DEFAULT_TEST: &str = "test-1,test-2,test-3";
/// The generalization set: config/trajectories/unseen-*.toml (docs/trajectories.md).
pub const DEFAULT_UNSEEN: &str =
    "unseen-1,unseen-2,unseen-3,unseen-4,unseen-5,unseen-6,unseen-7,unseen-8,unseen-9";

impl SeedsRun {
    /// The `flatflow seeds` command line that reruns it (stored in study.json), defaults
    /// left out.
    pub fn command_line(&self) -> String {
        let (p, s) = (&self.plan, &self.study);
        let mut c = format!(
            "flatflow seeds --k {} --flight-seeds {}",
            p.training_seeds.len(),
            p.flight_seeds.len()
        );
        if s.split_seed != 1 {
            c += &format!(" --split-seed {}", s.split_seed);
        }
        if s.epochs != 60 {
            c += &format!(" --epochs {}", s.epochs);
        }
        let (test, unseen) = (p.test.join(","), p.unseen.join(","));
        if test != DEFAULT_TEST {
            c += &format!(" --test {test}");
        }
        if unseen != DEFAULT_UNSEEN {
            c += &format!(" --unseen {unseen}");
        }
        c
    }

    /// The study's flights file.
    pub fn json(&self) -> PathBuf {
        self.out.join("study.json")
    }

    /// Runs the whole study, `say`ing how it goes (the data set's collection, training,
    /// where the outputs went); failed flights fail it once its outputs are written.
    pub fn run(&self, say: &mut dyn FnMut(&str)) -> Result<()> {
        let (start, s) = (Instant::now(), &self.study);
        let mut seconds = Timing::default();
        if !s.data.exists() {
            say(&format!(
                "{} missing: collecting it first",
                s.data.display()
            ));
            let mut bar = Bar::new("flights");
            Collection::paper().collect(StateSource::True, &s.data, Some(&mut bar), say)?;
            seconds.collect_s = start.elapsed().as_secs_f64();
        }
        let ds = read_dataset(&s.data)?;
        s.check_trajectories(&self.plan)?;
        let t = Instant::now();
        let (mut models, trained_s) = s.train_all(&ds, &self.plan, &mut Lines)?;
        mark_committed(&mut models, &self.committed);
        seconds.train_s = trained_s;
        say(&format!(
            "models ready in {:.0} s",
            t.elapsed().as_secs_f64()
        ));
        let t = Instant::now();
        let flights = s.fly_all(&self.plan, &mut Bar::new("flights"))?;
        seconds.fly_s = t.elapsed().as_secs_f64();
        seconds.total_s = start.elapsed().as_secs_f64();
        let data = StudyData {
            command: self.command_line(),
            plan: self.plan.clone(),
            split_seed: s.split_seed,
            epochs: s.epochs,
            dataset: (s.data.display().to_string(), ds.len()),
            models,
            flights,
            seconds,
        };
        let json = self.json();
        let report = write_study(&data, &json, &self.out)?;
        say(&format!("flights: {}", json.display()));
        say(&format!("report: {}", report.display()));
        check_flights(&data, &json)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(k: u64, epochs: usize, test: &str) -> SeedsRun {
        SeedsRun {
            study: SeedStudy {
                data: "d.csv".into(),
                epochs,
                split_seed: 1,
                work: "w".into(),
                keep_bags: false,
                choice: Default::default(),
                service: Default::default(),
            },
            plan: Plan {
                training_seeds: (1..=k).collect(),
                flight_seeds: (1..=3).collect(),
                test: test.split(',').map(String::from).collect(),
                unseen: DEFAULT_UNSEEN.split(',').map(String::from).collect(),
            },
            out: "o".into(),
            committed: "models".into(),
        }
    }

    #[test]
    fn the_command_line_names_what_differs_from_the_defaults() {
        let plain = run(10, 60, DEFAULT_TEST).command_line();
        assert_eq!(plain, "flatflow seeds --k 10 --flight-seeds 3");
        let other = run(2, 5, "test-1").command_line();
        assert_eq!(
            other,
            "flatflow seeds --k 2 --flight-seeds 3 --epochs 5 --test test-1"
        );
    }
}
