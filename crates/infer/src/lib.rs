//! Running a learned reference shaper (paper Section 4.3, inference): the network's input and
//! output vectors ([`features`], shared with the trainer) and the exported ONNX model run with
//! tract ([`OnnxNet`]), its metadata properties included. Training and the export are
//! `flatflow-learn`'s; this crate is all the shaper service needs.
#![deny(missing_docs)]

pub mod features;
mod model;

pub use features::{FlatXY, INPUT_DIM, N_AHEAD, OUTPUT_DIM};
pub use model::{plan_for_batch, OnnxNet, MAX_FIXED_BATCH};

use std::path::PathBuf;

/// Name of the graph input.
pub const INPUT_NAME: &str = "input";
/// Name of the graph output.
pub const OUTPUT_NAME: &str = "output";

/// Why a model could not be loaded or run.
#[derive(Debug, thiserror::Error)]
pub enum InferError {
    /// The file does not parse as ONNX, or its input and output are not the shaper's.
    #[error("onnx: {}: {reason}", path.display())]
    Model {
        /// The model file.
        path: PathBuf,
        /// What tract said, with its chain of causes.
        reason: String,
    },
    /// Running the model failed.
    #[error("onnx: inference: {0}")]
    Run(String),
}
