//! zenoh backend of the flatflow bus: CDR messages over TCP, within a host or across machines.
//!
//! # Key expressions and payloads
//! A topic `/plant/measurement` in namespace `<ns>` is the key expression
//! `flatflow/<ns>/plant/measurement` (the topic without its leading slash, after
//! `flatflow/<ns>`); the logger of another tool can subscribe to `flatflow/<ns>/**`.
//! Payloads are the CDR bytes of `flatflow_msgs::encode` (encapsulation header included,
//! encoding `application/cdr`): the same bytes the bag stores.
//!
//! # Connecting
//! [`ZenohOptions`] (mode, connect, listen, multicast scouting, namespace) maps onto a
//! `zenoh::Config`; see its documentation for one host (peers) and several machines
//! (clients of a router). Multicast scouting is off by default.
//!
//! # Delivery: nothing is lost in lock-step
//! - Publishers are reliable (zenoh's default `Reliability::Reliable`; the links are TCP)
//!   with `CongestionControl::Block`: a full transmission queue blocks `publish` instead of
//!   dropping the message. In real time ([`ZenohOptions::drop_when_congested`]) they use
//!   `CongestionControl::Drop`: a peer that cannot take a message (cut off, stalled) loses
//!   it instead of stalling the publisher, and a router drops it instead of blocking its
//!   forwarding for everyone; except on `flatflow_msgs::topics::NEVER_DROPPED` (the
//!   end-of-run report), which blocks as in lock-step.
//! - Every typed subscriber has a FIFO handler of [`QUEUE_DEPTH`] = 256 samples (the raw
//!   subscriber one such queue for all its topics). A full queue blocks the zenoh thread
//!   delivering into it: for a publisher in the same session that is the publisher's own
//!   thread (it blocks until the subscriber reads); for a remote publisher it is the link's
//!   receive task, so backpressure travels over TCP to the publisher, whose `publish` blocks.
//!   A remote publisher blocked for more than 5 s (zenoh's
//!   `transport/link/tx/queue/congestion_control/block/wait_before_close`) closes its session
//!   to that peer: messages are then lost, and the peer must reconnect.
//! - With [`ZenohOptions::recovery`] (real time), nothing a publisher sent is lost for the
//!   logger while the publisher lives and its last [`RECOVERY_DEPTH`] messages span the
//!   outage: it keeps them, and the raw subscriber asks for those it missed (a router restarted, a link cut, a message
//!   dropped on congestion) once the publisher's heartbeat reaches it again. The keys under
//!   `<topic key>/@adv/**` carry that exchange (zenoh-ext's advanced publisher: heartbeats,
//!   the cache's queryable); replies come on the topic's own key.
//! - A subscriber sees what is published after its declaration has reached the publisher's
//!   session: immediately in one session, after a round trip across sessions.
//!   [`ZenohPublisher::wait_for_subscribers`] waits for that.
//!
//! # Validation
//! Typed subscribers decode with `flatflow_msgs::decode` (encapsulation, length, type, every
//! float finite). Malformed samples (garbage bytes, another type, NaN) are skipped and
//! counted in [`Subscriber::rejected`], with one `tracing::warn!` per subscriber; they never
//! panic. The raw subscriber passes the bytes through untouched: the logger decodes them
//! and counts its own rejections per topic.
//!
//! # Threads
//! Only zenoh's sync API (`zenoh::Wait`) is used: services are plain threads. zenoh runs its
//! own tokio runtime internally; do not call into this crate from inside an async runtime.
#![deny(missing_docs)]

mod alive;
mod options;
mod ports;

pub use alive::AliveWatch;
pub use options::{run_on_one_thread, Mode, ZenohOptions, ZenohTls};
pub use ports::{
    ZenohPublisher, ZenohRaw, ZenohSubscriber, HEARTBEAT, QUEUE_DEPTH, RECOVERY_DEPTH,
};

use flatflow_bus::{Bus, BusError};
use flatflow_msgs::{topics, Message, Topic};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Duration;
use zenoh::{Session, Wait};

#[cfg(doc)]
use flatflow_bus::Subscriber;

/// The zenoh bus: one zenoh session, cheap to clone.
#[derive(Clone)]
pub struct ZenohBus {
    session: Session,
    prefix: Arc<str>,
    congestion: zenoh::qos::CongestionControl,
    recovery: bool,
    _alive: Option<Arc<zenoh::liveliness::LivelinessToken>>,
}

/// A zenoh failure without an error of zenoh's own.
pub(crate) fn backend(what: String) -> BusError {
    BusError::Backend {
        backend: "zenoh",
        what,
        source: None,
    }
}

/// A zenoh failure while doing `what`, keeping zenoh's error as the source.
pub(crate) fn backend_err(
    what: impl Into<String>,
    source: impl Into<Box<dyn std::error::Error + Send + Sync>>,
) -> BusError {
    BusError::backend("zenoh", what, source)
}

impl ZenohBus {
    /// Opens a zenoh session with these options.
    pub fn open(options: &ZenohOptions) -> Result<Self, BusError> {
        let prefix = namespace_prefix(&options.namespace)?;
        let config = options.to_config()?;
        let session = zenoh::open(config)
            .wait()
            .map_err(|e| backend_err("open", e))?;
        let alive = match &options.alive_as {
            Some(name) => Some(Arc::new(alive::declare(
                &session,
                alive::token_key(&prefix, name),
            )?)),
            None => None,
        };
        let congestion = if options.drop_when_congested {
            zenoh::qos::CongestionControl::Drop
        } else {
            zenoh::qos::CongestionControl::Block
        };
        Ok(Self {
            session,
            prefix: prefix.into(),
            congestion,
            recovery: options.recovery,
            _alive: alive,
        })
    }

    /// Watches the liveliness tokens of every namespace's services.
    pub fn watch_alive(&self) -> Result<AliveWatch, BusError> {
        AliveWatch::new(&self.session)
    }

    /// The keys of every namespace's live service tokens
    /// (`flatflow/<namespace>/alive/<service>`) that answer a query within `limit`, sorted.
    pub fn live_tokens(&self, limit: Duration) -> Result<Vec<String>, BusError> {
        alive::query(&self.session, limit)
    }

    /// Waits until `service`'s liveliness token in this bus's namespace is gone (its session
    /// closed or lost): true then, or at once if no session holds it; false after `limit` with
    /// it still there, or once `stop` is set.
    pub fn wait_until_gone(
        &self,
        service: &str,
        limit: Duration,
        stop: &AtomicBool,
    ) -> Result<bool, BusError> {
        alive::wait_gone(
            &self.session,
            &alive::token_key(&self.prefix, service),
            limit,
            stop,
        )
    }

    /// The zenoh session (for raw puts, diagnostics).
    pub fn session(&self) -> &Session {
        &self.session
    }

    /// The key expression of a topic: `flatflow/<namespace>/<topic without leading />`.
    pub fn key_expr(&self, topic: &str) -> String {
        format!("{}/{}", self.prefix, topic.trim_start_matches('/'))
    }
}

/// The key expression of `topic` in `namespace` (what [`ZenohBus::key_expr`] gives a bus of
/// that namespace): for access-control policies written before any session exists.
pub fn topic_key(namespace: &str, topic: &str) -> Result<String, BusError> {
    Ok(format!(
        "{}/{}",
        namespace_prefix(namespace)?,
        topic.trim_start_matches('/')
    ))
}

/// The liveliness token key of a service in `namespace` ([`ZenohOptions::alive_as`]).
pub fn alive_key(namespace: &str, service: &str) -> Result<String, BusError> {
    Ok(alive::token_key(&namespace_prefix(namespace)?, service))
}

/// `flatflow/<namespace>`, checked to be a valid key expression without wildcards.
fn namespace_prefix(namespace: &str) -> Result<String, BusError> {
    let prefix = format!("flatflow/{namespace}");
    let bad = || {
        backend(format!(
            "namespace {namespace:?} is not a plain key expression"
        ))
    };
    if namespace.contains(['*', '$', '?', '#']) {
        return Err(bad());
    }
    zenoh::key_expr::KeyExpr::try_from(prefix.as_str()).map_err(|_| bad())?;
    Ok(prefix)
}

impl Bus for ZenohBus {
    type Pub<M: Message> = ZenohPublisher<M>;
    type Sub<M: Message> = ZenohSubscriber<M>;
    type Raw = ZenohRaw;

    fn backend(&self) -> &'static str {
        "zenoh"
    }

    fn publisher<M: Message>(&self, topic: Topic<M>) -> Result<Self::Pub<M>, BusError> {
        let congestion = congestion_for(topic.name, self.congestion);
        let key = self.key_expr(topic.name);
        ZenohPublisher::new(&self.session, key, topic, congestion, self.recovery)
    }

    fn subscriber<M: Message>(&self, topic: Topic<M>) -> Result<Self::Sub<M>, BusError> {
        ZenohSubscriber::new(&self.session, self.key_expr(topic.name), topic)
    }

    fn raw_subscriber(&self, topics: &[&'static str]) -> Result<Self::Raw, BusError> {
        let keyed: Vec<_> = topics.iter().map(|&t| (t, self.key_expr(t))).collect();
        ZenohRaw::new(&self.session, &keyed, self.recovery)
    }
}

/// A publisher's congestion control: the bus's, but Block for the topics never dropped.
fn congestion_for(
    topic: &str,
    bus: zenoh::qos::CongestionControl,
) -> zenoh::qos::CongestionControl {
    match topics::NEVER_DROPPED.contains(&topic) {
        true => zenoh::qos::CongestionControl::Block,
        false => bus,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use zenoh::qos::CongestionControl::{Block, Drop};

    #[test]
    fn real_time_drops_all_but_the_report() {
        assert_eq!(congestion_for(topics::COMMAND.name, Drop), Drop);
        assert_eq!(congestion_for(topics::REPORT.name, Drop), Block);
        assert_eq!(congestion_for(topics::COMMAND.name, Block), Block);
    }

    #[test]
    fn namespaces_must_be_plain_key_expressions() {
        assert_eq!(namespace_prefix("lab/run1").unwrap(), "flatflow/lab/run1");
        for bad in ["", "a//b", "*", "a/**", "x$y", "a/"] {
            assert!(namespace_prefix(bad).is_err(), "{bad:?}");
        }
    }
}
