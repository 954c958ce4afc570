//! `flatflow router`: a zenoh session in router mode and nothing else, the meeting point of
//! services on several machines or containers (what `zenohd` would be, without installing it).

use super::service::TransportArg;
use anyhow::Result;
use clap::Args;
use flatflow_runtime::router::{route, Routing};

/// Arguments of `flatflow router`.
#[derive(Debug, Args)]
pub struct RouterArgs {
    /// Endpoints to listen on, e.g. tcp/0.0.0.0:7447; repeatable.
    #[arg(long, required = true)]
    pub listen: Vec<String>,
    /// Other routers to connect to; repeatable.
    #[arg(long)]
    pub connect: Vec<String>,
    /// Exit once services have connected and every one of them has left (their liveliness
    /// tokens are gone for a second): what a compose flight needs to end on its own.
    #[arg(long)]
    pub until_idle: bool,
    /// Mutual TLS with the router's identity from `flatflow certs DIR` (DIR/router/), and
    /// access control: each service (by its certificate's common name) may publish and
    /// subscribe only what the topic table says (`flatflow acl`), everything else denied.
    #[arg(long, value_name = "DIR")]
    pub tls: Option<std::path::PathBuf>,
    /// With --tls: a namespace the access-control policy covers; repeatable (a fleet: one
    /// per vehicle).
    #[arg(long, default_value = "default")]
    pub namespace: Vec<String>,
    /// The flight's transport: with anything but zenoh there is nothing to route and the
    /// router exits at once (compose.yaml passes FLATFLOW_TRANSPORT).
    #[arg(long, value_enum, env = "FLATFLOW_TRANSPORT", default_value_t = TransportArg::Zenoh)]
    pub transport: TransportArg,
    /// SCHED_FIFO priority (1-99; needs root or CAP_SYS_NICE). Every hop of the control path
    /// crosses the router, so give it the path's (`flatflow service --rt-priority`).
    #[arg(long, env = "FLATFLOW_RT_PRIORITY", value_parser = clap::value_parser!(u8).range(1..=99))]
    pub rt_priority: Option<u8>,
}

/// Routes until SIGTERM or Ctrl-C (or, with `--until-idle`, until the services have left).
pub fn main(a: RouterArgs) -> Result<()> {
    if a.transport != TransportArg::Zenoh {
        let transport = format!("{:?}", a.transport).to_lowercase();
        println!("router: the flight runs over {transport}; nothing to route");
        return Ok(());
    }
    Ok(route(Routing {
        listen: a.listen,
        connect: a.connect,
        until_idle: a.until_idle,
        tls: a.tls,
        namespaces: a.namespace,
        rt_priority: a.rt_priority,
    })?)
}
