//! System messages: the start-up handshake and the end-of-run publication counts.

use crate::SeqStamp;
use serde::{Deserialize, Serialize};

#[cfg(feature = "iceoryx2")]
use iceoryx2::prelude::ZeroCopySend;

/// Longest service name a [`Hello`] or [`Report`] carries.
pub const SERVICE_NAME_LEN: usize = 16;
/// Longest topic name a [`TopicCount`] carries.
pub const TOPIC_NAME_LEN: usize = 32;
/// Most topics one [`Report`] lists.
pub const MAX_REPORTED_TOPICS: usize = 4;

/// NUL-padded copy of `s`, cut at `N` bytes.
pub fn fixed_name<const N: usize>(s: &str) -> [u8; N] {
    let mut out = [0u8; N];
    for (o, b) in out.iter_mut().zip(s.bytes()) {
        *o = b;
    }
    out
}

/// The text of a NUL-padded name (invalid UTF-8 shows as an empty string).
pub fn name_str(bytes: &[u8]) -> &str {
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    std::str::from_utf8(&bytes[..end]).unwrap_or("")
}

/// A service announcing itself at start-up, with whom it has heard from.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "iceoryx2", derive(ZeroCopySend))]
#[cfg_attr(feature = "iceoryx2", type_name("flatflow_msgs/msg/Hello"))]
pub struct Hello {
    /// Header (stamp 0: sent before simulated time starts).
    pub header: SeqStamp,
    /// Service name.
    pub service: [u8; SERVICE_NAME_LEN],
    /// Bit per service ([`crate::service_bit`]) the sender has received a hello from.
    pub heard: u8,
    /// 1 in the plant's last hello: everyone has heard everyone, the run starts.
    pub go: u8,
}

impl Hello {
    /// A hello from `service` that has heard nobody yet.
    pub fn from(service: &str) -> Self {
        Self {
            header: SeqStamp::default(),
            service: fixed_name(service),
            heard: 0,
            go: 0,
        }
    }
    /// The service name.
    pub fn service(&self) -> &str {
        name_str(&self.service)
    }
}

/// Messages published on one topic.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "iceoryx2", derive(ZeroCopySend))]
#[cfg_attr(feature = "iceoryx2", type_name("flatflow_msgs/msg/TopicCount"))]
pub struct TopicCount {
    /// Topic name.
    pub topic: [u8; TOPIC_NAME_LEN],
    /// Messages published.
    pub published: u64,
}

/// Messages a service received on one topic and refused.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "iceoryx2", derive(ZeroCopySend))]
#[cfg_attr(feature = "iceoryx2", type_name("flatflow_msgs/msg/TopicRejections"))]
pub struct TopicRejections {
    /// Topic name.
    pub topic: [u8; TOPIC_NAME_LEN],
    /// Bytes that did not decode (form: encoding, length, non-finite floats).
    pub malformed: u64,
    /// Decoded but not believed ([`crate::plausible`]).
    pub implausible: u64,
}

/// What a service published over the run, and what it refused, sent once when it ends.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "iceoryx2", derive(ZeroCopySend))]
#[cfg_attr(feature = "iceoryx2", type_name("flatflow_msgs/msg/Report"))]
pub struct Report {
    /// Header (stamp: end of the run).
    pub header: SeqStamp,
    /// Service name.
    pub service: [u8; SERVICE_NAME_LEN],
    /// Valid entries of `counts`.
    pub len: u32,
    /// Per-topic counts.
    pub counts: [TopicCount; MAX_REPORTED_TOPICS],
    /// Valid entries of `rejected`.
    pub rejected_len: u32,
    /// Per subscribed topic, what was refused.
    pub rejected: [TopicRejections; MAX_REPORTED_TOPICS],
}

impl Report {
    /// A report of `service` at `stamp_ns`: published counts per topic, and (topic,
    /// malformed, implausible) per subscribed topic; entries beyond the capacity are dropped.
    pub fn new(
        service: &str,
        stamp_ns: u64,
        counts: &[(&str, u64)],
        rejected: &[(&str, u64, u64)],
    ) -> Self {
        let mut r = Self {
            header: SeqStamp::at(stamp_ns),
            service: fixed_name(service),
            ..Default::default()
        };
        for (slot, (topic, n)) in r.counts.iter_mut().zip(counts) {
            *slot = TopicCount {
                topic: fixed_name(topic),
                published: *n,
            };
            r.len += 1;
        }
        for (slot, (topic, malformed, implausible)) in r.rejected.iter_mut().zip(rejected) {
            *slot = TopicRejections {
                topic: fixed_name(topic),
                malformed: *malformed,
                implausible: *implausible,
            };
            r.rejected_len += 1;
        }
        r
    }
    /// The service name.
    pub fn service(&self) -> &str {
        name_str(&self.service)
    }
    /// (topic, published) pairs.
    pub fn entries(&self) -> impl Iterator<Item = (&str, u64)> {
        self.counts
            .iter()
            .take(self.len as usize)
            .map(|c| (name_str(&c.topic), c.published))
    }
    /// (topic, malformed, implausible) per subscribed topic.
    pub fn rejections(&self) -> impl Iterator<Item = (&str, u64, u64)> {
        self.rejected
            .iter()
            .take(self.rejected_len as usize)
            .map(|r| (name_str(&r.topic), r.malformed, r.implausible))
    }
}

message!(Hello, schema!("Hello.msg"), |_m| Vec::new());
message!(
    Report,
    schema!("Report.msg", "TopicCount", "TopicRejections"),
    |_m| Vec::new()
);

#[cfg(test)]
mod tests {
    use super::*;
    use crate::service_bit;

    #[test]
    fn names_round_trip_and_reports_list_their_topics() {
        assert_eq!(Hello::from("controller").service(), "controller");
        assert_eq!(service_bit("logger"), 1);
        assert_eq!(service_bit("plant"), 1 << 5);
        assert_eq!(service_bit("stranger"), 0);
        assert_eq!(name_str(&fixed_name::<4>("toolong")), "tool");
        let r = Report::new(
            "plant",
            7,
            &[("/plant/measurement", 701), ("/plant/clock", 71)],
            &[("/controller/command", 2, 5)],
        );
        assert_eq!(
            r.entries().collect::<Vec<_>>(),
            vec![("/plant/measurement", 701), ("/plant/clock", 71)]
        );
        assert_eq!(
            r.rejections().collect::<Vec<_>>(),
            vec![("/controller/command", 2, 5)]
        );
        let back: Report = crate::decode(&crate::encode(&r)).unwrap();
        assert_eq!(back, r);
    }
}
