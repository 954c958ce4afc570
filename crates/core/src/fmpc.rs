//! Flatness-based MPC (paper Section 4.2) with feedforward linearization (eq. 28).
//!
//! The flat model (eq. 22, corrected) is two triple integrators (x, y; input: jerk), a double
//! integrator (z; input: zdd) and a single integrator (yaw; input: yaw rate), discretized
//! exactly with a zero-order hold. The cost of eq. 23 is diagonal, so the QP of eqs. 23-27
//! separates into one small QP per axis; each is condensed (states eliminated through eq. 24)
//! and built once. Unconstrained, its optimum is linear in the state and the references,
//! computed each tick by the Riccati recursion of the same LQ problem (O(h), no h x h gain
//! to read); the predicted states are rolled out with the chain's step. With input limits
//! (beyond the paper), each axis bounds the linearized command c_k = tau * v_k + s_{k+1}[j]
//! (tilt ~ (tau_theta * xddd + xdd) / g, vertical speed = tau_z * zdd + zd, yaw rate = psid);
//! in the variables W = c the bounds are a plain box. Each tick an axis tries, in order: the
//! closed-form optimum (kept if it violates no bound); the previous tick's active set shifted
//! by one tick and refined by a few primal-dual active-set updates, each an exact solve with
//! the active bounds as equalities (kept if every KKT condition holds); Clarabel. The first two
//! are exact optima when accepted, not approximations.

use crate::config::FmpcConfig;
use crate::flatness::{inverse_input_map, FlatInput, FlatState, Input};
use crate::params::{Limits, ModelParams, G};
use crate::trajectory::RefSample;
use clarabel::algebra::CscMatrix;
use clarabel::solver::implementations::default::SolverError;
/// Clarabel's solver status, as [`Failure::Status`] carries it.
pub use clarabel::solver::SolverStatus;
use clarabel::solver::{DefaultSettings, DefaultSettingsBuilder, DefaultSolver, SupportedConeT};
use nalgebra::{DMatrix, DVector};

mod axis;
mod lq;
pub use axis::{AxisMpc, AxisOutcome, AxisSolution, BoundSpec, QpData, SetupError, SolveError};

/// Why an FMPC could not be built.
#[derive(Debug, thiserror::Error)]
pub enum FmpcError {
    /// A setting is out of range.
    #[error(transparent)]
    Config(#[from] crate::params::ConfigError),
    /// An axis QP could not be built (Clarabel's error, or a singular matrix).
    #[error("cannot set up the {axis} QP: {cause}")]
    Setup {
        /// Axis name.
        axis: &'static str,
        /// What went wrong.
        cause: SetupError,
    },
}

/// Why a tick fell back to the shifted plan or hover ([`FmpcStep::failure`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Failure {
    /// The flat state is not finite or the window is shorter than `window_len`: no solve.
    Input,
    /// Clarabel refused the tick's data update of `axis`.
    Update {
        /// Axis name.
        axis: &'static str,
    },
    /// Clarabel stopped on `axis` without a solution, with this status.
    Status {
        /// Axis name.
        axis: &'static str,
        /// Clarabel's status.
        status: SolverStatus,
    },
    /// Clarabel's solution for `axis` is not finite.
    NonFinite {
        /// Axis name.
        axis: &'static str,
    },
}

impl Failure {
    fn of_axis(axis: &'static str, e: &SolveError) -> Self {
        match e {
            SolveError::Update(_) => Self::Update { axis },
            SolveError::Status(status) => Self::Status {
                axis,
                status: *status,
            },
            SolveError::NonFinite => Self::NonFinite { axis },
        }
    }
}

/// How a tick's command was obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Every axis at its optimum; `solved` axes needed Clarabel, the others the closed form.
    Optimal {
        /// Axes solved by Clarabel this tick.
        solved: u32,
        /// Axes whose previous active set was verified optimal (no Clarabel call).
        warm: u32,
        /// Some axis reached only reduced accuracy.
        reduced_accuracy: bool,
    },
    /// A solve failed or the input was unusable; the shifted previous plan was used.
    ShiftedPlan,
    /// A solve failed and no usable plan was left: hover.
    Hover,
}

/// Result of one FMPC tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FmpcStep {
    /// Command (eq. 28).
    pub input: Input,
    /// Flat state the command was linearized at (predicted one tick ahead).
    pub z_op: FlatState,
    /// Flat input the command was linearized at.
    pub v_op: FlatInput,
    /// How it was obtained.
    pub outcome: Outcome,
    /// Interior-point iterations this tick.
    pub iterations: u32,
    /// Bounds active at the optimum.
    pub active_bounds: u32,
    /// Optimal cost.
    pub cost: f64,
    /// Fallbacks so far.
    pub fallback_count: u32,
    /// Why this tick fell back (`None` when it is optimal).
    pub failure: Option<Failure>,
}

/// The controller.
pub struct Fmpc {
    cfg: FmpcConfig,
    model: ModelParams,
    dt: f64,
    axes: [AxisMpc; 4],
    /// (z_{k+1}, v_k) of the last optimal plan, world frame.
    plan: Vec<(FlatState, FlatInput)>,
    ticks_since_plan: usize,
    fallback_count: u32,
}

const AXIS_NAMES: [&str; 4] = ["x", "y", "z", "yaw"];

impl Fmpc {
    /// Builds the four axis QPs for control period `dt`.
    pub fn new(
        cfg: &FmpcConfig,
        model: &ModelParams,
        limits: &Limits,
        dt: f64,
    ) -> Result<Self, FmpcError> {
        cfg.validate()?;
        model.validate()?;
        let m = cfg.limit_margin;
        let tilt = G * limits.max_tilt_rad.tan() * m;
        // x (in the yaw-aligned frame) is pitch, y is roll.
        let specs = [
            (
                3,
                BoundSpec {
                    tau: model.tau_theta,
                    state: Some(2),
                    max: tilt,
                },
            ),
            (
                3,
                BoundSpec {
                    tau: model.tau_phi,
                    state: Some(2),
                    max: tilt,
                },
            ),
            (
                2,
                BoundSpec {
                    tau: model.tau_z,
                    state: Some(1),
                    max: limits.max_vz_mps * m,
                },
            ),
            (
                1,
                BoundSpec {
                    tau: 1.0,
                    state: None,
                    max: limits.max_yaw_rate_radps * m,
                },
            ),
        ];
        let mut axes = Vec::with_capacity(4);
        for (i, (order, bound)) in specs.into_iter().enumerate() {
            let bound = cfg.constrained.then_some(bound);
            let axis = AxisMpc::new(
                order,
                cfg.horizon,
                dt,
                cfg.q[i],
                cfg.r[i],
                bound,
                cfg.always_solve,
            )
            .map_err(|cause| FmpcError::Setup {
                axis: AXIS_NAMES[i],
                cause,
            })?;
            axes.push(axis);
        }
        let axes: [AxisMpc; 4] = axes
            .try_into()
            .unwrap_or_else(|_| unreachable!("four axes"));
        Ok(Self {
            cfg: *cfg,
            model: *model,
            dt,
            axes,
            plan: Vec::new(),
            ticks_since_plan: 0,
            fallback_count: 0,
        })
    }

    /// Control period, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Horizon, steps.
    pub fn horizon(&self) -> usize {
        self.cfg.horizon
    }

    /// Reference points needed per tick ([`FmpcConfig::window_len`]).
    pub fn window_len(&self) -> usize {
        self.cfg.window_len()
    }

    /// One tick: flat state estimate `z` and reference `window` (window[k] at t + k dt,
    /// at least `window_len()` points).
    pub fn step(&mut self, z: &FlatState, window: &[RefSample]) -> FmpcStep {
        let usable = window.len() >= self.window_len() && flat_is_finite(z);
        if !usable {
            return self.fallback(Failure::Input);
        }
        let psi0 = if self.cfg.constrained { z.psi } else { 0.0 };
        let (c, s) = (psi0.cos(), psi0.sin());
        // Rotate x/y into the frame aligned with the current yaw, where tilt bounds are boxes.
        let rot = |x: f64, y: f64| (c * x + s * y, -s * x + c * y);
        let (x0, y0) = rot(z.x, z.y);
        let (xd0, yd0) = rot(z.xd, z.yd);
        let (xdd0, ydd0) = rot(z.xdd, z.ydd);
        let h = self.cfg.horizon;
        let refs: Vec<(f64, f64)> = window[1..=h]
            .iter()
            .map(|p| rot(p.pos[0], p.pos[1]))
            .collect();
        let rx: Vec<f64> = refs.iter().map(|r| r.0).collect();
        let ry: Vec<f64> = refs.iter().map(|r| r.1).collect();
        let rz: Vec<f64> = window[1..=h].iter().map(|p| p.pos[2]).collect();
        let ryaw: Vec<f64> = window[1..=h].iter().map(|p| p.yaw).collect();
        let inputs: [(&[f64], &[f64]); 4] = [
            (&[x0, xd0, xdd0], &rx),
            (&[y0, yd0, ydd0], &ry),
            (&[z.z, z.zd], &rz),
            (&[z.psi], &ryaw),
        ];
        let mut sols = Vec::with_capacity(4);
        for ((axis, name), (s0, r)) in self.axes.iter_mut().zip(AXIS_NAMES).zip(inputs) {
            match axis.solve(s0, r) {
                Ok(sol) => sols.push(sol),
                Err(e) => return self.fallback(Failure::of_axis(name, &e)),
            }
        }
        self.plan = world_plan(&sols, psi0, h);
        self.ticks_since_plan = 0;
        let (z_op, v_op) = self.plan[0];
        let solved = sols
            .iter()
            .filter(|s| {
                matches!(
                    s.outcome,
                    AxisOutcome::Solved | AxisOutcome::ReducedAccuracy
                )
            })
            .count() as u32;
        let warm = sols
            .iter()
            .filter(|s| s.outcome == AxisOutcome::ActiveSet)
            .count() as u32;
        let reduced = sols
            .iter()
            .any(|s| s.outcome == AxisOutcome::ReducedAccuracy);
        FmpcStep {
            input: inverse_input_map(&z_op, &v_op, &self.model),
            z_op,
            v_op,
            outcome: Outcome::Optimal {
                solved,
                warm,
                reduced_accuracy: reduced,
            },
            iterations: sols.iter().map(|s| s.iterations).sum(),
            active_bounds: sols.iter().map(|s| s.active_bounds).sum(),
            cost: sols.iter().map(|s| s.cost).sum(),
            fallback_count: self.fallback_count,
            failure: None,
        }
    }

    /// Uses the shifted previous plan for up to `fallback_ticks` ticks, then hovers.
    fn fallback(&mut self, failure: Failure) -> FmpcStep {
        self.fallback_count += 1;
        self.ticks_since_plan += 1;
        let j = self.ticks_since_plan;
        let within = j <= self.cfg.fallback_ticks as usize && j < self.plan.len();
        let (input, z_op, v_op, outcome) = if within {
            let (z, v) = self.plan[j];
            (
                inverse_input_map(&z, &v, &self.model),
                z,
                v,
                Outcome::ShiftedPlan,
            )
        } else {
            (
                Input::default(),
                FlatState::default(),
                FlatInput::default(),
                Outcome::Hover,
            )
        };
        FmpcStep {
            input,
            z_op,
            v_op,
            outcome,
            iterations: 0,
            active_bounds: 0,
            // No plan was optimized this tick: no cost to report.
            cost: 0.0,
            fallback_count: self.fallback_count,
            failure: Some(failure),
        }
    }
}

fn flat_is_finite(z: &FlatState) -> bool {
    [z.x, z.xd, z.xdd, z.y, z.yd, z.ydd, z.z, z.zd, z.psi]
        .iter()
        .all(|v| v.is_finite())
}

/// Rotates the per-axis plans back to the world frame: (z_{k+1}, v_k) for k < h.
fn world_plan(sols: &[AxisSolution], psi0: f64, h: usize) -> Vec<(FlatState, FlatInput)> {
    let (c, s) = (psi0.cos(), psi0.sin());
    let back = |x: f64, y: f64| (c * x - s * y, s * x + c * y);
    (0..h)
        .map(|k| {
            let (sx, sy, sz, sw) = (
                &sols[0].states[k],
                &sols[1].states[k],
                &sols[2].states[k],
                &sols[3].states[k],
            );
            let (x, y) = back(sx[0], sy[0]);
            let (xd, yd) = back(sx[1], sy[1]);
            let (xdd, ydd) = back(sx[2], sy[2]);
            let (xddd, yddd) = back(sols[0].inputs[k], sols[1].inputs[k]);
            let z = FlatState {
                x,
                xd,
                xdd,
                y,
                yd,
                ydd,
                z: sz[0],
                zd: sz[1],
                psi: sw[0],
            };
            let v = FlatInput {
                xddd,
                yddd,
                zdd: sols[2].inputs[k],
                psid: sols[3].inputs[k],
            };
            (z, v)
        })
        .collect()
}

/// Exact zero-order-hold discretization of an integrator chain of `order` states:
/// A_ij = dt^(j-i) / (j-i)!, B_i = dt^(order-i) / (order-i)!.
pub fn chain_zoh(order: usize, dt: f64) -> (DMatrix<f64>, DVector<f64>) {
    let fact = |k: usize| (1..=k).product::<usize>() as f64;
    let a = DMatrix::from_fn(order, order, |i, j| {
        if j >= i {
            dt.powi((j - i) as i32) / fact(j - i)
        } else {
            0.0
        }
    });
    let b = DVector::from_fn(order, |i, _| dt.powi((order - i) as i32) / fact(order - i));
    (a, b)
}

/// The single-axis QP that solver comparisons share (`flatflow bench cvxopt` hands it to
/// CVXOPT and times Clarabel on it, as the criterion bench `axis_qp_clarabel_h20` does): the x axis at horizon 20 and 100 ms, weights 10 and 0.1, its tilt bound at 90 % of
/// 0.35 rad (tau_theta 0.49 s), from 1.7 m at rest after a circle of 2 m and 3 s, which
/// makes bounds active; Clarabel runs on every `solve`. The axis, its state and reference.
pub fn comparison_axis() -> Result<(AxisMpc, Vec<f64>, Vec<f64>), SetupError> {
    let (h, dt) = (20, 0.1);
    let bound = BoundSpec {
        tau: 0.49,
        state: Some(2),
        max: G * 0.35f64.tan() * 0.9,
    };
    let axis = AxisMpc::new(3, h, dt, 10.0, 0.1, Some(bound), true)?;
    let w = 2.0 * std::f64::consts::PI / 3.0;
    let refs = (1..=h).map(|i| 2.0 * (w * i as f64 * dt).cos()).collect();
    Ok((axis, vec![1.7, 0.0, 0.0], refs))
}

pub(crate) fn solver_settings() -> DefaultSettings<f64> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        .max_iter(100)
        .build()
        .expect("static Clarabel settings are valid")
}

pub(crate) fn new_solver(
    p: &DMatrix<f64>,
    q: &[f64],
    a: &CscMatrix<f64>,
    b: &[f64],
    cones: &[SupportedConeT<f64>],
) -> Result<DefaultSolver<f64>, SolverError> {
    let pu = upper_csc(p);
    DefaultSolver::new(&pu, q, a, b, cones, solver_settings())
}

/// Upper triangle of a dense symmetric matrix, every entry stored (so updates keep the pattern).
pub(crate) fn upper_csc(m: &DMatrix<f64>) -> CscMatrix<f64> {
    let n = m.ncols();
    let (mut colptr, mut rowval, mut nzval) = (vec![0], Vec::new(), Vec::new());
    for j in 0..n {
        for i in 0..=j {
            rowval.push(i);
            nzval.push(m[(i, j)]);
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(m.nrows(), n, colptr, rowval, nzval)
}

pub(crate) fn status_ok(s: SolverStatus) -> Option<bool> {
    match s {
        SolverStatus::Solved => Some(false),
        SolverStatus::AlmostSolved => Some(true),
        _ => None,
    }
}

#[cfg(test)]
mod tests;
