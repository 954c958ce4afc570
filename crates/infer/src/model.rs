//! The shaper's ONNX model run with tract: loaded, checked and optimized once, then one
//! plan and run state per batch size.

use crate::features::{INPUT_DIM, OUTPUT_DIM};
use crate::InferError;
use std::path::Path;
use tract_onnx::pb;
use tract_onnx::prelude::*;

/// An ONNX shaper network loaded with tract, shapes checked: `[batch, 12] -> [batch, 6]`.
///
/// Besides the plan for a symbolic batch, it keeps one plan and run state per batch size it
/// has run (built on first use, at most [`MAX_FIXED_BATCH`]): with every dimension known
/// tract picks its matrix kernels once at optimization instead of resolving shapes on every
/// call, and a reused state saves building one per call; for a network this small that is
/// most of the cost (see BENCHMARKS.md).
#[derive(Debug, Clone)]
pub struct OnnxNet {
    metadata: Vec<(String, String)>,
    model: std::sync::Arc<InferenceModel>,
    plan: std::sync::Arc<TypedSimplePlan>,
    fixed: std::sync::Arc<std::sync::Mutex<std::collections::HashMap<usize, State>>>,
}

/// A runnable plan with its state, reused call after call (tract's `plan.run` would build a
/// fresh state every time).
type State = tract_onnx::tract_core::plan::SimpleState<TypedFact, Box<dyn TypedOp>>;

/// Largest batch that gets a plan of its own; larger ones use the symbolic plan.
pub const MAX_FIXED_BATCH: usize = 64;

fn onnx_err(path: &Path) -> impl Fn(TractError) -> InferError + '_ {
    move |e| InferError::Model {
        path: path.to_owned(),
        reason: format!("{e:#}"),
    }
}

impl OnnxNet {
    /// Loads and optimizes a model; a file that does not parse, or whose single input and
    /// output are not `[batch, 12]` and `[batch, 6]` floats, is an error.
    pub fn load(path: &Path) -> Result<Self, InferError> {
        let bytes = std::fs::read(path).map_err(|e| InferError::Model {
            path: path.to_owned(),
            reason: e.to_string(),
        })?;
        Self::from_bytes(&bytes, path)
    }

    /// [`OnnxNet::load`] of a model already read (`origin` names it in errors). A tensor
    /// anywhere in the model stored outside it (ONNX external data) is refused: a model file
    /// must not make the shaper read other files.
    pub fn from_bytes(bytes: &[u8], origin: &Path) -> Result<Self, InferError> {
        let path = origin;
        let err = onnx_err(path);
        // Decode the bytes once: the protobuf gives the metadata and the model.
        let onnx = tract_onnx::onnx();
        let proto = onnx.proto_model_for_read(&mut &bytes[..]).map_err(&err)?;
        if let Some(name) = dangling_name(&proto) {
            return Err(InferError::Model {
                path: path.to_owned(),
                reason: format!("{name:?} is used but no input, initializer or node makes it"),
            });
        }
        if let Some(name) = external_tensor(&proto) {
            return Err(InferError::Model {
                path: path.to_owned(),
                reason: format!(
                    "tensor {name:?} is stored outside the model file (external data); refused"
                ),
            });
        }
        // tract indexes maps by name and has panicked on inputs it did not expect (found by
        // fuzzing, target `model`): a panic in its analysis is a bad model, not a crash.
        let analysed = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            let model = onnx.model_for_proto_model(&proto)?;
            let typed = model.clone().into_typed()?;
            TractResult::Ok((model, typed))
        }));
        let (model, typed) = analysed
            .map_err(|_| InferError::Model {
                path: path.to_owned(),
                reason: "tract panicked analysing the model".into(),
            })?
            .map_err(&err)?;
        check_io(&typed).map_err(|reason| InferError::Model {
            path: path.to_owned(),
            reason,
        })?;
        let plan = codegen(typed)
            .map_err(&err)?
            .into_runnable()
            .map_err(&err)?;
        let metadata = proto
            .metadata_props
            .into_iter()
            .map(|p| (p.key, p.value))
            .collect();
        Ok(Self {
            metadata,
            model: std::sync::Arc::new(model),
            plan,
            fixed: Default::default(),
        })
    }

    /// A metadata property of the model file (`arch`, `seed`, `max_offset_m`, ...).
    pub fn metadata(&self, key: &str) -> Option<&str> {
        self.metadata
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    /// Runs one batch of `n` rows: on the reused fixed-shape state for small batches (built
    /// on first use), on the symbolic plan for larger ones.
    fn run(&self, n: usize, x: Tensor) -> Result<TVec<TValue>, TractError> {
        if n == 0 || n > MAX_FIXED_BATCH {
            return self.plan.run(tvec!(x.into_tvalue()));
        }
        let mut cache = self.fixed.lock().unwrap_or_else(|p| p.into_inner());
        let state = match cache.entry(n) {
            std::collections::hash_map::Entry::Occupied(e) => e.into_mut(),
            std::collections::hash_map::Entry::Vacant(v) => {
                let plan = plan_for_batch(&self.model, n)?.into_runnable()?;
                v.insert(plan.spawn()?)
            }
        };
        state.run(tvec!(x.into_tvalue()))
    }

    /// Runs the network on `inputs` (one batch).
    pub fn predict(
        &self,
        inputs: &[[f32; INPUT_DIM]],
    ) -> Result<Vec<[f32; OUTPUT_DIM]>, InferError> {
        let err = |e: TractError| InferError::Run(format!("{e:#}"));
        let flat: Vec<f32> = inputs.iter().flatten().copied().collect();
        let x = Tensor::from_shape(&[inputs.len(), INPUT_DIM], &flat).map_err(err)?;
        let out = self.run(inputs.len(), x).map_err(err)?;
        let view: Vec<f32> = out[0]
            .to_plain_array_view::<f32>()
            .map_err(err)?
            .iter()
            .copied()
            .collect();
        if view.len() != inputs.len() * OUTPUT_DIM {
            return Err(InferError::Run(format!(
                "output has {} values for {} inputs",
                view.len(),
                inputs.len()
            )));
        }
        Ok(view
            .chunks_exact(OUTPUT_DIM)
            .map(|c| {
                let mut o = [0f32; OUTPUT_DIM];
                o.copy_from_slice(c);
                o
            })
            .collect())
    }
}

/// A name the top-level graph uses (a node's input, a graph output) that no graph input,
/// initializer or node output makes (tract panicked on one: found by fuzzing).
fn dangling_name(proto: &pb::ModelProto) -> Option<String> {
    let g = proto.graph.as_ref()?;
    let made: std::collections::HashSet<&str> = g
        .input
        .iter()
        .map(|i| i.name.as_str())
        .chain(g.initializer.iter().map(|t| t.name.as_str()))
        .chain(
            g.node
                .iter()
                .flat_map(|n| n.output.iter().map(String::as_str)),
        )
        .collect();
    let used = g
        .node
        .iter()
        .flat_map(|n| n.input.iter().map(String::as_str));
    used.filter(|n| !n.is_empty())
        .chain(g.output.iter().map(|o| o.name.as_str()))
        .find(|n| !made.contains(n))
        .map(str::to_owned)
}

/// The name of a tensor anywhere in the model (initializers, sparse ones, node attributes,
/// subgraphs, functions) whose data lives in another file, if any.
fn external_tensor(proto: &pb::ModelProto) -> Option<String> {
    let in_functions = proto.functions.iter().flat_map(|f| &f.node);
    proto
        .graph
        .as_ref()
        .and_then(external_in_graph)
        .or_else(|| in_functions.into_iter().find_map(external_in_node))
}

fn external_in_graph(g: &pb::GraphProto) -> Option<String> {
    let sparse = g.sparse_initializer.iter().flat_map(sparse_parts);
    g.initializer
        .iter()
        .chain(sparse)
        .find_map(external_name)
        .or_else(|| g.node.iter().find_map(external_in_node))
}

fn external_in_node(n: &pb::NodeProto) -> Option<String> {
    n.attribute.iter().find_map(|a| {
        let sparse = a
            .sparse_tensor
            .iter()
            .chain(&a.sparse_tensors)
            .flat_map(sparse_parts);
        a.t.iter()
            .chain(&a.tensors)
            .chain(sparse)
            .find_map(external_name)
            .or_else(|| a.g.iter().chain(&a.graphs).find_map(external_in_graph))
    })
}

fn sparse_parts(s: &pb::SparseTensorProto) -> impl Iterator<Item = &pb::TensorProto> {
    s.values.iter().chain(&s.indices)
}

fn external_name(t: &pb::TensorProto) -> Option<String> {
    let external = pb::tensor_proto::DataLocation::External as i32;
    (t.data_location == Some(external)).then(|| t.name.clone())
}

/// tract's code generation without its declutter pass (`into_optimized` runs both): for
/// these graphs declutter only adds nodes, splitting every `Concat`-fed product into one
/// product per block (`ConcatThenEinsum`): 54 plan nodes instead of 25 for the DenseNet at
/// batch 1, twice the time per evaluation (BENCHMARKS.md).
fn codegen(mut typed: TypedModel) -> TractResult<TypedModel> {
    typed.optimize()?;
    Ok(typed)
}

/// The optimized model the shaper runs for batches of `n` rows (every dimension known, code
/// generated without declutter); `crates/learn/examples/plan_nodes.rs` lists its nodes.
pub fn plan_for_batch(model: &InferenceModel, n: usize) -> TractResult<TypedModel> {
    let fact = InferenceFact::dt_shape(f32::datum_type(), tvec!(n, INPUT_DIM));
    codegen(model.clone().with_input_fact(0, fact)?.into_typed()?)
}

fn check_io(m: &TypedModel) -> Result<(), String> {
    if m.inputs.len() != 1 || m.outputs.len() != 1 {
        return Err(format!(
            "expected 1 input and 1 output, found {} and {}",
            m.inputs.len(),
            m.outputs.len()
        ));
    }
    let fact = |f: &TypedFact, what: &str, width: usize| -> Result<(), String> {
        let dims = f.shape.dims();
        let ok = f.datum_type == f32::datum_type() && dims.len() == 2 && dims[1] == width.to_dim();
        if ok {
            Ok(())
        } else {
            Err(format!("{what} is {f:?}, expected f32 [batch, {width}]"))
        }
    };
    fact(
        m.input_fact(0).map_err(|e| e.to_string())?,
        "input",
        INPUT_DIM,
    )?;
    fact(
        m.output_fact(0).map_err(|e| e.to_string())?,
        "output",
        OUTPUT_DIM,
    )
}
