//! Reading bags: [`Bag`].

use crate::{BagError, METADATA_NAME};
use flatflow_msgs::viz::RosMessage;
use flatflow_msgs::{decode, decode_any, Message, MsgError, Topic};
use mcap::records::{self, op, ChunkHeader, Record};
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
        Self::from_bytes(&bytes, path)
    }

    /// Reads a bag from its bytes (`path` names it in errors); what [`Bag::open`] does
    /// after reading the file.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Self, BagError> {
        if !bytes.starts_with(mcap::MAGIC) {
            let found = bytes[..bytes.len().min(mcap::MAGIC.len())].to_vec();
            return Err(BagError::NotMcap {
                path: path.to_owned(),
                found,
            });
        }
        let mut loader = Loader::default();
        let truncated = loader.load(bytes).map_err(|source| BagError::Corrupt {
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

/// The records a bag reads at the top level of the file, and inside a chunk.
const AT_TOP: [u8; 6] = [
    op::SCHEMA,
    op::CHANNEL,
    op::MESSAGE,
    op::CHUNK,
    op::METADATA,
    op::DATA_END,
];
const IN_CHUNK: [u8; 3] = [op::SCHEMA, op::CHANNEL, op::MESSAGE];

/// The largest decompressed chunk a bag may hold (ours are at most 8 MiB; other writers'
/// are of the same order).
const MAX_CHUNK_BYTES: u64 = 256 << 20;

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
    /// Reads every record of the file; `Ok(true)` when it ends early (no footer, or a last
    /// record cut short). The records are walked here, each length checked against what is
    /// left, and only the kinds a bag needs go to mcap's parser (its attachment parser
    /// panicked on a short record: found by fuzzing, target `bag`).
    fn load(&mut self, bytes: &[u8]) -> McapResult<bool> {
        let mut rest = bytes.strip_prefix(mcap::MAGIC).ok_or(McapError::BadMagic)?;
        loop {
            let Some((op, body, after)) = split_record(rest) else {
                return Ok(true);
            };
            if op == op::FOOTER {
                // Then the closing magic: a file cut inside it is cut.
                return match after {
                    a if a.starts_with(mcap::MAGIC) => Ok(false),
                    a if mcap::MAGIC.starts_with(a) => Ok(true),
                    _ => Err(McapError::BadMagic),
                };
            }
            self.parse(op, body, &AT_TOP)?;
            rest = after;
        }
    }

    /// Parses one record if it is of a kind `read` lists; skips the others (indexes,
    /// statistics, attachments: the bag is read front to back).
    fn parse(&mut self, op: u8, body: &[u8], read: &[u8]) -> McapResult<()> {
        match read.contains(&op) {
            true => self.on_record(mcap::read::parse_record(op, body)?),
            false => Ok(()),
        }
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

    /// Decompresses a chunk (bounded by its header's size, checked against its CRC) and
    /// reads its records, each bounded by what is left of the chunk. Done here because mcap's
    /// chunk reader reserves whatever length a record inside claims before reading it: a
    /// forged length exhausted memory or panicked (found by fuzzing, target `bag`).
    fn read_chunk(&mut self, header: ChunkHeader, data: &[u8]) -> McapResult<()> {
        if header.uncompressed_size > MAX_CHUNK_BYTES {
            return Err(McapError::ChunkTooLarge(header.uncompressed_size));
        }
        let size = header.uncompressed_size as usize;
        let records: std::borrow::Cow<[u8]> = match header.compression.as_str() {
            "" => data.into(),
            "zstd" => zstd::bulk::decompress(data, size)
                .map_err(|e| McapError::DecompressionError(e.to_string()))?
                .into(),
            other => return Err(McapError::UnsupportedCompression(other.into())),
        };
        if records.len() != size {
            let what = format!(
                "chunk holds {} bytes, its header says {size}",
                records.len()
            );
            return Err(McapError::DecompressionError(what));
        }
        let crc = crc32fast::hash(&records);
        if header.uncompressed_crc != 0 && crc != header.uncompressed_crc {
            return Err(McapError::BadChunkCrc {
                saved: header.uncompressed_crc,
                calculated: crc,
            });
        }
        let mut rest = &records[..];
        while !rest.is_empty() {
            let (op, body, after) = split_record(rest).ok_or(McapError::UnexpectedEoc)?;
            self.parse(op, body, &IN_CHUNK)?;
            rest = after;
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

/// The next record of `bytes`: (opcode, body, what follows); `None` when `bytes` ends
/// before the record does.
fn split_record(bytes: &[u8]) -> Option<(u8, &[u8], &[u8])> {
    let (&op, rest) = bytes.split_first()?;
    let len = u64::from_le_bytes(rest.get(..8)?.try_into().ok()?);
    let rest = &rest[8..];
    let len = usize::try_from(len).ok().filter(|&n| n <= rest.len())?;
    Some((op, &rest[..len], &rest[len..]))
}
