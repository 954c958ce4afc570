//! The mathematics of flatflow: vehicle simulation, flatness maps, minimum-snap references,
//! FMPC, PD, state estimation and identification. No I/O beyond reading config files, no bus,
//! no async runtime.
#![deny(missing_docs)]

pub mod config;
pub mod dynamics;
pub mod estimator;
pub mod flatness;
pub mod fmpc;
pub mod ident;
pub mod minsnap;
pub mod params;
pub mod pd;
pub mod trajectory;
