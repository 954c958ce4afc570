//! The configuration files a user or a bag hands in: run (a bag's metadata), vehicle,
//! controller model, controller, trajectory. Input: one byte choosing the kind, then TOML
//! text (seeds: every file in config/ and the run file of a bag).
#![no_main]

use flatflow_core::config::{ControllerConfig, RunConfig};
use flatflow_core::params::{parse_toml, ModelParams, VehicleParams};
use flatflow_core::trajectory::TrajectorySpec;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&kind, text)) = data.split_first() else {
        return;
    };
    let Ok(text) = std::str::from_utf8(text) else {
        return;
    };
    match kind % 5 {
        0 => drop(RunConfig::from_toml(text, "fuzz")),
        1 => drop(parse_toml::<VehicleParams>(text, "fuzz").map(|v| v.validate())),
        2 => drop(parse_toml::<ModelParams>(text, "fuzz").map(|m| m.validate())),
        3 => drop(parse_toml::<ControllerConfig>(text, "fuzz").map(|c| c.fmpc.validate())),
        _ => drop(TrajectorySpec::parse(text, "fuzz")),
    }
});
