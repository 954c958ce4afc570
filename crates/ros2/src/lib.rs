//! flatflow's messages as ROS 2 sees them.
//!
//! - [`msg`] parses ROS 2 `.msg` text and the `ros2msg` schemas our messages carry (the
//!   definition, then each dependency after a line of `=` and `MSG: pkg/Type`).
//! - [`hash`] computes the REP-2011 type description of a message and its `RIHS01_` type hash
//!   exactly as `rosidl_generator_type_description` does (ROS 2 Jazzy), e.g. for the type part of
//!   an rmw_zenoh key expression.
//! - [`package`] generates the ROS 2 package `flatflow_msgs` (package.xml, CMakeLists.txt,
//!   msg/) from `schemas/*.msg`, writes it and compares a directory with it.
//!
//! [`type_hashes`] lists the hash of every message type we publish or record.
#![deny(missing_docs)]

pub mod hash;
pub mod msg;
pub mod package;

pub use hash::{type_hash, TypeDescription};
pub use msg::{parse_msg, parse_schema, Schema, TypeName};
pub use package::{check_package, generate_package, Difference, GeneratedFile, MsgFile};

use flatflow_msgs::viz::{self, RosMessage};
use flatflow_msgs::{topics, Message, TopicInfo};
use std::path::PathBuf;

/// Why a definition, a schema or a package could not be handled.
#[derive(Debug, thiserror::Error)]
pub enum Ros2Error {
    /// A line of a definition is not valid `.msg` syntax.
    #[error("{type_name}, line {line}: {reason}")]
    Parse {
        /// The type whose definition holds the line.
        type_name: String,
        /// Line number within that definition, from 1.
        line: usize,
        /// What is wrong with it.
        reason: String,
    },
    /// A type name is not `pkg/Name` or `pkg/msg/Name` with valid ROS 2 names.
    #[error("{name:?} is not a ROS 2 message type name: {reason}")]
    TypeName {
        /// The name as given.
        name: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A field refers to a type the schema does not define.
    #[error("{type_name}: field `{field}` has type {missing}, which the schema does not define")]
    UnknownType {
        /// The type holding the field.
        type_name: String,
        /// The field.
        field: String,
        /// The type it refers to.
        missing: String,
    },
    /// A schema defines one type twice.
    #[error("the schema defines {0} twice")]
    DuplicateType(String),
    /// A schema does not start with the definition of the type it is for, or a section
    /// separator is not followed by `MSG: pkg/Type`.
    #[error("schema of {type_name}: {reason}")]
    Schema {
        /// The type the schema is for.
        type_name: String,
        /// What is wrong with it.
        reason: String,
    },
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
}

/// Type name and `ros2msg` schema of every message type we publish or record: the pipeline's
/// messages (every topic of the registry, the handshake's too) and the standard types of the
/// derived visualization channels. Each type once, in the registry's order.
pub fn message_types() -> Vec<(&'static str, &'static str)> {
    let pipeline = topics::ALL
        .into_iter()
        .chain([TopicInfo::of(topics::HELLO)]);
    let mut all: Vec<_> = pipeline.map(|t| (t.type_name, t.schema)).collect();
    all.extend(viz_types());
    let mut seen = std::collections::HashSet::new();
    all.retain(|(name, _)| seen.insert(*name));
    all
}

/// The standard ROS 2 types of [`flatflow_msgs::viz`].
fn viz_types() -> [(&'static str, &'static str); 11] {
    fn of<M: RosMessage>() -> (&'static str, &'static str) {
        (M::TYPE_NAME, M::SCHEMA)
    }
    [
        of::<viz::Time>(),
        of::<viz::Header>(),
        of::<viz::Vector3>(),
        of::<viz::Quaternion>(),
        of::<viz::Point>(),
        of::<viz::Pose>(),
        of::<viz::PoseStamped>(),
        of::<viz::Transform>(),
        of::<viz::TransformStamped>(),
        of::<viz::TFMessage>(),
        of::<viz::Path>(),
    ]
}

/// The `RIHS01_` type hash of a pipeline message type.
pub fn message_hash<M: Message>() -> Result<String, Ros2Error> {
    type_hash(M::TYPE_NAME, M::SCHEMA)
}

/// The `RIHS01_` type hash of every type of [`message_types`], with its type name.
pub fn type_hashes() -> Result<Vec<(&'static str, String)>, Ros2Error> {
    message_types()
        .into_iter()
        .map(|(name, schema)| Ok((name, type_hash(name, schema)?)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_type_of_ours_hashes() {
        let hashes = type_hashes().expect("every schema of ours parses and hashes");
        let names: Vec<_> = hashes.iter().map(|(n, _)| *n).collect();
        for expected in [
            "flatflow_msgs/msg/Measurement",
            "flatflow_msgs/msg/ReferenceWindow",
            "flatflow_msgs/msg/Hello",
            "flatflow_msgs/msg/Report",
            "tf2_msgs/msg/TFMessage",
            "nav_msgs/msg/Path",
        ] {
            assert!(
                names.contains(&expected),
                "{expected} missing from {names:?}"
            );
        }
        for (name, hash) in &hashes {
            assert!(
                hash.starts_with("RIHS01_") && hash.len() == 71,
                "{name}: {hash}"
            );
        }
        let distinct: std::collections::HashSet<_> = hashes.iter().map(|(_, h)| h).collect();
        assert_eq!(distinct.len(), hashes.len(), "two types share a hash");
    }

    #[test]
    fn the_hash_follows_the_fields() {
        let base = message_hash::<flatflow_msgs::Measurement>().expect("hashes");
        let schema = flatflow_msgs::Measurement::SCHEMA;
        let name = flatflow_msgs::Measurement::TYPE_NAME;
        let renamed = schema.replacen("float64[3] att_rad", "float64[3] att_deg", 1);
        let resized = schema.replacen("float64[3] att_rad", "float64[4] att_rad", 1);
        let retyped = schema.replacen("float64[3] att_rad", "float32[3] att_rad", 1);
        let in_dependency = schema.replacen("uint64 stamp_ns", "int64 stamp_ns", 1);
        for changed in [renamed, resized, retyped, in_dependency] {
            assert_ne!(changed, schema, "the edit applies");
            assert_ne!(type_hash(name, &changed).expect("hashes"), base);
        }
        let commented = schema.replacen("float64[3] att_rad", "float64[3] att_rad # rad", 1);
        assert_eq!(type_hash(name, &commented).expect("hashes"), base);
    }
}
