//! The Foxglove WebSocket server: one channel per recorded topic of the registry and per
//! derived visualization channel, each with the bag's type name, `ros2msg` schema and CDR
//! payloads, logged at the message's simulated stamp (the bag's log time).

use flatflow_msgs::{derived, topics};
use foxglove::websocket::{Capability, ChannelView, Client, ServerListener};
use foxglove::{Context, PartialMetadata, RawChannel, Schema, WebSocketServer};
use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

/// Why the live view could not start.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    /// The Foxglove server failed (address in use, a bad channel).
    #[error("Foxglove live view on {addr}: {source}")]
    Foxglove {
        /// Where it was to listen.
        addr: SocketAddr,
        /// The SDK's error.
        #[source]
        source: foxglove::FoxgloveError,
    },
}

/// A channel of the live view: topic, ROS 2 type name, `ros2msg` schema.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LiveChannel {
    /// Topic.
    pub topic: &'static str,
    /// ROS 2 type name.
    pub type_name: &'static str,
    /// `ros2msg` schema.
    pub schema: &'static str,
}

/// The channels a bag has: every recorded topic of the registry, then the derived ones.
pub fn channels() -> Vec<LiveChannel> {
    let pipeline = topics::ALL.iter().map(|t| LiveChannel {
        topic: t.name,
        type_name: t.type_name,
        schema: t.schema,
    });
    let viz = derived::CHANNELS.iter().map(|c| LiveChannel {
        topic: c.topic,
        type_name: c.type_name,
        schema: c.schema,
    });
    pipeline.chain(viz).collect()
}

/// Counts subscriptions, so a player can wait for a viewer.
#[derive(Default)]
struct Subscriptions(AtomicUsize);

impl ServerListener for Subscriptions {
    fn on_subscribe(&self, _client: Client, _channel: ChannelView) {
        self.0.fetch_add(1, Ordering::SeqCst);
    }
    fn on_unsubscribe(&self, _client: Client, _channel: ChannelView) {
        self.0.fetch_sub(1, Ordering::SeqCst);
    }
}

/// A running Foxglove server with the live channels.
pub struct FoxgloveView {
    /// Owns the channels: they close when their context goes.
    _context: Arc<Context>,
    channels: BTreeMap<&'static str, Arc<RawChannel>>,
    server: foxglove::WebSocketServerHandle,
    subscriptions: Arc<Subscriptions>,
    logged: u64,
}

impl std::fmt::Debug for FoxgloveView {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FoxgloveView")
            .field("port", &self.port())
            .field("logged", &self.logged)
            .finish()
    }
}

impl FoxgloveView {
    /// Starts the server on `addr` (port 0: any free port) with every live channel.
    pub fn start(addr: SocketAddr) -> Result<Self, ViewError> {
        let err = |source| ViewError::Foxglove { addr, source };
        let ctx = Context::new();
        let mut map = BTreeMap::new();
        for c in channels() {
            let schema = Schema::new(c.type_name, "ros2msg", c.schema.as_bytes().to_vec());
            let channel = (ctx.channel_builder(c.topic))
                .message_encoding("cdr")
                .schema(schema)
                .build_raw()
                .map_err(err)?;
            map.insert(c.topic, channel);
        }
        let subscriptions = Arc::new(Subscriptions::default());
        let server = WebSocketServer::new()
            .name("flatflow")
            .bind(addr.ip().to_string(), addr.port())
            .context(&ctx)
            .capabilities([Capability::Time])
            .listener(subscriptions.clone())
            .start_blocking()
            .map_err(err)?;
        Ok(Self {
            _context: ctx,
            channels: map,
            server,
            subscriptions,
            logged: 0,
        })
    }

    /// The port it listens on.
    pub fn port(&self) -> u16 {
        self.server.port()
    }

    /// Connected clients.
    pub fn clients(&self) -> usize {
        self.server.client_count()
    }

    /// Subscriptions of all clients together.
    pub fn subscriptions(&self) -> usize {
        self.subscriptions.0.load(Ordering::SeqCst)
    }

    /// Sends `bytes` (CDR) on `topic`'s channel at `stamp_ns`; false for a topic without one.
    pub fn log(&mut self, topic: &str, stamp_ns: u64, bytes: &[u8]) -> bool {
        let Some(channel) = self.channels.get(topic) else {
            return false;
        };
        channel.log_with_meta(bytes, PartialMetadata::with_log_time(stamp_ns));
        self.logged += 1;
        true
    }

    /// Tells the clients the current (simulated) time.
    pub fn broadcast_time(&self, stamp_ns: u64) {
        self.server.broadcast_time(stamp_ns);
    }

    /// Messages sent so far (to however many subscribers).
    pub fn logged(&self) -> u64 {
        self.logged
    }

    /// Stops the server (clients are disconnected).
    pub fn stop(self) {
        self.server.stop().wait_blocking();
    }
}
