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
        t if t == TRUE_STATE.name => decode::<TrueState>(bytes).map(Decoded::TrueState),
        t if t == REFERENCE_RAW.name => {
            decode::<ReferenceWindow>(bytes).map(|w| Decoded::RawReference(Box::new(w)))
        }
        t if t == REFERENCE_SHAPED.name => {
            decode::<ReferenceWindow>(bytes).map(|w| Decoded::ShapedReference(Box::new(w)))
        }
        other => return topics::visit(other, Plain(bytes)),
    })
}

/// Any other topic: validated with its type, only the stamp kept.
struct Plain<'a>(&'a [u8]);

impl topics::Visit for Plain<'_> {
    type Out = Result<Decoded, MsgError>;
    fn visit<M: Message>(self, _: Topic<M>) -> Self::Out {
        decode::<M>(self.0).map(|m| Decoded::Plain {
            stamp_ns: m.header().stamp_ns,
        })
    }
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
