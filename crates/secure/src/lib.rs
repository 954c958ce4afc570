//! Security of the zenoh deployment: who a session is, and what it may do.
//!
//! - [`certs`]: `flatflow certs DIR` makes a certificate authority and one key and
//!   certificate per identity (common name = the service name, `router` for the router),
//!   each identity in its own directory `DIR/<name>/` (`ca.pem`, `cert.pem`, `key.pem`) so
//!   that a host or container can be given its own key and nobody else's.
//! - [`acl`]: the router's zenoh `access_control` block, default deny, one subject per
//!   service (its certificate's common name), generated from what each service produces and
//!   consumes; [`pipeline_policy`] reads both from the registry (`flatflow_msgs::graph`),
//!   so nothing here lists topics; the [`VIEWER`] identity (live view, topic tools) may
//!   subscribe to every recorded topic and publish nothing.
//!
//! An identity is handed out as the zenoh backend's TLS settings (`flatflow_bus_zenoh::ZenohTls`).
#![deny(missing_docs)]

pub mod acl;
pub mod certs;
mod pipeline;

pub use acl::{policy, Access};
pub use certs::{find_identity, make_identities, SecureError};
pub use pipeline::{
    identity_names, make_pipeline_identities, pipeline_policy, ROUTER, ROUTER_HOSTS, VIEWER,
};
