//! Prints, as JSON, the single-axis FMPC QP (horizon 20, tilt bounds active) that
//! `scripts/bench_cvxopt.py` hands to CVXOPT, so both solvers see the identical problem:
//! min 1/2 w'Pw + q'w  s.t.  G w <= h. Also prints Clarabel's optimal cost for checking.
//! Run: `cargo run -p flatflow-core --example export_qp > /tmp/qp.json`.

use flatflow_core::fmpc::{AxisMpc, BoundSpec};

fn main() {
    let spec = BoundSpec {
        tau: 0.49,
        state: Some(2),
        max: 9.81 * 0.35f64.tan() * 0.9,
    };
    let mut axis = AxisMpc::new(3, 20, 0.1, 10.0, 0.1, Some(spec), true).expect("axis");
    let w = 2.0 * std::f64::consts::PI / 3.0;
    let refs: Vec<f64> = (1..=20).map(|i| 2.0 * (w * i as f64 * 0.1).cos()).collect();
    let s0 = [1.7, 0.0, 0.0];
    let Some((p, q, a, b)) = axis.qp_data(&s0, &refs) else {
        eprintln!("axis has no QP");
        std::process::exit(1);
    };
    let sol = axis.solve(&s0, &refs).expect("solvable");
    let v = axis.bounded_quantity(&s0, &sol.inputs).expect("bounded");
    let obj: f64 = {
        let pw: Vec<f64> = (0..v.len())
            .map(|i| (0..v.len()).map(|j| p[(i, j)] * v[j]).sum())
            .collect();
        0.5 * v.iter().zip(&pw).map(|(x, y)| x * y).sum::<f64>()
            + q.iter().zip(&v).map(|(x, y)| x * y).sum::<f64>()
    };
    let rows = |m: &nalgebra::DMatrix<f64>| -> Vec<Vec<f64>> {
        (0..m.nrows())
            .map(|i| m.row(i).iter().copied().collect())
            .collect()
    };
    println!(
        "{{\"P\": {:?}, \"q\": {:?}, \"G\": {:?}, \"h\": {:?}, \"clarabel_objective\": {obj}, \"active_bounds\": {}}}",
        rows(&p),
        q,
        rows(&a),
        b,
        sol.active_bounds
    );
}
