//! `flatflow replay`.

use super::service::BusArgs;
use anyhow::{bail, Result};
use clap::Args;
use flatflow_liveview::playback::checked_speed;
use flatflow_runtime::play::{replay, replay_viewed, Playback};
use flatflow_runtime::review::{Recording, Serving};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

/// Republishes a bag's recorded topics over a transport, or serves bags to Foxglove with
/// the play bar's control.
#[derive(Debug, Clone, Args)]
pub struct ReplayArgs {
    /// The bag; with --foxglove, several bags on one timeline (each under a prefix).
    #[arg(required = true, num_args = 1..)]
    pub bags: Vec<PathBuf>,
    #[command(flatten)]
    pub bus: BusArgs,
    /// Playback speed relative to the recorded simulated time; 0 publishes in recorded order
    /// as fast as the transport takes it (not with --foxglove).
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// Only these topics [default: every recorded pipeline topic].
    #[arg(long, value_delimiter = ',')]
    pub topics: Vec<String>,
    /// Only the end-of-run reports of these services (a player standing in for the plant
    /// replays the plant's report, not the others') [default: every recorded report].
    #[arg(long, value_delimiter = ',')]
    pub reports_from: Vec<String>,
    /// zenoh with --tls: the identity whose certificate the player presents (standing in for
    /// the plant, the plant's: the router then lets it publish the plant's topics only).
    #[arg(long, default_value = "plant")]
    pub identity: String,
    /// Wait this long after creating the publishers, for subscribers to attach, ms.
    #[arg(long, default_value_t = 500)]
    pub startup_ms: u64,
    /// Serve the bags' channels (derived ones and the position error included) to Foxglove on
    /// this address, with play, pause, seek and speed from its play bar; with `--transport
    /// inproc`, only there. Serves until interrupted (Ctrl-C) unless --once.
    #[arg(long, value_name = "HOST:PORT")]
    pub foxglove: Option<SocketAddr>,
    /// With --foxglove: the topic prefix of each bag, in order [default: none for one bag,
    /// each file's stem for several, e.g. /fmpc].
    #[arg(long, requires = "foxglove")]
    pub prefix: Vec<String>,
    /// With --foxglove: start playing once a Foxglove client has subscribed to a channel.
    #[arg(long, requires = "foxglove")]
    pub wait_viewer: bool,
    /// With --foxglove: start paused (the play bar starts it).
    #[arg(long, requires = "foxglove")]
    pub paused: bool,
    /// With --foxglove: exit when playing reaches the end.
    #[arg(long, requires = "foxglove")]
    pub once: bool,
    /// With --foxglove: also write a Foxglove layout of these bags' panels here (Layouts >
    /// Import from file); docs/foxglove/replay.json is the one of a single bag.
    #[arg(long, value_name = "FILE", requires = "foxglove")]
    pub layout: Option<PathBuf>,
}

/// Replays the bag, or serves the bags.
pub fn main(a: ReplayArgs) -> Result<()> {
    let playback = Playback {
        speed: a.speed,
        topics: a.topics.clone(),
        reports_from: a.reports_from.clone(),
        startup: Duration::from_millis(a.startup_ms),
    };
    let endpoint = a.bus.endpoint(&a.identity)?;
    let Some(addr) = a.foxglove else {
        let [bag] = a.bags.as_slice() else {
            bail!("several bags are replayed to Foxglove only: add --foxglove HOST:PORT");
        };
        let n = replay(bag, &endpoint, &playback)?;
        eprintln!("replayed {n} messages from {}", bag.display());
        return Ok(());
    };
    let speed = checked_speed(a.speed as f32)?;
    let serving = Serving {
        addr,
        speed,
        paused: a.paused,
        wait_viewer: a.wait_viewer,
        once: a.once,
    };
    let recordings = Recording::of(&a.bags, &a.prefix)?;
    if let Some(file) = &a.layout {
        let prefixes: Vec<&str> = recordings.iter().map(|r| r.prefix.as_str()).collect();
        super::write_layout(file, &flatflow_runtime::layout::layout(&prefixes, false))?;
    }
    let served = replay_viewed(&recordings, &endpoint, &playback, &serving)?;
    eprintln!(
        "served {} messages ({} sent) from {} bag(s)",
        served.messages,
        served.sent,
        recordings.len()
    );
    Ok(())
}
