//! flatflow's topics as ROS 2 topics, over the wire format of rmw_zenoh (ROS 2's zenoh
//! middleware, Tier 1 since Jazzy): what `flatflow ros2 bridge` runs.
//!
//! A listener off the pipeline's hot path: one zenoh session subscribes to every recorded
//! topic of a namespace (`flatflow/<ns>/...`, as the logger does) and republishes each
//! sample's bytes unchanged (they are ROS 2 CDR already, encapsulation header included) where
//! an rmw_zenoh node connected to the same router finds them:
//!
//! - topic `/plant/measurement` of namespace `<ns>` is the ROS 2 topic
//!   `/flatflow/<ns>/plant/measurement` of type `flatflow_msgs/msg/Measurement`, its data on
//!   the key `<domain>/flatflow/<ns>/plant/measurement/flatflow_msgs::msg::dds_::Measurement_/
//!   RIHS01_<hash>` ([`names`]);
//! - each message carries rmw_zenoh's attachment: sequence number from 1, wall-clock source
//!   timestamp, publisher GID ([`attachment`]);
//! - the node `/flatflow/<ns>/bridge` and each publisher (and subscription) hold the
//!   liveliness tokens under `@ros2_lv/<domain>/...` that ROS 2's graph (`ros2 topic list`)
//!   is made of, with the QoS our topics have: reliable, volatile, keep last 128 ([`graph`]).
//!
//! Every format follows rmw_zenoh (docs/design.md, liveliness_utils.cpp,
//! `AttachmentData`, qos.cpp) and was checked against hiroz 0.2.1, an independent
//! implementation; where they differ (the GID) the code follows rmw_zenoh and says so.
//!
//! The other way, for the topics given in [`BridgeOptions::accept`] only: a subscription on
//! the ROS 2 topic takes what other zenoh sessions publish there, and forwards the bytes unchanged
//! to our key when they decode as our type (`flatflow_msgs::decode`: length, encoding,
//! finite floats); the others are counted as malformed and warned of once, never forwarded.
//! Our services then check them for plausibility as anything they receive.
//!
//! Delivery: in lock-step the ROS 2 publishers block on a congested link (nothing is lost,
//! and a slow ROS 2 subscriber slows a lock-step flight as a slow logger would); in real
//! time ([`ZenohOptions::drop_when_congested`]) and over TLS they drop instead.
#![deny(missing_docs)]

pub mod attachment;
mod bridge;
pub mod graph;
pub mod names;

pub use bridge::Bridge;
pub use names::Route;

use flatflow_bus::BusError;
use flatflow_bus_zenoh::ZenohOptions;
use flatflow_msgs::TopicInfo;
use std::collections::BTreeMap;
use std::sync::atomic::AtomicBool;

/// The bridge's ROS 2 node name (in the namespace `/flatflow/<ns>`).
pub const NODE_NAME: &str = "bridge";

/// Why the bridge could not start or stopped.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    /// Our bus: opening the session, the raw subscriber.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// A zenoh declaration or put of the ROS 2 side.
    #[error("zenoh: {what}")]
    Zenoh {
        /// What was being done.
        what: String,
        /// zenoh's error.
        #[source]
        source: zenoh::Error,
    },
    /// A namespace, topic or type that is no valid ROS 2 name.
    #[error("{name:?} is not a valid ROS 2 name: {reason}")]
    RosName {
        /// The name.
        name: String,
        /// The rule it breaks.
        reason: &'static str,
    },
    /// A type's schema did not hash.
    #[error(transparent)]
    TypeHash(#[from] flatflow_ros2::Ros2Error),
    /// The thread taking ROS 2's messages panicked.
    #[error("the thread forwarding from ROS 2 panicked")]
    Panicked,
}

/// What to bridge, and how to connect.
#[derive(Debug, Clone)]
pub struct BridgeOptions {
    /// The zenoh session's options; its namespace is the one bridged.
    pub zenoh: ZenohOptions,
    /// The ROS 2 domain id (`ROS_DOMAIN_ID`), the first chunk of every key.
    pub domain: u32,
    /// Topics of the registry a ROS 2 node may publish to us (e.g. `/reference/raw`);
    /// default none.
    pub accept: Vec<TopicInfo>,
}

/// Messages that went each way, per topic.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct BridgeStats {
    /// Ours republished to ROS 2.
    pub to_ros: BTreeMap<&'static str, u64>,
    /// ROS 2's forwarded to ours.
    pub from_ros: BTreeMap<&'static str, u64>,
    /// ROS 2's refused: they did not decode as our type.
    pub malformed: BTreeMap<&'static str, u64>,
}

/// Opens the bridge and forwards until `stop` is set.
pub fn run(options: &BridgeOptions, stop: &AtomicBool) -> Result<BridgeStats, BridgeError> {
    Bridge::open(options)?.run(stop)
}
