//! compose.yaml turned into a swarm stack. Swarm takes compose files but not everything in
//! ours: no `depends_on` conditions, `ipc`, `shm_size` or `network_mode`, and nothing runs
//! once before the others. So the stack is derived, not written twice: the same services,
//! images, commands and environment, with
//! - the one-shot services (`network_mode: none`: setup, certs, report) left out: the run
//!   file becomes a swarm config and each identity three swarm secrets, made beforehand by
//!   `flatflow swarm`; the report is `flatflow analyze` on the bags;
//! - each service placed by its compose network: `vehicle` on nodes labelled
//!   `flatflow.vehicle=true`, `ground` on `flatflow.ground=true` (one label per role, so that
//!   one node may carry both);
//! - the router, on both compose networks, split into one router per side, linked over a
//!   network of their own: the vehicle's router answers to `router` on the vehicle network,
//!   so every service keeps compose's command;
//! - a fleet as replicas: with more than one vehicle, the task slot names each replica's
//!   namespace and bag.

use crate::SwarmError;
use serde_yaml::{Mapping, Value};
use std::path::PathBuf;

/// The compose service that routes; the stack runs it once per side.
pub const ROUTER: &str = "router";
/// The vehicle side's router.
pub const VEHICLE_ROUTER: &str = "router-vehicle";
/// The ground router's name on the routers' link (the vehicle router connects to it), which
/// the router certificate therefore carries, as it does [`VEHICLE_ROUTER`].
pub const GROUND_ROUTER_HOST: &str = "router-ground";
/// The network only the two routers share.
pub const LINK: &str = "link";
/// The swarm config holding the run file.
pub const RUN_CONFIG: &str = "run";
/// The run file's name, in the bundle and in the directory compose mounts `setup` at.
pub const RUN_FILE: &str = "run.toml";
/// The files of one identity (`flatflow certs`), each its own swarm secret.
const IDENTITY_FILES: [&str; 3] = ["ca.pem", "cert.pem", "key.pem"];
/// The variables that name a replica's namespace and its logger's bag.
pub const NAMESPACE_VAR: &str = "FLATFLOW_NAMESPACE";
/// The logger's bag, in place of its `--bag` argument (swarm fills templates in the
/// environment, not in commands).
pub const BAG_VAR: &str = "FLATFLOW_BAG_PATH";
/// The swarm template of a replica's slot (1..=replicas).
const SLOT: &str = "{{.Task.Slot}}";

/// Where a service runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// Flies: the plant and the estimator.
    Vehicle,
    /// Everything else.
    Ground,
}

impl Role {
    /// The compose network of this side, and the node label (`flatflow.<name>=true`).
    pub fn name(self) -> &'static str {
        match self {
            Role::Vehicle => "vehicle",
            Role::Ground => "ground",
        }
    }

    /// The placement constraint of its services.
    pub fn constraint(self) -> String {
        format!("node.labels.flatflow.{} == true", self.name())
    }
}

/// What the stack holds besides compose's definitions.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StackOptions {
    /// Vehicles: replicas of every service but the routers.
    pub vehicles: usize,
    /// Where `./bags` is on the logger's node (an absolute path).
    pub bags: PathBuf,
    /// Compose profiles to include (`live`: the viewer).
    pub profiles: Vec<String>,
}

/// How a fleet's namespaces start: `vehicle-<slot>`.
const VEHICLE_PREFIX: &str = "vehicle-";

/// The namespace of vehicle `slot` (from 1) in a fleet.
pub fn vehicle_namespace(slot: usize) -> String {
    format!("{VEHICLE_PREFIX}{slot}")
}

/// The swarm stack of `compose` (a compose file with its merge keys applied).
pub fn stack_of(compose: &Value, o: &StackOptions) -> Result<Value, SwarmError> {
    if o.vehicles == 0 {
        return Err(SwarmError::Compose(
            "a stack needs at least one vehicle".into(),
        ));
    }
    let services = compose
        .get("services")
        .and_then(Value::as_mapping)
        .ok_or_else(|| SwarmError::Compose("no services".into()))?;
    let mut out = Mapping::new();
    let mut secrets = Mapping::new();
    for (name, s) in services {
        let name = name.as_str().unwrap_or_default();
        if skipped(s, &o.profiles) {
            continue;
        }
        for (name, service) in swarm_services(name, s, o)? {
            let mounts = mounts_of(&name, s, o)?;
            for identity in &mounts.identities {
                for (secret, file) in identity_secrets(identity) {
                    secrets.insert(secret.into(), map([("file", file.into())]));
                }
            }
            out.insert(name.into(), with_mounts(service, mounts));
        }
    }
    let overlay = || map([("driver", "overlay".into())]);
    let networks = map([
        (Role::Vehicle.name(), overlay()),
        (Role::Ground.name(), overlay()),
        (LINK, overlay()),
    ]);
    let configs = map([(RUN_CONFIG, map([("file", RUN_FILE.into())]))]);
    Ok(map([
        ("version", "3.8".into()),
        ("services", out.into()),
        ("networks", networks),
        ("secrets", secrets.into()),
        ("configs", configs),
    ]))
}

/// One-shot services, and those of a profile not asked for.
fn skipped(s: &Value, profiles: &[String]) -> bool {
    let one_shot = s.get("network_mode").and_then(Value::as_str) == Some("none");
    let of_profile = s.get("profiles").and_then(Value::as_sequence);
    let wanted = of_profile.is_none_or(|p| {
        p.iter()
            .any(|p| profiles.iter().any(|w| Some(w.as_str()) == p.as_str()))
    });
    one_shot || !wanted
}

/// The swarm services one compose service becomes: itself, or for the router one per side.
fn swarm_services(
    name: &str,
    s: &Value,
    o: &StackOptions,
) -> Result<Vec<(String, Mapping)>, SwarmError> {
    let command = strings(s.get("command"), name, "command")?;
    if name == ROUTER {
        return routers(s, &command, o);
    }
    let role = role_of(name, s)?;
    let mut env = environment(s);
    let mut command = command;
    if o.vehicles > 1 && name != "viewer" {
        env.insert(NAMESPACE_VAR.into(), vehicle_namespace_template().into());
    }
    if let Some(bag) = take_arg(&mut command, "--bag") {
        env.insert(BAG_VAR.into(), bag_of_slot(&bag, o.vehicles).into());
    }
    if name == "viewer" && o.vehicles > 1 {
        return Err(SwarmError::Compose(
            "the live view watches one flight: deploy it with one vehicle".into(),
        ));
    }
    let mut service = base(s, env, command);
    service.insert("networks".into(), seq([role.name()]));
    if let Some(ports) = s.get("ports") {
        service.insert("ports".into(), host_ports(ports, name)?);
    }
    service.insert("deploy".into(), deploy(role, o.vehicles, restart_of(name)));
    Ok(vec![(name.to_string(), service)])
}

/// The ground router (compose's, on the ground network and the link) and the vehicle's,
/// which answers to `router` on the vehicle network and connects to the ground one.
fn routers(
    s: &Value,
    command: &[String],
    o: &StackOptions,
) -> Result<Vec<(String, Mapping)>, SwarmError> {
    let port = listen_port(command)?;
    let mut command = command.to_vec();
    if o.vehicles > 1 {
        for slot in 1..=o.vehicles {
            command.extend(["--namespace".into(), vehicle_namespace(slot)]);
        }
    }
    let aliased = |alias: &str| map([("aliases", seq([alias]))]);
    // Each router connects to the other: whichever swarm replaces links at its start, rather
    // than when the survivor's next retry (zenoh's 1-4 s backoff) finds it.
    let mut ground_command = command.clone();
    ground_command.extend(["--connect".into(), format!("tls/{VEHICLE_ROUTER}:{port}")]);
    let mut ground = base(s, environment(s), ground_command);
    ground.insert(
        "networks".into(),
        map([
            (Role::Ground.name(), Mapping::new().into()),
            (LINK, aliased(GROUND_ROUTER_HOST)),
        ]),
    );
    ground.insert("deploy".into(), deploy(Role::Ground, 1, restart_of(ROUTER)));
    let mut vehicle_command = command;
    vehicle_command.extend([
        "--connect".into(),
        format!("tls/{GROUND_ROUTER_HOST}:{port}"),
    ]);
    let mut vehicle = base(s, environment(s), vehicle_command);
    vehicle.insert(
        "networks".into(),
        map([
            (Role::Vehicle.name(), aliased(ROUTER)),
            (LINK, Mapping::new().into()),
        ]),
    );
    vehicle.insert(
        "deploy".into(),
        deploy(Role::Vehicle, 1, restart_of(ROUTER)),
    );
    Ok(vec![
        (ROUTER.to_string(), ground),
        (VEHICLE_ROUTER.to_string(), vehicle),
    ])
}

/// Image, command and environment: what swarm takes from a compose service unchanged.
fn base(s: &Value, env: Mapping, command: Vec<String>) -> Mapping {
    let mut m = Mapping::new();
    if let Some(image) = s.get("image") {
        m.insert("image".into(), image.clone());
    }
    // Over several hosts only zenoh: iceoryx2 needs the logger's IPC namespace.
    let mut env = env;
    env.insert("FLATFLOW_TRANSPORT".into(), "zenoh".into());
    m.insert("environment".into(), env.into());
    m.insert(
        "command".into(),
        Value::Sequence(command.into_iter().map(Value::from).collect()),
    );
    m
}

/// The side a service runs on: its one compose network.
fn role_of(name: &str, s: &Value) -> Result<Role, SwarmError> {
    let networks = strings(s.get("networks"), name, "networks")?;
    match networks.iter().map(String::as_str).collect::<Vec<_>>()[..] {
        ["vehicle"] => Ok(Role::Vehicle),
        ["ground"] => Ok(Role::Ground),
        _ => Err(SwarmError::Compose(format!(
            "service {name}: networks {networks:?}; a swarm service is on `vehicle` or `ground`"
        ))),
    }
}

/// How long swarm waits before it restarts a failed task (its default is 5 s).
pub const RESTART_DELAY: &str = "2s";

/// Who is restarted when its task fails. A router, always: its clients reconnect. A
/// service, a few times: a container may fail to start (moby#48783: the secrets mount
/// races when many start at once), and in real time a service restarted mid-flight joins
/// as a late greeter while the plant hovers (docs/faults.md, the controller drill). Never
/// the logger: a second logger would write over the bag that holds the first part.
fn restart_of(service: &str) -> Value {
    match service {
        ROUTER => map([
            ("condition", "on-failure".into()),
            ("delay", RESTART_DELAY.into()),
        ]),
        "logger" => map([("condition", "none".into())]),
        _ => map([
            ("condition", "on-failure".into()),
            ("delay", RESTART_DELAY.into()),
            ("max_attempts", 3u64.into()),
        ]),
    }
}

fn deploy(role: Role, replicas: usize, restart: Value) -> Value {
    map([
        ("endpoint_mode", "dnsrr".into()),
        ("replicas", (replicas as u64).into()),
        ("restart_policy", restart),
        (
            "placement",
            map([("constraints", seq([role.constraint().as_str()]))]),
        ),
    ])
}

/// A replica's namespace, filled in by swarm.
fn vehicle_namespace_template() -> String {
    format!("{VEHICLE_PREFIX}{SLOT}")
}

/// `name.mcap` for one vehicle, `name-vehicle-<slot>.mcap` for each of a fleet.
fn bag_of_slot(bag: &str, vehicles: usize) -> String {
    match (vehicles, bag.strip_suffix(".mcap")) {
        (1, _) => bag.to_string(),
        (_, Some(stem)) => format!("{stem}-{}.mcap", vehicle_namespace_template()),
        (_, None) => format!("{bag}-{}", vehicle_namespace_template()),
    }
}

/// The port of the router's `--listen` endpoint (`tls/0.0.0.0:7447`).
fn listen_port(command: &[String]) -> Result<String, SwarmError> {
    let at = command.iter().position(|a| a == "--listen");
    at.and_then(|i| command.get(i + 1))
        .and_then(|e| e.rsplit_once(':'))
        .map(|(_, port)| port.to_string())
        .ok_or_else(|| SwarmError::Compose("the router has no --listen host:port".into()))
}

/// Removes `flag VALUE` from `command`, returning the value.
fn take_arg(command: &mut Vec<String>, flag: &str) -> Option<String> {
    let i = command.iter().position(|a| a == flag)?;
    let value = command.get(i + 1)?.clone();
    command.drain(i..i + 2);
    Some(value)
}

/// Published ports in host mode: without IPVS there is no routing mesh.
fn host_ports(ports: &Value, name: &str) -> Result<Value, SwarmError> {
    let bad = || SwarmError::Compose(format!("service {name}: ports must be \"host:container\""));
    let one = |p: &Value| -> Result<Value, SwarmError> {
        let (published, target) = p
            .as_str()
            .and_then(|p| p.rsplit_once(':'))
            .ok_or_else(bad)?;
        let target = target.parse::<u64>().map_err(|_| bad())?;
        // The published side may be a variable (`${FLATFLOW_FOXGLOVE_PORT:-8765}`), which
        // `docker stack deploy` fills in as compose does.
        let published: Value = match published.parse::<u64>() {
            Ok(n) => n.into(),
            Err(_) => published.into(),
        };
        Ok(map([
            ("target", target.into()),
            ("published", published),
            ("mode", "host".into()),
        ]))
    };
    let list = ports.as_sequence().ok_or_else(bad)?;
    Ok(Value::Sequence(
        list.iter().map(one).collect::<Result<_, _>>()?,
    ))
}

fn environment(s: &Value) -> Mapping {
    (s.get("environment").and_then(Value::as_mapping))
        .cloned()
        .unwrap_or_default()
}

/// A list of strings (command, networks), or what is wrong with it.
fn strings(v: Option<&Value>, service: &str, key: &str) -> Result<Vec<String>, SwarmError> {
    let bad = || {
        SwarmError::Compose(format!(
            "service {service}: {key} must be a list of strings"
        ))
    };
    let list = v.and_then(Value::as_sequence).ok_or_else(bad)?;
    list.iter()
        .map(|a| a.as_str().map(str::to_string).ok_or_else(bad))
        .collect()
}

/// A service's compose volumes as swarm sees them.
#[derive(Debug, Default)]
struct Mounts {
    configs: Vec<Value>,
    secrets: Vec<Value>,
    binds: Vec<Value>,
    /// The identities whose secrets it mounts.
    identities: Vec<String>,
}

/// Maps each compose volume: `setup` to the run config, `certs-NAME` to NAME's secrets,
/// `./bags` to the bag directory; `iceoryx2` has no use over zenoh. Anything else has no
/// swarm counterpart, and saying so beats a stack that silently lacks it.
fn mounts_of(service: &str, s: &Value, o: &StackOptions) -> Result<Mounts, SwarmError> {
    let mut m = Mounts::default();
    let volumes = match s.get("volumes") {
        None => Vec::new(),
        Some(v) => strings(Some(v), service, "volumes")?,
    };
    for v in volumes {
        let mut parts = v.split(':');
        let (source, target) = (parts.next().unwrap_or(""), parts.next().unwrap_or(""));
        match source {
            "setup" => m.configs.push(map([
                ("source", RUN_CONFIG.into()),
                ("target", format!("{target}/{RUN_FILE}").into()),
            ])),
            "iceoryx2" => {}
            "./bags" => m.binds.push(map([
                ("type", "bind".into()),
                ("source", o.bags.display().to_string().into()),
                ("target", target.into()),
            ])),
            _ => match source.strip_prefix("certs-") {
                Some(identity) => {
                    for ((secret, _), file) in identity_secrets(identity).zip(IDENTITY_FILES) {
                        let mode = if file == "key.pem" { 0o400 } else { 0o444 };
                        m.secrets.push(map([
                            ("source", secret.into()),
                            ("target", format!("{target}/{file}").into()),
                            ("mode", (mode as u64).into()),
                        ]));
                    }
                    m.identities.push(identity.to_string());
                }
                None => {
                    return Err(SwarmError::Compose(format!(
                        "service {service}: volume {v:?} has no swarm counterpart"
                    )))
                }
            },
        }
    }
    Ok(m)
}

/// The secrets of one identity and the bundle files they are made from.
fn identity_secrets(identity: &str) -> impl Iterator<Item = (String, String)> + '_ {
    IDENTITY_FILES.into_iter().map(move |file| {
        let stem = file.trim_end_matches(".pem");
        (
            format!("{identity}-{stem}"),
            format!("certs/{identity}/{file}"),
        )
    })
}

fn with_mounts(mut service: Mapping, m: Mounts) -> Value {
    for (key, list) in [
        ("configs", m.configs),
        ("secrets", m.secrets),
        ("volumes", m.binds),
    ] {
        if !list.is_empty() {
            service.insert(key.into(), Value::Sequence(list));
        }
    }
    service.into()
}

fn map<const N: usize>(entries: [(&str, Value); N]) -> Value {
    Value::Mapping(entries.into_iter().map(|(k, v)| (k.into(), v)).collect())
}

fn seq<const N: usize>(items: [&str; N]) -> Value {
    Value::Sequence(items.into_iter().map(Value::from).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn compose() -> Value {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../compose.yaml");
        crate::bundle::read_compose(std::path::Path::new(path)).unwrap()
    }

    fn stack(vehicles: usize, profiles: &[&str]) -> Value {
        let o = StackOptions {
            vehicles,
            bags: "/data/bags".into(),
            profiles: profiles.iter().map(|p| p.to_string()).collect(),
        };
        stack_of(&compose(), &o).unwrap()
    }

    fn names(v: &Value) -> Vec<&str> {
        v.as_mapping()
            .unwrap()
            .keys()
            .map(|k| k.as_str().unwrap())
            .collect()
    }

    fn constraint(s: &Value) -> &str {
        s["deploy"]["placement"]["constraints"][0].as_str().unwrap()
    }

    #[test]
    fn every_long_running_service_of_compose_is_placed_by_its_network() {
        let st = stack(1, &[]);
        let services = &st["services"];
        assert_eq!(
            names(services),
            [
                "router",
                VEHICLE_ROUTER,
                "logger",
                "estimator",
                "reference",
                "shaper",
                "controller",
                "plant"
            ]
        );
        for name in ["plant", "estimator", VEHICLE_ROUTER] {
            assert_eq!(
                constraint(&services[name]),
                "node.labels.flatflow.vehicle == true"
            );
        }
        for name in ["router", "logger", "reference", "shaper", "controller"] {
            assert_eq!(
                constraint(&services[name]),
                "node.labels.flatflow.ground == true"
            );
        }
        for (_, s) in services.as_mapping().unwrap() {
            assert_eq!(s["deploy"]["endpoint_mode"], "dnsrr");
            assert_eq!(s["environment"]["FLATFLOW_TRANSPORT"], "zenoh");
            for key in ["build", "ipc", "shm_size", "depends_on", "network_mode"] {
                assert!(s.get(key).is_none(), "{key} left in the stack");
            }
        }
    }

    #[test]
    fn each_service_mounts_only_its_own_identity_and_the_run_file() {
        let st = stack(1, &[]);
        let s = &st["services"]["controller"];
        let targets: Vec<&str> = (s["secrets"].as_sequence().unwrap().iter())
            .map(|m| m["target"].as_str().unwrap())
            .collect();
        assert_eq!(
            targets,
            [
                "/certs/controller/ca.pem",
                "/certs/controller/cert.pem",
                "/certs/controller/key.pem"
            ]
        );
        assert_eq!(s["secrets"][2]["mode"], 0o400);
        assert_eq!(s["configs"][0]["target"], "/setup/run.toml");
        assert_eq!(
            st["secrets"]["controller-key"]["file"],
            "certs/controller/key.pem"
        );
        let logger = &st["services"]["logger"];
        assert_eq!(logger["volumes"][0]["source"], "/data/bags");
        assert_eq!(
            logger["environment"][BAG_VAR],
            "/flatflow/bags/${FLATFLOW_BAG:-compose}.mcap"
        );
        let command: Vec<&str> = (logger["command"].as_sequence().unwrap().iter())
            .map(|a| a.as_str().unwrap())
            .collect();
        assert!(!command.contains(&"--bag"), "{command:?}");
    }

    #[test]
    fn the_vehicle_router_answers_to_router_on_its_side_and_links_to_the_ground_one() {
        let st = stack(1, &[]);
        let (ground, vehicle) = (&st["services"]["router"], &st["services"][VEHICLE_ROUTER]);
        assert_eq!(names(&ground["networks"]), ["ground", LINK]);
        assert_eq!(ground["networks"][LINK]["aliases"][0], GROUND_ROUTER_HOST);
        assert_eq!(names(&vehicle["networks"]), ["vehicle", LINK]);
        assert_eq!(vehicle["networks"]["vehicle"]["aliases"][0], ROUTER);
        let command = vehicle["command"].as_sequence().unwrap();
        let connect = command.iter().position(|a| a == "--connect").unwrap();
        assert_eq!(command[connect + 1], "tls/router-ground:7447");
        let back = ground["command"].as_sequence().unwrap();
        let connect = back.iter().position(|a| a == "--connect").unwrap();
        assert_eq!(back[connect + 1], "tls/router-vehicle:7447");
        assert_eq!(
            ground["deploy"]["restart_policy"]["condition"],
            "on-failure"
        );
        let restart = |s: &str| &st["services"][s]["deploy"]["restart_policy"];
        assert_eq!(restart("plant")["max_attempts"], 3);
        assert_eq!(restart("logger")["condition"], "none");
    }

    #[test]
    fn a_fleet_is_replicas_with_a_namespace_and_a_bag_per_slot() {
        let st = stack(3, &[]);
        let plant = &st["services"]["plant"];
        assert_eq!(plant["deploy"]["replicas"], 3);
        assert_eq!(
            plant["environment"][NAMESPACE_VAR],
            "vehicle-{{.Task.Slot}}"
        );
        assert_eq!(
            st["services"]["logger"]["environment"][BAG_VAR],
            "/flatflow/bags/${FLATFLOW_BAG:-compose}-vehicle-{{.Task.Slot}}.mcap"
        );
        let router = &st["services"]["router"];
        assert_eq!(router["deploy"]["replicas"], 1);
        let command: Vec<&str> = (router["command"].as_sequence().unwrap().iter())
            .map(|a| a.as_str().unwrap())
            .collect();
        let namespaces: Vec<&str> = (command.windows(2))
            .filter(|w| w[0] == "--namespace")
            .map(|w| w[1])
            .collect();
        assert_eq!(namespaces, ["vehicle-1", "vehicle-2", "vehicle-3"]);
    }

    #[test]
    fn the_viewer_comes_with_its_profile_in_host_mode() {
        assert!(stack(1, &[])["services"].get("viewer").is_none());
        let st = stack(1, &["live"]);
        let viewer = &st["services"]["viewer"];
        assert_eq!(viewer["ports"][0]["mode"], "host");
        assert_eq!(viewer["ports"][0]["target"], 8765);
        let o = StackOptions {
            vehicles: 2,
            bags: "/b".into(),
            profiles: vec!["live".into()],
        };
        assert!(stack_of(&compose(), &o).is_err());
    }

    #[test]
    fn what_swarm_cannot_carry_is_refused_by_name() {
        let mut c = compose();
        c["services"]["plant"]["volumes"]
            .as_sequence_mut()
            .unwrap()
            .push("./elsewhere:/x".into());
        let o = StackOptions {
            vehicles: 1,
            bags: "/b".into(),
            profiles: Vec::new(),
        };
        let e = stack_of(&c, &o).unwrap_err().to_string();
        assert!(e.contains("plant") && e.contains("./elsewhere:/x"), "{e}");
        c["services"]["plant"]["networks"] = vec![Value::from("vehicle"), "ground".into()].into();
        assert!(stack_of(&c, &o).is_err());
    }
}
