//! Helpers shared by the end-to-end tests.
#![allow(dead_code)]

use flatflow::setup::{build, RunChoice};
use flatflow_core::config::{ControllerKind, RunConfig};
use std::path::PathBuf;

/// The short fixture trajectory.
pub fn short_trajectory() -> String {
    format!("{}/tests/fixtures/short.toml", env!("CARGO_MANIFEST_DIR"))
}

/// A run config on the short trajectory.
pub fn short_config(kind: ControllerKind, constrained: bool, seed: u64) -> RunConfig {
    let choice = RunChoice {
        controller: Some(kind),
        constrained: Some(constrained),
        trajectory: short_trajectory(),
        seed,
        settle_s: 1.0,
        ..Default::default()
    };
    build(&choice).expect("fixture config builds")
}

/// A fresh temporary directory.
pub fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().expect("temp dir")
}

/// Path of a bag in `dir`.
pub fn bag_in(dir: &tempfile::TempDir, name: &str) -> PathBuf {
    dir.path().join(name)
}
