//! Watching a live flight. A [`Watch`] takes what a listener hears on the bus, checks it
//! like the logger does, and passes it on to a Foxglove live view
//! ([`foxglove::FoxgloveView`]: the bag's channels, derived ones included, from the same
//! [`flatflow_msgs::derived`] code as the bag) and to a [`status::Status`]. It only listens:
//! no hello, no report, so a flight watched is the flight unwatched. Recorded flights are
//! served with the play bar's control instead ([`playback`]).
#![deny(missing_docs)]

pub mod foxglove;
pub mod playback;
pub mod status;

use flatflow_bus::{Bus, BusError, RawSubscriber};
use flatflow_msgs::checked::{CheckedTopics, Decoded};
use flatflow_msgs::derived::Deriver;
use flatflow_msgs::{topics, RunFacts};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

pub use foxglove::{Controls, FoxgloveView, LiveChannel, Playback, ViewError};
pub use status::Status;

/// Checks messages and passes the believed ones on.
#[derive(Debug)]
pub struct Watch {
    checked: CheckedTopics,
    viz: Deriver,
    view: Option<FoxgloveView>,
    status: Status,
    /// When the server time was last broadcast.
    time_sent: Option<Instant>,
}

/// The server time goes out at most this often: each broadcast takes a place in every
/// client's control queue, and the SDK drops a client whose control queue is full.
pub const TIME_PERIOD: Duration = Duration::from_millis(50);

impl Watch {
    /// A watch feeding `view` (if any), checking against the run's facts (if known: without
    /// them, ranges and sequence numbers only).
    pub fn new(view: Option<FoxgloveView>, run: Option<RunFacts>) -> Self {
        Self {
            checked: CheckedTopics::new(run),
            viz: Deriver::default(),
            view,
            status: Status::default(),
            time_sent: None,
        }
    }

    /// Broadcasts `stamp_ns` as the server time, unless one went out within [`TIME_PERIOD`].
    fn broadcast_time(&mut self, stamp_ns: u64) {
        let Some(view) = &self.view else { return };
        if self.time_sent.is_none_or(|t| t.elapsed() >= TIME_PERIOD) {
            self.time_sent = Some(Instant::now());
            view.broadcast_time(stamp_ns);
        }
    }

    /// Takes one message of a pipeline topic as it travels on the bus: checked, then sent
    /// to the view with the channels derived from it, and counted in the status.
    pub fn take(&mut self, topic: &str, bytes: &[u8]) {
        let Some((info, Ok(decoded))) = self.checked.decode(topic, bytes) else {
            self.status.refuse();
            return;
        };
        self.status.take(&decoded);
        let Some(view) = &mut self.view else {
            return;
        };
        let stamp = decoded.stamp_ns();
        view.log(info.name, stamp, bytes);
        for d in self.viz.derive(&decoded) {
            view.log(d.channel.topic, d.stamp_ns, &d.bytes);
        }
        if let Decoded::Clock(_) = decoded {
            self.broadcast_time(stamp);
        }
    }

    /// The status so far.
    pub fn status(&mut self) -> &Status {
        self.status.update_latency();
        &self.status
    }

    /// The view, if any.
    pub fn view(&self) -> Option<&FoxgloveView> {
        self.view.as_ref()
    }

    /// Sends the paths that grew since their last publication, and returns the final status
    /// and the view (still serving, so a viewer keeps what it has).
    pub fn finish(mut self) -> (Status, Option<FoxgloveView>) {
        if let Some(view) = &mut self.view {
            for d in self.viz.finish() {
                view.log(d.channel.topic, d.stamp_ns, &d.bytes);
            }
        }
        self.status.update_latency();
        (self.status, self.view)
    }
}

/// How often [`watch`] hands the status to its callback.
pub const STATUS_PERIOD: Duration = Duration::from_millis(500);
/// Where stderr is not a terminal, one status line per this many [`STATUS_PERIOD`]s (5 s).
pub const QUIET_EVERY: u64 = 10;
/// After the END clock, how long a standalone viewer waits for reports still missing.
pub const END_GRACE: Duration = Duration::from_secs(3);
/// How long a standalone viewer that heard a flight waits in silence before it decides the
/// flight is gone (its END clock lost, or its router gone).
pub const SILENCE: Duration = Duration::from_secs(10);

/// A subscriber to every recorded topic of `bus` (create it before the flight starts to
/// hear it from its first message).
pub fn subscribe_all<B: Bus>(bus: &B) -> Result<B::Raw, BusError> {
    let names: Vec<&'static str> = topics::ALL.iter().map(|t| t.name).collect();
    bus.raw_subscriber(&names)
}

/// Feeds `w` from `sub` until `stop` is set or, with `until_end` (a standalone viewer), the
/// flight is over: its END clock and every publishing service's report heard, [`END_GRACE`]
/// after the END clock, or [`SILENCE`] after the last message. Calls `status` every
/// [`STATUS_PERIOD`]. What is queued when it stops is still taken.
pub fn watch(
    mut sub: impl RawSubscriber,
    w: &mut Watch,
    stop: &AtomicBool,
    until_end: bool,
    mut status: impl FnMut(&Status),
) -> Result<(), BusError> {
    let reports = flatflow_msgs::graph::publishing().count() as u64;
    let (mut last_status, mut heard, mut ended) = (Instant::now(), None::<Instant>, None);
    while !stop.load(Ordering::SeqCst) {
        if let Some(sample) = sub.recv_timeout(Duration::from_millis(50))? {
            w.take(sample.topic, &sample.bytes);
            heard = Some(Instant::now());
        }
        if last_status.elapsed() >= STATUS_PERIOD {
            last_status = Instant::now();
            status(w.status());
        }
        if w.status.ended {
            ended.get_or_insert_with(Instant::now);
        }
        let over = ended.is_some_and(|t| w.status.reports >= reports || t.elapsed() >= END_GRACE)
            || heard.is_some_and(|t| t.elapsed() >= SILENCE);
        if until_end && over {
            break;
        }
    }
    while let Some(sample) = sub.recv_timeout(Duration::from_millis(1))? {
        w.take(sample.topic, &sample.bytes);
    }
    Ok(())
}
