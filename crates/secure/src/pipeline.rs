//! The policy of the flatflow pipeline: every service of the registry
//! (`flatflow_msgs::graph`), with the zenoh key expressions of what it publishes and
//! subscribes to in one namespace, and the [`VIEWER`], who only listens.

use crate::acl::{policy, Access};
use crate::certs::{make_identities, SecureError};
use flatflow_bus::BusError;
use flatflow_bus_zenoh::{alive_key, topic_key};
use flatflow_msgs::graph::services;
use serde_json::Value;
use std::path::Path;

/// The identity of listeners (live view, topic tools): it may subscribe to every recorded
/// topic of the registry and publish nothing.
pub const VIEWER: &str = "viewer";

/// Every identity `flatflow certs` makes besides the router's: the registry's services, then
/// the [`VIEWER`].
pub fn identity_names() -> Vec<&'static str> {
    services().iter().map(|s| s.name).chain([VIEWER]).collect()
}

/// Host names every router certificate carries: compose's service name and the loopback.
pub const ROUTER_HOSTS: [&str; 3] = ["router", "localhost", "127.0.0.1"];

/// Makes in `dir` a CA and an identity for each of [`identity_names`] and for the router,
/// whose certificate names [`ROUTER_HOSTS`] and `more_hosts`; returns the names, in order.
pub fn make_pipeline_identities(
    dir: &Path,
    more_hosts: &[String],
) -> Result<Vec<&'static str>, SecureError> {
    let hosts: Vec<&str> = (ROUTER_HOSTS.into_iter())
        .chain(more_hosts.iter().map(String::as_str))
        .collect();
    let mut names: Vec<(&str, &[&str])> = (identity_names().into_iter())
        .map(|name| (name, &[][..]))
        .collect();
    names.push((ROUTER, &hosts));
    make_identities(dir, &names)?;
    Ok(identity_names().into_iter().chain([ROUTER]).collect())
}

/// The router's identity (and its certificate's common name).
pub const ROUTER: &str = "router";

/// The router's `access_control` block for the pipeline in each of `namespaces` (a fleet:
/// one per vehicle). Another router holding the router identity (one router per side,
/// linked) relays everything in those namespaces.
pub fn pipeline_policy(namespaces: &[&str]) -> Result<Value, BusError> {
    let keys = |topics: Vec<flatflow_msgs::TopicInfo>| -> Result<Vec<String>, BusError> {
        (namespaces.iter())
            .flat_map(|ns| topics.iter().map(move |t| topic_key(ns, t.name)))
            .collect()
    };
    let tokens = |service: &str| -> Result<Vec<String>, BusError> {
        namespaces.iter().map(|ns| alive_key(ns, service)).collect()
    };
    let accesses = services()
        .iter()
        .map(|s| {
            Ok(Access {
                service: s.name.to_string(),
                puts: keys(s.publications())?,
                subscribes: keys(s.subscriptions())?,
                tokens: tokens(s.name)?,
                relays: Vec::new(),
            })
        })
        .chain(std::iter::once(Ok(Access {
            service: VIEWER.into(),
            puts: Vec::new(),
            subscribes: keys(flatflow_msgs::topics::ALL.to_vec())?,
            tokens: Vec::new(),
            relays: Vec::new(),
        })))
        .chain(std::iter::once(Ok(Access {
            service: ROUTER.into(),
            puts: Vec::new(),
            subscribes: Vec::new(),
            tokens: Vec::new(),
            relays: relayed_keys(namespaces)?,
        })))
        .collect::<Result<Vec<_>, BusError>>()?;
    Ok(policy(&accesses))
}

/// What a linked router relays in each namespace: everything, recovery included
/// (`flatflow/<ns>/**` does not match the `@adv` chunk of the recovery keys).
fn relayed_keys(namespaces: &[&str]) -> Result<Vec<String>, BusError> {
    let mut keys = Vec::new();
    for ns in namespaces {
        let ns = namespace_key(ns)?;
        keys.extend([format!("{ns}/**"), format!("{ns}/**/@adv/**")]);
    }
    Ok(keys)
}

/// `flatflow/<namespace>`, checked as the topic keys are.
fn namespace_key(namespace: &str) -> Result<String, BusError> {
    let probe = topic_key(namespace, "x")?;
    Ok(probe.trim_end_matches("/x").to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pipeline_gets_an_identity_per_service_the_viewer_and_the_router() {
        let dir = tempfile::tempdir().unwrap();
        let names = make_pipeline_identities(dir.path(), &["10.0.0.7".into()]).unwrap();
        assert_eq!(names.len(), services().len() + 2);
        assert_eq!(names[names.len() - 2..], [VIEWER, "router"]);
        for name in names {
            crate::find_identity(dir.path(), name).unwrap();
        }
    }

    #[test]
    fn the_viewer_hears_every_topic_and_may_not_publish() {
        let p = pipeline_policy(&["lab"]).unwrap();
        let rules = p["rules"].as_array().unwrap();
        let of_viewer: Vec<&str> = (rules.iter())
            .map(|r| r["id"].as_str().unwrap())
            .filter(|id| id.starts_with("viewer: "))
            .collect();
        assert_eq!(
            of_viewer,
            [
                "viewer: subscribe",
                "viewer: receive",
                "viewer: ask",
                "viewer: hear keepers",
                "viewer: recover"
            ]
        );
        let receive = rules.iter().find(|r| r["id"] == "viewer: receive").unwrap();
        let keys = receive["key_exprs"].as_array().unwrap();
        assert_eq!(keys.len(), flatflow_msgs::topics::ALL.len());
        assert!(keys.contains(&serde_json::json!("flatflow/lab/plant/true_state")));
        assert_eq!(identity_names().last(), Some(&VIEWER));
    }

    #[test]
    fn only_the_controller_may_command_and_only_its_consumers_and_the_viewer_hear_it() {
        let p = pipeline_policy(&["lab"]).unwrap();
        let command = serde_json::json!("flatflow/lab/controller/command");
        let rules = p["rules"].as_array().unwrap();
        let holders = |suffix: &str| -> Vec<String> {
            rules
                .iter()
                .filter(|r| r["id"].as_str().unwrap().ends_with(suffix))
                .filter(|r| r["key_exprs"].as_array().unwrap().contains(&command))
                .map(|r| r["id"].as_str().unwrap().to_string())
                .collect()
        };
        assert_eq!(holders(": put"), ["controller: put"]);
        assert_eq!(holders(": resend"), ["controller: resend"], "replies too");
        assert_eq!(
            holders(": receive"),
            ["logger: receive", "plant: receive", "viewer: receive"]
        );
    }

    #[test]
    fn a_linked_router_relays_every_message_of_each_namespace_and_nothing_else() {
        let p = pipeline_policy(&["vehicle-1", "vehicle-2"]).unwrap();
        let rules = p["rules"].as_array().unwrap();
        let of = |id: &str| rules.iter().find(|r| r["id"] == id).unwrap();
        let relay = of("router: relay");
        assert_eq!(
            relay["key_exprs"],
            serde_json::json!([
                "flatflow/vehicle-1/**",
                "flatflow/vehicle-1/**/@adv/**",
                "flatflow/vehicle-2/**",
                "flatflow/vehicle-2/**/@adv/**"
            ])
        );
        assert_eq!(relay["flows"], serde_json::json!(["ingress", "egress"]));
        assert!(relay["messages"]
            .as_array()
            .unwrap()
            .contains(&"liveliness_token".into()));
        let plant_puts = of("plant: put")["key_exprs"].as_array().unwrap();
        for ns in ["vehicle-1", "vehicle-2"] {
            let clock = serde_json::json!(format!("flatflow/{ns}/plant/clock"));
            assert!(plant_puts.contains(&clock), "{ns}");
        }
        let ids: Vec<&str> = rules.iter().map(|r| r["id"].as_str().unwrap()).collect();
        assert_eq!(
            ids.iter().filter(|id| id.starts_with("router: ")).count(),
            1
        );
        assert_eq!(
            p["subjects"].as_array().unwrap().last().unwrap()["id"],
            ROUTER
        );
    }
}
