//! Writing bags: [`BagWriter`].

use crate::{BagError, MESSAGE_ENCODING, METADATA_NAME, PROFILE, SCHEMA_ENCODING};
use flatflow_msgs::{encode_into, viz::RosMessage, Message, Topic};
use mcap::records::{MessageHeader, Metadata};
use mcap::McapError;
use std::collections::{BTreeMap, HashMap};
use std::fs::{self, File};
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// The channel metadata key rosbag2 reads a topic's QoS from.
const OFFERED_QOS_KEY: &str = "offered_qos_profiles";

/// The QoS every channel offers, in the form rosbag2's MCAP storage writes (Jazzy:
/// `serialize_rclcpp_qos_vector`, yaml-cpp's dump of one `rclcpp::QoS`, policies as names):
/// reliable, volatile, keep-last, the rest as rosbag2's default offer (`rmw_qos_profile_default`:
/// durations unspecified, liveliness system default).
// Depth 128: what a subscriber queues per publisher on the default transport (iceoryx2).
const OFFERED_QOS_PROFILES: &str = "- history: keep_last
  depth: 128
  reliability: reliable
  durability: volatile
  deadline:
    sec: 0
    nsec: 0
  lifespan:
    sec: 0
    nsec: 0
  liveliness: system_default
  liveliness_lease_duration:
    sec: 0
    nsec: 0
  avoid_ros_namespace_conventions: false";

/// How a [`BagWriter`] chunks and flushes.
///
/// A flush ends the current chunk and hands everything written so far to the OS, so a
/// recorder killed right after it loses nothing; killed between flushes, it loses at most the
/// last [`flush_every_ns`](Self::flush_every_ns) of log time (or one chunk, if
/// [`chunk_size_bytes`](Self::chunk_size_bytes) came first). Flushing by log time, not by
/// message count, keeps the number of chunks per second of flight independent of the message
/// rate, and chunks cost memory until [`BagWriter::finish`]: the MCAP writer keeps an index of
/// each (about 330 bytes, measured) for the summary (BENCHMARKS.md, Soak). With the defaults a
/// 10 Hz pipeline run (about 370 messages and 300 kB per simulated second) and a 100 Hz one
/// (1 000 messages, 3 MB) both make one chunk per 2 simulated seconds.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BagWriterOptions {
    /// Target uncompressed size of a chunk: a chunk ends once it is larger, so it holds at most
    /// this plus one message. Default 8 MiB.
    pub chunk_size_bytes: u64,
    /// Flush once a message is logged this long (ns of log time) after the first message
    /// written since the last flush (a chunk ended by its size does not reset it). Default 2 s.
    pub flush_every_ns: u64,
    /// Compress chunks with zstd (in the calling thread). Default true.
    pub compress: bool,
}

impl Default for BagWriterOptions {
    fn default() -> Self {
        Self {
            chunk_size_bytes: 8 << 20,
            flush_every_ns: 2_000_000_000,
            compress: true,
        }
    }
}

impl BagWriterOptions {
    /// Checks that the size and the period are positive.
    pub fn validate(&self) -> Result<(), BagError> {
        let fields = [
            ("chunk_size_bytes", self.chunk_size_bytes),
            ("flush_every_ns", self.flush_every_ns),
        ];
        match fields.into_iter().find(|&(_, value)| value == 0) {
            Some((name, value)) => Err(BagError::BadOption { name, value }),
            None => Ok(()),
        }
    }
}

/// What a finished bag holds.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct BagStats {
    /// Messages written, per topic.
    pub topics: BTreeMap<String, u64>,
    /// Chunks written.
    pub chunks: usize,
}

impl BagStats {
    /// Messages written, over all topics.
    pub fn total(&self) -> u64 {
        self.topics.values().sum()
    }
}

/// A channel of the bag: one topic with one type.
#[derive(Debug)]
struct Channel {
    topic: String,
    id: u16,
    type_name: String,
    next_sequence: u32,
    count: u64,
}

/// Writes an MCAP bag. Channels and schemas are registered when a topic is first written.
///
/// Dropping a writer finishes the file too, but ignores errors: call [`BagWriter::finish`].
pub struct BagWriter {
    path: PathBuf,
    mcap: mcap::Writer<BufWriter<File>>,
    channels: Vec<Channel>,
    by_topic: HashMap<String, usize>,
    options: BagWriterOptions,
    /// Log time of the first message written since the last flush.
    unflushed_since_ns: Option<u64>,
    scratch: Vec<u8>,
}

impl BagWriter {
    /// Creates a bag with the default [`BagWriterOptions`]; see [`BagWriter::create_with`].
    pub fn create(path: &Path, metadata: &BTreeMap<String, String>) -> Result<Self, BagError> {
        Self::create_with(path, metadata, BagWriterOptions::default())
    }

    /// Creates the bag (and its parent directories), writes `metadata` as the Metadata record
    /// named [`METADATA_NAME`] and flushes it.
    pub fn create_with(
        path: &Path,
        metadata: &BTreeMap<String, String>,
        options: BagWriterOptions,
    ) -> Result<Self, BagError> {
        options.validate()?;
        let file = create_file(path)?;
        let write_error = |source| BagError::Write {
            path: path.to_owned(),
            source,
        };
        let mcap = mcap_options(&options)
            .create(BufWriter::new(file))
            .map_err(write_error)?;
        let mut writer = Self {
            path: path.to_owned(),
            mcap,
            channels: Vec::new(),
            by_topic: HashMap::new(),
            options,
            unflushed_since_ns: None,
            scratch: Vec::with_capacity(1 << 14),
        };
        let record = Metadata {
            name: METADATA_NAME.to_owned(),
            metadata: metadata.clone(),
        };
        writer.mcap.write_metadata(&record).map_err(write_error)?;
        writer.flush()?;
        Ok(writer)
    }

    /// Adds `metadata` to the run's ([`METADATA_NAME`] again: readers merge the records, the
    /// later one winning per key), e.g. what was learned only during the recording.
    pub fn add_metadata(&mut self, metadata: &BTreeMap<String, String>) -> Result<(), BagError> {
        let record = Metadata {
            name: METADATA_NAME.to_owned(),
            metadata: metadata.clone(),
        };
        self.mcap
            .write_metadata(&record)
            .map_err(|source| BagError::Write {
                path: self.path.clone(),
                source,
            })
    }

    /// The bag's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Writes one encoded message; `publish_time` is `log_time_ns` and the MCAP sequence
    /// counts the topic's messages from 0 (wrapping at 2^32). Flushes when the options say so
    /// (a message logged earlier than the first since the last flush never does).
    pub fn write(
        &mut self,
        topic: &str,
        type_name: &str,
        schema: &str,
        log_time_ns: u64,
        bytes: &[u8],
    ) -> Result<(), BagError> {
        let index = self.channel(topic, type_name, schema)?;
        let channel = &mut self.channels[index];
        let header = MessageHeader {
            channel_id: channel.id,
            sequence: channel.next_sequence,
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        self.mcap
            .write_to_known_channel(&header, bytes)
            .map_err(|source| BagError::Write {
                path: self.path.clone(),
                source,
            })?;
        channel.next_sequence = channel.next_sequence.wrapping_add(1);
        channel.count += 1;
        let since = *self.unflushed_since_ns.get_or_insert(log_time_ns);
        if log_time_ns.saturating_sub(since) >= self.options.flush_every_ns {
            self.flush()?;
        }
        Ok(())
    }

    /// Writes a pipeline message, logged at its header's stamp.
    pub fn write_msg<M: Message>(&mut self, topic: &Topic<M>, msg: &M) -> Result<(), BagError> {
        self.write_encoded(
            topic.name,
            M::TYPE_NAME,
            M::SCHEMA,
            msg.header().stamp_ns,
            msg,
        )
    }

    /// Writes a ROS message (e.g. a [`flatflow_msgs::viz`] type) logged at `log_time_ns`.
    pub fn write_ros<M: RosMessage>(
        &mut self,
        topic: &str,
        log_time_ns: u64,
        msg: &M,
    ) -> Result<(), BagError> {
        self.write_encoded(topic, M::TYPE_NAME, M::SCHEMA, log_time_ns, msg)
    }

    fn write_encoded<T: serde::Serialize>(
        &mut self,
        topic: &str,
        type_name: &str,
        schema: &str,
        log_time_ns: u64,
        msg: &T,
    ) -> Result<(), BagError> {
        let mut bytes = std::mem::take(&mut self.scratch);
        let result = encode_into(msg, &mut bytes)
            .map_err(|source| BagError::Encode {
                topic: topic.to_owned(),
                source,
            })
            .and_then(|()| self.write(topic, type_name, schema, log_time_ns, &bytes));
        self.scratch = bytes;
        result
    }

    /// Ends the current chunk and flushes the file to the OS: what was written so far
    /// survives the process being killed.
    pub fn flush(&mut self) -> Result<(), BagError> {
        self.mcap.flush().map_err(|source| BagError::Write {
            path: self.path.clone(),
            source,
        })?;
        self.unflushed_since_ns = None;
        Ok(())
    }

    /// Writes the summary and footer, syncs the file, and says what the bag holds.
    pub fn finish(self) -> Result<BagStats, BagError> {
        let Self {
            path,
            mut mcap,
            channels,
            ..
        } = self;
        let write_error = |source| BagError::Write {
            path: path.clone(),
            source,
        };
        let summary = mcap.finish().map_err(write_error)?;
        let file = mcap
            .into_inner()
            .into_inner()
            .map_err(|e| write_error(e.into_error().into()))?;
        file.sync_all().map_err(|e| write_error(e.into()))?;
        Ok(BagStats {
            topics: channels.into_iter().map(|c| (c.topic, c.count)).collect(),
            chunks: summary.chunk_indexes.len(),
        })
    }

    /// The index of the topic's channel, registering it (and its schema) on first use.
    fn channel(&mut self, topic: &str, type_name: &str, schema: &str) -> Result<usize, BagError> {
        if let Some(&index) = self.by_topic.get(topic) {
            let registered = &self.channels[index].type_name;
            if registered != type_name {
                return Err(BagError::TypeMismatch {
                    topic: topic.to_owned(),
                    registered: registered.clone(),
                    given: type_name.to_owned(),
                });
            }
            return Ok(index);
        }
        let write_error = |source: McapError| BagError::Write {
            path: self.path.clone(),
            source,
        };
        let schema_id = self
            .mcap
            .add_schema(type_name, SCHEMA_ENCODING, schema.as_bytes())
            .map_err(write_error)?;
        let qos = BTreeMap::from([(OFFERED_QOS_KEY.to_owned(), OFFERED_QOS_PROFILES.to_owned())]);
        let id = self
            .mcap
            .add_channel(schema_id, topic, MESSAGE_ENCODING, &qos)
            .map_err(write_error)?;
        self.channels.push(Channel {
            topic: topic.to_owned(),
            id,
            type_name: type_name.to_owned(),
            next_sequence: 0,
            count: 0,
        });
        self.by_topic
            .insert(topic.to_owned(), self.channels.len() - 1);
        Ok(self.channels.len() - 1)
    }
}

/// The MCAP writer options for these bag options: ROS 2 profile, zstd in the calling thread.
fn mcap_options(options: &BagWriterOptions) -> mcap::WriteOptions {
    let library = format!(
        "flatflow-bag/{} ({})",
        env!("CARGO_PKG_VERSION"),
        mcap::LIBRARY_IDENTIFIER
    );
    mcap::WriteOptions::new()
        .profile(PROFILE)
        .library(library)
        .compression(options.compress.then_some(mcap::Compression::Zstd))
        .compression_threads(0)
        .chunk_size(Some(options.chunk_size_bytes))
}

/// Creates the file and its parent directories.
fn create_file(path: &Path) -> Result<File, BagError> {
    let create_error = |source| BagError::Create {
        path: path.to_owned(),
        source,
    };
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        fs::create_dir_all(parent).map_err(create_error)?;
    }
    File::create(path).map_err(create_error)
}

#[cfg(test)]
mod tests {
    use super::*;
    use flatflow_msgs::{topics, viz, Measurement, TrueState};

    /// A bag with two pipeline topics and a derived one, as bytes.
    fn written_bag() -> Vec<u8> {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("qos.mcap");
        let mut bag = BagWriter::create(&path, &BTreeMap::new()).expect("creates");
        let measurement = Measurement::default();
        let state = TrueState::default();
        bag.write_msg(&topics::MEASUREMENT, &measurement)
            .expect("writes");
        bag.write_msg(&topics::TRUE_STATE, &state).expect("writes");
        let tf = viz::tf_from_true_state(&state);
        bag.write_ros(viz::TF_TOPIC, 0, &tf).expect("writes");
        bag.finish().expect("finishes");
        fs::read(&path).expect("reads back")
    }

    /// The `key: value` entries of a YAML block, by indentation, as (indent, key, value).
    fn yaml_entries(text: &str) -> Vec<(usize, String, String)> {
        let mut entries = Vec::new();
        for line in text.lines() {
            let item = line.strip_prefix("- ").unwrap_or(line);
            let indent = if line.starts_with("- ") {
                2
            } else {
                line.len() - line.trim_start().len()
            };
            let (key, value) = item
                .trim()
                .split_once(':')
                .expect("every line is `key: value`");
            entries.push((indent, key.to_owned(), value.trim().to_owned()));
        }
        entries
    }

    #[test]
    fn every_channel_offers_its_qos_as_rosbag2_writes_it() {
        let bytes = written_bag();
        let summary = mcap::Summary::read(&bytes)
            .expect("reads")
            .expect("has a summary");
        assert_eq!(summary.channels.len(), 3);
        for channel in summary.channels.values() {
            let qos = &channel.metadata[OFFERED_QOS_KEY];
            assert!(
                qos.starts_with("- ") && !qos.ends_with('\n'),
                "{}: one YAML list item",
                channel.topic
            );
            let entries = yaml_entries(qos);
            let top: Vec<(&str, &str)> = (entries.iter())
                .filter(|(indent, ..)| *indent == 2)
                .map(|(_, k, v)| (k.as_str(), v.as_str()))
                .collect();
            let keys: Vec<&str> = top.iter().map(|(k, _)| *k).collect();
            assert_eq!(
                keys,
                [
                    "history",
                    "depth",
                    "reliability",
                    "durability",
                    "deadline",
                    "lifespan",
                    "liveliness",
                    "liveliness_lease_duration",
                    "avoid_ros_namespace_conventions"
                ]
            );
            let value = |key: &str| top.iter().find(|(k, _)| *k == key).map(|(_, v)| *v);
            assert_eq!(value("history"), Some("keep_last"));
            assert_eq!(value("reliability"), Some("reliable"));
            assert_eq!(value("durability"), Some("volatile"));
            assert!(value("depth")
                .and_then(|d| d.parse::<u32>().ok())
                .is_some_and(|d| d > 0));
            let durations: Vec<&str> = (entries.iter())
                .filter(|(indent, ..)| *indent == 4)
                .map(|(_, k, _)| k.as_str())
                .collect();
            assert_eq!(durations, ["sec", "nsec", "sec", "nsec", "sec", "nsec"]);
        }
    }

    #[test]
    fn the_header_declares_the_ros2_profile() {
        let bytes = written_bag();
        let first = mcap::read::LinearReader::new(&bytes).expect("opens").next();
        match first {
            Some(Ok(mcap::records::Record::Header(header))) => assert_eq!(header.profile, "ros2"),
            other => panic!("the first record is not a header: {other:?}"),
        }
    }
}
