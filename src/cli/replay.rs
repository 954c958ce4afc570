//! `flatflow replay`.

use super::service::BusArgs;
use anyhow::{anyhow, bail, Context, Result};
use clap::Args;
use flatflow::dynamic::TopicPublishers;
use flatflow::process::Transport;
use flatflow_bag::Bag;
use flatflow_bus::Bus;
use flatflow_bus_iceoryx2::IceoryxBus;
use flatflow_bus_zenoh::ZenohBus;
use flatflow_msgs::{decode, topics, Report};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// Republishes a bag's recorded topics over a transport.
#[derive(Debug, Clone, Args)]
pub struct ReplayArgs {
    /// The bag.
    pub bag: PathBuf,
    #[command(flatten)]
    pub bus: BusArgs,
    /// Playback speed relative to the recorded simulated time; 0 publishes in recorded order
    /// as fast as the transport takes it.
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
}

/// Replays the bag.
pub fn main(a: ReplayArgs) -> Result<()> {
    if !(a.speed >= 0.0 && a.speed.is_finite()) {
        bail!("--speed must be a finite number >= 0, not {}", a.speed);
    }
    for t in &a.topics {
        if topics::info(t).is_none() {
            bail!(
                "unknown topic {t:?}; recorded topics are {:?}",
                topics::ALL.iter().map(|t| t.name).collect::<Vec<_>>()
            );
        }
    }
    let bag = Bag::open(&a.bag).with_context(|| format!("opening {}", a.bag.display()))?;
    super::service::zenoh_on_one_thread(a.bus.tls.is_some(), false);
    let n = match Transport::from(a.bus.transport) {
        Transport::Iceoryx2 => play(&IceoryxBus::new(&a.bus.namespace)?, &bag, &a)?,
        Transport::Zenoh => play(&ZenohBus::open(&a.bus.zenoh(&a.identity)?)?, &bag, &a)?,
        Transport::Inproc => {
            bail!("replay needs a transport other processes can hear: iceoryx2 or zenoh")
        }
    };
    eprintln!("replayed {n} messages from {}", a.bag.display());
    Ok(())
}

fn play<B: Bus>(bus: &B, bag: &Bag, a: &ReplayArgs) -> Result<usize> {
    let mut pubs = TopicPublishers::new(bus)?;
    std::thread::sleep(Duration::from_millis(a.startup_ms));
    let wanted = |t: &str| {
        topics::info(t).is_some() && (a.topics.is_empty() || a.topics.iter().any(|w| w == t))
    };
    let reported_by_wanted = |m: &flatflow_bag::RawMessage| {
        m.topic != topics::REPORT.name
            || a.reports_from.is_empty()
            || decode::<Report>(&m.data)
                .is_ok_and(|r| a.reports_from.iter().any(|s| s == r.service()))
    };
    let mut msgs: Vec<_> = bag
        .messages
        .iter()
        .filter(|m| wanted(&m.topic) && reported_by_wanted(m))
        .collect();
    msgs.sort_by_key(|m| m.log_time_ns);
    let t0 = msgs
        .first()
        .map(|m| m.log_time_ns)
        .ok_or_else(|| anyhow!("nothing to replay"))?;
    let start = Instant::now();
    for m in &msgs {
        if a.speed > 0.0 {
            let due = Duration::from_secs_f64((m.log_time_ns - t0) as f64 * 1e-9 / a.speed);
            if let Some(wait) = due.checked_sub(start.elapsed()) {
                std::thread::sleep(wait);
            }
        }
        pubs.publish(&m.topic, &m.data)?;
    }
    Ok(msgs.len())
}
