//! Decoding a recorded message just enough: its stamp, and the content the derived
//! channels need.

use flatflow_msgs::{decode, topics, Message, MsgError, ReferenceWindow, Topic, TrueState};

/// A validated message of a pipeline topic.
#[derive(Debug)]
pub(crate) enum Decoded {
    /// A true state (source of `/tf` and the flown path).
    TrueState(TrueState),
    /// A raw reference window (source of the desired path).
    RawReference(Box<ReferenceWindow>),
    /// A shaped reference window (source of the shaped path).
    ShapedReference(Box<ReferenceWindow>),
    /// Any other message: only its stamp matters.
    Plain {
        /// Header stamp.
        stamp_ns: u64,
    },
}

impl Decoded {
    /// The header stamp, the message's log time.
    pub(crate) fn stamp_ns(&self) -> u64 {
        match self {
            Self::TrueState(m) => m.header.stamp_ns,
            Self::RawReference(w) | Self::ShapedReference(w) => w.header.stamp_ns,
            Self::Plain { stamp_ns } => *stamp_ns,
        }
    }
}

/// Decodes (and validates) bytes of `topic` with the topic's type; `None` for a topic this
/// recorder has no type for.
pub(crate) fn decode_for(topic: &str, bytes: &[u8]) -> Option<Result<Decoded, MsgError>> {
    use topics::*;
    Some(match topic {
        t if t == TRUE_STATE.name => typed(TRUE_STATE, bytes).map(Decoded::TrueState),
        t if t == REFERENCE_RAW.name => {
            typed(REFERENCE_RAW, bytes).map(|w| Decoded::RawReference(Box::new(w)))
        }
        t if t == REFERENCE_SHAPED.name => {
            typed(REFERENCE_SHAPED, bytes).map(|w| Decoded::ShapedReference(Box::new(w)))
        }
        t if t == MEASUREMENT.name => plain(MEASUREMENT, bytes),
        t if t == CLOCK.name => plain(CLOCK, bytes),
        t if t == FLAT_STATE.name => plain(FLAT_STATE, bytes),
        t if t == COMMAND.name => plain(COMMAND, bytes),
        t if t == CONTROLLER_DIAG.name => plain(CONTROLLER_DIAG, bytes),
        t if t == TIMING.name => plain(TIMING, bytes),
        t if t == REPORT.name => plain(REPORT, bytes),
        t if t == REALTIME.name => plain(REALTIME, bytes),
        _ => return None,
    })
}

/// Decodes with the type of `topic` (the topic argument only ties the type).
fn typed<M: Message>(_topic: Topic<M>, bytes: &[u8]) -> Result<M, MsgError> {
    decode::<M>(bytes)
}

fn plain<M: Message>(topic: Topic<M>, bytes: &[u8]) -> Result<Decoded, MsgError> {
    typed(topic, bytes).map(|m| Decoded::Plain {
        stamp_ns: m.header().stamp_ns,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use flatflow_msgs::{encode, Clock, SeqStamp};

    #[test]
    fn every_pipeline_topic_has_a_decoder() {
        for info in topics::ALL {
            assert!(
                matches!(
                    decode_for(info.name, &[]),
                    Some(Err(MsgError::BadEncapsulation { .. }))
                ),
                "{}",
                info.name
            );
        }
        assert!(decode_for("/not/a/topic", &[]).is_none());
    }

    #[test]
    fn the_stamp_comes_from_the_header() {
        let clock = Clock {
            header: SeqStamp {
                seq: 4,
                stamp_ns: 123,
            },
            ..Default::default()
        };
        let decoded = decode_for(topics::CLOCK.name, &encode(&clock)).expect("known");
        assert_eq!(decoded.expect("valid").stamp_ns(), 123);
        let wrong_type = decode_for(topics::COMMAND.name, &encode(&clock)).expect("known");
        assert!(matches!(wrong_type, Err(MsgError::Malformed { .. })));
    }
}
