//! `flatflow topic list | echo | hz | delay` (`flatflow_runtime::topic`, live flights from
//! `flatflow_runtime::discover`): listening only.

use super::service::{BusArgs, TransportArg};
use anyhow::Result;
use clap::{Args, Subcommand};
use flatflow_runtime::discover;
use flatflow_runtime::listen::{self, Tool, Windows};
use flatflow_runtime::process::Transport;

/// `flatflow topic ...`.
#[derive(Debug, Subcommand)]
pub enum TopicCommand {
    /// The live flights: per namespace its topics and who publishes them (iceoryx2: the
    /// services open on this host; zenoh: the services' liveliness tokens, over --connect or
    /// the endpoints `flatflow run` announced); with --registry, every recorded topic's type,
    /// producer and consumers.
    List {
        /// The registry's topics instead of the live flights.
        #[arg(long)]
        registry: bool,
        /// JSON instead of a table.
        #[arg(long)]
        json: bool,
        /// zenoh: endpoints to query [default: those `flatflow run` announced]; repeatable.
        #[arg(long)]
        connect: Vec<String>,
    },
    /// Print a topic's messages as they arrive, decoded with its schema.
    Echo {
        /// Topic, e.g. /plant/clock.
        topic: String,
        /// Stop after this many messages.
        #[arg(long)]
        count: Option<u64>,
        /// One JSON object per line.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        bus: BusArgs,
    },
    /// A topic's rate, per window (the first window starts with the first message); e.g.
    /// /plant/measurement.
    Hz(Windowed),
    /// How old a topic's messages are when they arrive (wall clock, from their publish time;
    /// real-time flights; /estimator/flat_state and /controller/command).
    Delay(Windowed),
}

/// A tool that measures a topic over windows.
#[derive(Debug, Args)]
pub struct Windowed {
    /// Topic.
    topic: String,
    /// Window length, s.
    #[arg(long, default_value_t = 1.0)]
    window: f64,
    /// Windows to measure.
    #[arg(long, default_value_t = 5)]
    windows: u64,
    /// One JSON object per window.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    bus: BusArgs,
}

impl Windowed {
    /// The tool's windows.
    fn windows(&self) -> Windows {
        Windows {
            window_s: self.window,
            windows: self.windows,
        }
    }
}

/// Without --namespace, points `bus` at the one flight live on its transport (over zenoh
/// also at its announced endpoint, without --connect); with several, or none, says so and
/// fails, unless `default_if_none` (view: then it waits on the namespace `default`).
pub fn attach(bus: &mut BusArgs, identity: &str, default_if_none: bool) -> Result<()> {
    if bus.namespace.is_some() || bus.transport == TransportArg::Inproc {
        return Ok(());
    }
    let transport = Transport::from(bus.transport);
    let flights = discover::flights_at(&bus.endpoint(identity)?)?;
    let connect_given = !bus.connect.is_empty();
    let name = transport.name();
    match discover::choose(&flights, transport, connect_given, default_if_none)? {
        Some(one) => {
            eprintln!("attaching to the live flight {} over {name}", one.namespace);
            bus.namespace = Some(one.namespace.clone());
            if !connect_given {
                bus.connect.extend(one.endpoint.clone());
            }
        }
        None => eprintln!("no live flight over {name} found: waiting on the namespace `default` (--namespace NS for another)"),
    }
    Ok(())
}

/// Runs a topic tool.
pub fn main(c: TopicCommand) -> Result<()> {
    let (topic, tool, json, mut bus) = match c {
        TopicCommand::List {
            registry,
            json,
            connect,
        } => {
            print!("{}", discover::list_text(registry, json, &connect)?);
            return Ok(());
        }
        TopicCommand::Echo {
            topic,
            count,
            json,
            bus,
        } => (topic, Tool::Echo { count }, json, bus),
        TopicCommand::Hz(a) => (a.topic.clone(), Tool::Hz(a.windows()), a.json, a.bus),
        TopicCommand::Delay(a) => (a.topic.clone(), Tool::Delay(a.windows()), a.json, a.bus),
    };
    attach(&mut bus, flatflow_secure::VIEWER, false)?;
    tool.check()?;
    let endpoint = bus.endpoint(flatflow_secure::VIEWER)?;
    Ok(listen::run(
        &endpoint,
        &topic,
        tool,
        json,
        &mut std::io::stdout().lock(),
    )?)
}
