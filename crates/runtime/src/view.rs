//! A standalone Foxglove live view of a flight (`flatflow view`), listening only: what
//! compose's `viewer` service runs.

use crate::endpoint::Endpoint;
use crate::flight::interrupt_flag;
use crate::{Result, RuntimeError};
use flatflow_bus::Bus;
use flatflow_bus_iceoryx2::IceoryxBus;
use flatflow_bus_zenoh::ZenohBus;
use flatflow_liveview::{subscribe_all, watch, FoxgloveView, Watch};
use flatflow_msgs::RunFacts;
use std::net::SocketAddr;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// How long a view keeps serving once the flight is over, `seconds` checked (None: until
/// interrupted).
pub fn linger(seconds: Option<f64>) -> Result<Option<Duration>> {
    match seconds {
        Some(s) if !(s.is_finite() && s >= 0.0) => Err(RuntimeError::Linger),
        s => Ok(s.map(Duration::from_secs_f64)),
    }
}

/// Serves the view on `addr` of the flight on `endpoint` until it ends (and `linger` passes)
/// or an interrupt; with `run`, messages are checked against the run's facts too.
pub fn serve(
    endpoint: &Endpoint,
    addr: SocketAddr,
    run: Option<RunFacts>,
    linger: Option<Duration>,
) -> Result<()> {
    // Before the view's threads exist: zenoh reads its runtime's size once.
    endpoint.prepare();
    let view = FoxgloveView::start(addr)?;
    eprintln!("Foxglove live view: ws://{}:{}", addr.ip(), view.port());
    let w = Watch::new(Some(view), run);
    match endpoint {
        Endpoint::Iceoryx2 { namespace } => {
            listen(&IceoryxBus::new(namespace)?, w, endpoint, linger)
        }
        Endpoint::Zenoh(o) => listen(&ZenohBus::open(o)?, w, endpoint, linger),
        Endpoint::Inproc => Err(RuntimeError::ViewInproc),
    }
}

fn listen<B: Bus>(bus: &B, mut w: Watch, e: &Endpoint, linger: Option<Duration>) -> Result<()> {
    let stop = interrupt_flag()?;
    let sub = subscribe_all(bus)?;
    eprintln!("listening to every topic of namespace {}", e.namespace());
    let mut calls = 0u64;
    watch(sub, &mut w, &stop, true, |s| {
        calls += 1;
        if calls.is_multiple_of(flatflow_liveview::QUIET_EVERY) {
            eprintln!("{}", s.line());
        }
    })?;
    let (status, view) = w.finish();
    eprintln!("{}", status.line());
    let until = linger.map(|d| Instant::now() + d);
    while !stop.load(Ordering::SeqCst) && until.is_none_or(|t| Instant::now() < t) {
        std::thread::sleep(Duration::from_millis(100));
    }
    if let Some(v) = view {
        v.stop();
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_linger_is_a_finite_number_of_seconds_or_none() {
        assert_eq!(super::linger(None).unwrap(), None);
        let half = super::linger(Some(0.5)).unwrap();
        assert_eq!(half, Some(std::time::Duration::from_millis(500)));
        for bad in [-1.0, f64::NAN, f64::INFINITY] {
            let e = super::linger(Some(bad)).unwrap_err().to_string();
            assert_eq!(e, "--linger must be a finite number of seconds >= 0");
        }
    }
}
