//! Publishing a bag's recorded topics onto a bus (`flatflow replay`), at the recorded pace or
//! as fast as the transport takes them, until done or interrupted; with a Foxglove view, the
//! view's play bar drives the playback ([`crate::review`]) and the bus hears what it plays.

use crate::dynamic::TopicPublishers;
use crate::endpoint::Endpoint;
use crate::flight::interrupt_flag;
use crate::review::{self, Recording, Served, Serving};
use crate::{Interruption, Result, RuntimeError};
use flatflow_bag::{Bag, RawMessage};
use flatflow_bus::Bus;
use flatflow_bus_iceoryx2::IceoryxBus;
use flatflow_bus_zenoh::ZenohBus;
use flatflow_liveview::playback::Timeline;
use flatflow_msgs::{decode, topics, Report};
use std::path::Path;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// What is played and how fast.
#[derive(Debug, Clone)]
pub struct Playback {
    /// Relative to the recorded simulated time; 0 is as fast as the transport takes it.
    pub speed: f64,
    /// Only these topics (every recorded pipeline topic when empty).
    pub topics: Vec<String>,
    /// Only the end-of-run reports of these services (every recorded one when empty).
    pub reports_from: Vec<String>,
    /// The pause after creating the publishers, for subscribers to attach.
    pub startup: Duration,
}

impl Playback {
    /// A speed that is a finite number >= 0 and topics of the registry.
    pub fn check(&self) -> Result<()> {
        if !(self.speed >= 0.0 && self.speed.is_finite()) {
            return Err(RuntimeError::ReplaySpeed { speed: self.speed });
        }
        match self.topics.iter().find(|t| topics::info(t).is_none()) {
            Some(t) => Err(RuntimeError::UnknownTopic {
                topic: t.clone(),
                known: topics::ALL.iter().map(|t| t.name).collect(),
            }),
            None => Ok(()),
        }
    }
}

/// Replays the bag at `path` onto `endpoint`; returns the messages played.
pub fn replay(path: &Path, endpoint: &Endpoint, p: &Playback) -> Result<usize> {
    p.check()?;
    let bag = crate::open_bag(path)?;
    endpoint.prepare();
    match endpoint {
        Endpoint::Iceoryx2 { namespace } => play(&IceoryxBus::new(namespace)?, &bag, p),
        Endpoint::Zenoh(o) => play(&ZenohBus::open(o)?, &bag, p),
        Endpoint::Inproc => Err(RuntimeError::ReplayInproc),
    }
}

/// Serves `recordings` to Foxglove with the play bar's control; one recording without a
/// prefix is also published onto `endpoint` (unless in-process) as it plays.
pub fn replay_viewed(
    recordings: &[Recording],
    endpoint: &Endpoint,
    p: &Playback,
    serving: &Serving,
) -> Result<Served> {
    p.check()?;
    let onto_bus = !matches!(endpoint, Endpoint::Inproc);
    if onto_bus && (recordings.len() != 1 || !recordings[0].prefix.is_empty()) {
        return Err(RuntimeError::SeveralOntoBus);
    }
    // Derived channels are the view's: they stay whatever topics are chosen.
    let keep = |m: &RawMessage| topics::info(&m.topic).is_none() || chosen_one(p, m);
    let (timeline, channels) = review::timeline_of(recordings, &keep)?;
    endpoint.prepare();
    match endpoint {
        Endpoint::Iceoryx2 { namespace } => serve_onto(
            &IceoryxBus::new(namespace)?,
            timeline,
            &channels,
            p,
            serving,
        ),
        Endpoint::Zenoh(o) => serve_onto(&ZenohBus::open(o)?, timeline, &channels, p, serving),
        Endpoint::Inproc => review::serve(timeline, &channels, serving, |_| Ok(())),
    }
}

fn serve_onto<B: Bus>(
    bus: &B,
    timeline: Timeline,
    channels: &[flatflow_liveview::LiveChannel],
    p: &Playback,
    serving: &Serving,
) -> Result<Served> {
    let mut pubs = TopicPublishers::new(bus)?;
    std::thread::sleep(p.startup);
    review::serve(timeline, channels, serving, |e| {
        match topics::info(&e.topic) {
            Some(_) => pubs.publish(&e.topic, &e.bytes),
            None => Ok(()),
        }
    })
}

fn reported_by(p: &Playback, bytes: &[u8]) -> bool {
    p.reports_from.is_empty()
        || decode::<Report>(bytes).is_ok_and(|r| p.reports_from.iter().any(|s| s == r.service()))
}

/// Publishes the chosen messages of `bag` onto `bus` in recorded order.
pub fn play<B: Bus>(bus: &B, bag: &Bag, p: &Playback) -> Result<usize> {
    let mut pubs = TopicPublishers::new(bus)?;
    std::thread::sleep(p.startup);
    let stop = interrupt_flag()?;
    let msgs = chosen(bag, p);
    let t0 = msgs
        .first()
        .map(|m| m.log_time_ns)
        .ok_or(RuntimeError::NothingToReplay)?;
    let start = Instant::now();
    for (i, m) in msgs.iter().enumerate() {
        if stop.load(Ordering::SeqCst) {
            let while_ = Interruption::Replaying {
                sent: i,
                of: msgs.len(),
            };
            return Err(RuntimeError::Interrupted { while_ });
        }
        if p.speed > 0.0 {
            let due = Duration::from_secs_f64((m.log_time_ns - t0) as f64 * 1e-9 / p.speed);
            if let Some(wait) = due.checked_sub(start.elapsed()) {
                std::thread::sleep(wait);
            }
        }
        pubs.publish(&m.topic, &m.data)?;
    }
    Ok(msgs.len())
}

/// A pipeline message of a chosen topic (and, for reports, of a chosen service).
fn chosen_one(p: &Playback, m: &RawMessage) -> bool {
    let chosen = p.topics.is_empty() || p.topics.contains(&m.topic);
    chosen && (m.topic != topics::REPORT.name || reported_by(p, &m.data))
}

/// The messages to play, in recorded order.
fn chosen<'b>(bag: &'b Bag, p: &Playback) -> Vec<&'b RawMessage> {
    let mut msgs: Vec<_> = (bag.messages.iter())
        .filter(|m| topics::info(&m.topic).is_some() && chosen_one(p, m))
        .collect();
    msgs.sort_by_key(|m| m.log_time_ns);
    msgs
}
