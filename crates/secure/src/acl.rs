//! The router's zenoh access-control policy: default deny, one subject per service (matched
//! by its certificate's common name), allowed exactly what the topic table says it does.

use serde_json::{json, Value};

/// What one service does on the bus, as zenoh key expressions.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Access {
    /// The service name: its certificate's common name and its subject id.
    pub service: String,
    /// Key expressions it publishes on.
    pub puts: Vec<String>,
    /// Key expressions it subscribes to.
    pub subscribes: Vec<String>,
    /// Its liveliness tokens' key expressions (one per namespace; none for a listener).
    pub tokens: Vec<String>,
    /// Key expressions on which it may send and receive every kind of message: what another
    /// router relays for its own side (none for a service).
    pub relays: Vec<String>,
}

/// Every message kind zenoh's access control knows: a linked router forwards them all.
const ALL_MESSAGES: [&str; 9] = [
    "put",
    "delete",
    "declare_subscriber",
    "query",
    "declare_queryable",
    "reply",
    "liveliness_token",
    "declare_liveliness_subscriber",
    "liveliness_query",
];

/// One allow rule, or nothing for an empty list of key expressions (zenoh refuses those).
fn rule(id: String, messages: &[&str], flows: &[&str], keys: &[String]) -> Option<(String, Value)> {
    (!keys.is_empty()).then(|| {
        let r = json!({
            "id": id, "permission": "allow", "flows": flows,
            "messages": messages, "key_exprs": keys,
        });
        (id, r)
    })
}

/// The allow rules of one service, seen from the router: what it may send in (ingress)
/// and what the router may send out to it (egress).
fn rules_of(a: &Access) -> Vec<(String, Value)> {
    let s = &a.service;
    [
        // It publishes its topics, and hears who subscribes to them.
        rule(format!("{s}: put"), &["put"], &["ingress"], &a.puts),
        rule(
            format!("{s}: learn subscribers"),
            &["declare_subscriber"],
            &["egress"],
            &a.puts,
        ),
        // It subscribes to its inputs and receives them.
        rule(
            format!("{s}: subscribe"),
            &["declare_subscriber"],
            &["ingress"],
            &a.subscribes,
        ),
        rule(
            format!("{s}: receive"),
            &["put"],
            &["egress"],
            &a.subscribes,
        ),
        rule(
            format!("{s}: alive"),
            &["liveliness_token"],
            &["ingress"],
            &a.tokens,
        ),
        rule(
            format!("{s}: relay"),
            &ALL_MESSAGES,
            &["ingress", "egress"],
            &a.relays,
        ),
    ]
    .into_iter()
    .flatten()
    .collect()
}

/// The `access_control` block of the router's zenoh configuration.
pub fn policy(services: &[Access]) -> Value {
    let mut rules = Vec::new();
    let mut subjects = Vec::new();
    let mut policies = Vec::new();
    for a in services {
        let own = rules_of(a);
        let ids: Vec<&String> = own.iter().map(|(id, _)| id).collect();
        policies.push(json!({"id": a.service, "rules": ids, "subjects": [a.service]}));
        subjects.push(json!({"id": a.service, "cert_common_names": [a.service]}));
        rules.extend(own.iter().map(|(_, r)| r.clone()));
    }
    json!({
        "enabled": true,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn access(service: &str, puts: &[&str], subscribes: &[&str]) -> Access {
        let keys = |v: &[&str]| v.iter().map(|s| s.to_string()).collect();
        Access {
            service: service.into(),
            puts: keys(puts),
            subscribes: keys(subscribes),
            tokens: vec![format!("ns/alive/{service}")],
            relays: Vec::new(),
        }
    }

    #[test]
    fn each_service_may_only_do_what_it_is_listed_for() {
        let p = policy(&[
            access("plant", &["ns/clock"], &["ns/command"]),
            access("logger", &[], &["ns/clock"]),
        ]);
        assert_eq!(p["default_permission"], "deny");
        let rules = p["rules"].as_array().unwrap();
        let find = |id: &str| {
            rules
                .iter()
                .find(|r| r["id"] == id)
                .unwrap_or_else(|| panic!("{id}"))
        };
        assert_eq!(find("plant: put")["key_exprs"], json!(["ns/clock"]));
        assert_eq!(find("plant: put")["flows"], json!(["ingress"]));
        assert_eq!(find("plant: receive")["key_exprs"], json!(["ns/command"]));
        assert_eq!(find("logger: receive")["flows"], json!(["egress"]));
        assert!(
            rules.iter().all(|r| r["id"] != "logger: put"),
            "no empty rule"
        );
        assert_eq!(
            p["subjects"][1],
            json!({"id": "logger", "cert_common_names": ["logger"]})
        );
        let logger_rules = p["policies"][1]["rules"].as_array().unwrap();
        assert!(logger_rules
            .iter()
            .all(|r| r.as_str().unwrap().starts_with("logger: ")));
    }
}
