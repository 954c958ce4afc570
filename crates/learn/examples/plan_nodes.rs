//! Prints the nodes of a shaper model's tract plan at batch 1, optimized as the shaper does
//! it (`onnx::plan_for_batch`: code generation without the declutter pass), which is what the
//! shaper step benchmark pays per node: `cargo run -p flatflow-learn --example plan_nodes -- FILE`.
//! `--declutter` shows tract's full `into_optimized` plan instead.
use flatflow_learn::onnx::plan_for_batch;
use tract_onnx::prelude::*;

fn main() -> TractResult<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let path = args
        .iter()
        .find(|a| !a.starts_with("--"))
        .expect("model path");
    let model = tract_onnx::onnx().model_for_path(path)?;
    let plan = if args.iter().any(|a| a == "--declutter") {
        model
            .with_input_fact(0, InferenceFact::dt_shape(f32::datum_type(), tvec!(1, 12)))?
            .into_optimized()?
    } else {
        plan_for_batch(&model, 1)?
    };
    for n in plan.nodes() {
        println!("{:>3} {:<30} {}", n.id, n.name, n.op().name());
    }
    Ok(())
}
