//! Reading bags: [`Bag`].

use crate::{BagError, METADATA_NAME};
use flatflow_msgs::viz::RosMessage;
use flatflow_msgs::{decode, decode_any, Message, MsgError, Topic};
use mcap::records::{self, ChunkHeader, Record};
use mcap::{McapError, McapResult};
use std::collections::{BTreeMap, HashMap};
use std::path::Path;

/// A message as stored in a bag.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawMessage {
    /// Topic.
    pub topic: String,
    /// ROS 2 type name of the topic's schema (empty when the channel has none).
    pub type_name: String,
    /// MCAP log time.
    pub log_time_ns: u64,
    /// MCAP sequence (per-topic counter in flatflow bags).
    pub sequence: u32,
    /// The encoded message.
    pub data: Vec<u8>,
}

/// A bag read into memory.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Bag {
    /// Every message, in file order.
    pub messages: Vec<RawMessage>,
    /// The run's metadata (the Metadata record named [`METADATA_NAME`]).
    pub metadata: BTreeMap<String, String>,
    /// Schema text of every type used by a channel, by type name.
    pub schemas: BTreeMap<String, String>,
    /// True when the file ends early (a recorder killed mid-write): `messages` then holds
    /// every message of the complete chunks.
    pub truncated: bool,
}

impl Bag {
    /// Reads the whole bag. A file cut short opens with `truncated` set; a missing file, a
    /// file that is not MCAP and a damaged complete record are errors.
    pub fn open(path: &Path) -> Result<Self, BagError> {
        let bytes = std::fs::read(path).map_err(|source| match source.kind() {
            std::io::ErrorKind::NotFound => BagError::NotFound {
                path: path.to_owned(),
            },
            _ => BagError::Read {
                path: path.to_owned(),
                source,
            },
        })?;
        if !bytes.starts_with(mcap::MAGIC) {
            let found = bytes[..bytes.len().min(mcap::MAGIC.len())].to_vec();
            return Err(BagError::NotMcap {
                path: path.to_owned(),
                found,
            });
        }
        let mut loader = Loader::default();
        let truncated = loader.load(&bytes).map_err(|source| BagError::Corrupt {
            path: path.to_owned(),
            source,
        })?;
        Ok(Self {
            truncated,
            ..loader.bag
        })
    }

    /// Number of messages per topic.
    pub fn topics(&self) -> BTreeMap<String, usize> {
        let mut counts = BTreeMap::new();
        for m in &self.messages {
            *counts.entry(m.topic.clone()).or_insert(0) += 1;
        }
        counts
    }

    /// The messages of one topic, in file order.
    pub fn on<'a>(&'a self, topic: &'a str) -> impl Iterator<Item = &'a RawMessage> + 'a {
        self.messages.iter().filter(move |m| m.topic == topic)
    }

    /// Decodes (and validates) every message of a pipeline topic; none if it is absent.
    pub fn decode<M: Message>(&self, topic: &Topic<M>) -> Result<Vec<M>, BagError> {
        self.decode_with(topic.name, M::TYPE_NAME, decode::<M>)
    }

    /// Decodes every message of a ROS topic (e.g. `/tf`); none if it is absent.
    pub fn decode_ros<M: RosMessage>(&self, topic: &str) -> Result<Vec<M>, BagError> {
        self.decode_with(topic, M::TYPE_NAME, |b| decode_any::<M>(b, M::TYPE_NAME))
    }

    fn decode_with<T>(
        &self,
        topic: &str,
        type_name: &'static str,
        decode: impl Fn(&[u8]) -> Result<T, MsgError>,
    ) -> Result<Vec<T>, BagError> {
        self.on(topic)
            .enumerate()
            .map(|(index, m)| {
                if m.type_name != type_name {
                    return Err(BagError::WrongType {
                        topic: topic.to_owned(),
                        expected: type_name,
                        found: m.type_name.clone(),
                    });
                }
                decode(&m.data).map_err(|source| BagError::Decode {
                    topic: topic.to_owned(),
                    index,
                    source,
                })
            })
            .collect()
    }
}

/// Collects a bag from the records of an MCAP file.
#[derive(Default)]
struct Loader {
    /// Schema id -> (type name, text).
    schemas: HashMap<u16, (String, String)>,
    /// Channel id -> (topic, type name).
    channels: HashMap<u16, (String, String)>,
    bag: Bag,
    past_data_end: bool,
}

impl Loader {
    /// Reads every record of the file; `Ok(true)` when it ends early. Chunks are read only
    /// when complete, so a cut loses the last partial chunk and nothing before it.
    fn load(&mut self, bytes: &[u8]) -> McapResult<bool> {
        for record in mcap::read::LinearReader::new(bytes)? {
            match record {
                Ok(record) => self.on_record(record)?,
                Err(err) if is_cut(&err, bytes.len()) => return Ok(true),
                Err(err) => return Err(err),
            }
        }
        Ok(false)
    }

    fn on_record(&mut self, record: Record<'_>) -> McapResult<()> {
        if self.past_data_end {
            return Ok(()); // the summary repeats schemas and channels
        }
        match record {
            Record::Schema { header, data } => {
                let text = String::from_utf8_lossy(&data).into_owned();
                self.schemas.insert(header.id, (header.name, text));
            }
            Record::Channel(channel) => self.add_channel(channel)?,
            Record::Message { header, data } => self.add_message(header, data.into_owned())?,
            Record::Chunk { header, data } => self.read_chunk(header, &data)?,
            Record::Metadata(m) if m.name == METADATA_NAME => self.bag.metadata.extend(m.metadata),
            Record::DataEnd(_) => self.past_data_end = true,
            _ => {}
        }
        Ok(())
    }

    fn read_chunk(&mut self, header: ChunkHeader, data: &[u8]) -> McapResult<()> {
        for record in mcap::read::ChunkReader::new(header, data)? {
            self.on_record(record?)?;
        }
        Ok(())
    }

    fn add_channel(&mut self, channel: records::Channel) -> McapResult<()> {
        let type_name = match channel.schema_id {
            0 => String::new(),
            id => {
                let (name, text) = self
                    .schemas
                    .get(&id)
                    .ok_or_else(|| McapError::UnknownSchema(channel.topic.clone(), id))?;
                self.bag.schemas.insert(name.clone(), text.clone());
                name.clone()
            }
        };
        self.channels.insert(channel.id, (channel.topic, type_name));
        Ok(())
    }

    fn add_message(&mut self, header: records::MessageHeader, data: Vec<u8>) -> McapResult<()> {
        let (topic, type_name) =
            self.channels
                .get(&header.channel_id)
                .ok_or(McapError::UnknownChannel(
                    header.sequence,
                    header.channel_id,
                ))?;
        self.bag.messages.push(RawMessage {
            topic: topic.clone(),
            type_name: type_name.clone(),
            log_time_ns: header.log_time,
            sequence: header.sequence,
            data,
        });
        Ok(())
    }
}

/// Whether a read error means the file ends early: the reader ran out of bytes, or a record
/// claims more bytes than the file has (a chunk still being written has a placeholder length).
fn is_cut(err: &McapError, file_len: usize) -> bool {
    match err {
        McapError::UnexpectedEof => true,
        McapError::RecordTooLarge { len, .. } => *len > file_len as u64,
        _ => false,
    }
}
