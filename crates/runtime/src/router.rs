//! A zenoh session in router mode and nothing else (`flatflow router`): the meeting point of
//! services on several machines or containers, with mutual TLS and the access policy, saying
//! what the policy denied.

use crate::denied::Denials;
use crate::flight::{interrupt_flag, zenoh_on_one_thread};
use crate::service::tls_of;
use crate::{Result, RuntimeError};
use flatflow_bus_zenoh::{Mode, ZenohBus, ZenohOptions};
use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// How long the router stays up once the last service has left (`until_idle`).
const IDLE_GRACE: Duration = Duration::from_secs(1);

/// What the router listens on and enforces.
#[derive(Debug, Clone, Default)]
pub struct Routing {
    /// Endpoints to listen on.
    pub listen: Vec<String>,
    /// Other routers to connect to.
    pub connect: Vec<String>,
    /// Exit once services have connected and every one of them has left.
    pub until_idle: bool,
    /// Mutual TLS with the router's identity in this directory, and access control.
    pub tls: Option<PathBuf>,
    /// With `tls`: the namespaces the access-control policy covers.
    pub namespaces: Vec<String>,
    /// SCHED_FIFO priority, given before zenoh starts its threads.
    pub rt_priority: Option<u8>,
}

/// Routes until SIGTERM or Ctrl-C (or, with `until_idle`, until the services have left).
pub fn route(r: Routing) -> Result<()> {
    if let Some(p) = r.rt_priority {
        // Before zenoh starts its threads: they inherit the policy.
        flatflow_service::set_realtime_priority(p)?;
        eprintln!("router: SCHED_FIFO priority {p}");
    }
    let stop = interrupt_flag()?;
    let namespaces: Vec<&str> = r.namespaces.iter().map(String::as_str).collect();
    let (tls, access_control) = match &r.tls {
        Some(dir) => (
            Some(tls_of(dir, "router")?),
            Some(flatflow_secure::pipeline_policy(&namespaces)?),
        ),
        None => (None, None),
    };
    zenoh_on_one_thread(tls.is_some(), false);
    let secure = match tls.is_some() {
        true => format!(
            "mutual TLS, access control for namespace {}",
            namespaces.join(", ")
        ),
        false => "plain TCP, no authentication".to_string(),
    };
    let options = ZenohOptions {
        mode: Mode::Router,
        connect: r.connect.clone(),
        listen: r.listen.clone(),
        tls,
        access_control,
        ..Default::default()
    };
    let router = ZenohBus::open(&options).map_err(RuntimeError::OpenRouter)?;
    let mut watch = router.watch_alive().map_err(RuntimeError::WatchServices)?;
    eprintln!("router: listening on {:?} ({secure})", r.listen);
    say_ready()?;
    let (mut seen_any, mut idle_since) = (false, None::<Instant>);
    while !stop.load(Ordering::SeqCst) {
        std::thread::sleep(Duration::from_millis(50));
        say_denials(&namespaces);
        if !watch.update().is_empty() {
            seen_any = true;
            idle_since = None;
        } else if r.until_idle && seen_any {
            let since = *idle_since.get_or_insert_with(Instant::now);
            if since.elapsed() >= IDLE_GRACE {
                println!("router: every service has left; exiting");
                break;
            }
        }
    }
    say_denials(&namespaces);
    Ok(())
}

/// The line a launcher or test reads, as it does a service's.
fn say_ready() -> Result<()> {
    let mut out = std::io::stdout().lock();
    writeln!(out, "READY router")
        .and_then(|()| out.flush())
        .map_err(RuntimeError::Ready)
}

/// Warns of each key expression the access policy denied (first denial only): zenoh says
/// them at trace level, and a service denied its namespace only times out.
fn say_denials(namespaces: &[&str]) {
    for d in Denials::of_process().take_new() {
        let covered = (namespaces.iter()).any(|ns| d.key.starts_with(&format!("flatflow/{ns}/")));
        let why = match covered {
            true => "the topic table does not allow it to this service".to_string(),
            false => format!(
                "the policy covers namespace {} only: the router's --namespace",
                namespaces.join(", ")
            ),
        };
        tracing::warn!(
            "router: access denied: {} on {} from session {} ({why}); not said again for this key expression",
            d.what,
            d.key,
            d.who
        );
    }
}
