//! A listener beside a flight: a [`Watch`] (crate `flatflow-liveview`) fed on its own thread
//! from the flight's bus, for `run --foxglove` and the real-time status line ([`Live`]).

use crate::launch::FlightBus;
use crate::process::Transport;
use crate::{Interruption, Result, RuntimeError};
use flatflow_bus::Bus;
use flatflow_bus_iceoryx2::IceoryxBus;
use flatflow_bus_zenoh::{ZenohBus, ZenohOptions};
use flatflow_liveview::{FoxgloveView, Status, Watch, QUIET_EVERY};
use flatflow_msgs::RunFacts;
use std::io::IsTerminal;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

/// A [`Watch`] running on its own thread.
pub struct Watcher {
    stop: Arc<AtomicBool>,
    thread: JoinHandle<Result<Watch>>,
}

impl Watcher {
    /// Subscribes to every recorded topic of `bus` now (so nothing published after this is
    /// missed) and feeds `w` on a thread, calling `status` every status period.
    pub fn spawn<B: Bus>(
        bus: B,
        mut w: Watch,
        mut status: impl FnMut(&Status) + Send + 'static,
    ) -> Result<Self> {
        let sub = flatflow_liveview::subscribe_all(&bus)?;
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::Builder::new()
            .name("watch".into())
            .spawn(move || {
                let _bus = bus;
                flatflow_liveview::watch(sub, &mut w, &flag, false, &mut status)?;
                Ok(w)
            })
            .map_err(|source| RuntimeError::SpawnThread {
                thread: "watch",
                source,
            })?;
        Ok(Self { stop, thread })
    }

    /// Listens to a launched flight's bus (a zenoh peer of its logger, or iceoryx2 in its
    /// namespace).
    pub fn attach(
        bus: &FlightBus,
        w: Watch,
        status: impl FnMut(&Status) + Send + 'static,
    ) -> Result<Self> {
        match bus.transport {
            Transport::Iceoryx2 => Self::spawn(IceoryxBus::new(&bus.namespace)?, w, status),
            Transport::Zenoh => {
                let options = ZenohOptions {
                    connect: bus.zenoh_endpoint.iter().cloned().collect(),
                    namespace: bus.namespace.clone(),
                    ..Default::default()
                };
                Self::spawn(ZenohBus::open(&options)?, w, status)
            }
            Transport::Inproc => Err(RuntimeError::WatchInproc),
        }
    }

    /// Stops listening; the final status, and the view (still serving).
    pub fn finish(self) -> Result<(Status, Option<FoxgloveView>)> {
        self.stop.store(true, Ordering::SeqCst);
        let w = (self.thread.join()).map_err(|_| RuntimeError::Panicked {
            thread: "watch".into(),
        })??;
        Ok(w.finish())
    }
}

/// What watches a flight while it flies.
#[derive(Debug, Default)]
pub struct Live {
    /// Foxglove live view address.
    pub foxglove: Option<SocketAddr>,
    /// With `foxglove`: fly once a client has subscribed to a channel.
    pub wait_viewer: bool,
    /// A status line on stderr.
    pub status_line: bool,
    /// The status as JSON lines on stderr ([`crate::fleet::STATUS_PREFIX`] + JSON).
    pub status_json: bool,
    /// The run's facts, for the watcher's checks.
    pub run: Option<RunFacts>,
}

impl Live {
    /// Whether anything watches.
    pub fn wanted(&self) -> bool {
        self.foxglove.is_some() || self.status_line || self.status_json
    }

    /// The watch, before the flight: the view started (an address in use fails here, before
    /// any service), its URL said, and with `wait_viewer` a client subscribed. `None` when
    /// nothing watches.
    pub fn prepare(&self, interrupted: &AtomicBool) -> Result<Option<Watch>> {
        if !self.wanted() {
            return Ok(None);
        }
        let view = match self.foxglove {
            None => None,
            Some(addr) => Some(start_view(addr, self.wait_viewer, interrupted)?),
        };
        Ok(Some(Watch::new(view, self.run)))
    }

    /// The status printer: one updated line on a terminal, a line every 5 s elsewhere; JSON
    /// lines for a fleet.
    pub fn printer(&self) -> impl FnMut(&Status) + Send + 'static {
        let (line, json) = (self.status_line, self.status_json);
        let tty = std::io::stderr().is_terminal();
        let mut calls = 0u64;
        move |s: &Status| {
            calls += 1;
            if json {
                let text = serde_json::to_string(s).unwrap_or_default();
                eprintln!("{}{text}", crate::fleet::STATUS_PREFIX);
            }
            if line && tty {
                eprint!("\r\x1b[K{}", s.line());
            } else if line && calls.is_multiple_of(QUIET_EVERY) {
                eprintln!("{}", s.line());
            }
        }
    }

    /// After the flight (whatever its outcome): the last status line, the view closed. A
    /// failed watcher is said, not an error: the flight and its bag do not depend on it.
    pub fn done(&self, watcher: Option<Watcher>) {
        let Some(watcher) = watcher else { return };
        let (status, view) = match watcher.finish() {
            Ok(done) => done,
            Err(e) => {
                let e = flatflow_service::error_chain(&e);
                eprintln!("warning: the live watcher failed: {e}");
                return;
            }
        };
        if self.status_line {
            let clear = if std::io::stderr().is_terminal() {
                "\r\x1b[K"
            } else {
                ""
            };
            eprintln!("{clear}{}", status.line());
        }
        if let Some(v) = view {
            eprintln!("Foxglove live view closed ({} messages sent)", v.logged());
            v.stop();
        }
    }
}

/// Starts the Foxglove view on `addr`; with `wait`, until a client subscribed.
fn start_view(addr: SocketAddr, wait: bool, interrupted: &AtomicBool) -> Result<FoxgloveView> {
    let v = FoxgloveView::start(addr)?;
    let url = format!("ws://{}:{}", addr.ip(), v.port());
    eprintln!("Foxglove live view: {url} (Open connection > Foxglove WebSocket)");
    if wait {
        eprintln!("waiting for a Foxglove client to subscribe at {url}");
        wait_for_viewer(&v, interrupted)?;
    }
    Ok(v)
}

/// Returns once a client of `view` has subscribed to a channel (an error if interrupted).
pub(crate) fn wait_for_viewer(view: &FoxgloveView, interrupted: &AtomicBool) -> Result<()> {
    while view.subscriptions() == 0 {
        if interrupted.load(Ordering::SeqCst) {
            let while_ = Interruption::WaitingForViewer;
            return Err(RuntimeError::Interrupted { while_ });
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    Ok(())
}
