//! Minimum-snap generation and sampling: test-2 with 1 and 20 loops (8 and 160 segments),
//! and 1000 samples along the 20-loop trajectory.
//!
//! Run with `cargo bench -p flatflow-core --bench minsnap`.

use criterion::{criterion_group, criterion_main, Criterion};
use flatflow_core::trajectory::{Trajectory, TrajectoryOptions, TrajectorySpec};
use std::hint::black_box;
use std::path::Path;

const TEST_2: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../config/trajectories/test-2.toml"
);

fn options(loops: u32) -> TrajectoryOptions {
    TrajectoryOptions {
        loops: Some(loops),
        ..Default::default()
    }
}

fn bench(c: &mut Criterion) {
    let spec = TrajectorySpec::load(Path::new(TEST_2)).expect("test-2.toml loads");
    for loops in [1, 20] {
        c.bench_function(&format!("minsnap generate test-2 x{loops}"), |b| {
            b.iter(|| Trajectory::generate(black_box(&spec), &options(loops)).expect("solves"))
        });
    }
    let traj = Trajectory::generate(&spec, &options(20)).expect("solves");
    let dt = traj.duration_s() / 1000.0;
    c.bench_function("trajectory sample x1000", |b| {
        b.iter(|| {
            (0..1000)
                .map(|i| traj.sample(black_box(i as f64 * dt)).acc[0])
                .sum::<f64>()
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
