//! Who is connected: each service session declares a liveliness token
//! `flatflow/<namespace>/alive/<service>` ([`crate::ZenohOptions::alive_as`]); a router or a
//! tool watches them with [`AliveWatch`]. zenoh withdraws a token when its session closes or
//! its link is lost, so a crashed service disappears too.

use crate::backend_err;
use flatflow_bus::BusError;
use std::collections::BTreeSet;
use zenoh::handlers::FifoChannelHandler;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::Subscriber;
use zenoh::sample::{Sample, SampleKind};
use zenoh::{Session, Wait};

/// Every namespace's tokens (a namespace may hold `/`).
const EVERY_TOKEN: &str = "flatflow/**/alive/*";

/// The token key of a service in a namespace prefix (`flatflow/<namespace>`).
pub(crate) fn token_key(prefix: &str, service: &str) -> String {
    format!("{prefix}/alive/{service}")
}

pub(crate) fn declare(session: &Session, key: String) -> Result<LivelinessToken, BusError> {
    session
        .liveliness()
        .declare_token(key.clone())
        .wait()
        .map_err(|e| backend_err(format!("liveliness token {key}"), e))
}

/// The set of live service tokens, kept up to date from zenoh's liveliness samples.
pub struct AliveWatch {
    subscriber: Subscriber<FifoChannelHandler<Sample>>,
    alive: BTreeSet<String>,
}

impl AliveWatch {
    pub(crate) fn new(session: &Session) -> Result<Self, BusError> {
        let subscriber = session
            .liveliness()
            .declare_subscriber(EVERY_TOKEN)
            .history(true)
            .wait()
            .map_err(|e| backend_err("liveliness subscriber", e))?;
        Ok(Self {
            subscriber,
            alive: BTreeSet::new(),
        })
    }

    /// Takes in what changed since the last call; returns the live tokens' keys.
    pub fn update(&mut self) -> &BTreeSet<String> {
        while let Ok(Some(sample)) = self.subscriber.try_recv() {
            let key = sample.key_expr().as_str().to_string();
            match sample.kind() {
                SampleKind::Put => self.alive.insert(key),
                SampleKind::Delete => self.alive.remove(&key),
            };
        }
        &self.alive
    }
}
