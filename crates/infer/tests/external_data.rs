//! Bad model files are errors, not panics or file reads: a model whose weights claim to live
//! in another file is refused before tract would read it, and the fuzzer's inputs (target
//! `model`) are refused.

use flatflow_infer::OnnxNet;
use prost::Message;
use std::path::Path;
use tract_onnx::pb;

fn committed_model() -> (Vec<u8>, &'static Path) {
    let path = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../models/dnn.onnx"
    ));
    (std::fs::read(path).expect("the committed DNN model"), path)
}

#[test]
fn the_committed_model_loads_and_one_with_external_data_is_refused() {
    let (bytes, path) = committed_model();
    OnnxNet::from_bytes(&bytes, path).expect("the committed model loads");
    let mut proto = pb::ModelProto::decode(&bytes[..]).expect("valid protobuf");
    let weights = &mut proto.graph.as_mut().expect("a graph").initializer[0];
    weights.data_location = Some(pb::tensor_proto::DataLocation::External as i32);
    weights.external_data = vec![pb::StringStringEntryProto {
        key: "location".into(),
        value: "../../../etc/passwd".into(),
    }];
    let err = OnnxNet::from_bytes(&proto.encode_to_vec(), path).expect_err("refused");
    assert!(err.to_string().contains("external data"), "{err}");
}

/// Regression (cargo fuzz, target `model`; the fuzzer's input): a graph output that no node
/// makes made tract panic indexing its name table.
#[test]
fn a_graph_output_nobody_makes_is_an_error_not_a_panic() {
    let path = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fuzz/output-nobody-makes.onnx"
    ));
    let bytes = std::fs::read(path).unwrap();
    let err = OnnxNet::from_bytes(&bytes, path).expect_err("refused");
    assert!(
        err.to_string()
            .contains("no input, initializer or node makes it"),
        "{err}"
    );
}
