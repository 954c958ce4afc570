//! Training, reproducibility and ONNX export on a small synthetic data set.

use flatflow_learn::dataset::Sample;
use flatflow_learn::onnx::{self, OnnxNet};
use flatflow_learn::train::{candle_predict, train, TrainConfig};
use flatflow_learn::{Arch, INPUT_DIM, OUTPUT_DIM};
use prost::Message;

/// Labels a smooth nonlinear function of the inputs, with the real inputs' zero columns.
fn synthetic(n: usize) -> Vec<Sample> {
    (0..n)
        .map(|i| {
            let t = i as f32 * 0.37;
            let mut input = [0f32; INPUT_DIM];
            for (j, v) in input.iter_mut().enumerate() {
                if j % 3 != 0 || j >= 6 {
                    *v = (t * (1.0 + j as f32 * 0.13)).sin() * (1.0 + j as f32 * 0.1);
                }
            }
            let mut label = [0f32; OUTPUT_DIM];
            for (k, l) in label.iter_mut().enumerate() {
                *l = 0.1 * (k + 1) as f32 * input[6 + k] + 0.05 * input[1 + k].abs();
            }
            Sample { input, label }
        })
        .collect()
}

fn short(arch: Arch) -> TrainConfig {
    TrainConfig {
        epochs: 8,
        ..TrainConfig::paper(arch)
    }
}

#[test]
fn a_short_run_lowers_the_loss() {
    for arch in [Arch::Dnn, Arch::Densenet] {
        let out = train(&synthetic(400), &short(arch), &mut |_| {}).unwrap();
        let (first, last) = (out.history[0], out.history[out.history.len() - 1]);
        assert!(
            last.train_rmse < first.train_rmse,
            "{arch:?}: {:?}",
            out.history
        );
        // Predicting the mean scores 1 on normalized labels.
        assert!(last.val_rmse < 0.5, "{arch:?}: {:?}", out.history);
        assert_eq!((out.train_len, out.val.len()), (360, 40));
    }
}

#[test]
fn the_same_seed_reproduces_the_weights_bit_for_bit() {
    let data = synthetic(200);
    let cfg = TrainConfig {
        epochs: 3,
        ..TrainConfig::paper(Arch::Densenet)
    };
    let a = train(&data, &cfg, &mut |_| {}).unwrap();
    let b = train(&data, &cfg, &mut |_| {}).unwrap();
    assert_eq!(a.weights, b.weights);
    let losses = |h: &[flatflow_learn::EpochStats]| -> Vec<(f32, f32)> {
        h.iter().map(|e| (e.train_rmse, e.val_rmse)).collect()
    };
    assert_eq!(losses(&a.history), losses(&b.history));
    let c = train(&data, &TrainConfig { seed: 2, ..cfg }, &mut |_| {}).unwrap();
    assert_ne!(a.weights, c.weights);
}

#[test]
fn a_split_seed_fixes_the_validation_set_and_equal_to_the_seed_changes_nothing() {
    let data = synthetic(200);
    let cfg = TrainConfig {
        epochs: 2,
        ..TrainConfig::paper(Arch::Dnn)
    };
    let plain = train(&data, &cfg, &mut |_| {}).unwrap();
    let same = TrainConfig {
        split_seed: Some(1),
        ..cfg
    };
    assert_eq!(
        train(&data, &same, &mut |_| {}).unwrap().weights,
        plain.weights
    );
    let val_inputs = |o: &flatflow_learn::TrainOutcome| -> Vec<[f32; 12]> {
        o.val.iter().map(|s| s.input).collect()
    };
    let seed2 = TrainConfig { seed: 2, ..same };
    let fixed = train(&data, &seed2, &mut |_| {}).unwrap();
    assert_eq!(
        val_inputs(&fixed),
        val_inputs(&plain),
        "split_seed 1 holds out seed 1's set"
    );
    assert_ne!(
        fixed.weights, plain.weights,
        "the seed still changes the initialization"
    );
    let free = train(
        &data,
        &TrainConfig {
            split_seed: None,
            ..seed2
        },
        &mut |_| {},
    )
    .unwrap();
    assert_ne!(
        val_inputs(&free),
        val_inputs(&plain),
        "without it the seed moves the split"
    );
}

/// Relative tolerance between candle, tract and the naive forward pass: f32 sums of up to
/// 162 terms in different orders (candle's gemm, tract's kernels) differ by a few ulps.
const TOL: f32 = 1e-5;

fn close(a: &[f32], b: &[f32]) -> bool {
    a.iter()
        .zip(b)
        .all(|(x, y)| (x - y).abs() <= TOL * y.abs().max(1.0))
}

#[test]
fn onnx_through_tract_matches_candle_and_the_naive_forward_pass() {
    let dir = tempfile::tempdir().unwrap();
    for arch in [Arch::Dnn, Arch::Densenet] {
        let out = train(&synthetic(1000), &short(arch), &mut |_| {}).unwrap();
        let path = dir.path().join(format!("{}.onnx", arch.name()));
        onnx::write(&path, &onnx::export(&out.weights, &[("seed", "1".into())])).unwrap();
        let net = OnnxNet::load(&path).unwrap();
        let inputs: Vec<[f32; INPUT_DIM]> = out.val.iter().map(|s| s.input).collect();
        let tract = net.predict(&inputs).unwrap();
        let candle = candle_predict(&out.weights, &inputs).unwrap();
        for ((t, c), x) in tract.iter().zip(&candle).zip(&inputs) {
            assert!(close(t, c), "{arch:?}: tract {t:?} candle {c:?}");
            assert!(
                close(&out.weights.predict(x), c),
                "{arch:?}: naive vs candle"
            );
        }
        // The validation batch (> MAX_FIXED_BATCH rows) ran on the symbolic plan; small
        // batches get fixed-shape plans, which must agree with it, also when reused.
        assert!(inputs.len() > onnx::MAX_FIXED_BATCH);
        for n in [1, 22, 1, onnx::MAX_FIXED_BATCH] {
            let fixed = net.predict(&inputs[..n]).unwrap();
            for (f, c) in fixed.iter().zip(&candle) {
                assert!(close(f, c), "{arch:?}, batch {n}: {f:?} vs {c:?}");
            }
        }
    }
}

#[test]
fn a_file_that_is_not_onnx_or_has_other_shapes_is_a_load_error() {
    let dir = tempfile::tempdir().unwrap();
    let garbage = dir.path().join("garbage.onnx");
    std::fs::write(&garbage, b"definitely not protobuf \xff\xff\xff").unwrap();
    assert!(OnnxNet::load(&garbage).is_err());
    let missing = OnnxNet::load(&dir.path().join("missing.onnx")).unwrap_err();
    assert!(missing.to_string().contains("missing.onnx"), "{missing}");

    // A valid model of the wrong width: input - mean, so the output is 12 wide, not 6.
    let out = train(
        &synthetic(100),
        &TrainConfig {
            epochs: 1,
            ..short(Arch::Dnn)
        },
        &mut |_| {},
    )
    .unwrap();
    let mut model =
        tract_onnx::pb::ModelProto::decode(&onnx::export(&out.weights, &[])[..]).unwrap();
    let graph = model.graph.as_mut().unwrap();
    graph.node.truncate(1); // Sub only: output = input - mean
    graph.node[0].output[0] = onnx::OUTPUT_NAME.into();
    use tract_onnx::pb::{tensor_shape_proto::dimension::Value, type_proto};
    let Some(type_proto::Value::TensorType(t)) =
        graph.output[0].r#type.as_mut().unwrap().value.as_mut()
    else {
        panic!("tensor output")
    };
    t.shape.as_mut().unwrap().dim[1].value = Some(Value::DimValue(INPUT_DIM as i64));
    let wrong = dir.path().join("wrong.onnx");
    std::fs::write(&wrong, model.encode_to_vec()).unwrap();
    let err = OnnxNet::load(&wrong).unwrap_err().to_string();
    assert!(err.contains("output"), "{err}");
}

/// The exported form (normalization folded into the weights) computes what the literal form
/// (separate normalization nodes) computes, through tract, for both networks; a fold applied
/// to a layer that does not read the input (DNN layers 2-5) would break it.
#[test]
fn the_folded_form_equals_the_literal_form() {
    use prost::Message;
    let dir = tempfile::tempdir().unwrap();
    let load = |name: &str, graph| {
        let model = tract_onnx::pb::ModelProto {
            ir_version: 8,
            opset_import: vec![tract_onnx::pb::OperatorSetIdProto {
                domain: String::new(),
                version: 13,
            }],
            graph: Some(graph),
            ..Default::default()
        };
        let path = dir.path().join(name);
        std::fs::write(&path, model.encode_to_vec()).unwrap();
        OnnxNet::load(&path).unwrap()
    };
    for arch in [Arch::Dnn, Arch::Densenet] {
        let out = train(&synthetic(300), &short(arch), &mut |_| {}).unwrap();
        let literal = load("literal.onnx", onnx::graph_concat(&out.weights));
        let folded = load("folded.onnx", onnx::graph_folded(&out.weights));
        let inputs: Vec<[f32; INPUT_DIM]> = out.val.iter().map(|s| s.input).collect();
        let (a, b) = (
            literal.predict(&inputs).unwrap(),
            folded.predict(&inputs).unwrap(),
        );
        for (x, y) in a.iter().zip(&b) {
            assert!(close(x, y), "{arch:?}: literal {x:?} vs folded {y:?}");
        }
    }
}
