//! Decoding a message of a named topic and checking it ([`Checker`]): its stamp, and the
//! content the derived channels ([`crate::derived`]) and a live status need. The logger and
//! the live view read the bus through this.

use crate::{
    decode, topics, Checker, Clock, Implausible, Message, MsgError, RealtimeDiag, ReferenceWindow,
    Report, RunFacts, Topic, TopicInfo, TrueState,
};
use std::collections::BTreeMap;

/// What a listener of every topic keeps (the logger, the live view): one [`Checker`] per
/// topic, made on first use with the run's facts (if known).
#[derive(Debug, Default)]
pub struct CheckedTopics {
    run: Option<RunFacts>,
    checkers: BTreeMap<&'static str, Checker>,
}

impl CheckedTopics {
    /// Checkers against `run` (without: ranges and sequence numbers only).
    pub fn new(run: Option<RunFacts>) -> Self {
        Self {
            run,
            checkers: BTreeMap::new(),
        }
    }

    /// The topic's registry entry and its message decoded and checked by the topic's
    /// checker; `None` for a topic outside the registry.
    pub fn decode(
        &mut self,
        topic: &str,
        bytes: &[u8],
    ) -> Option<(TopicInfo, Result<Decoded, Refused>)> {
        let info = topics::info(topic)?;
        let run = self.run;
        let checker = (self.checkers)
            .entry(info.name)
            .or_insert_with(|| Checker::new(info.name, run));
        Some((*info, decode_for(info.name, bytes, checker)?))
    }
}

/// A validated message of a pipeline topic.
#[derive(Debug)]
pub enum Decoded {
    /// A true state (source of `/tf` and the flown path).
    TrueState(TrueState),
    /// A raw reference window (source of the desired path).
    RawReference(Box<ReferenceWindow>),
    /// A shaped reference window (source of the shaped path).
    ShapedReference(Box<ReferenceWindow>),
    /// A clock tick.
    Clock(Clock),
    /// The plant's real-time diagnostics of one tick.
    Realtime(RealtimeDiag),
    /// A service's end-of-run report.
    Report(Box<Report>),
    /// Any other message: only its stamp matters.
    Plain {
        /// Header stamp.
        stamp_ns: u64,
    },
}

impl Decoded {
    /// The header stamp, the message's log time.
    pub fn stamp_ns(&self) -> u64 {
        match self {
            Self::TrueState(m) => m.header.stamp_ns,
            Self::RawReference(w) | Self::ShapedReference(w) => w.header.stamp_ns,
            Self::Clock(m) => m.header.stamp_ns,
            Self::Realtime(m) => m.header.stamp_ns,
            Self::Report(m) => m.header.stamp_ns,
            Self::Plain { stamp_ns } => *stamp_ns,
        }
    }
}

/// Why a message is not recorded.
#[derive(Debug, thiserror::Error)]
pub enum Refused {
    /// The bytes did not decode as the topic's type.
    #[error(transparent)]
    Malformed(#[from] MsgError),
    /// Decoded, but not plausible.
    #[error("implausible: {0}")]
    Implausible(#[from] Implausible),
}

/// Decodes bytes of `topic` with the topic's type and checks them with `checker`; `None`
/// for a topic this recorder has no type for.
pub fn decode_for(
    topic: &str,
    bytes: &[u8],
    checker: &mut Checker,
) -> Option<Result<Decoded, Refused>> {
    use topics::*;
    Some(match topic {
        t if t == TRUE_STATE.name => checked(bytes, checker).map(Decoded::TrueState),
        t if t == REFERENCE_RAW.name => {
            checked(bytes, checker).map(|w| Decoded::RawReference(Box::new(w)))
        }
        t if t == REFERENCE_SHAPED.name => {
            checked(bytes, checker).map(|w| Decoded::ShapedReference(Box::new(w)))
        }
        t if t == CLOCK.name => checked(bytes, checker).map(Decoded::Clock),
        t if t == REALTIME.name => checked(bytes, checker).map(Decoded::Realtime),
        t if t == REPORT.name => checked(bytes, checker).map(|r| Decoded::Report(Box::new(r))),
        other => return topics::visit(other, Plain(bytes, checker)),
    })
}

fn checked<M: Message>(bytes: &[u8], checker: &mut Checker) -> Result<M, Refused> {
    let m = decode::<M>(bytes)?;
    checker.check(&m)?;
    Ok(m)
}

/// Any other topic: validated with its type, only the stamp kept.
struct Plain<'a, 'c>(&'a [u8], &'c mut Checker);

impl topics::Visit for Plain<'_, '_> {
    type Out = Result<Decoded, Refused>;
    fn visit<M: Message>(self, _: Topic<M>) -> Self::Out {
        checked::<M>(self.0, self.1).map(|m| Decoded::Plain {
            stamp_ns: m.header().stamp_ns,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{encode, SeqStamp};

    fn any() -> Checker {
        Checker::new("/any", None)
    }

    #[test]
    fn every_pipeline_topic_has_a_decoder() {
        for info in topics::ALL {
            assert!(
                matches!(
                    decode_for(info.name, &[], &mut any()),
                    Some(Err(Refused::Malformed(MsgError::BadEncapsulation { .. })))
                ),
                "{}",
                info.name
            );
        }
        assert!(decode_for("/not/a/topic", &[], &mut any()).is_none());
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
        let decoded = decode_for(topics::CLOCK.name, &encode(&clock), &mut any()).expect("known");
        assert_eq!(decoded.expect("valid").stamp_ns(), 123);
        let wrong_type = decode_for(topics::COMMAND.name, &encode(&clock), &mut any());
        assert!(matches!(
            wrong_type,
            Some(Err(Refused::Malformed(MsgError::Malformed { .. })))
        ));
        let phase_9 = Clock { phase: 9, ..clock };
        let refused = decode_for(topics::CLOCK.name, &encode(&phase_9), &mut any());
        assert!(matches!(refused, Some(Err(Refused::Implausible(_)))));
    }
}
