//! How a zenoh bus connects: [`ZenohOptions`], mapped onto a `zenoh::Config`.

use crate::{backend, backend_err};
use flatflow_bus::BusError;
use serde_json::json;
use std::path::PathBuf;

/// Mutual TLS: this session's certificate and key, and the CA every peer must be signed by
/// (zenoh's `transport/link/tls`). Endpoints are then `tls/host:port`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ZenohTls {
    /// The CA certificate (PEM).
    pub root_ca: PathBuf,
    /// This session's certificate (PEM); its common name is its identity for access control.
    pub cert: PathBuf,
    /// Its private key (PEM).
    pub key: PathBuf,
}

/// zenoh's runtimes (rx, tx, acceptor, net, app) all on one worker thread.
const ONE_THREAD_RUNTIME: &str =
    "(rx: (worker_threads: 1), tx: (handover: rx), acc: (handover: rx), net: (handover: rx), app: (handover: rx))";

/// Runs every zenoh session this process opens on one thread, unless `ZENOH_RUNTIME` says
/// otherwise. Call it before the first session and before the process has threads (zenoh
/// reads the variable once). Required over TLS: zenoh 1.10's TLS link reads and writes one
/// rustls stream from two tasks (`zenoh-link-tls` `unicast.rs`, one socket behind two
/// mutexes), which raced on several threads and killed links mid-flight ("TX task failed:
/// handshake not complete", once an invalid-opcode trap in a `tx-0` thread).
pub fn run_on_one_thread() {
    if std::env::var_os("ZENOH_RUNTIME").is_none() {
        std::env::set_var("ZENOH_RUNTIME", ONE_THREAD_RUNTIME);
    }
}

/// Batches of a link's data queue with recovery and in a router: room for a cache's answer.
pub const RECOVERY_QUEUE_BATCHES: usize = 16;

/// How long a client waits for its router to accept the connection, ms.
pub const CLIENT_CONNECT_TIMEOUT_MS: u64 = 10_000;

/// Role of the session in the zenoh network.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Mode {
    /// Talks directly to the peers it connects to or that connect to it (one host).
    #[default]
    Peer,
    /// Talks only through the router (or peer) it connects to (several machines).
    Client,
    /// Routes between the clients and peers that connect to it (`flatflow router`): the
    /// meeting point of several machines or containers; carries no service.
    Router,
}

impl Mode {
    /// zenoh's name for the mode.
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Peer => "peer",
            Mode::Client => "client",
            Mode::Router => "router",
        }
    }
}

/// Settings of the zenoh bus, in the shape of the zenoh examples' `CommonArgs`.
///
/// - One host: every service in [`Mode::Peer`]; one of them listens on a fixed endpoint
///   (`tcp/127.0.0.1:7447`) and the others connect to it. Gossip scouting (zenoh's default,
///   over the links already open) then lets the peers find each other; no multicast needed.
/// - Several machines or containers: every service in [`Mode::Client`] with `connect` set to
///   a zenoh router (`flatflow router --listen tcp/0.0.0.0:7447`, or `zenohd`), or to a
///   peer that listens. Docker networks carry no UDP multicast, which is why multicast
///   scouting is off by default.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ZenohOptions {
    /// Peer or client; default peer.
    pub mode: Mode,
    /// Endpoints to connect to, e.g. `tcp/127.0.0.1:7447`; default none. A peer keeps
    /// retrying in the background; a client retries for [`CLIENT_CONNECT_TIMEOUT_MS`], then
    /// fails to open.
    pub connect: Vec<String>,
    /// Endpoints to listen on; empty keeps zenoh's default (peer: `tcp/[::]:0`, a free port
    /// on every interface; client: none).
    pub listen: Vec<String>,
    /// UDP multicast scouting (discovery on the LAN); default false.
    pub multicast_scouting: bool,
    /// Namespace of the key expressions (`flatflow/<namespace>/...`); default `default`.
    pub namespace: String,
    /// Declare the liveliness token `flatflow/<namespace>/alive/<name>` for the session's
    /// life, so that a router (`flatflow router --until-idle`) or a tool sees which services
    /// are connected; default none.
    pub alive_as: Option<String>,
    /// Mutual TLS on every link (router and clients only: secure mode has no peers); every
    /// endpoint must then be `tls/...`, and without it none may be. Default none.
    pub tls: Option<ZenohTls>,
    /// zenoh's `access_control` block (a router's; `flatflow_secure::policy`). Default none.
    pub access_control: Option<serde_json::Value>,
    /// Real time: publishers drop a message a congested link cannot take instead of
    /// blocking (`CongestionControl::Drop`), but for `flatflow_msgs::topics::NEVER_DROPPED`;
    /// default false (lock-step: nothing is lost).
    pub drop_when_congested: bool,
    /// Messages missed are asked for again (zenoh-ext's advanced publisher and subscriber):
    /// publishers keep their last [`RECOVERY_DEPTH`](crate::RECOVERY_DEPTH) messages and
    /// say the sequence number of their last one every [`HEARTBEAT`](crate::HEARTBEAT); raw
    /// subscribers (the logger) ask a publisher's cache for what they have not received,
    /// and deliver each publisher's messages in order. What a router restart or a cut link
    /// drops then still reaches the bag. Default false.
    pub recovery: bool,
}

impl Default for ZenohOptions {
    fn default() -> Self {
        Self {
            mode: Mode::Peer,
            connect: Vec::new(),
            listen: Vec::new(),
            multicast_scouting: false,
            namespace: "default".into(),
            alive_as: None,
            tls: None,
            access_control: None,
            drop_when_congested: false,
            recovery: false,
        }
    }
}

impl ZenohOptions {
    /// The zenoh configuration these options describe (zenoh's defaults elsewhere).
    pub fn to_config(&self) -> Result<zenoh::Config, BusError> {
        let mut config = zenoh::Config::default();
        set(&mut config, "mode", json!(self.mode.as_str()))?;
        if !self.connect.is_empty() {
            set(&mut config, "connect/endpoints", json!(self.connect))?;
        }
        if !self.listen.is_empty() {
            set(&mut config, "listen/endpoints", json!(self.listen))?;
        }
        set(
            &mut config,
            "scouting/multicast/enabled",
            json!(self.multicast_scouting),
        )?;
        self.secure(&mut config)?;
        if self.recovery || self.mode == Mode::Router {
            // A cache answers a query from zenoh's one thread (over TLS), and a router forwards
            // the answer from its one thread, so no tx task drains the link meanwhile: the
            // whole answer must fit in the queue (zenoh's default is 2 batches of 64 KiB; 16
            // is its largest).
            set(
                &mut config,
                "transport/link/tx/queue/size/data",
                json!(RECOVERY_QUEUE_BATCHES),
            )?;
        }
        if self.mode == Mode::Client {
            // zenoh's client tries its router once; a container started with its router
            // (compose starts dependents without waiting for readiness) waits for it instead.
            set(
                &mut config,
                "connect/timeout_ms",
                json!(CLIENT_CONNECT_TIMEOUT_MS),
            )?;
            let retry =
                json!({"period_init_ms": 100, "period_max_ms": 1000, "period_increase_factor": 2});
            set(&mut config, "connect/retry", retry)?;
        }
        Ok(config)
    }
}

impl ZenohOptions {
    /// TLS settings and the access-control block, after checking that the endpoints agree
    /// with them.
    fn secure(&self, config: &mut zenoh::Config) -> Result<(), BusError> {
        let endpoints = self.connect.iter().chain(&self.listen);
        for e in endpoints {
            match (e.starts_with("tls/"), self.tls.is_some()) {
                (false, true) => {
                    return Err(backend(format!(
                        "endpoint {e}: with TLS every endpoint is tls/host:port"
                    )))
                }
                (true, false) => {
                    return Err(backend(format!(
                        "endpoint {e}: a tls/ endpoint needs certificates (--tls DIR)"
                    )))
                }
                _ => {}
            }
        }
        if let Some(tls) = &self.tls {
            if self.mode == Mode::Peer {
                return Err(backend(
                    "TLS is for a router and its clients: use --mode client".into(),
                ));
            }
            let path = |p: &PathBuf| json!(p.display().to_string());
            let t = "transport/link/tls";
            set(
                config,
                &format!("{t}/root_ca_certificate"),
                path(&tls.root_ca),
            )?;
            set(config, &format!("{t}/enable_mtls"), json!(true))?;
            for side in ["listen", "connect"] {
                set(config, &format!("{t}/{side}_certificate"), path(&tls.cert))?;
                set(config, &format!("{t}/{side}_private_key"), path(&tls.key))?;
            }
        }
        if let Some(acl) = &self.access_control {
            set(config, "access_control", acl.clone())?;
        }
        Ok(())
    }
}

fn set(config: &mut zenoh::Config, key: &str, value: serde_json::Value) -> Result<(), BusError> {
    config
        .insert_json5(key, &value.to_string())
        .map_err(|e| backend_err(format!("config {key} = {value}"), e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_a_peer_without_multicast() {
        let c = ZenohOptions::default().to_config().unwrap();
        assert_eq!(c.get_json("mode").unwrap(), "\"peer\"");
        assert_eq!(c.get_json("scouting/multicast/enabled").unwrap(), "false");
    }

    #[test]
    fn options_map_onto_the_config() {
        let options = ZenohOptions {
            mode: Mode::Client,
            connect: vec!["tcp/10.0.0.1:7447".into()],
            listen: vec!["tcp/127.0.0.1:7448".into()],
            multicast_scouting: true,
            namespace: "x".into(),
            alive_as: None,
            tls: None,
            access_control: None,
            drop_when_congested: false,
            recovery: false,
        };
        let c = options.to_config().unwrap();
        assert_eq!(c.get_json("mode").unwrap(), "\"client\"");
        assert_eq!(
            c.get_json("connect/endpoints").unwrap(),
            "[\"tcp/10.0.0.1:7447\"]"
        );
        assert_eq!(
            c.get_json("listen/endpoints").unwrap(),
            "[\"tcp/127.0.0.1:7448\"]"
        );
        assert_eq!(c.get_json("scouting/multicast/enabled").unwrap(), "true");
        assert_eq!(c.get_json("connect/timeout_ms").unwrap(), "10000");
    }

    #[test]
    fn tls_and_endpoints_must_agree() {
        let tls = ZenohTls {
            root_ca: "ca.pem".into(),
            cert: "c.pem".into(),
            key: "k.pem".into(),
        };
        let plain_with_tls = ZenohOptions {
            mode: Mode::Client,
            connect: vec!["tcp/127.0.0.1:7447".into()],
            tls: Some(tls.clone()),
            ..Default::default()
        };
        assert!(plain_with_tls.to_config().is_err());
        let tls_without = ZenohOptions {
            mode: Mode::Client,
            connect: vec!["tls/127.0.0.1:7447".into()],
            ..Default::default()
        };
        assert!(tls_without.to_config().is_err());
        let peer = ZenohOptions {
            listen: vec!["tls/127.0.0.1:7447".into()],
            tls: Some(tls.clone()),
            ..Default::default()
        };
        assert!(peer.to_config().is_err(), "secure mode has no peers");
        let client = ZenohOptions {
            mode: Mode::Client,
            connect: vec!["tls/127.0.0.1:7447".into()],
            tls: Some(tls),
            ..Default::default()
        };
        let c = client.to_config().unwrap();
        assert_eq!(
            c.get_json("transport/link/tls/enable_mtls").unwrap(),
            "true"
        );
        assert_eq!(
            c.get_json("transport/link/tls/connect_certificate")
                .unwrap(),
            "\"c.pem\""
        );
    }

    #[test]
    fn bad_endpoints_are_errors() {
        let options = ZenohOptions {
            connect: vec!["nonsense".into()],
            ..Default::default()
        };
        let err = options.to_config().expect_err("not an endpoint");
        // zenoh's own error is kept as the source (an error chain prints it once).
        let source = std::error::Error::source(&err).expect("zenoh's error as the source");
        assert!(!err.to_string().contains(&source.to_string()), "{err}");
    }
}
