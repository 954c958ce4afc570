//! flatflow on Docker Swarm: the stack derived from compose.yaml ([`stack`]) and the bundle
//! `docker stack deploy` reads ([`bundle`]): the stack file, the run file its config is made
//! from, and the identities its secrets are made from.

pub mod bundle;
pub mod cluster;
pub mod docker;
pub mod stack;
pub mod worker;

pub use bundle::{write_bundle, Bundle};
pub use stack::{stack_of, Role, StackOptions};

use std::path::PathBuf;

/// Why no stack could be made.
#[derive(Debug, thiserror::Error)]
pub enum SwarmError {
    /// The compose file does not read.
    #[error("cannot read {}", .path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The compose file is not YAML.
    #[error("{} is not a compose file", .path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// Why.
        source: serde_yaml::Error,
    },
    /// The compose file holds something the stack cannot carry over.
    #[error("compose file: {0}")]
    Compose(String),
    /// A bundle file cannot be written.
    #[error("cannot write {}", .path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The stack does not render as YAML.
    #[error("the stack does not render as YAML")]
    Render(#[source] serde_yaml::Error),
    /// A docker command failed.
    #[error("`{command}` failed: {output}")]
    Docker {
        /// The command.
        command: String,
        /// What it said.
        output: String,
    },
    /// The engine is already part of a swarm.
    #[error("this Docker engine is already in a swarm (state {0}); leave it first (`docker swarm leave`)")]
    InSwarm(String),
    /// Something did not happen in time.
    #[error("timed out waiting for {what}; then: {tasks:?}")]
    Timeout {
        /// What was awaited.
        what: String,
        /// The state seen last.
        tasks: Vec<String>,
    },
    /// The second engine could not be set up.
    #[error("second Docker engine: {0}")]
    Worker(String),
    /// The identities cannot be made.
    #[error(transparent)]
    Identities(#[from] flatflow_secure::SecureError),
}
