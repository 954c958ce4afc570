//! Re-simulation: feed the recorded inputs of one service to a freshly started instance and
//! compare its outputs with the recorded ones, message by message. For an unchanged service
//! and configuration the outputs must be identical (determinism: `record == resim(record)`);
//! for a changed one the report says, per topic, how much and from where they differ.

use crate::dynamic::{floats_of, TopicPublishers};
use crate::services::{self, Job};
use crate::{Result, RuntimeError};
use flatflow_bag::{Bag, RawMessage};
use flatflow_bus::inproc::InProcBus;
use flatflow_bus::{Bus, RawSubscriber};
use flatflow_core::config::{ControllerKind, RunConfig};
use flatflow_msgs::{RunFacts, ServiceKind};
use flatflow_service::{Go, ServiceOptions};
use serde::Serialize;
use std::path::Path;
use std::time::Duration;

/// Comparison of one output topic.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TopicDiff {
    /// Topic.
    pub topic: String,
    /// Messages in the bag.
    pub recorded: usize,
    /// Messages the fresh service published.
    pub resimulated: usize,
    /// Messages identical to the byte, in order.
    pub identical: usize,
    /// Index of the first differing message.
    pub first_difference: Option<usize>,
    /// Largest absolute difference over every float of the compared messages.
    pub max_abs_diff: f64,
}

impl TopicDiff {
    /// Same messages, same bytes.
    pub fn is_identical(&self) -> bool {
        self.recorded == self.resimulated && self.first_difference.is_none()
    }
}

/// The result of a resim.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ResimReport {
    /// The service that was replaced.
    pub service: String,
    /// Per output topic.
    pub topics: Vec<TopicDiff>,
}

impl ResimReport {
    /// Every output identical.
    pub fn identical(&self) -> bool {
        self.topics.iter().all(TopicDiff::is_identical)
    }

    /// An error unless every output is identical (`--expect-identical`).
    pub fn expect_identical(&self) -> Result<()> {
        match self.identical() {
            true => Ok(()),
            false => Err(RuntimeError::ResimDiffers {
                service: self.service.clone(),
            }),
        }
    }

    /// The report for a person, of a resim on `bag`: a line per topic, then the verdict.
    pub fn text(&self, bag: &Path) -> String {
        let mut s = format!("resim of the {} on {}\n", self.service, bag.display());
        s += &format!(
            "{:<26} {:>9} {:>11} {:>10} {:>14} {:>14}\n",
            "topic", "recorded", "resimulated", "identical", "first diff", "max |diff|"
        );
        for t in &self.topics {
            let first = t.first_difference.map_or("-".into(), |i| i.to_string());
            s += &format!(
                "{:<26} {:>9} {:>11} {:>10} {:>14} {:>14.3e}\n",
                t.topic, t.recorded, t.resimulated, t.identical, first, t.max_abs_diff
            );
        }
        s += match self.identical() {
            true => "outputs identical\n",
            false => "outputs differ\n",
        };
        s
    }
}

/// What a resim changes in the recorded configuration (nothing: a determinism check).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Changes {
    /// Another controller kind.
    pub controller: Option<ControllerKind>,
    /// Another FMPC horizon.
    pub horizon: Option<usize>,
    /// FMPC with or without input limits.
    pub constrained: Option<bool>,
}

impl Changes {
    /// `cfg` with these changes.
    pub fn apply(&self, cfg: &mut RunConfig) {
        if let Some(k) = self.controller {
            cfg.controller.kind = k;
        }
        if let Some(h) = self.horizon {
            cfg.controller.fmpc.horizon = h;
        }
        if let Some(c) = self.constrained {
            cfg.controller.fmpc.constrained = c;
        }
    }
}

/// Inputs and compared outputs of each service, from the registry (wall-clock topics are not
/// compared).
pub fn ports(kind: ServiceKind) -> Result<(Vec<&'static str>, Vec<&'static str>)> {
    if kind == ServiceKind::Logger {
        return Err(RuntimeError::ResimLogger);
    }
    let spec = kind.spec();
    let inputs = spec.consumes.iter().map(|t| t.name).collect();
    Ok((inputs, spec.deterministic_outputs().collect()))
}

/// Re-runs `kind` on the recorded inputs of `bag`, with the bag's configuration changed by
/// `change` (identity for a pure determinism check).
pub fn resim(
    bag_path: &Path,
    kind: ServiceKind,
    change: impl FnOnce(&mut RunConfig),
) -> Result<ResimReport> {
    let bag = crate::open_bag(bag_path)?;
    let text = bag
        .metadata
        .get("run_config")
        .ok_or_else(|| RuntimeError::NoRunConfig {
            path: bag_path.to_path_buf(),
        })?;
    let mut cfg = RunConfig::from_toml(text, "bag metadata")?;
    // The recorded inputs are checked against the run they were recorded in, not the changed one.
    let recorded = crate::services::facts(&cfg, &crate::services::trajectory(&cfg)?);
    change(&mut cfg);
    cfg.validate()?;
    let (inputs, outputs) = ports(kind)?;
    let bus = InProcBus::new();
    let mut out = bus.raw_subscriber(&outputs)?;
    let mut pubs = TopicPublishers::new(&bus)?;
    let service = start(&bus, kind, &cfg, recorded)?;
    let handle = std::thread::spawn(service);
    let mut recorded_inputs: Vec<&RawMessage> = bag
        .messages
        .iter()
        .filter(|m| inputs.contains(&m.topic.as_str()))
        .collect();
    recorded_inputs.sort_by_key(|m| m.log_time_ns);
    for m in recorded_inputs {
        pubs.publish(&m.topic, &m.data)?;
    }
    handle.join().map_err(|_| RuntimeError::Panicked {
        thread: kind.name().into(),
    })??;
    let mut fresh: Vec<(String, Vec<u8>)> = Vec::new();
    while let Some(s) = out.recv_timeout(Duration::ZERO)? {
        fresh.push((s.topic.to_string(), s.bytes));
    }
    let topics = outputs.iter().map(|t| compare(t, &bag, &fresh)).collect();
    Ok(ResimReport {
        service: kind.name().into(),
        topics,
    })
}

fn start(bus: &InProcBus, kind: ServiceKind, cfg: &RunConfig, run: RunFacts) -> Result<Job> {
    // Inputs are all queued at once: a generous timeout only matters if the bag is cut.
    let opts = ServiceOptions {
        timeout: Duration::from_secs(2),
        run: Some(run),
        ..Default::default()
    };
    // No plant, so no go: every output answers an input of the bag.
    services::build(bus, kind, cfg, opts, &Go::default())
}

fn compare(topic: &str, bag: &Bag, fresh: &[(String, Vec<u8>)]) -> TopicDiff {
    let old: Vec<&[u8]> = bag
        .messages
        .iter()
        .filter(|m| m.topic == topic)
        .map(|m| m.data.as_slice())
        .collect();
    let new: Vec<&[u8]> = fresh
        .iter()
        .filter(|(t, _)| t == topic)
        .map(|(_, b)| b.as_slice())
        .collect();
    let identical = old.iter().zip(&new).take_while(|(a, b)| a == b).count();
    let first_difference = (identical < old.len().max(new.len())).then_some(identical);
    let max_abs_diff = old
        .iter()
        .zip(&new)
        .filter_map(|(a, b)| Some((floats_of(topic, a)?, floats_of(topic, b)?)))
        .flat_map(|(a, b)| {
            a.into_iter()
                .zip(b)
                .map(|(x, y)| (x - y).abs())
                .collect::<Vec<_>>()
        })
        .fold(0.0, f64::max);
    TopicDiff {
        topic: topic.into(),
        recorded: old.len(),
        resimulated: new.len(),
        identical,
        first_difference,
        max_abs_diff,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn diff(topic: &str, first_difference: Option<usize>) -> TopicDiff {
        TopicDiff {
            topic: topic.into(),
            recorded: 10,
            resimulated: 10,
            identical: first_difference.unwrap_or(10),
            first_difference,
            max_abs_diff: first_difference.map_or(0.0, |_| 0.5),
        }
    }

    #[test]
    fn a_report_reads_as_a_line_per_topic_and_a_verdict() {
        let same = ResimReport {
            service: "controller".into(),
            topics: vec![diff("/controller/command", None)],
        };
        let text = same.text(Path::new("a.mcap"));
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "resim of the controller on a.mcap");
        assert!(lines[1].starts_with("topic") && lines[1].ends_with("max |diff|"));
        let cells: Vec<&str> = lines[2].split_whitespace().collect();
        assert_eq!(
            cells,
            ["/controller/command", "10", "10", "10", "-", "0.000e0"]
        );
        assert_eq!(lines[3], "outputs identical");
        assert!(same.expect_identical().is_ok());
        let differ = ResimReport {
            topics: vec![diff("/controller/command", Some(3))],
            ..same
        };
        let text = differ.text(Path::new("a.mcap"));
        assert!(text.lines().nth(2).unwrap().contains(" 3 "), "{text}");
        assert!(text.ends_with("outputs differ\n"));
        let e = differ.expect_identical().unwrap_err().to_string();
        assert_eq!(e, "the resimulated controller differs from the recording");
    }

    #[test]
    fn changes_touch_only_what_they_name() {
        let cfg = crate::setup::build(&crate::setup::RunChoice::default()).unwrap();
        let mut same = cfg.clone();
        Changes::default().apply(&mut same);
        assert_eq!(same, cfg);
        let mut changed = cfg.clone();
        let horizon = cfg.controller.fmpc.horizon + 5;
        Changes {
            horizon: Some(horizon),
            ..Default::default()
        }
        .apply(&mut changed);
        assert_eq!(changed.controller.fmpc.horizon, horizon);
        assert_eq!(changed.controller.kind, cfg.controller.kind);
        assert_eq!(
            changed.controller.fmpc.constrained,
            cfg.controller.fmpc.constrained
        );
    }
}
