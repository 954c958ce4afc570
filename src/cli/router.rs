//! `flatflow router`: a zenoh session in router mode and nothing else, the meeting point of
//! services on several machines or containers (what `zenohd` would be, without installing it).

use anyhow::{Context, Result};
use clap::Args;
use flatflow_bus_zenoh::{Mode, ZenohBus, ZenohOptions};
use std::io::Write;
use std::sync::atomic::Ordering;
use std::time::Duration;

/// Arguments of `flatflow router`.
#[derive(Debug, Args)]
pub struct RouterArgs {
    /// Endpoints to listen on, e.g. tcp/0.0.0.0:7447; repeatable.
    #[arg(long, required = true)]
    pub listen: Vec<String>,
    /// Other routers to connect to; repeatable.
    #[arg(long)]
    pub connect: Vec<String>,
}

/// Routes until SIGTERM or Ctrl-C.
pub fn main(a: RouterArgs) -> Result<()> {
    let stop = super::interrupt_flag()?;
    let options = ZenohOptions {
        mode: Mode::Router,
        connect: a.connect,
        listen: a.listen.clone(),
        ..Default::default()
    };
    let _router = ZenohBus::open(&options).context("opening the zenoh router")?;
    tracing::info!(listen = ?a.listen, "zenoh router up");
    // A launcher or test reads this line, as it does a service's.
    let mut out = std::io::stdout().lock();
    writeln!(out, "READY router")?;
    out.flush()?;
    drop(out);
    while !stop.load(Ordering::SeqCst) {
        std::thread::sleep(Duration::from_millis(50));
    }
    Ok(())
}
