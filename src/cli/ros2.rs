//! `flatflow ros2 bridge | package | check`: the flight as ROS 2 sees it (crates
//! `flatflow-ros2-bridge` and `flatflow-ros2`).

use super::service::{BusArgs, TransportArg};
use anyhow::{bail, Result};
use clap::{Args, Subcommand, ValueEnum};
use flatflow_msgs::{topics, TopicInfo};
use flatflow_ros2_bridge::{Bridge, BridgeOptions};
use std::path::PathBuf;

/// `flatflow ros2 ...`.
#[derive(Debug, Subcommand)]
pub enum Ros2Command {
    /// Republish a flight's topics to ROS 2 over zenoh in rmw_zenoh's format (listening only,
    /// unless --accept): topics /flatflow/<namespace>/..., types flatflow_msgs/msg/...
    Bridge(BridgeArgs),
    /// Write the ROS 2 package flatflow_msgs (package.xml, CMakeLists.txt, msg/) that
    /// `colcon build` turns into our types.
    Package {
        /// Directory to write it to (made if missing), e.g. a ROS 2 workspace's
        /// src/flatflow_msgs.
        #[arg(long)]
        out: PathBuf,
    },
    /// Check that a directory holds the package flatflow_msgs as generated from our schemas.
    Check {
        /// The package's directory.
        dir: PathBuf,
    },
}

/// A topic a ROS 2 node may publish to us.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum AcceptArg {
    /// The raw reference window, /reference/raw: a ROS 2 reference generator in place of
    /// ours (the shaper and controller follow it).
    Reference,
}

impl AcceptArg {
    fn topic(self) -> TopicInfo {
        match self {
            Self::Reference => TopicInfo::of(topics::REFERENCE_RAW),
        }
    }
}

/// `flatflow ros2 bridge`.
#[derive(Debug, Args)]
pub struct BridgeArgs {
    /// ROS 2 domain id: the first chunk of every ROS 2 key expression.
    #[arg(long, env = "ROS_DOMAIN_ID", default_value_t = 0)]
    pub domain: u32,
    /// Also forward what ROS 2 nodes publish on this topic to ours (messages that do not
    /// decode as our type are counted and dropped); repeatable.
    #[arg(long, value_enum)]
    pub accept: Vec<AcceptArg>,
    /// The flight runs in real time: drop what a congested ROS 2 link cannot take instead of
    /// blocking (in lock-step nothing is lost).
    #[arg(long, env = "FLATFLOW_REALTIME")]
    pub realtime: bool,
    /// zenoh with --tls: the identity whose certificate the bridge presents.
    #[arg(long, default_value = flatflow_secure::VIEWER)]
    pub identity: String,
    #[command(flatten)]
    pub bus: BusArgs,
}

/// Runs a `flatflow ros2` subcommand.
pub fn main(c: Ros2Command) -> Result<()> {
    match c {
        Ros2Command::Bridge(a) => bridge(a),
        Ros2Command::Package { out } => {
            for path in flatflow_ros2::generate_package(&out)? {
                println!("wrote {}", path.display());
            }
            Ok(())
        }
        Ros2Command::Check { dir } => check(&dir),
    }
}

fn check(dir: &std::path::Path) -> Result<()> {
    let differences = flatflow_ros2::check_package(dir)?;
    if differences.is_empty() {
        println!("{}: in sync with the schemas", dir.display());
        return Ok(());
    }
    for d in &differences {
        println!("{d}");
    }
    let (d, n) = (dir.display(), differences.len());
    bail!(
        "{d} differs from the generated package in {n} file(s); \
         `flatflow ros2 package --out {d}` rewrites it"
    )
}

/// Opens the bridge, prints `READY ros2-bridge` and the routes, forwards until SIGTERM or
/// Ctrl-C, then prints what went each way as one JSON line.
fn bridge(a: BridgeArgs) -> Result<()> {
    if a.bus.transport != TransportArg::Zenoh {
        bail!("the ROS 2 bridge speaks zenoh (rmw_zenoh): --transport zenoh");
    }
    let mut zenoh = a.bus.zenoh(&a.identity)?;
    zenoh.drop_when_congested = a.realtime;
    let options = BridgeOptions {
        zenoh,
        domain: a.domain,
        accept: a.accept.iter().map(|t| t.topic()).collect(),
    };
    let stop = flatflow_runtime::flight::interrupt_flag()?;
    let bridge = Bridge::open(&options)?;
    println!("READY ros2-bridge");
    describe(&bridge, a.domain);
    let stats = bridge.run(&stop)?;
    println!("{}", serde_json::to_string(&stats)?);
    Ok(())
}

fn describe(bridge: &Bridge, domain: u32) {
    let node = bridge.node();
    eprintln!(
        "ROS 2 node {}/{} (domain {domain}, zenoh id {})",
        node.namespace, node.name, node.zid
    );
    for r in bridge.outbound() {
        eprintln!("  {} -> {} ({})", r.our_key, r.ros_topic, r.topic.type_name);
    }
    for r in bridge.inbound() {
        eprintln!("  {} <- {} ({})", r.our_key, r.ros_topic, r.topic.type_name);
    }
}
