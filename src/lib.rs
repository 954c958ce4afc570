//! flatflow: the pieces behind the `flatflow` command — building run configurations from the
//! committed config files, the in-process pipeline, and the experiment grid.
#![deny(missing_docs)]

pub mod dynamic;
pub mod launch;
pub mod pipeline;
pub mod process;
pub mod resim;
pub mod setup;
