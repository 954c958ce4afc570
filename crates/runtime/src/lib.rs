//! flatflow's runtime, the pieces behind the `flatflow` command: building run configurations
//! from the committed config files, building the services of the registry, the in-process
//! pipeline, service processes and their launcher, replay and resim, a live watcher beside a
//! flight, a fleet of vehicles flown at once, the topic tools that listen to a flight and find
//! live ones, the experiment grid and studies, data collection, the router with its denial
//! warnings, and (feature `lab`) training and the seed study's flights; what each command
//! prints (as strings or `Display`), its log and its progress bars.
#![deny(missing_docs)]

pub mod collect;
pub mod denied;
pub mod discover;
pub mod dynamic;
pub mod endpoint;
mod error;
pub mod fleet;
pub mod flight;
pub mod flown;
pub mod grid;
pub mod identify;
#[cfg(feature = "lab")]
pub mod lab;
pub mod launch;
pub mod layout;
pub mod listen;
pub mod logging;
pub mod pipeline;
pub mod play;
pub mod process;
pub mod progress;
pub mod resim;
pub mod review;
pub mod router;
#[cfg(feature = "lab")]
pub mod seeds;
pub mod service;
pub mod services;
pub mod setup;
pub mod study;
pub mod topic;
pub mod view;
pub mod watching;

pub use error::{Interruption, Result, RuntimeError};

/// Reads the bag at `path` whole; a failure names the file.
pub(crate) fn open_bag(path: &std::path::Path) -> Result<flatflow_bag::Bag> {
    flatflow_bag::Bag::open(path).map_err(|source| RuntimeError::OpenBag {
        path: path.to_owned(),
        source,
    })
}
