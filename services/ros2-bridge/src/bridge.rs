//! The bridge's I/O: one zenoh session, our raw subscriber to every recorded topic, a ROS 2
//! publisher per topic, and for each accepted topic a ROS 2 subscription forwarding to ours.

use crate::attachment::{unix_now_ns, Attachment};
use crate::graph::{gid, EndpointKind, Node, FLATFLOW_QOS};
use crate::names::{ros_namespace, Route};
use crate::{BridgeError, BridgeOptions, BridgeStats, NODE_NAME};
use flatflow_bus::{Bus, RawSubscriber};
use flatflow_bus_zenoh::{ZenohBus, ZenohRaw, QUEUE_DEPTH};
use flatflow_msgs::topics::{self, Visit};
use flatflow_msgs::{decode, Message, MsgError, Topic, TopicInfo};
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;
use zenoh::bytes::Encoding;
use zenoh::handlers::{FifoChannel, FifoChannelHandler};
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::CongestionControl;
use zenoh::sample::{Locality, Sample};
use zenoh::{Session, Wait};

/// How long a loop waits for a sample before it looks at the stop flag again.
const POLL: Duration = Duration::from_millis(50);

/// The ROS 2 face of one namespace, declared and ready to [`run`](Bridge::run).
pub struct Bridge {
    node: Node,
    outbound: Vec<Outbound>,
    inbound: Vec<Inbound>,
    raw: ZenohRaw,
    // Dropped last: undeclaring the tokens takes the endpoints out of ROS 2's graph.
    _tokens: Vec<LivelinessToken>,
    _bus: ZenohBus,
}

/// One of our topics, republished to ROS 2.
struct Outbound {
    route: Route,
    publisher: Publisher<'static>,
    gid: [u8; 16],
    seq: i64,
}

/// One ROS 2 topic forwarded to ours.
struct Inbound {
    route: Route,
    subscriber: Subscriber<FifoChannelHandler<Sample>>,
    publisher: Publisher<'static>,
    warned: bool,
}

fn zenoh_err(what: String) -> impl FnOnce(zenoh::Error) -> BridgeError {
    move |source| BridgeError::Zenoh { what, source }
}

impl Bridge {
    /// Opens the zenoh session of `options` and declares the node, a publisher per recorded
    /// topic, a subscription per accepted one, and their liveliness tokens.
    pub fn open(options: &BridgeOptions) -> Result<Self, BridgeError> {
        if options.zenoh.tls.is_some() {
            // zenoh 1.10's TLS link is not safe on several threads (flatflow_bus_zenoh).
            flatflow_bus_zenoh::run_on_one_thread();
        }
        let ns = &options.zenoh.namespace;
        let route = |t: &TopicInfo| Route::new(*t, ns, options.domain);
        let routes: Vec<_> = topics::ALL.iter().map(route).collect::<Result<_, _>>()?;
        let accepted: Vec<_> = options.accept.iter().map(route).collect::<Result<_, _>>()?;
        let bus = ZenohBus::open(&options.zenoh)?;
        let session = bus.session().clone();
        let node = Node {
            domain: options.domain,
            zid: session.zid().to_string(),
            id: 0,
            namespace: ros_namespace(ns)?,
            name: NODE_NAME.into(),
        };
        // As rmw_zenoh: the node's token, then each endpoint and its token; ids from 1.
        let mut tokens = vec![declare_token(&session, node.token())?];
        let cc = congestion(options);
        let declare_out = |(id, r)| Outbound::declare(&session, &node, id, r, cc, &mut tokens);
        let outbound = (1..)
            .zip(routes)
            .map(declare_out)
            .collect::<Result<Vec<_>, _>>()?;
        let first = 1 + outbound.len() as u64;
        let declare_in = |(id, r)| Inbound::declare(&session, &node, id, r, cc, &mut tokens);
        let inbound = (first..)
            .zip(accepted)
            .map(declare_in)
            .collect::<Result<Vec<_>, _>>()?;
        let names: Vec<&'static str> = outbound.iter().map(|o| o.route.topic.name).collect();
        let raw = bus.raw_subscriber(&names)?;
        Ok(Self {
            node,
            outbound,
            inbound,
            raw,
            _tokens: tokens,
            _bus: bus,
        })
    }

    /// The ROS 2 node the endpoints belong to.
    pub fn node(&self) -> &Node {
        &self.node
    }

    /// Our topics as republished to ROS 2.
    pub fn outbound(&self) -> Vec<&Route> {
        self.outbound.iter().map(|o| &o.route).collect()
    }

    /// The ROS 2 topics forwarded to ours.
    pub fn inbound(&self) -> Vec<&Route> {
        self.inbound.iter().map(|i| &i.route).collect()
    }

    /// Forwards until `stop` is set (then what is already queued, up to a queue's depth),
    /// or a put fails; returns what went each way.
    pub fn run(self, stop: &AtomicBool) -> Result<BridgeStats, BridgeError> {
        let Self {
            mut outbound,
            mut inbound,
            mut raw,
            _tokens,
            _bus,
            ..
        } = self;
        let halt = Halt {
            stop,
            done: AtomicBool::new(false),
        };
        std::thread::scope(|s| {
            let back = (!inbound.is_empty()).then(|| s.spawn(|| take_inbound(&mut inbound, &halt)));
            let sent = send_outbound(&mut raw, &mut outbound, &halt);
            let (from_ros, malformed) = match back {
                Some(t) => t.join().map_err(|_| BridgeError::Panicked)??,
                None => Default::default(),
            };
            Ok(BridgeStats {
                to_ros: sent?,
                from_ros,
                malformed,
            })
        })
    }
}

/// Drop for real time and over TLS (one zenoh thread: a put blocked on a congested link
/// would stall the thread that delivers our samples), else block: nothing is lost.
fn congestion(options: &BridgeOptions) -> CongestionControl {
    match options.zenoh.drop_when_congested || options.zenoh.tls.is_some() {
        true => CongestionControl::Drop,
        false => CongestionControl::Block,
    }
}

fn declare_token(session: &Session, key: String) -> Result<LivelinessToken, BridgeError> {
    session
        .liveliness()
        .declare_token(key.clone())
        .wait()
        .map_err(zenoh_err(format!("liveliness token {key}")))
}

/// Set by the caller to stop, or by either loop when it ends (so the other ends too).
struct Halt<'a> {
    stop: &'a AtomicBool,
    done: AtomicBool,
}

impl Halt<'_> {
    fn now(&self) -> bool {
        self.stop.load(Ordering::SeqCst) || self.done.load(Ordering::SeqCst)
    }

    /// Runs `step` (waiting up to `wait`) until halted, then on what is queued until a step
    /// finds nothing (at most a queue's depth); then halts the other direction too, even
    /// when a step failed.
    fn pump(
        &self,
        wait: Duration,
        mut step: impl FnMut(Duration) -> Result<bool, BridgeError>,
    ) -> Result<(), BridgeError> {
        let mut run = || {
            while !self.now() {
                step(wait)?;
            }
            for _ in 0..QUEUE_DEPTH {
                if !step(Duration::ZERO)? {
                    break;
                }
            }
            Ok(())
        };
        let result = run();
        self.done.store(true, Ordering::SeqCst);
        result
    }
}

impl Outbound {
    fn declare(
        session: &Session,
        node: &Node,
        id: u64,
        route: Route,
        congestion: CongestionControl,
        tokens: &mut Vec<LivelinessToken>,
    ) -> Result<Self, BridgeError> {
        // No encoding, as rmw_zenoh: its payloads are CDR by construction.
        let publisher = session
            .declare_publisher(route.ros_key.clone())
            .congestion_control(congestion)
            .wait()
            .map_err(zenoh_err(format!("publisher on {}", route.ros_key)))?;
        let token = node.endpoint_token(id, EndpointKind::Publisher, &route, FLATFLOW_QOS);
        let gid = gid(&token);
        tokens.push(declare_token(session, token)?);
        Ok(Self {
            route,
            publisher,
            gid,
            seq: 0,
        })
    }

    /// Republishes a sample's bytes with the next attachment (rmw_zenoh counts from 1).
    fn forward(&mut self, bytes: Vec<u8>) -> Result<(), BridgeError> {
        self.seq += 1;
        let attachment = Attachment {
            seq: self.seq,
            stamp_ns: unix_now_ns(),
            gid: self.gid,
        };
        self.publisher
            .put(bytes)
            .attachment(attachment.encode().to_vec())
            .wait()
            .map_err(zenoh_err(format!("put on {}", self.route.ros_key)))
    }
}

/// Our samples to ROS 2 until halted, then what is queued (at most a queue's depth).
fn send_outbound(
    raw: &mut ZenohRaw,
    out: &mut [Outbound],
    halt: &Halt<'_>,
) -> Result<BTreeMap<&'static str, u64>, BridgeError> {
    let mut sent: BTreeMap<_, _> = out.iter().map(|o| (o.route.topic.name, 0)).collect();
    halt.pump(POLL, |wait| send_one(raw, out, &mut sent, wait))?;
    Ok(sent)
}

/// One of our samples (if one comes within `wait`) to ROS 2; true if one came.
fn send_one(
    raw: &mut ZenohRaw,
    out: &mut [Outbound],
    sent: &mut BTreeMap<&'static str, u64>,
    wait: Duration,
) -> Result<bool, BridgeError> {
    let Some(s) = raw.recv_timeout(wait)? else {
        return Ok(false);
    };
    if let Some(o) = out.iter_mut().find(|o| o.route.topic.name == s.topic) {
        o.forward(s.bytes)?;
        *sent.entry(s.topic).or_default() += 1;
    }
    Ok(true)
}

/// Per topic: forwarded to ours, and refused as malformed.
type Taken = (BTreeMap<&'static str, u64>, BTreeMap<&'static str, u64>);

impl Inbound {
    fn declare(
        session: &Session,
        node: &Node,
        id: u64,
        route: Route,
        congestion: CongestionControl,
        tokens: &mut Vec<LivelinessToken>,
    ) -> Result<Self, BridgeError> {
        // Remote only: our own ROS 2 publisher on this topic is not heard back; and what we
        // forward reaches remote subscribers only, so our raw subscriber does not send it to
        // ROS 2 again (the ROS 2 publisher's subscribers have it already).
        let subscriber = session
            .declare_subscriber(route.ros_key.clone())
            .allowed_origin(Locality::Remote)
            .with(FifoChannel::new(QUEUE_DEPTH))
            .wait()
            .map_err(zenoh_err(format!("subscriber on {}", route.ros_key)))?;
        let publisher = session
            .declare_publisher(route.our_key.clone())
            .allowed_destination(Locality::Remote)
            .congestion_control(congestion)
            .encoding(Encoding::APPLICATION_CDR)
            .wait()
            .map_err(zenoh_err(format!("publisher on {}", route.our_key)))?;
        let token = node.endpoint_token(id, EndpointKind::Subscription, &route, FLATFLOW_QOS);
        tokens.push(declare_token(session, token)?);
        Ok(Self {
            route,
            subscriber,
            publisher,
            warned: false,
        })
    }

    /// Forwards the sample's bytes unchanged if they decode as the topic's type; counts it.
    fn take(&mut self, sample: &Sample, taken: &mut Taken) -> Result<(), BridgeError> {
        let topic = self.route.topic.name;
        let bytes = sample.payload().to_bytes();
        match topics::visit(topic, Decodes(&bytes)) {
            Some(Ok(())) => {
                self.publisher
                    .put(bytes.into_owned())
                    .wait()
                    .map_err(zenoh_err(format!("put on {}", self.route.our_key)))?;
                *taken.0.entry(topic).or_default() += 1;
            }
            Some(Err(why)) => {
                if !std::mem::replace(&mut self.warned, true) {
                    let name = &self.route.ros_topic;
                    tracing::warn!(
                        "{name}: malformed message from ROS 2 skipped (next ones counted): {why}"
                    );
                }
                *taken.1.entry(topic).or_default() += 1;
            }
            // Accepted topics come from the registry: cannot happen.
            None => {}
        }
        Ok(())
    }
}

/// Whether bytes decode as the message type of a topic.
struct Decodes<'a>(&'a [u8]);

impl Visit for Decodes<'_> {
    type Out = Result<(), MsgError>;
    fn visit<M: Message>(self, _: Topic<M>) -> Self::Out {
        decode::<M>(self.0).map(drop)
    }
}

/// ROS 2 samples to ours until halted, then what is queued (at most a queue's depth).
fn take_inbound(inbound: &mut [Inbound], halt: &Halt<'_>) -> Result<Taken, BridgeError> {
    let names = || inbound.iter().map(|i| (i.route.topic.name, 0)).collect();
    let mut taken: Taken = (names(), names());
    let wait = POLL / inbound.len().max(1) as u32;
    halt.pump(wait, |wait| take_round(inbound, &mut taken, wait))?;
    Ok(taken)
}

/// One sample (if any comes within `wait`) of each inbound topic; true if any came.
fn take_round(
    inbound: &mut [Inbound],
    taken: &mut Taken,
    wait: Duration,
) -> Result<bool, BridgeError> {
    let mut any = false;
    for i in inbound.iter_mut() {
        let sample = i
            .subscriber
            .recv_timeout(wait)
            .map_err(zenoh_err(format!("subscriber on {}", i.route.ros_key)))?;
        if let Some(s) = sample {
            i.take(&s, taken)?;
            any = true;
        }
    }
    Ok(any)
}
