//! Message types of flatflow, defined once for every service, bus backend and bag.
//!
//! Every message is a fixed-size `#[repr(C)]` plain struct (so the same type can travel
//! zero-copy over shared memory), carries a [`SeqStamp`] header, and has a ROS 2 `.msg`
//! definition in `schemas/` that describes its CDR encoding. Only this crate calls the
//! codec: [`encode`] and [`decode`] are the one place where bytes become messages.
#![deny(missing_docs)]

/// The `ros2msg` schema of `schemas/$file`: the definition, then every dependency
/// (SeqStamp always, plus the listed ones) after a line of 80 '=' and `MSG: pkg/Type`.
macro_rules! schema {
    ($file:literal $(, $dep:literal)*) => {
        concat!(
            include_str!(concat!("../../../schemas/", $file)),
            "\n================================================================================\nMSG: flatflow_msgs/SeqStamp\n",
            include_str!("../../../schemas/SeqStamp.msg")
            $(, "\n================================================================================\nMSG: flatflow_msgs/", $dep, "\n",
              include_str!(concat!("../../../schemas/", $dep, ".msg")))*
        )
    };
}

/// Implements [`Message`] for a struct with a `header` field; `$floats` lists its floats,
/// and the optional `all_finite` expression checks them without building that list (for the
/// large messages, whose check runs on every receive).
macro_rules! message {
    ($ty:ident, $schema:expr, |$m:ident| $floats:expr) => {
        message!(
            $ty,
            $schema,
            |$m| $floats,
            all_finite = |m| m.floats().iter().all(|v| v.is_finite())
        );
    };
    ($ty:ident, $schema:expr, |$m:ident| $floats:expr, all_finite = |$c:ident| $check:expr) => {
        impl $crate::Message for $ty {
            const TYPE_NAME: &'static str = concat!("flatflow_msgs/msg/", stringify!($ty));
            const SCHEMA: &'static str = $schema;
            fn header(&self) -> &$crate::SeqStamp {
                &self.header
            }
            fn header_mut(&mut self) -> &mut $crate::SeqStamp {
                &mut self.header
            }
            fn floats(&self) -> Vec<f64> {
                let $m = self;
                $floats
            }
            fn all_finite(&self) -> bool {
                let $c = self;
                $check
            }
        }
    };
}

pub mod checked;
mod codec;
pub mod derived;
pub mod graph;
pub mod plausible;
mod system;
mod types;
pub mod viz;

pub use codec::{decode, decode_any, encode, encode_into, MsgError, CDR_LE_HEADER};
pub use graph::{service_bit, topics, ServiceKind, ServiceSpec};
pub use plausible::{Checker, Implausible, Plausible, RunFacts};
pub use system::*;
pub use types::*;

use serde::{de::DeserializeOwned, Serialize};
use std::fmt::Debug;
use std::marker::PhantomData;

/// What the transports need of a message type besides [`Message`]'s own items: with feature
/// `iceoryx2`, its shared-memory layout (`ZeroCopySend`, derived on every message type);
/// without it, nothing.
#[cfg(feature = "iceoryx2")]
pub trait Transportable: iceoryx2::prelude::ZeroCopySend {}
#[cfg(feature = "iceoryx2")]
impl<T: iceoryx2::prelude::ZeroCopySend> Transportable for T {}
/// What the transports need of a message type besides [`Message`]'s own items: with feature
/// `iceoryx2`, its shared-memory layout (`ZeroCopySend`, derived on every message type);
/// without it, nothing.
#[cfg(not(feature = "iceoryx2"))]
pub trait Transportable {}
#[cfg(not(feature = "iceoryx2"))]
impl<T> Transportable for T {}

/// A bus message: fixed size, plain data, with a schema, a header and its plausibility
/// checks.
pub trait Message:
    Copy
    + Send
    + Sync
    + 'static
    + Serialize
    + DeserializeOwned
    + PartialEq
    + Debug
    + Transportable
    + Plausible
{
    /// ROS 2 type name, e.g. `flatflow_msgs/msg/Measurement`.
    const TYPE_NAME: &'static str;
    /// ROS 2 `.msg` text including the definitions it depends on (MCAP `ros2msg` encoding).
    const SCHEMA: &'static str;
    /// The header.
    fn header(&self) -> &SeqStamp;
    /// The header, mutable (publishers fill in `seq`).
    fn header_mut(&mut self) -> &mut SeqStamp;
    /// Every float in the message, for the finiteness check done on every decode.
    fn floats(&self) -> Vec<f64>;
    /// True when every float of [`Message::floats`] is finite (without allocating for the
    /// large messages).
    fn all_finite(&self) -> bool;
    /// The index (in [`Message::floats`]) and value of the first non-finite float, if any.
    fn first_non_finite(&self) -> Option<(usize, f64)> {
        if self.all_finite() {
            return None;
        }
        self.floats()
            .into_iter()
            .enumerate()
            .find(|(_, v)| !v.is_finite())
    }
}

/// A named topic carrying messages of one type.
#[derive(Debug)]
pub struct Topic<M> {
    /// Topic name, ROS style (`/plant/measurement`).
    pub name: &'static str,
    _m: PhantomData<fn() -> M>,
}

impl<M> Topic<M> {
    /// A topic with this name.
    pub const fn new(name: &'static str) -> Self {
        Self {
            name,
            _m: PhantomData,
        }
    }
}

impl<M> Clone for Topic<M> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<M> Copy for Topic<M> {}

/// Untyped description of a topic: what a logger or a replayer needs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TopicInfo {
    /// Topic name.
    pub name: &'static str,
    /// ROS 2 type name.
    pub type_name: &'static str,
    /// ROS 2 `.msg` schema text.
    pub schema: &'static str,
}

impl TopicInfo {
    /// The description of a typed topic.
    pub const fn of<M: Message>(t: Topic<M>) -> Self {
        Self {
            name: t.name,
            type_name: M::TYPE_NAME,
            schema: M::SCHEMA,
        }
    }
}
