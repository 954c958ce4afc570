//! The two architectures of Section 5.2 and their framework-independent weights.
//!
//! Both have 5 hidden layers of 30 ReLU units and a linear output of 2N = 6. The plain DNN is
//! a chain. In the DenseNet each hidden layer sees the (normalized) input concatenated with
//! the outputs of every earlier hidden layer, and so does the output layer (it is the last
//! layer of the dense block), so layer k has 12 + 30 k inputs and the output 162.

use crate::features::{INPUT_DIM, OUTPUT_DIM};
use crate::norm::Norm;
use serde::{Deserialize, Serialize};

/// Hidden layers (paper: 5).
pub const HIDDEN_LAYERS: usize = 5;
/// Units per hidden layer (paper: 30).
pub const HIDDEN_UNITS: usize = 30;

/// Which network.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Arch {
    /// Plain chain of dense layers.
    Dnn,
    /// Densely connected: every layer sees the input and all earlier layers' outputs.
    Densenet,
}

impl Arch {
    /// Lower-case name (file stem of the model: `models/<name>.onnx`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Dnn => "dnn",
            Self::Densenet => "densenet",
        }
    }

    /// Inputs of hidden layer `k` (0-based); `k == HIDDEN_LAYERS` is the output layer.
    pub fn layer_inputs(self, k: usize) -> usize {
        match (self, k) {
            (Self::Dnn, 0) => INPUT_DIM,
            (Self::Dnn, _) => HIDDEN_UNITS,
            (Self::Densenet, _) => INPUT_DIM + HIDDEN_UNITS * k,
        }
    }
}

/// One affine layer `y = W x + b`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Layer {
    /// Inputs.
    pub inputs: usize,
    /// Outputs.
    pub outputs: usize,
    /// Weights, `outputs x inputs`, row-major.
    pub w: Vec<f32>,
    /// Bias, `outputs`.
    pub b: Vec<f32>,
}

impl Layer {
    /// `W x + b`, accumulated in f32 in index order.
    pub fn apply(&self, x: &[f32]) -> Vec<f32> {
        (0..self.outputs)
            .map(|o| {
                let row = &self.w[o * self.inputs..(o + 1) * self.inputs];
                row.iter().zip(x).fold(self.b[o], |acc, (w, v)| acc + w * v)
            })
            .collect()
    }
}

/// A trained network with its normalization: everything the ONNX export needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Weights {
    /// Architecture.
    pub arch: Arch,
    /// Hidden layers, in order.
    pub hidden: Vec<Layer>,
    /// Output layer (linear).
    pub output: Layer,
    /// Input normalization.
    pub input_norm: Norm,
    /// Label normalization (the output is de-normalized with it).
    pub label_norm: Norm,
}

impl Weights {
    /// Naive forward pass on one raw input (normalization included): the reference the
    /// candle and ONNX paths are compared with.
    pub fn predict(&self, input: &[f32; INPUT_DIM]) -> [f32; OUTPUT_DIM] {
        let mut x = input.to_vec();
        self.input_norm.apply(&mut x);
        let mut features = x.clone();
        let mut last = x;
        for layer in &self.hidden {
            let src = match self.arch {
                Arch::Dnn => &last,
                Arch::Densenet => &features,
            };
            let h: Vec<f32> = layer.apply(src).into_iter().map(|v| v.max(0.0)).collect();
            features.extend_from_slice(&h);
            last = h;
        }
        let src = match self.arch {
            Arch::Dnn => &last,
            Arch::Densenet => &features,
        };
        let mut y = self.output.apply(src);
        self.label_norm.invert(&mut y);
        let mut out = [0f32; OUTPUT_DIM];
        out.copy_from_slice(&y);
        out
    }
}
