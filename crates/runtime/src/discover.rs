//! Which flights are live, for the listening tools (`flatflow topic`, `flatflow view`).
//!
//! - iceoryx2: the publish-subscribe services a live process holds open
//!   ([`flatflow_bus_iceoryx2::live_services`]); a service `flatflow/<namespace>/<topic>` names
//!   its namespace and topic.
//! - zenoh: the services' liveliness tokens `flatflow/<namespace>/alive/<service>`
//!   ([`flatflow_bus_zenoh::ZenohBus::live_tokens`]), queried over the endpoints given or
//!   those the launcher announced.
//! - The launcher announces each flight it runs ([`announce`]): a file in
//!   `<temp dir>/flatflow-flights/` with its transport, namespace and (zenoh) the endpoint its
//!   services use, removed when the flight ends; files of processes that are gone are ignored.

use crate::endpoint::Endpoint;
use crate::launch::FlightBus;
use crate::process::Transport;
use crate::topic::publisher_of;
use crate::RuntimeError;
use flatflow_bus::BusError;
use flatflow_bus_zenoh::{ZenohBus, ZenohOptions};
use flatflow_msgs::{graph, topics};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Duration;

/// A live flight as the tools see it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct LiveFlight {
    /// `iceoryx2` or `zenoh`.
    pub transport: &'static str,
    /// Its namespace.
    pub namespace: String,
    /// zenoh: an endpoint that reaches its services (announced by the launcher or given).
    pub endpoint: Option<String>,
    /// zenoh: the services whose liveliness token is live.
    pub services: Vec<String>,
    /// Its live topics, each with the service that publishes it (the registry's producer).
    pub topics: Vec<LiveTopic>,
}

/// A topic of a live flight.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct LiveTopic {
    /// Topic name.
    pub name: &'static str,
    /// Who publishes it.
    pub publisher: String,
}

/// The flights live over iceoryx2 on this host, by namespace.
pub fn iceoryx2_flights() -> Result<Vec<LiveFlight>, BusError> {
    let mut by_ns: BTreeMap<String, Vec<LiveTopic>> = BTreeMap::new();
    for name in flatflow_bus_iceoryx2::live_services()? {
        let Some((ns, topic)) = split_service(&name) else {
            continue;
        };
        by_ns.entry(ns).or_default().push(LiveTopic {
            name: topic,
            publisher: publisher_of(topic),
        });
    }
    Ok(by_ns
        .into_iter()
        .map(|(namespace, topics)| LiveFlight {
            transport: "iceoryx2",
            namespace,
            endpoint: None,
            services: Vec::new(),
            topics,
        })
        .collect())
}

/// `<namespace>/<topic>` as the namespace and the registry's topic.
fn split_service(name: &str) -> Option<(String, &'static str)> {
    topics::ALL.iter().find_map(|t| {
        let ns = name.strip_suffix(t.name)?;
        (!ns.is_empty()).then(|| (ns.to_string(), t.name))
    })
}

/// How long a zenoh listener waits for the tokens.
const QUERY_LIMIT: Duration = Duration::from_secs(1);

/// The flights live over zenoh that `connect` reaches (default: the endpoints the launcher
/// announced), by namespace; none if there is nothing to connect to. `open` opens the
/// listener's session from the options (its identity, TLS).
pub fn zenoh_flights(
    options: &ZenohOptions,
    open: impl FnOnce(&ZenohOptions) -> Result<ZenohBus, BusError>,
) -> Result<Vec<LiveFlight>, BusError> {
    let mut o = options.clone();
    let announced: Vec<Announced> = (announced().into_iter())
        .filter(|a| a.transport == "zenoh" && a.endpoint.is_some())
        .collect();
    if o.connect.is_empty() {
        o.connect = announced
            .iter()
            .filter_map(|a| a.endpoint.clone())
            .collect();
        o.connect.sort();
        o.connect.dedup();
    }
    if o.connect.is_empty() && !o.multicast_scouting {
        return Ok(Vec::new());
    }
    let bus = open(&o)?;
    // Peers joining the mesh meet the others through gossip: give them a moment.
    std::thread::sleep(Duration::from_millis(300));
    let mut by_ns: BTreeMap<String, Vec<String>> = BTreeMap::new();
    for key in bus.live_tokens(QUERY_LIMIT)? {
        let Some((ns, service)) =
            (key.strip_prefix("flatflow/")).and_then(|k| k.rsplit_once("/alive/"))
        else {
            continue;
        };
        by_ns.entry(ns.into()).or_default().push(service.into());
    }
    Ok(by_ns
        .into_iter()
        .map(|(namespace, services)| {
            let endpoint = match options.connect.is_empty() {
                true => (announced.iter())
                    .find(|a| a.namespace == namespace)
                    .and_then(|a| a.endpoint.clone()),
                false => o.connect.first().cloned(),
            };
            let topics = (topics::ALL.iter())
                .filter(|t| {
                    graph::producer(t.name).is_none_or(|p| services.iter().any(|s| s == p.name))
                })
                .map(|t| LiveTopic {
                    name: t.name,
                    publisher: publisher_of(t.name),
                })
                .collect();
            LiveFlight {
                transport: "zenoh",
                namespace,
                endpoint,
                services,
                topics,
            }
        })
        .collect())
}

/// What the launcher says about a flight it runs.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Announced {
    /// `iceoryx2` or `zenoh`.
    pub transport: String,
    /// The flight's namespace.
    pub namespace: String,
    /// zenoh: the endpoint its services use.
    pub endpoint: Option<String>,
    /// The launcher's process.
    pub pid: u32,
}

/// Removes its flight's announcement when dropped.
#[derive(Debug)]
pub struct Announcement(Option<PathBuf>);

impl Drop for Announcement {
    fn drop(&mut self) {
        if let Some(p) = &self.0 {
            let _ = std::fs::remove_file(p);
        }
    }
}

fn announce_dir() -> PathBuf {
    std::env::temp_dir().join("flatflow-flights")
}

/// Announces `bus` until the result is dropped (best effort: a failure to write is logged).
pub fn announce(bus: &FlightBus) -> Announcement {
    let a = Announced {
        transport: bus.transport.name().into(),
        namespace: bus.namespace.clone(),
        endpoint: bus.zenoh_endpoint.clone(),
        pid: std::process::id(),
    };
    let dir = announce_dir();
    let path = dir.join(format!("{}.json", bus.namespace.replace('/', "%")));
    let written = std::fs::create_dir_all(&dir)
        .and_then(|()| std::fs::write(&path, serde_json::to_string(&a).unwrap_or_default()));
    match written {
        Ok(()) => Announcement(Some(path)),
        Err(e) => {
            tracing::warn!("cannot announce the flight in {}: {e}", dir.display());
            Announcement(None)
        }
    }
}

/// The flights announced by launchers still running.
pub fn announced() -> Vec<Announced> {
    let Ok(dir) = std::fs::read_dir(announce_dir()) else {
        return Vec::new();
    };
    let mut all: Vec<Announced> = dir
        .flatten()
        .filter_map(|e| std::fs::read_to_string(e.path()).ok())
        .filter_map(|s| serde_json::from_str::<Announced>(&s).ok())
        .filter(|a| nix::sys::signal::kill(nix::unistd::Pid::from_raw(a.pid as i32), None).is_ok())
        .collect();
    all.sort_by(|a, b| a.namespace.cmp(&b.namespace));
    all
}

/// Every live flight: over iceoryx2 on this host, over zenoh through `connect` (default: the
/// endpoints the launcher announced).
pub fn live_flights(connect: &[String]) -> Result<Vec<LiveFlight>, BusError> {
    let mut flights = iceoryx2_flights()?;
    let options = ZenohOptions {
        connect: connect.to_vec(),
        ..Default::default()
    };
    flights.extend(zenoh_flights(&options, ZenohBus::open)?);
    Ok(flights)
}

/// What `flatflow topic list` prints: the registry's topics with `registry`, else the live
/// flights found through `connect` (the registry when none is live); JSON with `json`.
pub fn list_text(registry: bool, json: bool, connect: &[String]) -> Result<String, RuntimeError> {
    let lines = |l: Vec<String>| l.iter().map(|l| format!("{l}\n")).collect::<String>();
    if registry {
        return Ok(match json {
            true => pretty(&crate::topic::list())?,
            false => lines(crate::topic::list_table()),
        });
    }
    let flights = live_flights(connect)?;
    Ok(match json {
        true => pretty(&flights)?,
        false if flights.is_empty() => {
            "no live flight (iceoryx2 on this host; zenoh: no endpoint announced or given with --connect); the registry (topic list --registry):\n".to_string()
                + &lines(crate::topic::list_table())
        }
        false => lines(flights_table(&flights)),
    })
}

/// `v` as indented JSON, a line.
fn pretty(v: &impl Serialize) -> Result<String, serde_json::Error> {
    Ok(serde_json::to_string_pretty(v)? + "\n")
}

/// The flights live on the transport `endpoint` listens on, whatever their namespace
/// (over zenoh through its endpoints, default: those announced); none in-process.
pub fn flights_at(endpoint: &Endpoint) -> Result<Vec<LiveFlight>, BusError> {
    match endpoint {
        Endpoint::Iceoryx2 { .. } => iceoryx2_flights(),
        Endpoint::Zenoh(o) => {
            endpoint.prepare();
            zenoh_flights(o, ZenohBus::open)
        }
        Endpoint::Inproc => Ok(Vec::new()),
    }
}

/// The flight a listener given no namespace attaches to: the one of `flights` (live over
/// `transport`). None live is `None` if `default_if_none` (the listener then waits on the
/// namespace `default`), else an error saying what to give, as several are.
pub fn choose(
    flights: &[LiveFlight],
    transport: Transport,
    connect_given: bool,
    default_if_none: bool,
) -> Result<Option<&LiveFlight>, RuntimeError> {
    match flights {
        [one] => Ok(Some(one)),
        [] if default_if_none => Ok(None),
        [] => Err(RuntimeError::NoLiveFlight {
            transport: transport.name(),
            hint: match transport {
                Transport::Zenoh if !connect_given => {
                    " (none announced on this host: give --connect ENDPOINT, and --namespace NS)"
                }
                _ => " (give --namespace NS for a flight yet to start)",
            },
        }),
        several => {
            let names: Vec<&str> = several.iter().map(|f| f.namespace.as_str()).collect();
            Err(RuntimeError::SeveralLiveFlights {
                count: names.len(),
                transport: transport.name(),
                names: names.join(", "),
            })
        }
    }
}

/// The live flights as lines for a person: per flight its namespace, then its topics and
/// who publishes them.
pub fn flights_table(flights: &[LiveFlight]) -> Vec<String> {
    let mut lines = Vec::new();
    for f in flights {
        let mut head = format!("{} namespace {}", f.transport, f.namespace);
        if let Some(e) = &f.endpoint {
            head += &format!(" (connect {e})");
        }
        if !f.services.is_empty() {
            head += &format!(", live services: {}", f.services.join(", "));
        }
        lines.push(head);
        lines.extend(
            (f.topics.iter()).map(|t| format!("  {:<26} published by {}", t.name, t.publisher)),
        );
    }
    lines
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_service_name_gives_its_namespace_and_topic() {
        assert_eq!(
            split_service("lab/run1/plant/clock"),
            Some(("lab/run1".into(), "/plant/clock"))
        );
        assert_eq!(split_service("/plant/clock"), None);
        assert_eq!(split_service("ns/not/a/topic"), None);
    }

    #[test]
    fn the_registry_is_listed_as_its_table_or_as_json() {
        let text = list_text(true, false, &[]).unwrap();
        let table: Vec<String> = crate::topic::list_table();
        assert_eq!(text.lines().collect::<Vec<_>>(), table);
        let json: serde_json::Value =
            serde_json::from_str(&list_text(true, true, &[]).unwrap()).unwrap();
        assert_eq!(json.as_array().unwrap().len(), crate::topic::list().len());
        assert_eq!(json[0]["name"], crate::topic::list()[0].name);
    }

    fn flight(namespace: &str) -> LiveFlight {
        LiveFlight {
            transport: "iceoryx2",
            namespace: namespace.into(),
            endpoint: None,
            services: Vec::new(),
            topics: Vec::new(),
        }
    }

    #[test]
    fn a_listener_attaches_to_the_one_live_flight_and_is_told_what_to_give_otherwise() {
        let one = [flight("a")];
        let got = choose(&one, Transport::Iceoryx2, false, false).unwrap();
        assert_eq!(got.map(|f| f.namespace.as_str()), Some("a"));
        assert_eq!(choose(&[], Transport::Iceoryx2, false, true).unwrap(), None);
        let none = |t, connect| choose(&[], t, connect, false).unwrap_err().to_string();
        assert_eq!(
            none(Transport::Iceoryx2, false),
            "no live flight over iceoryx2 (give --namespace NS for a flight yet to start)"
        );
        assert!(none(Transport::Zenoh, false).contains("give --connect ENDPOINT"));
        assert!(none(Transport::Zenoh, true)
            .ends_with("(give --namespace NS for a flight yet to start)"));
        let two = [flight("a"), flight("b")];
        let e = choose(&two, Transport::Zenoh, true, true)
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "2 live flights over zenoh: a, b; choose one with --namespace"
        );
    }
}
