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

/// Where zenoh-ext's advanced publisher of each of `keys` announces its last sequence number
/// and answers for its cache (`<key>/@adv/**`; `**` alone never matches the `@adv` chunk).
fn recovery_keys(keys: &[String]) -> Vec<String> {
    keys.iter().map(|k| format!("{k}/@adv/**")).collect()
}

/// The keys and their recovery keys: a cache's replies carry the topic's own key.
fn with_recovery(keys: &[String]) -> Vec<String> {
    keys.iter().cloned().chain(recovery_keys(keys)).collect()
}

/// The rules of recovery (zenoh-ext's advanced publisher and subscriber), on exactly the
/// topics the service already publishes or hears: its publishers announce their last
/// message and answer queries for the ones missed; its subscribers ask for them.
fn recovery_rules_of(a: &Access) -> [Option<(String, Value)>; 6] {
    let s = &a.service;
    let (kept, asked) = (recovery_keys(&a.puts), recovery_keys(&a.subscribes));
    [
        rule(
            format!("{s}: keep"),
            &["put", "declare_queryable"],
            &["ingress"],
            &kept,
        ),
        rule(
            format!("{s}: resend"),
            &["reply"],
            &["ingress"],
            &with_recovery(&a.puts),
        ),
        rule(
            format!("{s}: hear askers"),
            &["query", "declare_subscriber"],
            &["egress"],
            &kept,
        ),
        rule(
            format!("{s}: ask"),
            &["declare_subscriber", "query"],
            &["ingress"],
            &asked,
        ),
        rule(
            format!("{s}: hear keepers"),
            &["put", "declare_queryable"],
            &["egress"],
            &asked,
        ),
        rule(
            format!("{s}: recover"),
            &["reply"],
            &["egress"],
            &with_recovery(&a.subscribes),
        ),
    ]
}

/// The allow rules of one service, seen from the router: what it may send in (ingress)
/// and what the router may send out to it (egress).
fn rules_of(a: &Access) -> Vec<(String, Value)> {
    let s = &a.service;
    let plain = [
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
    ];
    (plain.into_iter().chain(recovery_rules_of(a)))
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
        let adv = json!(["ns/clock/@adv/**"]);
        assert_eq!(find("plant: keep")["key_exprs"], adv);
        assert_eq!(find("plant: keep")["flows"], json!(["ingress"]));
        assert_eq!(find("plant: hear askers")["flows"], json!(["egress"]));
        assert_eq!(find("logger: ask")["key_exprs"], adv);
        let replies = json!(["ns/clock", "ns/clock/@adv/**"]);
        assert_eq!(find("plant: resend")["key_exprs"], replies);
        assert_eq!(find("logger: recover")["key_exprs"], replies);
        assert_eq!(find("logger: recover")["messages"], json!(["reply"]));
        let logger_rules = p["policies"][1]["rules"].as_array().unwrap();
        assert!(logger_rules
            .iter()
            .all(|r| r.as_str().unwrap().starts_with("logger: ")));
    }
}
