//! Shaper model files (ONNX) as the shaper service loads them: protobuf decoding, the
//! external-data refusal, tract's analysis, the input/output shape checks, optimization, and
//! one prediction and the metadata lookup of whatever loads. Seeds: the models in models/.
#![no_main]

use flatflow_infer::{OnnxNet, INPUT_DIM};
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    if let Ok(net) = OnnxNet::from_bytes(data, Path::new("fuzz.onnx")) {
        let _ = net.predict(&[[0.5; INPUT_DIM]]);
        let _ = net.metadata("max_offset_m");
    }
});
