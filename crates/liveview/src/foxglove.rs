//! The Foxglove WebSocket server: for a live view one channel per recorded topic of the
//! registry and per derived visualization channel ([`channels`]; a served recording adds its
//! own), each with the bag's type name, `ros2msg` schema and CDR payloads, logged at the
//! message's simulated stamp (the bag's log time). Serving a recorded timeline, it also has
//! the play bar's playback control ([`Playback`]).

use crate::playback::{Request, State, Status};
use flatflow_msgs::{derived, topics};
use foxglove::websocket::{
    Capability, ChannelView, Client, PlaybackCommand, PlaybackControlRequest, PlaybackState,
    PlaybackStatus, ServerListener,
};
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
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LiveChannel {
    /// Topic.
    pub topic: String,
    /// ROS 2 type name.
    pub type_name: &'static str,
    /// `ros2msg` schema.
    pub schema: &'static str,
}

/// The channels a bag has: every recorded topic of the registry, then the derived ones.
pub fn channels() -> Vec<LiveChannel> {
    let pipeline = topics::ALL.iter().map(|t| LiveChannel {
        topic: t.name.to_owned(),
        type_name: t.type_name,
        schema: t.schema,
    });
    let viz = derived::CHANNELS.iter().map(|c| LiveChannel {
        topic: c.topic.to_owned(),
        type_name: c.type_name,
        schema: c.schema,
    });
    pipeline.chain(viz).collect()
}

/// What answers the play bar of a served recording.
pub trait Controls: Send + Sync {
    /// Applies a play bar request; the state to show.
    fn request(&self, r: Request) -> State;
    /// A client connected (it has not seen the playback state yet).
    fn connected(&self) {}
}

/// Playback control: the recording's time range and what answers requests.
pub struct Playback {
    /// First and last log time, simulated ns.
    pub range: (u64, u64),
    /// Answers the requests.
    pub controls: Arc<dyn Controls>,
}

/// Counts subscriptions, so a player can wait for a viewer, and passes playback requests on.
#[derive(Default)]
struct Listener {
    subscriptions: AtomicUsize,
    controls: Option<Arc<dyn Controls>>,
}

impl ServerListener for Listener {
    fn on_subscribe(&self, _client: Client, _channel: ChannelView) {
        self.subscriptions.fetch_add(1, Ordering::SeqCst);
    }
    fn on_unsubscribe(&self, _client: Client, _channel: ChannelView) {
        self.subscriptions.fetch_sub(1, Ordering::SeqCst);
    }
    fn on_client_connect(&self) {
        if let Some(c) = &self.controls {
            c.connected();
        }
    }
    fn on_playback_control_request(&self, r: PlaybackControlRequest) -> Option<PlaybackState> {
        let request = Request {
            play: r.playback_command == PlaybackCommand::Play,
            speed: r.playback_speed,
            seek_ns: r.seek_time,
        };
        Some(wire_state(self.controls.as_ref()?.request(request)))
    }
}

/// The protocol's form of a state (the SDK sets the request id of an answer).
fn wire_state(s: State) -> PlaybackState {
    PlaybackState {
        status: match s.status {
            Status::Playing => PlaybackStatus::Playing,
            Status::Paused => PlaybackStatus::Paused,
            Status::Ended => PlaybackStatus::Ended,
        },
        current_time: s.current_ns,
        playback_speed: s.speed,
        did_seek: s.did_seek,
        request_id: None,
    }
}

/// A running Foxglove server with the live channels.
pub struct FoxgloveView {
    /// Owns the channels: they close when their context goes.
    _context: Arc<Context>,
    channels: BTreeMap<String, Arc<RawChannel>>,
    server: foxglove::WebSocketServerHandle,
    listener: Arc<Listener>,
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
        Self::serve(addr, &channels(), None)
    }

    /// Starts the server on `addr` with `channels`, and playback control if given.
    pub fn serve(
        addr: SocketAddr,
        channels: &[LiveChannel],
        playback: Option<Playback>,
    ) -> Result<Self, ViewError> {
        let err = |source| ViewError::Foxglove { addr, source };
        let ctx = Context::new();
        let mut map = BTreeMap::new();
        for c in channels {
            let schema = Schema::new(c.type_name, "ros2msg", c.schema.as_bytes().to_vec());
            let channel = (ctx.channel_builder(&c.topic))
                .message_encoding("cdr")
                .schema(schema)
                .build_raw()
                .map_err(err)?;
            map.insert(c.topic.clone(), channel);
        }
        let listener = Arc::new(Listener {
            controls: playback.as_ref().map(|p| p.controls.clone()),
            ..Default::default()
        });
        let mut server = WebSocketServer::new()
            .name("flatflow")
            .bind(addr.ip().to_string(), addr.port())
            .context(&ctx)
            .capabilities([Capability::Time])
            .listener(listener.clone());
        if let Some(p) = &playback {
            server = server.playback_time_range(p.range.0, p.range.1);
        }
        Ok(Self {
            _context: ctx,
            channels: map,
            server: server.start_blocking().map_err(err)?,
            listener,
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
        self.listener.subscriptions.load(Ordering::SeqCst)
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

    /// Tells the clients the playback state (served with playback control only).
    pub fn broadcast_state(&self, state: State) {
        self.server.broadcast_playback_state(wire_state(state));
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
