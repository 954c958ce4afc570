//! `flatflow review`.

use super::run::ControllerArg;
use anyhow::{bail, Context, Result};
use clap::Args;
use flatflow_core::config::ControllerKind;
use flatflow_liveview::playback::checked_speed;
use flatflow_runtime::review::{serve, whatif_timeline, Serving};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Instant;

/// Flies a recorded flight again with a changed configuration (lock-step) and serves the
/// recording (/recorded/...) and the what-if (/whatif/...) side by side to Foxglove.
#[derive(Debug, Clone, Args)]
pub struct ReviewArgs {
    /// The recorded bag.
    pub bag: PathBuf,
    /// Where the Foxglove server listens.
    #[arg(long, value_name = "HOST:PORT")]
    pub foxglove: SocketAddr,
    /// A change of the recorded run configuration: a dotted key and a TOML value, e.g.
    /// `controller.kind=pd`, `controller.pd.kp_xy=3`, `shaper=densenet`; repeatable.
    /// None: the what-if flies the recorded configuration again.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub changes: Vec<String>,
    /// Shorthand for `--set controller.kind=KIND`.
    #[arg(long, value_enum)]
    pub controller: Option<ControllerArg>,
    /// Keep the what-if's bag here [default: a temporary file, removed at exit].
    #[arg(long, value_name = "FILE")]
    pub whatif_bag: Option<PathBuf>,
    /// Speed at the start, relative to the simulated clock.
    #[arg(long, default_value_t = 1.0)]
    pub speed: f32,
    /// Start paused (the play bar starts it).
    #[arg(long)]
    pub paused: bool,
    /// Start playing once a Foxglove client has subscribed to a channel.
    #[arg(long)]
    pub wait_viewer: bool,
    /// Exit when playing reaches the end (default: serve until interrupted).
    #[arg(long)]
    pub once: bool,
    /// Also write the review's Foxglove layout here (docs/foxglove/review.json is it).
    #[arg(long, value_name = "FILE")]
    pub layout: Option<PathBuf>,
}

/// Flies the what-if and serves both flights.
pub fn main(a: ReviewArgs) -> Result<()> {
    if let Some(file) = &a.layout {
        super::write_layout(file, &flatflow_runtime::layout::review())?;
    }
    checked_speed(a.speed)?;
    let mut changes = a.changes.clone();
    if let Some(c) = a.controller {
        let kind = toml::Value::try_from(ControllerKind::from(c))?;
        changes.push(format!("controller.kind={kind}"));
    }
    let scratch = tempfile::tempdir().context("a scratch directory for the what-if bag")?;
    let out = (a.whatif_bag.clone()).unwrap_or_else(|| scratch.path().join("whatif.mcap"));
    if same_file(&out, &a.bag) {
        bail!(
            "--whatif-bag {} is the recording itself: give another file",
            out.display()
        );
    }
    // From here Ctrl-C is ours: the what-if flight ends, then serving stops and cleans up.
    flatflow_runtime::flight::interrupt_flag()?;
    let started = Instant::now();
    let (timeline, channels) = whatif_timeline(&a.bag, &changes, &out)?;
    eprintln!(
        "what-if flown and both flights on one timeline in {:.2} s ({})",
        started.elapsed().as_secs_f64(),
        if changes.is_empty() {
            "nothing changed".into()
        } else {
            changes.join(", ")
        }
    );
    let serving = Serving {
        addr: a.foxglove,
        speed: a.speed,
        paused: a.paused,
        wait_viewer: a.wait_viewer,
        once: a.once,
    };
    let served = serve(timeline, &channels, &serving, |_| Ok(()))?;
    eprintln!("served {} messages ({} sent)", served.messages, served.sent);
    Ok(())
}

/// Whether `a` and `b` name one existing file.
fn same_file(a: &std::path::Path, b: &std::path::Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}
