//! `flatflow swarm`: the Docker Swarm stack of compose.yaml, with the run file and the
//! identities its configs and secrets are made from (what compose's setup and certs do).

use super::run::{config_of, ChoiceArgs};
use anyhow::{Context, Result};
use clap::Args;
use flatflow_swarm::StackOptions;
use std::path::PathBuf;

/// Arguments of `flatflow swarm`.
#[derive(Debug, Args)]
pub struct SwarmArgs {
    /// The flight (the variables compose's setup service reads work here too).
    #[command(flatten)]
    pub choice: ChoiceArgs,
    /// The compose file the stack is derived from.
    #[arg(long, default_value = "compose.yaml")]
    pub compose: PathBuf,
    /// Directory for stack.yaml, run.toml and certs/ (replaced).
    #[arg(long, default_value = "swarm")]
    pub out: PathBuf,
    /// Vehicles: each its own replica of every service, namespace and bag.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    pub vehicles: u64,
    /// Where the logger writes the bags, on the ground node that runs it [default: ./bags
    /// beside the compose file].
    #[arg(long, value_name = "DIR")]
    pub bags: Option<PathBuf>,
    /// Compose profiles to include (`live`: the Foxglove viewer); repeatable.
    #[arg(long)]
    pub profile: Vec<String>,
}

/// Writes the bundle and says how to deploy it.
pub fn main(a: SwarmArgs) -> Result<()> {
    let cfg = config_of(&a.choice)?;
    let compose_dir = std::path::absolute(&a.compose)
        .with_context(|| format!("locating {}", a.compose.display()))?
        .parent()
        .map(PathBuf::from)
        .unwrap_or_default();
    let bags = std::path::absolute(a.bags.unwrap_or_else(|| compose_dir.join("bags")))?;
    let o = StackOptions {
        vehicles: a.vehicles as usize,
        bags,
        profiles: a.profile,
    };
    let bundle = flatflow_swarm::write_bundle(&a.compose, &a.out, &cfg.to_toml(), &o)?;
    println!(
        "stack of {} services ({}) for {} vehicle(s), bags into {}, written to {}",
        bundle.services.len(),
        bundle.services.join(", "),
        o.vehicles,
        o.bags.display(),
        bundle.stack.display()
    );
    println!(
        "deploy: docker stack deploy --resolve-image never -c {} flatflow",
        bundle.stack.display()
    );
    Ok(())
}
