//! CDR codec (little endian, with the 4-byte encapsulation header ROS 2 uses).

use crate::Message;
use byteorder::LittleEndian;
use serde::{de::DeserializeOwned, Serialize};

/// Encapsulation header of plain little-endian CDR (`CDR_LE`).
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Why bytes could not become a message.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum MsgError {
    /// Fewer than 4 bytes, or an encapsulation other than CDR_LE.
    #[error("bad CDR encapsulation header {found:02x?} (expected {CDR_LE_HEADER:02x?})")]
    BadEncapsulation {
        /// The bytes found.
        found: Vec<u8>,
    },
    /// The CDR body did not decode as this type.
    #[error("malformed {type_name} payload: {reason}")]
    Malformed {
        /// Type expected.
        type_name: &'static str,
        /// What the decoder said.
        reason: String,
    },
    /// Bytes left over after the message.
    #[error("{type_name} payload has {extra} trailing bytes")]
    TrailingBytes {
        /// Type expected.
        type_name: &'static str,
        /// How many bytes were left.
        extra: usize,
    },
    /// A NaN or infinite value.
    #[error("{type_name} contains a non-finite value ({value}) at float #{index}")]
    NonFinite {
        /// Type.
        type_name: &'static str,
        /// Index among the message's floats.
        index: usize,
        /// The value.
        value: f64,
    },
    /// The encoder failed (cannot happen for the fixed-size types; kept to avoid a panic).
    #[error("encoding failed: {0}")]
    Encode(String),
}

/// Encodes a message (or any serde value) as CDR_LE with its encapsulation header.
pub fn encode<T: Serialize>(msg: &T) -> Vec<u8> {
    let mut out = Vec::with_capacity(256);
    encode_into(msg, &mut out).expect("CDR encoding of plain data into a Vec cannot fail");
    out
}

/// Encodes into a reusable buffer (cleared first).
pub fn encode_into<T: Serialize>(msg: &T, out: &mut Vec<u8>) -> Result<(), MsgError> {
    out.clear();
    out.extend_from_slice(&CDR_LE_HEADER);
    cdr_encoding::to_writer::<T, LittleEndian, _>(&mut *out, msg)
        .map_err(|e| MsgError::Encode(e.to_string()))
}

/// Decodes any serde value from CDR_LE bytes, without the finiteness check.
pub fn decode_any<T: DeserializeOwned>(
    bytes: &[u8],
    type_name: &'static str,
) -> Result<T, MsgError> {
    if bytes.len() < 4 || bytes[..4] != CDR_LE_HEADER {
        return Err(MsgError::BadEncapsulation {
            found: bytes[..bytes.len().min(4)].to_vec(),
        });
    }
    let body = &bytes[4..];
    let (value, used) =
        cdr_encoding::from_bytes::<T, LittleEndian>(body).map_err(|e| MsgError::Malformed {
            type_name,
            reason: e.to_string(),
        })?;
    // CDR may pad the end to the alignment of the last field; more than 7 bytes is garbage.
    let extra = body.len() - used;
    if extra > 7 || body[used..].iter().any(|&b| b != 0) {
        return Err(MsgError::TrailingBytes { type_name, extra });
    }
    Ok(value)
}

/// Decodes and validates a message: right encapsulation, right length, every float finite.
pub fn decode<M: Message>(bytes: &[u8]) -> Result<M, MsgError> {
    let msg: M = decode_any(bytes, M::TYPE_NAME)?;
    if let Some((index, value)) = msg.first_non_finite() {
        return Err(MsgError::NonFinite {
            type_name: M::TYPE_NAME,
            index,
            value,
        });
    }
    Ok(msg)
}
