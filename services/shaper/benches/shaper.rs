//! One shaper step with the committed models: a single network evaluation through tract, and
//! the full per-tick step (the window's 20 + 2 pairs batched into one tract call, averaging,
//! fallback checks) that the shaper service runs every control tick.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use flatflow_core::config::ShaperKind;
use flatflow_infer::{OnnxNet, INPUT_DIM};
use flatflow_msgs::{RefPoint, ReferenceWindow, SeqStamp};
use flatflow_shaper::{model_path, LearnedShaper, Shaper};
use std::hint::black_box;

/// A circle of radius 2 m at 1.5 rad/s sampled every 0.1 s (21 points: horizon 20 + 1).
fn window(tick: u64) -> ReferenceWindow {
    let mut w = ReferenceWindow {
        header: SeqStamp::at(tick * 100_000_000),
        tick,
        dt_s: 0.1,
        len: 21,
        ..Default::default()
    };
    for i in 0..21 {
        let a = 1.5 * (tick as usize + i) as f64 * 0.1;
        w.points[i] = RefPoint {
            pos_m: [2.0 * a.cos(), 2.0 * a.sin(), 1.5],
            vel_mps: [-3.0 * a.sin(), 3.0 * a.cos(), 0.0],
            acc_mps2: [-4.5 * a.cos(), -4.5 * a.sin(), 0.0],
            ..Default::default()
        };
    }
    w
}

fn bench(c: &mut Criterion) {
    for (name, kind) in [("dnn", ShaperKind::Dnn), ("densenet", ShaperKind::Densenet)] {
        let path = model_path(kind).expect("a learned kind has a model");
        let net = OnnxNet::load(&path).expect("committed model loads");
        let one = [[0.1f32; INPUT_DIM]];
        c.bench_function(&format!("shaper/{name}/one_evaluation"), |b| {
            b.iter(|| black_box(net.predict(black_box(&one)).expect("inference")))
        });
        let mut shaper = LearnedShaper::load(&path).expect("committed model loads");
        let mut tick = 0u64;
        c.bench_function(&format!("shaper/{name}/window_step_h20"), |b| {
            b.iter_batched(
                || {
                    tick += 1;
                    window(tick)
                },
                |w| black_box(shaper.shape(&w)),
                BatchSize::SmallInput,
            )
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
