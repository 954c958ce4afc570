//! Topics handled by name at run time (replay, resim): typed publishers for every recorded
//! topic, and the floats of a message given its topic.

use anyhow::{anyhow, Result};
use flatflow_bus::{Bus, Publisher};
use flatflow_msgs::{decode, topics, Message, Topic};

/// One publisher per recorded topic.
pub struct TopicPublishers<B: Bus> {
    meas: B::Pub<flatflow_msgs::Measurement>,
    truth: B::Pub<flatflow_msgs::TrueState>,
    clock: B::Pub<flatflow_msgs::Clock>,
    flat: B::Pub<flatflow_msgs::FlatState>,
    raw: B::Pub<flatflow_msgs::ReferenceWindow>,
    shaped: B::Pub<flatflow_msgs::ReferenceWindow>,
    command: B::Pub<flatflow_msgs::Command>,
    diag: B::Pub<flatflow_msgs::ControllerDiag>,
    timing: B::Pub<flatflow_msgs::Timing>,
    report: B::Pub<flatflow_msgs::Report>,
    realtime: B::Pub<flatflow_msgs::RealtimeDiag>,
}

fn send<M: Message, P: Publisher<M>>(p: &mut P, t: Topic<M>, bytes: &[u8]) -> Result<()> {
    let m: M = decode(bytes).map_err(|e| anyhow!("{}: {e}", t.name))?;
    p.publish(m)?;
    Ok(())
}

impl<B: Bus> TopicPublishers<B> {
    /// A publisher on every recorded topic.
    pub fn new(bus: &B) -> Result<Self> {
        use topics::*;
        Ok(Self {
            meas: bus.publisher(MEASUREMENT)?,
            truth: bus.publisher(TRUE_STATE)?,
            clock: bus.publisher(CLOCK)?,
            flat: bus.publisher(FLAT_STATE)?,
            raw: bus.publisher(REFERENCE_RAW)?,
            shaped: bus.publisher(REFERENCE_SHAPED)?,
            command: bus.publisher(COMMAND)?,
            diag: bus.publisher(CONTROLLER_DIAG)?,
            timing: bus.publisher(TIMING)?,
            report: bus.publisher(REPORT)?,
            realtime: bus.publisher(REALTIME)?,
        })
    }

    /// Decodes `bytes` as the type of `topic` and publishes it. The publisher renumbers
    /// `seq` from 0 per topic, as the original publisher did.
    pub fn publish(&mut self, topic: &str, bytes: &[u8]) -> Result<()> {
        use topics::*;
        match topic {
            t if t == MEASUREMENT.name => send(&mut self.meas, MEASUREMENT, bytes),
            t if t == TRUE_STATE.name => send(&mut self.truth, TRUE_STATE, bytes),
            t if t == CLOCK.name => send(&mut self.clock, CLOCK, bytes),
            t if t == FLAT_STATE.name => send(&mut self.flat, FLAT_STATE, bytes),
            t if t == REFERENCE_RAW.name => send(&mut self.raw, REFERENCE_RAW, bytes),
            t if t == REFERENCE_SHAPED.name => send(&mut self.shaped, REFERENCE_SHAPED, bytes),
            t if t == COMMAND.name => send(&mut self.command, COMMAND, bytes),
            t if t == CONTROLLER_DIAG.name => send(&mut self.diag, CONTROLLER_DIAG, bytes),
            t if t == TIMING.name => send(&mut self.timing, TIMING, bytes),
            t if t == REPORT.name => send(&mut self.report, REPORT, bytes),
            t if t == REALTIME.name => send(&mut self.realtime, REALTIME, bytes),
            other => Err(anyhow!("no publisher for topic {other}")),
        }
    }
}

/// The floats of a message of `topic` (None for an unknown topic or bytes that do not decode).
pub fn floats_of(topic: &str, bytes: &[u8]) -> Option<Vec<f64>> {
    use topics::*;
    fn f<M: Message>(_t: Topic<M>, b: &[u8]) -> Option<Vec<f64>> {
        decode::<M>(b).ok().map(|m| m.floats())
    }
    match topic {
        t if t == MEASUREMENT.name => f(MEASUREMENT, bytes),
        t if t == TRUE_STATE.name => f(TRUE_STATE, bytes),
        t if t == FLAT_STATE.name => f(FLAT_STATE, bytes),
        t if t == REFERENCE_RAW.name => f(REFERENCE_RAW, bytes),
        t if t == REFERENCE_SHAPED.name => f(REFERENCE_SHAPED, bytes),
        t if t == COMMAND.name => f(COMMAND, bytes),
        t if t == CONTROLLER_DIAG.name => f(CONTROLLER_DIAG, bytes),
        t if t == CLOCK.name || t == TIMING.name || t == REPORT.name || t == REALTIME.name => {
            Some(Vec::new())
        }
        _ => None,
    }
}
