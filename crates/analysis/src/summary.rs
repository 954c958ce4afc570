//! Runs grouped by method (the config's label) and trajectory, as Figure 4 reports them.

use crate::stats::{improvement_pct, Spread};
use crate::RunMetrics;
use serde::Serialize;

/// Labels the improvement percentages are measured against, when present (any case).
pub const BASELINES: [&str; 3] = ["PD", "FMPC", "FMPC+DNN"];

/// The trials of one method on one trajectory.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GroupSummary {
    /// Method (label).
    pub method: String,
    /// Trajectory name.
    pub trajectory: String,
    /// Seeds of the trials, in run order.
    pub seeds: Vec<u64>,
    /// Sampled RMS (eq. 32) over the trials, m.
    pub rms_7hz: Spread,
    /// All-samples RMS over the trials, m.
    pub rms_all: Spread,
    /// Largest error over the trials, m.
    pub max_error: Spread,
    /// Controller fallbacks, summed over the trials.
    pub fallbacks: u64,
    /// Trials whose bag was truncated.
    pub truncated: usize,
}

/// Every group, with methods and trajectories in the order they first appear in the runs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Methods, first appearance first.
    pub methods: Vec<String>,
    /// Trajectories, first appearance first.
    pub trajectories: Vec<String>,
    /// One entry per (method, trajectory) pair that has runs.
    pub groups: Vec<GroupSummary>,
}

fn push_new(list: &mut Vec<String>, item: &str) {
    if !list.iter().any(|x| x == item) {
        list.push(item.to_owned());
    }
}

impl Summary {
    /// Groups the runs.
    pub fn of(runs: &[&RunMetrics]) -> Self {
        let (mut methods, mut trajectories) = (Vec::new(), Vec::new());
        for r in runs {
            push_new(&mut methods, &r.label);
            push_new(&mut trajectories, &r.trajectory);
        }
        let groups = methods
            .iter()
            .flat_map(|m| trajectories.iter().map(move |t| (m, t)))
            .filter_map(|(m, t)| group(runs, m, t))
            .collect();
        Self {
            methods,
            trajectories,
            groups,
        }
    }

    /// The group of this method on this trajectory.
    pub fn group(&self, method: &str, trajectory: &str) -> Option<&GroupSummary> {
        self.groups
            .iter()
            .find(|g| g.method == method && g.trajectory == trajectory)
    }

    /// The methods among [`BASELINES`], in that order.
    pub fn baselines(&self) -> Vec<&str> {
        BASELINES
            .iter()
            .filter_map(|b| {
                self.methods
                    .iter()
                    .find(|m| m.eq_ignore_ascii_case(b))
                    .map(String::as_str)
            })
            .collect()
    }

    /// Improvement of `method` over `base` on a trajectory, % of the base's mean sampled RMS.
    pub fn improvement(&self, base: &str, method: &str, trajectory: &str) -> Option<f64> {
        let b = self.group(base, trajectory)?.rms_7hz.mean;
        let m = self.group(method, trajectory)?.rms_7hz.mean;
        improvement_pct(b, m)
    }

    /// Mean of [`Summary::improvement`] over the trajectories where both methods flew (the
    /// paper's "on average").
    pub fn mean_improvement(&self, base: &str, method: &str) -> Option<f64> {
        let v: Vec<f64> = self
            .trajectories
            .iter()
            .filter_map(|t| self.improvement(base, method, t))
            .collect();
        Spread::of(&v).map(|s| s.mean)
    }
}

fn group(runs: &[&RunMetrics], method: &str, trajectory: &str) -> Option<GroupSummary> {
    let trials: Vec<&RunMetrics> = runs
        .iter()
        .copied()
        .filter(|r| r.label == method && r.trajectory == trajectory)
        .collect();
    let spread =
        |f: fn(&RunMetrics) -> f64| Spread::of(&trials.iter().map(|r| f(r)).collect::<Vec<_>>());
    Some(GroupSummary {
        method: method.to_owned(),
        trajectory: trajectory.to_owned(),
        seeds: trials.iter().map(|r| r.seed).collect(),
        rms_7hz: spread(|r| r.rms_7hz)?,
        rms_all: spread(|r| r.rms_all)?,
        max_error: spread(|r| r.max_error)?,
        fallbacks: trials.iter().map(|r| u64::from(r.fallbacks)).sum(),
        truncated: trials.iter().filter(|r| r.truncated).count(),
    })
}
