//! The mathematics of flatflow: vehicle simulation, flatness maps, minimum-snap references,
//! FMPC, PD, state estimation and identification. No I/O beyond reading config files, no bus,
//! no async runtime.
#![deny(missing_docs)]

pub mod flatness;
pub mod minsnap;
pub mod params;
pub mod trajectory;
