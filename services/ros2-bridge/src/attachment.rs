//! The attachment rmw_zenoh puts on every message (docs/design.md, "Publishers";
//! `AttachmentData::serialize_to_zbytes`): the sequence number, the
//! source timestamp and the publisher's GID, in zenoh-ext's serialization. hiroz 0.2.1
//! (attachment.rs) writes the same bytes.

/// Bytes of an attachment: 8 + 8 + 1 + 16.
pub const LEN: usize = 33;

/// The GID's length, written before it (zenoh-ext's LEB128 length of a sequence: one byte).
const GID_LEN: u8 = 16;

/// What rmw_zenoh attaches to a message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Attachment {
    /// The publisher's sequence number (rmw_zenoh's first is 1).
    pub seq: i64,
    /// When it was published: ns since the UNIX epoch (wall clock).
    pub stamp_ns: i64,
    /// The publisher's GID.
    pub gid: [u8; 16],
}

impl Attachment {
    /// The bytes: seq (i64, little-endian), stamp (i64, little-endian), the GID's length (16)
    /// and the GID.
    pub fn encode(&self) -> [u8; LEN] {
        let mut out = [0u8; LEN];
        out[..8].copy_from_slice(&self.seq.to_le_bytes());
        out[8..16].copy_from_slice(&self.stamp_ns.to_le_bytes());
        out[16] = GID_LEN;
        out[17..].copy_from_slice(&self.gid);
        out
    }

    /// The attachment in `bytes`, if they are one.
    pub fn parse(bytes: &[u8]) -> Option<Self> {
        if bytes.len() != LEN || bytes[16] != GID_LEN {
            return None;
        }
        let i64_at = |at: usize| {
            let mut b = [0u8; 8];
            b.copy_from_slice(&bytes[at..at + 8]);
            i64::from_le_bytes(b)
        };
        let mut gid = [0u8; 16];
        gid.copy_from_slice(&bytes[17..]);
        Some(Self {
            seq: i64_at(0),
            stamp_ns: i64_at(8),
            gid,
        })
    }
}

/// Now, ns since the UNIX epoch (0 before it, `i64::MAX` after 2262).
pub fn unix_now_ns() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Attachment {
        Attachment {
            seq: 7,
            stamp_ns: 1_700_000_000_123_456_789,
            gid: std::array::from_fn(|i| i as u8 * 17),
        }
    }

    #[test]
    fn the_bytes_are_zenoh_exts_serialization() {
        let a = sample();
        let mut ser = zenoh_ext::ZSerializer::new();
        ser.serialize(a.seq);
        ser.serialize(a.stamp_ns);
        ser.serialize(a.gid);
        let theirs = ser.finish().to_bytes().into_owned();
        assert_eq!(a.encode().as_slice(), theirs.as_slice());
        let ours = zenoh::bytes::ZBytes::from(a.encode().to_vec());
        let mut de = zenoh_ext::ZDeserializer::new(&ours);
        assert_eq!(de.deserialize::<i64>().unwrap(), a.seq);
        assert_eq!(de.deserialize::<i64>().unwrap(), a.stamp_ns);
        assert_eq!(de.deserialize::<[u8; 16]>().unwrap(), a.gid);
        assert!(de.done());
    }

    #[test]
    fn parse_reads_what_encode_writes_and_refuses_the_rest() {
        let a = sample();
        assert_eq!(Attachment::parse(&a.encode()), Some(a));
        let mut wrong_len = a.encode();
        wrong_len[16] = 15;
        assert_eq!(Attachment::parse(&wrong_len), None);
        assert_eq!(Attachment::parse(&a.encode()[..32]), None);
        assert_eq!(Attachment::parse(&[]), None);
    }

    #[test]
    fn now_is_after_2020() {
        assert!(unix_now_ns() > 1_577_836_800_000_000_000);
    }
}
