//! The liveliness tokens ROS 2's graph is made of under rmw_zenoh: a node's, and one per
//! publisher and subscription, with the QoS encoded in the key and the GID derived from it.
//!
//! Formats from rmw_zenoh docs/design.md ("Graph Cache") and liveliness_utils.cpp
//! (`Entity::Entity`, `qos_to_keyexpr`, `mangle_name`), checked against hiroz-protocol 0.2.1
//! (`format/rmw_zenoh.rs`, `qos.rs`), which writes the same keys for our entities:
//!
//! - node: `@ros2_lv/<domain>/<zid>/<node id>/<node id>/NN/<enclave>/<namespace>/<node name>`
//! - endpoint: `@ros2_lv/<domain>/<zid>/<node id>/<entity id>/<MP|MS>/<enclave>/<namespace>/
//!   <node name>/<topic>/<DDS type name>/<type hash>/<qos>`
//!
//! with every name mangled (`/` as `%`; the root `/` as `%`) and no enclave (`%`).

use crate::names::{mangle, Route};

/// rmw_zenoh's admin space: a hermetic zenoh namespace (`*` and `**` never match it).
pub const ADMIN_SPACE: &str = "@ros2_lv";

/// What kind of endpoint a token declares.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EndpointKind {
    /// A message publisher (`MP`).
    Publisher,
    /// A message subscription (`MS`).
    Subscription,
}

impl EndpointKind {
    /// The token's entity chunk.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Publisher => "MP",
            Self::Subscription => "MS",
        }
    }
}

/// A history policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum History {
    /// Keep the last this many.
    KeepLast(u32),
    /// Keep everything.
    KeepAll,
}

/// The QoS policies a token states (the durations stay rmw_zenoh's infinite defaults, the
/// liveliness automatic).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// Reliable, else best effort.
    pub reliable: bool,
    /// Transient local, else volatile.
    pub transient_local: bool,
    /// The history.
    pub history: History,
}

/// rmw_zenoh's default depth (qos.cpp), left out of a token.
const DEFAULT_DEPTH: u32 = 42;

/// Our topics' QoS, as the bags offer it too: reliable, volatile, keep last 128.
pub const FLATFLOW_QOS: Qos = Qos {
    reliable: true,
    transient_local: false,
    history: History::KeepLast(128),
};

impl Qos {
    /// The token chunk, as `qos_to_keyexpr` writes it: `<reliability>:<durability>:
    /// <history>,<depth>:<deadline s>,<ns>:<lifespan s>,<ns>:<liveliness>,<lease s>,<ns>`,
    /// each field empty where it is rmw_zenoh's default (reliable, volatile, keep last 42,
    /// infinite durations, automatic), e.g. `::,10:,:,:,,` for a depth of 10.
    pub fn encode(&self) -> String {
        // RMW enum values: RELIABLE 1, BEST_EFFORT 2; TRANSIENT_LOCAL 1, VOLATILE 2;
        // KEEP_LAST 1, KEEP_ALL 2.
        let reliability = if self.reliable { "" } else { "2" };
        let durability = if self.transient_local { "1" } else { "" };
        let (kind, depth) = match self.history {
            History::KeepLast(d) => ("", d),
            // Keep all has no depth; rmw_zenoh adapts its 0 to the default.
            History::KeepAll => ("2", DEFAULT_DEPTH),
        };
        let depth = match depth {
            DEFAULT_DEPTH => String::new(),
            d => d.to_string(),
        };
        format!("{reliability}:{durability}:{kind},{depth}:,:,:,,")
    }
}

/// The ROS 2 node that owns our endpoints.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Node {
    /// ROS domain id.
    pub domain: u32,
    /// The zenoh session's id, as zenoh prints it.
    pub zid: String,
    /// The node's id within its zenoh session.
    pub id: u64,
    /// Its namespace, e.g. `/flatflow/default`.
    pub namespace: String,
    /// Its name, e.g. `bridge`.
    pub name: String,
}

impl Node {
    /// The chunks every token of this node starts with, up to the node's name, `kind` and
    /// `entity` in place.
    fn prefix(&self, entity: u64, kind: &str) -> String {
        format!(
            "{ADMIN_SPACE}/{}/{}/{}/{entity}/{kind}/%/{}/{}",
            self.domain,
            self.zid,
            self.id,
            mangle(&self.namespace),
            mangle(&self.name)
        )
    }

    /// The node's own token.
    pub fn token(&self) -> String {
        self.prefix(self.id, "NN")
    }

    /// The token of endpoint `entity` of this node on `route`.
    pub fn endpoint_token(
        &self,
        entity: u64,
        kind: EndpointKind,
        route: &Route,
        qos: Qos,
    ) -> String {
        format!(
            "{}/{}/{}/{}/{}",
            self.prefix(entity, kind.as_str()),
            mangle(&route.ros_topic),
            mangle(&route.dds_type),
            mangle(&route.type_hash),
            qos.encode()
        )
    }
}

/// The GID of the entity whose token is `token`, as rmw_zenoh derives it: the XXH3 128-bit
/// hash of the token, its low 64 bits then its high 64 bits, each little-endian.
///
/// hiroz 0.2.1 derives GIDs otherwise (the first 16 bytes of SHA-256 over the zenoh id and
/// the entity id); we follow rmw_zenoh, whose graph computes the same value from our token,
/// so the GID in our attachments is the one its tools show for our publishers.
pub fn gid(token: &str) -> [u8; 16] {
    twox_hash::XxHash3_128::oneshot(token.as_bytes()).to_le_bytes()
}

#[cfg(test)]
mod tests {
    use super::*;
    use flatflow_msgs::{topics, TopicInfo};

    fn node(ns: &str) -> Node {
        Node {
            domain: 2,
            zid: "aac3178e146ba6f1fc6e6a4085e77f21".into(),
            id: 0,
            namespace: ns.into(),
            name: "listener".into(),
        }
    }

    #[test]
    fn a_node_token_is_rmw_zenohs() {
        // rmw_zenoh docs/design.md: the `listener` node of demo_nodes_cpp in domain 2.
        assert_eq!(
            node("/").token(),
            "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener"
        );
        assert_eq!(
            node("/flatflow/default").token(),
            "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%flatflow%default/listener"
        );
    }

    #[test]
    fn an_endpoint_token_is_rmw_zenohs() {
        // rmw_zenoh docs/design.md: `listener`'s subscription on `chatter` (depth 10).
        let hash = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18";
        let chatter = Route {
            topic: TopicInfo::of(topics::CLOCK),
            ros_topic: "/chatter".into(),
            dds_type: "std_msgs::msg::dds_::String_".into(),
            type_hash: hash.into(),
            ros_key: String::new(),
            our_key: String::new(),
        };
        let qos = Qos {
            history: History::KeepLast(10),
            ..FLATFLOW_QOS
        };
        let token = node("/").endpoint_token(10, EndpointKind::Subscription, &chatter, qos);
        let expected = format!(
            "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/10/MS/%/%/listener/%chatter/\
             std_msgs::msg::dds_::String_/{hash}/::,10:,:,:,,"
        );
        assert_eq!(token, expected);
        zenoh::key_expr::KeyExpr::try_from(token.as_str()).expect("a valid key");
    }

    #[test]
    fn qos_fields_are_empty_where_they_are_the_default() {
        assert_eq!(FLATFLOW_QOS.encode(), "::,128:,:,:,,");
        let default = Qos {
            history: History::KeepLast(DEFAULT_DEPTH),
            ..FLATFLOW_QOS
        };
        assert_eq!(default.encode(), "::,:,:,:,,");
        let other = Qos {
            reliable: false,
            transient_local: true,
            history: History::KeepAll,
        };
        assert_eq!(other.encode(), "2:1:2,:,:,:,,");
    }

    #[test]
    fn the_gid_is_the_xxh3_128_of_the_token() {
        // Reference values from libxxhash 0.8.1's XXH3_128bits (high64, low64).
        let token = "@ros2_lv/0/aac3178e146ba6f1fc6e6a4085e77f21/0/10/MS/%/%/listener/%chatter/\
                     std_msgs::msg::dds_::String_/RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db128\
                     8021743503259e948f6b1a18/::,10:,:,:,,";
        let cases: [(&[u8], u64, u64); 6] = [
            (b"", 0x99aa06d3014798d8, 0x6001c324468d497f),
            (b"abc", 0x06b05ab6733a6185, 0x78af5f94892f3950),
            (&[b'x'; 17], 0x9e8a29b5dfc13013, 0x416e526dfb687d89),
            (&[b'y'; 129], 0xbb7c9d33213620ab, 0x23521396c7b8fd20),
            (&[b'z'; 241], 0xbf2133f5b80f3682, 0xc9b6e99de4449036),
            (&[b'w'; 1000], 0xaec7cf595ec38a7e, 0x4ac08ee5da1c44c7),
        ];
        for (data, high, low) in cases {
            let h = twox_hash::XxHash3_128::oneshot(data);
            assert_eq!((h >> 64) as u64, high, "{} bytes", data.len());
            assert_eq!(h as u64, low, "{} bytes", data.len());
        }
        assert_eq!(token.len(), 187);
        let g = gid(token);
        assert_eq!(g[..8], 0x8922fcfad2215ff1u64.to_le_bytes());
        assert_eq!(g[8..], 0xcbbf098386dbb01bu64.to_le_bytes());
    }
}
