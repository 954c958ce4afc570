//! ONNX export (prost-encoded `tract_onnx::pb` protobufs); loading and running a model is
//! `flatflow-infer`'s (re-exported here).
//!
//! The exported graph takes the raw input `input: float[batch, 12]` and returns the
//! de-normalized `output: float[batch, 6]`. DNN: `Sub`/`Div` by the input mean/std, `Gemm`
//! (`transB = 1`, the `outputs x inputs` weights as stored) + `Relu` per hidden layer, a
//! linear `Gemm`, then `Mul`/`Add` by the label std/mean; the DenseNet feeds each layer the
//! `Concat` of the input and every earlier output ([`graph_concat`], the literal form). What
//! is exported is the same function with the normalization folded into the weights
//! ([`graph_folded`]).
//! Opset 13, IR version 8, so any ONNX runtime loads it; the architecture, the seed and the
//! shaper's fallback bound are in the model's metadata properties, the normalization in the
//! JSON written next to it.

use crate::features::{INPUT_DIM, OUTPUT_DIM};
use crate::net::{Arch, Layer, Weights};
use crate::LearnError;
use prost::Message;
use std::path::Path;
use tract_onnx::pb::tensor_proto::DataType;
use tract_onnx::pb::tensor_shape_proto::{dimension, Dimension};
use tract_onnx::pb::{
    attribute_proto::AttributeType, type_proto, AttributeProto, GraphProto, ModelProto, NodeProto,
    OperatorSetIdProto, StringStringEntryProto, TensorProto, TensorShapeProto, TypeProto,
    ValueInfoProto,
};

pub use flatflow_infer::{plan_for_batch, OnnxNet, INPUT_NAME, MAX_FIXED_BATCH, OUTPUT_NAME};

fn tensor(name: &str, dims: &[usize], data: &[f32]) -> TensorProto {
    TensorProto {
        name: name.into(),
        dims: dims.iter().map(|&d| d as i64).collect(),
        data_type: DataType::Float as i32,
        float_data: data.to_vec(),
        ..Default::default()
    }
}

fn node(op: &str, inputs: &[&str], output: &str, attribute: Vec<AttributeProto>) -> NodeProto {
    NodeProto {
        input: inputs.iter().map(|s| s.to_string()).collect(),
        output: vec![output.into()],
        name: format!("{op}_{output}"),
        op_type: op.into(),
        attribute,
        ..Default::default()
    }
}

fn int_attr(name: &str, i: i64) -> AttributeProto {
    AttributeProto {
        name: name.into(),
        r#type: AttributeType::Int as i32,
        i,
        ..Default::default()
    }
}

fn value_info(name: &str, width: usize) -> ValueInfoProto {
    let dim = |v| Dimension {
        value: Some(v),
        ..Default::default()
    };
    let shape = TensorShapeProto {
        dim: vec![
            dim(dimension::Value::DimParam("batch".into())),
            dim(dimension::Value::DimValue(width as i64)),
        ],
    };
    ValueInfoProto {
        name: name.into(),
        r#type: Some(TypeProto {
            value: Some(type_proto::Value::TensorType(type_proto::Tensor {
                elem_type: DataType::Float as i32,
                shape: Some(shape),
            })),
            ..Default::default()
        }),
        ..Default::default()
    }
}

/// Adds `Gemm(src, W, b)` for `layer`, named `tag`; returns the output name.
fn gemm(g: &mut GraphProto, layer: &Layer, src: &str, tag: &str) -> String {
    let (w, b, out) = (
        format!("{tag}_w"),
        format!("{tag}_b"),
        format!("{tag}_gemm"),
    );
    g.initializer
        .push(tensor(&w, &[layer.outputs, layer.inputs], &layer.w));
    g.initializer.push(tensor(&b, &[layer.outputs], &layer.b));
    g.node.push(node(
        "Gemm",
        &[src, &w, &b],
        &out,
        vec![int_attr("transB", 1)],
    ));
    out
}

/// The layer input for layer `k`: the last output (DNN) or the concatenation (DenseNet).
fn layer_source(g: &mut GraphProto, arch: Arch, outs: &[String], k: usize) -> String {
    match (arch, outs.len()) {
        (Arch::Dnn, _) | (Arch::Densenet, 1) => outs[outs.len() - 1].clone(),
        (Arch::Densenet, _) => {
            let name = format!("concat{k}");
            let ins: Vec<&str> = outs.iter().map(String::as_str).collect();
            g.node
                .push(node("Concat", &ins, &name, vec![int_attr("axis", 1)]));
            name
        }
    }
}

/// The literal form: each layer's input is the `Concat` of the normalized input and every
/// earlier layer's output (the DNN: just the last output).
pub fn graph_concat(w: &Weights) -> GraphProto {
    let mut g = GraphProto {
        name: format!("flatflow_{}", w.arch.name()),
        input: vec![value_info(INPUT_NAME, INPUT_DIM)],
        output: vec![value_info(OUTPUT_NAME, OUTPUT_DIM)],
        ..Default::default()
    };
    let norms = [
        ("in_mean", &w.input_norm.mean),
        ("in_std", &w.input_norm.std),
        ("out_mean", &w.label_norm.mean),
        ("out_std", &w.label_norm.std),
    ];
    for (name, values) in norms {
        g.initializer.push(tensor(name, &[values.len()], values));
    }
    g.node
        .push(node("Sub", &[INPUT_NAME, "in_mean"], "x_centered", vec![]));
    g.node
        .push(node("Div", &["x_centered", "in_std"], "x_norm", vec![]));
    let mut outs = vec!["x_norm".to_string()];
    for (k, layer) in w.hidden.iter().enumerate() {
        let src = layer_source(&mut g, w.arch, &outs, k);
        let lin = gemm(&mut g, layer, &src, &format!("h{k}"));
        let h = format!("h{k}_relu");
        g.node.push(node("Relu", &[&lin], &h, vec![]));
        outs.push(h);
    }
    let src = layer_source(&mut g, w.arch, &outs, w.hidden.len());
    let y = gemm(&mut g, &w.output, &src, "out");
    g.node
        .push(node("Mul", &[&y, "out_std"], "y_scaled", vec![]));
    g.node
        .push(node("Add", &["y_scaled", "out_mean"], OUTPUT_NAME, vec![]));
    g
}

/// The form the shaper runs: the normalization folded into the weights (done in f64,
/// rounded once to f32), so the graph is only `Gemm` + `Relu` per hidden layer, one `Concat`
/// per layer for the DenseNet (the state grows by each layer's output), and the output
/// `Gemm`. For a network this small tract's cost per plan node is most of an evaluation:
/// the DenseNet has 25 plan nodes in this form and 31 in the literal one (BENCHMARKS.md).
pub fn graph_folded(w: &Weights) -> GraphProto {
    let folded = fold_normalization(w);
    let mut g = GraphProto {
        name: format!("flatflow_{}", w.arch.name()),
        input: vec![value_info(INPUT_NAME, INPUT_DIM)],
        output: vec![value_info(OUTPUT_NAME, OUTPUT_DIM)],
        ..Default::default()
    };
    let mut state = INPUT_NAME.to_string();
    for (k, layer) in folded.hidden.iter().enumerate() {
        let lin = gemm(&mut g, layer, &state, &format!("h{k}"));
        let h = format!("h{k}_relu");
        g.node.push(node("Relu", &[&lin], &h, vec![]));
        state = match w.arch {
            Arch::Dnn => h,
            Arch::Densenet => {
                let next = format!("s{}", k + 1);
                let axis = vec![int_attr("axis", 1)];
                g.node.push(node("Concat", &[&state, &h], &next, axis));
                next
            }
        };
    }
    let y = gemm(&mut g, &folded.output, &state, "out");
    g.node.push(node("Identity", &[&y], OUTPUT_NAME, vec![]));
    g
}

/// `w` with its normalization folded into the weights: the first [`INPUT_DIM`] columns of
/// every layer that reads the input (the input block, read raw instead of normalized) and
/// the output layer's rows (de-normalized labels). The returned norms are the identity.
fn fold_normalization(w: &Weights) -> Weights {
    let (mean, std) = (&w.input_norm.mean, &w.input_norm.std);
    let fold_input = |l: &Layer| -> (Vec<f64>, Vec<f64>) {
        let mut wt: Vec<f64> = l.w.iter().map(|&v| f64::from(v)).collect();
        let mut b: Vec<f64> = l.b.iter().map(|&v| f64::from(v)).collect();
        for r in 0..l.outputs {
            for j in 0..INPUT_DIM {
                let v = wt[r * l.inputs + j] / f64::from(std[j]);
                wt[r * l.inputs + j] = v;
                b[r] -= v * f64::from(mean[j]);
            }
        }
        (wt, b)
    };
    let to_layer = |l: &Layer, wt: Vec<f64>, b: Vec<f64>| Layer {
        inputs: l.inputs,
        outputs: l.outputs,
        w: wt.into_iter().map(|v| v as f32).collect(),
        b: b.into_iter().map(|v| v as f32).collect(),
    };
    // Every DenseNet layer reads the input block (its first columns); a DNN only the first.
    let reads_input = |k: usize| k == 0 || w.arch == Arch::Densenet;
    let keep = |l: &Layer| {
        (
            l.w.iter().map(|&v| f64::from(v)).collect(),
            l.b.iter().map(|&v| f64::from(v)).collect(),
        )
    };
    let hidden = w
        .hidden
        .iter()
        .enumerate()
        .map(|(k, l)| {
            let (wt, b) = if reads_input(k) {
                fold_input(l)
            } else {
                keep(l)
            };
            to_layer(l, wt, b)
        })
        .collect();
    let (mut wt, mut b) = if reads_input(w.hidden.len()) {
        fold_input(&w.output)
    } else {
        keep(&w.output)
    };
    let o = &w.output;
    for r in 0..o.outputs {
        let (s, m) = (
            f64::from(w.label_norm.std[r]),
            f64::from(w.label_norm.mean[r]),
        );
        for v in &mut wt[r * o.inputs..(r + 1) * o.inputs] {
            *v *= s;
        }
        b[r] = b[r] * s + m;
    }
    let identity = |n: usize| crate::norm::Norm {
        mean: vec![0.0; n],
        std: vec![1.0; n],
    };
    Weights {
        arch: w.arch,
        hidden,
        output: to_layer(o, wt, b),
        input_norm: identity(INPUT_DIM),
        label_norm: identity(OUTPUT_DIM),
    }
}

/// The encoded ONNX model of `w`; `metadata` goes into the model's metadata properties.
pub fn export(w: &Weights, metadata: &[(&str, String)]) -> Vec<u8> {
    let mut props = vec![StringStringEntryProto {
        key: "arch".into(),
        value: w.arch.name().into(),
    }];
    props.extend(metadata.iter().map(|(k, v)| StringStringEntryProto {
        key: (*k).into(),
        value: v.clone(),
    }));
    let model = ModelProto {
        ir_version: 8,
        opset_import: vec![OperatorSetIdProto {
            domain: String::new(),
            version: 13,
        }],
        producer_name: "flatflow".into(),
        producer_version: env!("CARGO_PKG_VERSION").into(),
        doc_string: "learned reference shaper (FMPC + DNN/DenseNet)".into(),
        graph: Some(graph_folded(w)),
        metadata_props: props,
        ..Default::default()
    };
    model.encode_to_vec()
}

/// Writes the encoded model to `path`.
pub fn write(path: &Path, bytes: &[u8]) -> Result<(), LearnError> {
    std::fs::write(path, bytes).map_err(LearnError::io(path))
}
