//! MCAP bags of flatflow messages, following the ROS 2 MCAP conventions: schemas in the
//! `ros2msg` encoding, messages in `cdr`, profile `ros2`, so that Foxglove and the ROS 2
//! tooling read them as they would a `rosbag2` recording.
//!
//! [`BagWriter`] writes zstd-compressed chunks of bounded size and ends the current chunk every
//! few messages or bytes, so that a recorder killed with SIGKILL leaves a file whose complete
//! chunks [`Bag::open`] still reads (it reports `truncated`). The pipeline metadata (what the
//! writer is given: for a run, its configuration with the seed, the version and the
//! transport) travels in one MCAP Metadata record named [`METADATA_NAME`].
#![deny(missing_docs)]

pub mod compare;
mod read;
mod write;

pub use read::{Bag, RawMessage};
pub use write::{BagStats, BagWriter, BagWriterOptions};

use flatflow_msgs::MsgError;
use std::path::PathBuf;

/// MCAP profile of the bags.
pub const PROFILE: &str = "ros2";
/// MCAP schema encoding of the bags' schemas.
pub const SCHEMA_ENCODING: &str = "ros2msg";
/// MCAP message encoding of the bags' messages.
pub const MESSAGE_ENCODING: &str = "cdr";
/// Name of the MCAP Metadata record holding the run's metadata.
pub const METADATA_NAME: &str = "flatflow";

/// Why a bag could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    /// The bag file or its directory could not be created.
    #[error("cannot create bag {path}: {source}")]
    Create {
        /// The bag.
        path: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
    /// Writing to the bag failed.
    #[error("cannot write bag {path}: {source}")]
    Write {
        /// The bag.
        path: PathBuf,
        /// What the MCAP writer said.
        source: mcap::McapError,
    },
    /// A [`BagWriterOptions`] field is zero.
    #[error("bag writer option {name} must be > 0 (is {value})")]
    BadOption {
        /// The field.
        name: &'static str,
        /// Its value.
        value: u64,
    },
    /// A message could not be encoded.
    #[error("cannot encode a message for topic {topic}: {source}")]
    Encode {
        /// The topic.
        topic: String,
        /// What the encoder said.
        source: MsgError,
    },
    /// A topic was written with two different types.
    #[error("topic {topic} carries {registered}, cannot write a {given} to it")]
    TypeMismatch {
        /// The topic.
        topic: String,
        /// The type it was first written with.
        registered: String,
        /// The type given now.
        given: String,
    },
    /// There is no file at this path.
    #[error("no bag at {path}")]
    NotFound {
        /// The path.
        path: PathBuf,
    },
    /// The file exists but could not be read.
    #[error("cannot read bag {path}: {source}")]
    Read {
        /// The bag.
        path: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
    /// The file does not start with the MCAP magic.
    #[error("{path} is not an MCAP file (found {found:02x?} where the MCAP magic should be)")]
    NotMcap {
        /// The file.
        path: PathBuf,
        /// Its first bytes (at most 8).
        found: Vec<u8>,
    },
    /// A complete record of the file is damaged (not a cut at the end: that is `truncated`).
    #[error("bag {path} is corrupt: {source}")]
    Corrupt {
        /// The bag.
        path: PathBuf,
        /// What the MCAP reader said.
        source: mcap::McapError,
    },
    /// A topic holds messages of another type than the one asked for.
    #[error("topic {topic} carries {found}, not {expected}")]
    WrongType {
        /// The topic.
        topic: String,
        /// The type asked for.
        expected: &'static str,
        /// The type in the bag.
        found: String,
    },
    /// A message of a topic did not decode.
    #[error("message #{index} of topic {topic} does not decode: {source}")]
    Decode {
        /// The topic.
        topic: String,
        /// Index of the message among that topic's messages, from 0.
        index: usize,
        /// What the decoder said.
        source: MsgError,
    },
}

#[cfg(test)]
mod tests {
    /// Errors cross threads and convert into `anyhow::Error`.
    #[test]
    fn errors_are_send_and_sync() {
        fn check<T: Send + Sync + 'static + std::error::Error>() {}
        check::<super::BagError>();
    }
}
