//! ROS 2 names of our topics and types, and the rmw_zenoh data key expression that carries
//! them (rmw_zenoh docs/design.md, "Topic and Service name mapping to Zenoh key
//! expressions"; `TopicInfo::TopicInfo` in liveliness_utils.cpp).

use crate::BridgeError;
use flatflow_msgs::TopicInfo;

/// The ROS 2 namespace every bridged topic lives under: `/flatflow/<namespace>`.
pub fn ros_namespace(namespace: &str) -> Result<String, BridgeError> {
    let ns = format!("/flatflow/{namespace}");
    check_ros_name(&ns)?;
    Ok(ns)
}

/// The ROS 2 name of one of our topics: `/flatflow/<namespace>/<topic without leading />`,
/// e.g. `/flatflow/default/plant/measurement`.
pub fn ros_topic(namespace: &str, topic: &str) -> Result<String, BridgeError> {
    let name = format!(
        "{}/{}",
        ros_namespace(namespace)?,
        topic.trim_start_matches('/')
    );
    check_ros_name(&name)?;
    Ok(name)
}

/// The type's name as DDS (and so rmw_zenoh's keys) spell it: `pkg/msg/Name` becomes
/// `pkg::msg::dds_::Name_`.
pub fn dds_type_name(ros_type: &str) -> Result<String, BridgeError> {
    let bad = |reason| BridgeError::RosName {
        name: ros_type.to_owned(),
        reason,
    };
    match ros_type.split('/').collect::<Vec<_>>()[..] {
        [pkg, "msg", name] if !pkg.is_empty() && !name.is_empty() => {
            Ok(format!("{pkg}::msg::dds_::{name}_"))
        }
        _ => Err(bad("a message type is pkg/msg/Name")),
    }
}

/// `/` replaced by `%`: how rmw_zenoh writes a name into one chunk of a liveliness key.
pub fn mangle(name: &str) -> String {
    name.replace('/', "%")
}

/// The key expression of a topic's data: `<domain>/<topic without leading or trailing
/// />/<DDS type name>/<type hash>`, e.g.
/// `0/flatflow/default/plant/measurement/flatflow_msgs::msg::dds_::Measurement_/RIHS01_...`.
pub fn data_key(domain: u32, ros_topic: &str, dds_type: &str, type_hash: &str) -> String {
    let topic = ros_topic.trim_start_matches('/').trim_end_matches('/');
    format!("{domain}/{topic}/{dds_type}/{type_hash}")
}

/// A fully qualified ROS 2 name: `/` then tokens of letters, digits and `_` joined by `/`,
/// none empty or starting with a digit (rcl's topic name rules, without substitutions).
pub fn check_ros_name(name: &str) -> Result<(), BridgeError> {
    let bad = |reason| BridgeError::RosName {
        name: name.to_owned(),
        reason,
    };
    let Some(rest) = name.strip_prefix('/') else {
        return Err(bad("a fully qualified name starts with /"));
    };
    for token in rest.split('/') {
        let mut chars = token.chars();
        match chars.next() {
            None => return Err(bad("a name has no empty token (no // and no trailing /)")),
            Some(c) if c.is_ascii_digit() => {
                return Err(bad("a token does not start with a digit"))
            }
            _ => {}
        }
        if !token.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
            return Err(bad("a token has only letters, digits and _"));
        }
    }
    Ok(())
}

/// One of our topics as ROS 2 sees it, with both its key expressions.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Route {
    /// Our topic (registry name, type name, schema).
    pub topic: TopicInfo,
    /// Its ROS 2 name, e.g. `/flatflow/default/plant/measurement`.
    pub ros_topic: String,
    /// Its type as DDS names it, e.g. `flatflow_msgs::msg::dds_::Measurement_`.
    pub dds_type: String,
    /// The type's `RIHS01_` hash.
    pub type_hash: String,
    /// rmw_zenoh's key expression of its data.
    pub ros_key: String,
    /// Our key expression of it, `flatflow/<namespace>/<topic>`.
    pub our_key: String,
}

impl Route {
    /// The route of `topic` in our `namespace` and the ROS 2 domain `domain`.
    pub fn new(topic: TopicInfo, namespace: &str, domain: u32) -> Result<Self, BridgeError> {
        let ros_topic = ros_topic(namespace, topic.name)?;
        let dds_type = dds_type_name(topic.type_name)?;
        let type_hash = flatflow_ros2::type_hash(topic.type_name, topic.schema)?;
        Ok(Self {
            ros_key: data_key(domain, &ros_topic, &dds_type, &type_hash),
            our_key: flatflow_bus_zenoh::topic_key(namespace, topic.name)?,
            topic,
            ros_topic,
            dds_type,
            type_hash,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use flatflow_msgs::topics;

    #[test]
    fn our_topics_get_ros_names_under_flatflow_and_the_namespace() {
        assert_eq!(
            ros_topic("default", "/plant/measurement").unwrap(),
            "/flatflow/default/plant/measurement"
        );
        assert_eq!(ros_namespace("v2").unwrap(), "/flatflow/v2");
        for bad in ["", "a-b", "2nd", "a/b/", "a//b", "x.y", "*"] {
            assert!(
                ros_namespace(bad).is_err(),
                "{bad:?} is no ROS 2 name token"
            );
        }
    }

    #[test]
    fn every_registry_topic_has_a_route() {
        for t in topics::ALL {
            let r = Route::new(t, "default", 0).unwrap();
            assert!(r.ros_topic.starts_with("/flatflow/default/"), "{r:?}");
            assert_eq!(r.our_key, format!("flatflow/default{}", t.name));
            zenoh::key_expr::KeyExpr::try_from(r.ros_key.as_str()).expect("a valid key");
        }
    }

    #[test]
    fn type_names_are_spelled_as_dds_spells_them() {
        assert_eq!(
            dds_type_name("flatflow_msgs/msg/Measurement").unwrap(),
            "flatflow_msgs::msg::dds_::Measurement_"
        );
        assert_eq!(
            dds_type_name("std_msgs/msg/String").unwrap(),
            "std_msgs::msg::dds_::String_"
        );
        for bad in ["Measurement", "a/srv/B", "a/msg/", "/msg/B", "a/msg/B/c"] {
            assert!(dds_type_name(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn the_data_key_is_rmw_zenohs() {
        // rmw_zenoh docs/design.md's own examples.
        let hash = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18";
        let string = "std_msgs::msg::dds_::String_";
        assert_eq!(
            data_key(0, "/chatter", string, hash),
            format!("0/chatter/{string}/{hash}")
        );
        assert_eq!(
            data_key(0, "/robot1/chatter", string, hash),
            format!("0/robot1/chatter/{string}/{hash}")
        );
        let r = Route::new(TopicInfo::of(topics::MEASUREMENT), "default", 3).unwrap();
        assert_eq!(
            r.ros_key,
            "3/flatflow/default/plant/measurement/flatflow_msgs::msg::dds_::Measurement_/\
             RIHS01_1655a4e8f371b2a716e0aa814d1f25e4dc4f129136c7f5b25a5e8c7b04e150c2"
        );
    }

    #[test]
    fn mangling_replaces_every_slash() {
        assert_eq!(mangle("/flatflow/default"), "%flatflow%default");
        assert_eq!(mangle("/"), "%");
        assert_eq!(mangle("abc"), "abc");
    }
}
