//! Prints the nodes of a shaper model's optimized tract plan at batch 1 (what the shaper
//! step benchmark pays per node): `cargo run -p flatflow-learn --example plan_nodes -- FILE`.
use tract_onnx::prelude::*;

fn main() -> TractResult<()> {
    let path = std::env::args().nth(1).expect("model path");
    let model = tract_onnx::onnx()
        .model_for_path(&path)?
        .with_input_fact(0, InferenceFact::dt_shape(f32::datum_type(), tvec!(1, 12)))?
        .into_optimized()?;
    for n in model.nodes() {
        println!("{:>3} {:<30} {}", n.id, n.name, n.op().name());
    }
    Ok(())
}
