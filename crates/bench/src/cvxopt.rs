//! CVXOPT, the paper's QP solver, against Clarabel on the identical single-axis FMPC QP
//! (`flatflow_core::fmpc::comparison_axis`: horizon 20, tilt bounds active). The harness
//! builds the QP, writes it as JSON, and times CVXOPT's `solvers.qp` in the project's Python
//! (`scripts/python_env`, so run from the repository's root; the script is embedded in this
//! binary); then it times Clarabel in process on the path the criterion bench
//! `axis_qp_clarabel_h20` takes (`AxisMpc::solve`, Clarabel on every call; flatflow-core and
//! Clarabel build at opt-level 3 in every profile). The verdict says whether the two
//! objectives agree.

use crate::output::{group, point_chart};
use crate::run::{command, json, number, project_python};
use crate::{BenchError, Context, Outcome, Result};
use flatflow_analysis::table::Table;
use flatflow_analysis::{percentile, PointChart};
use flatflow_core::fmpc::{comparison_axis, AxisMpc};
use nalgebra::{DMatrix, DVector};
use std::time::Instant;

/// The CVXOPT side, run by the project's Python.
const SCRIPT: &str = include_str!("cvxopt_solve.py");
/// Largest relative difference of the two objectives that counts as agreement: both solvers
/// stop at a duality gap of 1e-8.
const AGREE: f64 = 1e-6;

/// `flatflow bench cvxopt`.
#[derive(Debug, Clone, clap::Args)]
pub struct Options {
    /// Solves per solver (each timed on its own); --quick: 50.
    #[arg(long, default_value_t = 2000)]
    pub solves: usize,
}

/// One solver's solves.
#[derive(Debug, Clone, serde::Serialize)]
struct Solver {
    name: String,
    objective: f64,
    times_us: Vec<f64>,
}

/// Times both solvers and compares them.
pub fn run(ctx: &mut Context<'_>, o: &Options) -> Result<Outcome> {
    let solves = if ctx.quick { 50 } else { o.solves };
    if solves == 0 {
        return Err(BenchError::Options("--solves must be at least 1".into()));
    }
    let (mut axis, s0, refs) =
        comparison_axis().map_err(|e| BenchError::output("the comparison QP", e.to_string()))?;
    ctx.progress.start(2);
    ctx.progress.flying("CVXOPT");
    let cvxopt = solve_cvxopt(ctx, &axis, &s0, &refs, solves)?;
    ctx.progress.flown();
    ctx.progress.flying("Clarabel");
    let (clarabel, active) = solve_clarabel(&mut axis, &s0, &refs, solves)?;
    ctx.progress.flown();
    ctx.progress.finish();
    Ok(outcome(solves, active, &cvxopt, &clarabel))
}

/// Writes the QP and the script to scratch and runs the script with the project's Python.
fn solve_cvxopt(
    ctx: &Context<'_>,
    axis: &AxisMpc,
    s0: &[f64],
    refs: &[f64],
    solves: usize,
) -> Result<Solver> {
    let (p, q, g, h) = axis
        .qp_data(s0, refs)
        .ok_or_else(|| BenchError::output("the comparison QP", "the axis has no QP"))?;
    let qp = serde_json::json!({ "P": rows(&p), "q": q, "G": rows(&g), "h": h });
    let (qp_path, script) = (
        ctx.scratch.join("axis_qp.json"),
        ctx.scratch.join("cvxopt_solve.py"),
    );
    for (path, text) in [(&qp_path, qp.to_string()), (&script, SCRIPT.to_owned())] {
        std::fs::write(path, text).map_err(|e| BenchError::io(path.display().to_string(), e))?;
    }
    let python = project_python()?;
    let what = "CVXOPT (the embedded cvxopt_solve.py)";
    let mut cmd = command(&python, [&script, &qp_path]);
    let doc = json(cmd.arg(solves.to_string()), what)?;
    let text = |k: &str| {
        doc.get(k)
            .and_then(serde_json::Value::as_str)
            .ok_or_else(|| BenchError::output(what, format!("no text at {k}")))
    };
    let status = text("status")?;
    if status != "optimal" {
        return Err(BenchError::output(
            what,
            format!("status {status}, not optimal"),
        ));
    }
    let times_us: Vec<f64> = serde_json::from_value(doc["times_us"].clone())
        .map_err(|e| BenchError::output(what, format!("times_us: {e}")))?;
    if times_us.len() != solves {
        return Err(BenchError::output(
            what,
            format!("{} times for {solves} solves", times_us.len()),
        ));
    }
    Ok(Solver {
        name: format!("CVXOPT {} (`solvers.qp`, Python)", text("version")?),
        objective: number(&doc, "/objective", what)?,
        times_us,
    })
}

/// Solves the axis `solves` times with Clarabel; the solver and the active bounds.
fn solve_clarabel(
    axis: &mut AxisMpc,
    s0: &[f64],
    refs: &[f64],
    solves: usize,
) -> Result<(Solver, u32)> {
    let mut times_us = Vec::with_capacity(solves);
    let mut last = None;
    for _ in 0..solves {
        let t0 = Instant::now();
        let sol = axis.solve(s0, refs);
        times_us.push(t0.elapsed().as_secs_f64() * 1e6);
        last = Some(sol.map_err(|e| BenchError::output("Clarabel", e.to_string()))?);
    }
    let sol = last.expect("at least one solve");
    let w = axis
        .bounded_quantity(s0, &sol.inputs)
        .ok_or_else(|| BenchError::output("Clarabel", "the axis has no bound"))?;
    let (p, q, _, _) = axis
        .qp_data(s0, refs)
        .ok_or_else(|| BenchError::output("Clarabel", "the axis has no QP"))?;
    let w = DVector::from_vec(w);
    let objective = 0.5 * w.dot(&(&p * &w)) + DVector::from_vec(q).dot(&w);
    Ok((
        Solver {
            name: "Clarabel (Rust, `AxisMpc::solve` in process)".into(),
            objective,
            times_us,
        },
        sol.active_bounds,
    ))
}

/// A matrix as its rows.
fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}

/// |a - b| relative to the larger magnitude (0 when both are 0).
fn relative_difference(a: f64, b: f64) -> f64 {
    let scale = a.abs().max(b.abs());
    if scale == 0.0 {
        0.0
    } else {
        (a - b).abs() / scale
    }
}

fn outcome(solves: usize, active: u32, cvxopt: &Solver, clarabel: &Solver) -> Outcome {
    let stat = |s: &Solver, p: f64| percentile(&s.times_us, p).unwrap_or(f64::NAN);
    let mut table = Table::numeric(
        "solver on the identical single-axis QP (h = 20, bounds active)",
        ["median", "p90", "objective"],
    );
    for s in [cvxopt, clarabel] {
        table.row([
            s.name.clone(),
            format!("{:.0} µs", stat(s, 50.0)),
            format!("{:.0} µs", stat(s, 90.0)),
            format!("{:.7}", s.objective),
        ]);
    }
    let ratio = stat(cvxopt, 50.0) / stat(clarabel, 50.0);
    let diff = relative_difference(cvxopt.objective, clarabel.objective);
    let agree = if diff <= AGREE {
        format!("objectives agree (relative difference {diff:.1e}, at most {AGREE:.0e})")
    } else {
        format!("objectives DISAGREE (relative difference {diff:.1e}, more than {AGREE:.0e})")
    };
    let verdict = format!(
        "no target; Clarabel's median solve is {ratio:.1}x faster than CVXOPT's ({:.0} µs \
         against {:.0} µs, {solves} solves each, {active} bounds active); {agree}.",
        stat(clarabel, 50.0),
        stat(cvxopt, 50.0)
    );
    Outcome {
        command: format!("flatflow bench cvxopt --solves {solves}"),
        figures: serde_json::json!({
            "solves": solves,
            "active_bounds": active,
            "ratio_of_medians": ratio,
            "objective_relative_difference": diff,
            "objectives_agree": diff <= AGREE,
            "solvers": [summary(cvxopt, stat), summary(clarabel, stat)],
        }),
        table: table.finish(),
        verdict,
        chart: chart(cvxopt, clarabel),
    }
}

fn summary(s: &Solver, stat: impl Fn(&Solver, f64) -> f64) -> serde_json::Value {
    serde_json::json!({
        "solver": s.name,
        "objective": s.objective,
        "median_us": stat(s, 50.0),
        "p90_us": stat(s, 90.0),
        "times_us": s.times_us,
    })
}

/// Each solver's solve times at the percentiles 1, 2, ..., 100 (all of them, when fewer).
fn chart(cvxopt: &Solver, clarabel: &Solver) -> Option<PointChart> {
    let groups = ([cvxopt, clarabel].iter().enumerate())
        .map(|(i, s)| {
            let label = s.name.split(" (").next().unwrap_or(&s.name).to_owned();
            group(label, i, percentiles(&s.times_us))
        })
        .collect();
    let title = "One solve of the single-axis FMPC QP (h = 20, bounds active)";
    point_chart(title, "solve time, µs (percentiles 1..100)", groups, &[])
}

fn percentiles(v: &[f64]) -> Vec<f64> {
    if v.len() <= 100 {
        return v.to_vec();
    }
    (1..=100).filter_map(|p| percentile(v, p as f64)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn objectives_are_compared_relative_to_their_size() {
        assert_eq!(relative_difference(0.0, 0.0), 0.0);
        assert_eq!(relative_difference(-200.0, -199.0), 0.005);
        assert_eq!(relative_difference(2.0, -2.0), 2.0);
    }

    #[test]
    fn a_chart_shows_at_most_a_hundred_points_per_solver() {
        let v: Vec<f64> = (1..=1000).map(f64::from).collect();
        let p = percentiles(&v);
        assert_eq!(p.len(), 100);
        assert_eq!((p[0], p[49], p[99]), (10.0, 500.0, 1000.0));
        assert_eq!(percentiles(&v[..7]), &v[..7]);
    }

    #[test]
    fn the_table_and_verdict_say_both_solvers_and_the_ratio() {
        let s = |name: &str, objective, t: f64| Solver {
            name: name.into(),
            objective,
            times_us: vec![t; 5],
        };
        let o = outcome(
            5,
            3,
            &s("CVXOPT 1.3.3", -465.0, 500.0),
            &s("Clarabel", -465.0, 125.0),
        );
        assert!(
            o.table
                .contains("| CVXOPT 1.3.3 | 500 µs | 500 µs | -465.0000000 |"),
            "{}",
            o.table
        );
        assert!(o.verdict.contains("4.0x faster"), "{}", o.verdict);
        assert!(o.verdict.contains("objectives agree"), "{}", o.verdict);
        let o = outcome(
            5,
            3,
            &s("CVXOPT", -465.0, 500.0),
            &s("Clarabel", -400.0, 125.0),
        );
        assert!(o.verdict.contains("DISAGREE"), "{}", o.verdict);
        assert_eq!(o.figures["objectives_agree"], false);
    }
}
