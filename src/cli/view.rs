//! `flatflow view`: a standalone Foxglove live view of a flight (crate `flatflow-liveview`),
//! listening only: what compose's `viewer` service runs.

use super::service::BusArgs;
use anyhow::Result;
use clap::Args;
use flatflow_runtime::service::read_run_config;
use flatflow_runtime::services::run_facts;
use flatflow_runtime::view::{linger, serve};
use std::net::SocketAddr;
use std::path::PathBuf;

/// `flatflow view`.
#[derive(Debug, Clone, Args)]
pub struct ViewArgs {
    /// Where the Foxglove WebSocket server listens (ws://HOST:PORT).
    #[arg(long, value_name = "HOST:PORT", default_value = "127.0.0.1:8765")]
    pub foxglove: SocketAddr,
    /// The flight's run configuration: messages are then checked against the run's facts
    /// too, not only ranges and sequence numbers.
    #[arg(long, value_name = "RUN.toml")]
    pub config: Option<PathBuf>,
    /// Once the flight is over (its END clock and every report heard, 3 s after the END
    /// clock, or 10 s of silence after messages), keep serving this long, s, then exit
    /// [default: until interrupted].
    #[arg(long)]
    pub linger: Option<f64>,
    /// zenoh with --tls: the identity whose certificate the viewer presents.
    #[arg(long, default_value = flatflow_secure::VIEWER)]
    pub identity: String,
    #[command(flatten)]
    pub bus: BusArgs,
}

/// Serves the live view until the flight ends (and `--linger` passes) or an interrupt.
pub fn main(mut a: ViewArgs) -> Result<()> {
    let linger = linger(a.linger)?;
    let run = a.config.as_deref().map(read_run_config).transpose()?;
    let run = run.as_ref().map(run_facts).transpose()?;
    super::topic::attach(&mut a.bus, &a.identity, true)?;
    let endpoint = a.bus.endpoint(&a.identity)?;
    Ok(serve(&endpoint, a.foxglove, run, linger)?)
}
