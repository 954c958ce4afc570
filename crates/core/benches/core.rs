//! FMPC step benchmarks: one tick (QP update + solve + inverse map) at several horizons,
//! unconstrained (the LQ optimum), constrained with no bound active (closed form checked against
//! the bounds), and constrained with bounds active (Clarabel on every translational axis).
//! The flight's ticks are also timed with cold caches, as a controller service meets them.
//! Run: `cargo bench -p flatflow-core --bench core`.

use criterion::{criterion_group, criterion_main, BatchSize, BenchmarkId, Criterion};
use flatflow_core::config::FmpcConfig;
use flatflow_core::flatness::FlatState;
use flatflow_core::fmpc::Fmpc;
use flatflow_core::params::{Limits, ModelParams};
use flatflow_core::trajectory::RefSample;
use std::hint::black_box;

const DT: f64 = 0.1;
const LIMITS: Limits = Limits {
    max_tilt_rad: 0.35,
    max_vz_mps: 1.0,
    max_yaw_rate_radps: 1.75,
};
const MODEL: ModelParams = ModelParams {
    tau_z: 0.5,
    tau_phi: 0.28,
    tau_theta: 0.49,
};

/// A circle of radius r and period T sampled from t0: aggressive enough (r = 2 m, T = 3 s)
/// to push the tilt bounds.
fn circle_window(n: usize, r: f64, period: f64) -> Vec<RefSample> {
    let w = 2.0 * std::f64::consts::PI / period;
    (0..n)
        .map(|i| {
            let t = i as f64 * DT;
            let (s, c) = (w * t).sin_cos();
            RefSample {
                pos: [r * c, r * s, 1.5 + 0.3 * s],
                vel: [-r * w * s, r * w * c, 0.3 * w * c],
                acc: [-r * w * w * c, -r * w * w * s, 0.0],
                jerk: [r * w.powi(3) * s, -r * w.powi(3) * c, 0.0],
                yaw: 0.1 * t,
                yaw_rate: 0.1,
            }
        })
        .collect()
}

fn bench_fmpc(c: &mut Criterion) {
    let mut g = c.benchmark_group("fmpc_step");
    for h in [20usize, 50, 100] {
        for (name, constrained, r, period) in [
            ("unconstrained", false, 2.0, 3.0),
            ("constrained_inactive", true, 0.5, 20.0),
            ("constrained_active", true, 2.0, 3.0),
        ] {
            let cfg = FmpcConfig {
                horizon: h,
                constrained,
                ..Default::default()
            };
            let mut mpc = Fmpc::new(&cfg, &MODEL, &LIMITS, DT).expect("valid config");
            let window = circle_window(h + 1, r, period);
            let z = FlatState {
                x: r - 0.3,
                y: 0.2,
                z: 1.4,
                ..Default::default()
            };
            g.bench_with_input(BenchmarkId::new(name, h), &h, |b, _| {
                b.iter(|| black_box(mpc.step(black_box(&z), &window)))
            });
        }
    }
    g.finish();
}

/// Recorded ticks of a closed-loop flight on the controller's own model along the aggressive
/// circle: the benchmark replays them in order, so the warm active set sees realistic
/// tick-to-tick changes rather than one problem solved again and again.
fn flight_ticks(cfg: &FmpcConfig, n: usize) -> Vec<(FlatState, Vec<RefSample>)> {
    use flatflow_core::flatness::{model_derivative, state_to_flat, State};
    let mut mpc = Fmpc::new(cfg, &MODEL, &LIMITS, DT).expect("valid config");
    let h = cfg.horizon;
    let full = circle_window(n + h + 1, 2.0, 3.0);
    let mut s = State {
        pos: full[0].pos,
        vel: full[0].vel,
        ..Default::default()
    };
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let z = state_to_flat(&s);
        let window = full[k..=k + h].to_vec();
        let u = mpc.step(&z, &window).input;
        out.push((z, window));
        for _ in 0..50 {
            let d = model_derivative(&s, &u, &MODEL);
            let dt = DT / 50.0;
            for i in 0..3 {
                s.pos[i] += dt * d.pos[i];
                s.vel[i] += dt * d.vel[i];
            }
            (s.phi, s.theta, s.psi) = (
                s.phi + dt * d.phi,
                s.theta + dt * d.theta,
                s.psi + dt * d.psi,
            );
        }
    }
    out
}

/// The constrained flight's ticks at horizon `h` and a fresh controller to replay them.
fn flight(h: usize) -> (Vec<(FlatState, Vec<RefSample>)>, Fmpc) {
    let cfg = FmpcConfig {
        horizon: h,
        constrained: true,
        ..Default::default()
    };
    let ticks = flight_ticks(&cfg, 200);
    (
        ticks,
        Fmpc::new(&cfg, &MODEL, &LIMITS, DT).expect("valid config"),
    )
}

fn bench_flight(c: &mut Criterion) {
    let mut g = c.benchmark_group("fmpc_tick_in_flight");
    for h in [20usize, 50, 100] {
        let (ticks, mut mpc) = flight(h);
        let mut i = 0;
        g.bench_with_input(BenchmarkId::new("constrained", h), &h, |b, _| {
            b.iter(|| {
                let (z, w) = &ticks[i % ticks.len()];
                i += 1;
                black_box(mpc.step(z, w))
            })
        });
    }
    g.finish();
}

/// The single-axis QP `flatflow bench cvxopt` hands to CVXOPT and times Clarabel on in
/// process: `flatflow_core::fmpc::comparison_axis`, one definition for both.
fn bench_axis_qp(c: &mut Criterion) {
    let (mut axis, s0, refs) = flatflow_core::fmpc::comparison_axis().expect("axis");
    c.bench_function("axis_qp_clarabel_h20", |b| {
        b.iter(|| black_box(axis.solve(black_box(&s0), &refs)))
    });
}

/// The flight's ticks again, each after the caches were flushed (32 MiB written outside the
/// timing): a controller service runs one tick per period and sleeps between, while other
/// processes use the caches, so its matrices are usually cold when a tick starts.
fn bench_flight_cold(c: &mut Criterion) {
    let mut g = c.benchmark_group("fmpc_tick_in_flight_cold_cache");
    let mut flush = vec![0u8; 32 << 20];
    for h in [20usize, 100] {
        let (ticks, mut mpc) = flight(h);
        let mut i = 0;
        g.bench_with_input(BenchmarkId::new("constrained", h), &h, |b, _| {
            b.iter_batched(
                || {
                    flush.iter_mut().for_each(|x| *x = x.wrapping_add(1));
                    i += 1;
                    &ticks[i % ticks.len()]
                },
                |(z, w)| black_box(mpc.step(z, w)),
                BatchSize::PerIteration,
            )
        });
    }
    g.finish();
}

criterion_group!(
    benches,
    bench_fmpc,
    bench_flight,
    bench_flight_cold,
    bench_axis_qp
);
criterion_main!(benches);
