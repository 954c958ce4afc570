//! A listener beside a flight: a [`Watch`] (crate `flatflow-liveview`) fed on its own thread
//! from the flight's bus, for `run --foxglove` and the real-time status line.

use crate::launch::FlightBus;
use crate::process::Transport;
use anyhow::{anyhow, bail, Result};
use flatflow_bus::Bus;
use flatflow_bus_iceoryx2::IceoryxBus;
use flatflow_bus_zenoh::{ZenohBus, ZenohOptions};
use flatflow_liveview::{FoxgloveView, Status, Watch};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;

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
            Transport::Inproc => bail!("an in-process flight is watched through its own bus"),
        }
    }

    /// Stops listening; the final status, and the view (still serving).
    pub fn finish(self) -> Result<(Status, Option<FoxgloveView>)> {
        self.stop.store(true, Ordering::SeqCst);
        let w = (self.thread.join()).map_err(|_| anyhow!("the watch thread panicked"))??;
        Ok(w.finish())
    }
}
