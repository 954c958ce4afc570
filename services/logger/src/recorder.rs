//! [`Recorder`]: pipeline messages in, a bag with the Foxglove channels out.

use flatflow_bag::{BagError, BagWriter, BagWriterOptions};
use flatflow_msgs::checked::{CheckedTopics, Decoded, Refused};
use flatflow_msgs::derived::{Derived, Deriver};
use flatflow_msgs::RunFacts;
use std::collections::BTreeMap;
use std::fmt::Display;
use std::path::Path;

/// Why recording failed (a rejected message is not a failure: it is counted).
#[derive(Debug, thiserror::Error)]
pub enum RecorderError {
    /// The bag could not be written.
    #[error(transparent)]
    Bag(#[from] BagError),
    /// A [`RecorderOptions`] period is zero.
    #[error("recorder option {name} must be > 0 (is {value})")]
    BadOption {
        /// The field.
        name: &'static str,
        /// Its value.
        value: u64,
    },
}

/// How a [`Recorder`] writes its bag and its derived paths.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecorderOptions {
    /// Chunking and flushing of the bag (see [`BagWriterOptions`] for the defaults).
    pub bag: BagWriterOptions,
    /// Spacing of the path samples on the simulated clock. Default 100 ms (10 Hz).
    pub path_sample_period_ns: u64,
    /// How often each path is republished (its last [`TRAIL_NS`](flatflow_msgs::derived::TRAIL_NS)),
    /// on the simulated clock. Default 1 s.
    pub path_publish_period_ns: u64,
}

impl Default for RecorderOptions {
    fn default() -> Self {
        Self {
            bag: BagWriterOptions::default(),
            path_sample_period_ns: flatflow_msgs::derived::DEFAULT_SAMPLE_PERIOD_NS,
            path_publish_period_ns: flatflow_msgs::derived::DEFAULT_PUBLISH_PERIOD_NS,
        }
    }
}

impl RecorderOptions {
    /// Checks the periods and the bag options.
    pub fn validate(&self) -> Result<(), RecorderError> {
        self.bag.validate()?;
        let periods = [
            ("path_sample_period_ns", self.path_sample_period_ns),
            ("path_publish_period_ns", self.path_publish_period_ns),
        ];
        match periods.into_iter().find(|&(_, value)| value == 0) {
            Some((name, value)) => Err(RecorderError::BadOption { name, value }),
            None => Ok(()),
        }
    }
}

/// Messages of one topic.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TopicCounts {
    /// Written to the bag.
    pub recorded: u64,
    /// Refused: unknown topic, or bytes that do not decode as the topic's type.
    pub rejected: u64,
    /// Refused: decoded, but implausible ([`flatflow_msgs::plausible`]).
    pub implausible: u64,
}

/// What a [`Recorder`] did, per topic (derived channels included).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RecorderStats {
    /// Counts by topic name.
    pub topics: BTreeMap<String, TopicCounts>,
}

impl RecorderStats {
    /// Messages recorded on `topic`.
    pub fn recorded(&self, topic: &str) -> u64 {
        self.topics.get(topic).map_or(0, |c| c.recorded)
    }

    /// Messages rejected on `topic` (malformed or implausible).
    pub fn rejected(&self, topic: &str) -> u64 {
        self.topics
            .get(topic)
            .map_or(0, |c| c.rejected + c.implausible)
    }

    /// Messages rejected on all topics (malformed or implausible).
    pub fn total_rejected(&self) -> u64 {
        self.topics
            .values()
            .map(|c| c.rejected + c.implausible)
            .sum()
    }

    /// Messages recorded on every topic.
    pub fn recorded_total(&self) -> u64 {
        self.topics.values().map(|c| c.recorded).sum()
    }
}

/// Metadata key of the logger's refusals: `logger.rejected` (the total), and per topic with
/// refusals `logger.rejected <topic>` = `<malformed> malformed, <implausible> implausible`.
pub const REJECTED_KEY: &str = "logger.rejected";

/// What the logger refused, as bag metadata ([`REJECTED_KEY`]).
pub fn refusals_metadata(stats: &RecorderStats) -> BTreeMap<String, String> {
    let mut out = BTreeMap::from([(REJECTED_KEY.to_owned(), stats.total_rejected().to_string())]);
    for (topic, c) in stats
        .topics
        .iter()
        .filter(|(_, c)| c.rejected + c.implausible > 0)
    {
        let value = format!("{} malformed, {} implausible", c.rejected, c.implausible);
        out.insert(format!("{REJECTED_KEY} {topic}"), value);
    }
    out
}

/// Records pipeline messages to a bag with the Foxglove channels derived from them
/// ([`Deriver`], at the cadence of [`RecorderOptions`]; the last publications by
/// [`Recorder::finish`]).
///
/// Every message is logged at its header's stamp (simulated time); derived messages at the
/// stamp of the message they come from. Only messages its per-topic [`Checker`]s believe
/// are recorded ([`Recorder::checking`]); the bag's metadata gets what was refused.
pub struct Recorder {
    bag: BagWriter,
    checked: CheckedTopics,
    stats: RecorderStats,
    viz: Deriver,
}

impl Recorder {
    /// Creates the bag at `path` with the run's `metadata`.
    pub fn create(
        path: &Path,
        metadata: &BTreeMap<String, String>,
        options: RecorderOptions,
    ) -> Result<Self, RecorderError> {
        options.validate()?;
        Ok(Self {
            bag: BagWriter::create_with(path, metadata, options.bag.clone())?,
            checked: CheckedTopics::default(),
            stats: RecorderStats::default(),
            viz: Deriver::new(
                options.path_sample_period_ns,
                options.path_publish_period_ns,
            ),
        })
    }

    /// Checks messages against the facts of the run being recorded (without: ranges and
    /// sequence numbers only).
    pub fn checking(mut self, run: RunFacts) -> Self {
        self.checked = CheckedTopics::new(Some(run));
        self
    }

    /// Records one message of `topic`. Unknown topics, bytes that do not decode as the
    /// topic's type and implausible messages are not written but counted as rejected (with a
    /// warning the first time per topic); only a failing bag is an error. True when the
    /// message was recorded.
    pub fn record(&mut self, topic: &str, bytes: &[u8]) -> Result<bool, RecorderError> {
        let Some((info, decoded)) = self.checked.decode(topic, bytes) else {
            self.reject(topic, "unknown topic");
            return Ok(false);
        };
        let decoded = match decoded {
            Ok(decoded) => decoded,
            Err(Refused::Implausible(why)) => {
                let counts = self.count(topic);
                counts.implausible += 1;
                if counts.implausible == 1 {
                    tracing::warn!(topic, %why, "implausible message not recorded (further ones only counted)");
                }
                return Ok(false);
            }
            Err(err) => {
                self.reject(topic, err);
                return Ok(false);
            }
        };
        self.bag.write(
            info.name,
            info.type_name,
            info.schema,
            decoded.stamp_ns(),
            bytes,
        )?;
        self.count(info.name).recorded += 1;
        self.derive(&decoded)?;
        Ok(true)
    }

    /// Counts so far.
    pub fn stats(&self) -> &RecorderStats {
        &self.stats
    }

    /// Flushes the bag: what was recorded so far survives the process being killed.
    pub fn flush(&mut self) -> Result<(), RecorderError> {
        Ok(self.bag.flush()?)
    }

    /// Publishes the paths that grew since their last publication, adds what was refused to
    /// the bag's metadata ([`refusals_metadata`]) and finishes the bag.
    pub fn finish(mut self) -> Result<RecorderStats, RecorderError> {
        for derived in self.viz.finish() {
            self.write_derived(&derived)?;
        }
        self.bag.add_metadata(&refusals_metadata(&self.stats))?;
        self.bag.finish()?;
        Ok(self.stats)
    }

    /// Writes the channels derived from `decoded`.
    fn derive(&mut self, decoded: &Decoded) -> Result<(), RecorderError> {
        for d in self.viz.derive(decoded) {
            self.write_derived(&d)?;
        }
        Ok(())
    }

    fn write_derived(&mut self, d: &Derived) -> Result<(), RecorderError> {
        let c = d.channel;
        (self.bag).write(c.topic, c.type_name, c.schema, d.stamp_ns, &d.bytes)?;
        self.count(c.topic).recorded += 1;
        Ok(())
    }

    fn reject(&mut self, topic: &str, reason: impl Display) {
        let counts = self.count(topic);
        counts.rejected += 1;
        if counts.rejected == 1 {
            tracing::warn!(
                topic,
                %reason,
                "message rejected, not recorded (further rejections on this topic are only counted)"
            );
        }
    }

    fn count(&mut self, topic: &str) -> &mut TopicCounts {
        if !self.stats.topics.contains_key(topic) {
            self.stats
                .topics
                .insert(topic.to_owned(), TopicCounts::default());
        }
        self.stats.topics.get_mut(topic).expect("inserted above")
    }
}
