//! One axis of the FMPC: a condensed QP over an integrator chain, built once.

use super::lq::LqTracker;
use super::{chain_zoh, new_solver, status_ok};
use clarabel::algebra::CscMatrix;
use clarabel::solver::implementations::default::{DataUpdateError, SolverError};
use clarabel::solver::{DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::{DMatrix, DVector};

/// Why an axis QP could not be built.
#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    /// A matrix that must be inverted is singular.
    #[error("singular {0}")]
    Singular(&'static str),
    /// Clarabel refused the problem data or settings.
    #[error("Clarabel: {0}")]
    Solver(#[from] SolverError),
}

/// Why a tick's solve of an axis gave no solution.
#[derive(Debug, thiserror::Error)]
pub enum SolveError {
    /// Clarabel refused the tick's data update.
    #[error("Clarabel refused the data update: {0}")]
    Update(#[from] DataUpdateError),
    /// Clarabel stopped without a solution.
    #[error("Clarabel stopped with status {0:?}")]
    Status(SolverStatus),
    /// Clarabel's solution has a NaN or infinity.
    #[error("Clarabel's solution is not finite")]
    NonFinite,
}

/// The bounded quantity of an axis: c_k = tau * v_k + s_k[state] (or tau * v_k), |c_k| <= max.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoundSpec {
    /// Time constant multiplying the input.
    pub tau: f64,
    /// Index of the state added to it, if any.
    pub state: Option<usize>,
    /// Bound.
    pub max: f64,
}

/// How an axis reached its optimum.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AxisOutcome {
    /// Unconstrained optimum (the LQ solution) satisfied every bound, so it is the QP optimum.
    ClosedForm,
    /// Clarabel solved it.
    Solved,
    /// Clarabel solved it with reduced accuracy.
    ReducedAccuracy,
    /// The previous tick's active set, re-solved as an equality-constrained QP, satisfied
    /// every KKT condition: the exact optimum without calling Clarabel.
    ActiveSet,
}

/// Optimal plan of one axis.
#[derive(Debug, Clone, PartialEq)]
pub struct AxisSolution {
    /// v_0 .. v_{h-1}.
    pub inputs: Vec<f64>,
    /// s_1 .. s_h, each padded to 3 entries.
    pub states: Vec<[f64; 3]>,
    /// How it was obtained.
    pub outcome: AxisOutcome,
    /// Interior-point iterations (0 for the closed form).
    pub iterations: u32,
    /// Bounds active at the optimum.
    pub active_bounds: u32,
    /// Cost of eq. 23 for this axis.
    pub cost: f64,
}

/// A QP as (P, q, A, b): min 1/2 w'Pw + q'w s.t. A w <= b.
pub type QpData = (DMatrix<f64>, Vec<f64>, DMatrix<f64>, Vec<f64>);

/// The QP of one axis in the variables W: V = T (W - t(s0)).
struct Qp {
    solver: DefaultSolver<f64>,
    /// q(W) = gs s0 + gr r.
    gs: DMatrix<f64>,
    gr: DMatrix<f64>,
    q: Vec<f64>,
    /// Hessian in W and the box bound (bounded QPs only), for the active-set check.
    p: DMatrix<f64>,
    /// Active set of the last optimum: -1 at the lower bound, +1 at the upper, 0 free.
    active: Vec<i8>,
}

/// Bound data: c = m V + phim s0, kept as the map back from W = c to V.
struct Bound {
    spec: BoundSpec,
    minv: DMatrix<f64>,
    phim: DMatrix<f64>,
}

/// Condensed MPC of one integrator chain.
pub struct AxisMpc {
    order: usize,
    h: usize,
    q: f64,
    r: f64,
    /// The chain's step s' = a s + b v: each tick's prediction is rolled out with it, not
    /// with the stacked (order h) x h matrices, which a 100-step horizon makes too big to stay
    /// in cache between ticks (BENCHMARKS.md, FMPC step).
    a: DMatrix<f64>,
    b: DVector<f64>,
    /// Hessian of the cost in V (for [`AxisMpc::qp_data`]).
    hess: DMatrix<f64>,
    /// The unconstrained optimum, each tick.
    lq: LqTracker,
    bound: Option<Bound>,
    qp: Option<Qp>,
    always_solve: bool,
}

impl AxisMpc {
    /// Builds the axis for chain `order`, horizon `h`, period `dt`, weights `q` (output error)
    /// and `r` (input). `always_solve` calls Clarabel every tick even without active bounds.
    pub fn new(
        order: usize,
        h: usize,
        dt: f64,
        q: f64,
        r: f64,
        bound: Option<BoundSpec>,
        always_solve: bool,
    ) -> Result<Self, SetupError> {
        let (a, b) = chain_zoh(order, dt);
        let (phi_s, gam_s) = prediction(&a, &b, h);
        let rows: Vec<usize> = (0..h).map(|k| k * order).collect();
        let phi_y = phi_s.select_rows(&rows);
        let gam_y = gam_s.select_rows(&rows);
        let hess = gam_y.transpose() * &gam_y * q + DMatrix::identity(h, h) * r;
        let lq = LqTracker::new(&a, &b, h, q, r).ok_or(SetupError::Singular("LQ input weight"))?;
        let bound = bound
            .map(|spec| bound_matrices(spec, order, h, &phi_s, &gam_s))
            .transpose()?;
        let need_qp = always_solve || bound.is_some();
        let qp = if need_qp {
            Some(build_qp(&hess, &phi_y, &gam_y, q, bound.as_ref())?)
        } else {
            None
        };
        Ok(Self {
            order,
            h,
            q,
            r,
            a,
            b,
            hess,
            lq,
            bound,
            qp,
            always_solve,
        })
    }

    /// Solves for initial state `s0` (length = order) and output reference `refs` (length h);
    /// an error says why Clarabel gave no solution.
    pub fn solve(&mut self, s0: &[f64], refs: &[f64]) -> Result<AxisSolution, SolveError> {
        let (v_unc, states) = self.lq.plan(s0, refs);
        let s0 = DVector::from_column_slice(s0);
        let r = DVector::from_column_slice(refs);
        let bound_ok = self.bound.as_ref().is_none_or(|b| {
            b.quantity(&v_unc, &states)
                .all(|c| c.abs() <= b.spec.max * (1.0 + 1e-9))
        });
        if bound_ok && !self.always_solve {
            return Ok(self.solution(&r, v_unc, states, AxisOutcome::ClosedForm, 0));
        }
        let (v, outcome, iterations) = match self.warm_active_set(&s0, &r) {
            Some(v) => (v, AxisOutcome::ActiveSet, 0),
            None => self.solve_qp(&s0, &r)?,
        };
        let states = self.rollout(&s0, &v);
        Ok(self.solution(&r, v, states, outcome, iterations))
    }

    /// s_1 .. s_h from s0 under v, each padded to 3 entries: phi_s s0 + gam_s v by recursion.
    fn rollout(&self, s0: &DVector<f64>, v: &DVector<f64>) -> Vec<[f64; 3]> {
        let n = self.order;
        let mut s = [0.0; 3];
        s[..n].copy_from_slice(s0.as_slice());
        v.iter()
            .map(|&vk| {
                let mut next = [0.0; 3];
                for (i, x) in next.iter_mut().enumerate().take(n) {
                    *x = (0..n).map(|j| self.a[(i, j)] * s[j]).sum::<f64>() + self.b[i] * vk;
                }
                s = next;
                next
            })
            .collect()
    }

    /// Starts from the last active set shifted by one tick and refines it with a few exact
    /// active-set updates; accepts the result only if every KKT condition holds.
    fn warm_active_set(&mut self, s0: &DVector<f64>, r: &DVector<f64>) -> Option<DVector<f64>> {
        if self.always_solve {
            return None;
        }
        let (qp, b) = (self.qp.as_mut()?, self.bound.as_ref()?);
        let q = &qp.gs * s0 + &qp.gr * r;
        let mut guess = qp.active[1..].to_vec();
        guess.push(*qp.active.last()?);
        let w = kkt_box_check(&qp.p, &q, b.spec.max, &mut guess)?;
        qp.active = guess;
        Some(&b.minv * (w - &b.phim * s0))
    }

    fn solve_qp(
        &mut self,
        s0: &DVector<f64>,
        r: &DVector<f64>,
    ) -> Result<(DVector<f64>, AxisOutcome, u32), SolveError> {
        // Reached only with bounds or `always_solve`, and `new` builds the QP for both.
        let qp = self
            .qp
            .as_mut()
            .expect("an axis with bounds or always_solve has a QP");
        let g = &qp.gs * s0 + &qp.gr * r;
        qp.q.copy_from_slice(g.as_slice());
        qp.solver.update_q(&qp.q)?;
        qp.solver.solve();
        let sol = &qp.solver.solution;
        let reduced = status_ok(sol.status).ok_or(SolveError::Status(sol.status))?;
        let w = DVector::from_column_slice(&sol.x);
        if w.iter().any(|x| !x.is_finite()) {
            return Err(SolveError::NonFinite);
        }
        if let Some(b) = &self.bound {
            qp.active = w.iter().map(|&x| active_sign(x, b.spec.max)).collect();
        }
        let v = match &self.bound {
            Some(b) => &b.minv * (w - &b.phim * s0),
            None => w,
        };
        let outcome = if reduced {
            AxisOutcome::ReducedAccuracy
        } else {
            AxisOutcome::Solved
        };
        Ok((v, outcome, sol.iterations))
    }

    fn solution(
        &self,
        r: &DVector<f64>,
        v: DVector<f64>,
        states: Vec<[f64; 3]>,
        outcome: AxisOutcome,
        iterations: u32,
    ) -> AxisSolution {
        // The output is the chain's first state: y_k = s_{k+1}[0].
        let tracking: f64 = states
            .iter()
            .zip(r.iter())
            .map(|(s, r)| (s[0] - r).powi(2))
            .sum();
        let cost = 0.5 * self.q * tracking + 0.5 * self.r * v.norm_squared();
        let active_bounds = self.bound.as_ref().map_or(0, |b| {
            b.quantity(&v, &states)
                .filter(|c| c.abs() >= b.spec.max * (1.0 - 1e-6))
                .count() as u32
        });
        AxisSolution {
            inputs: v.as_slice().to_vec(),
            states,
            outcome,
            iterations,
            active_bounds,
            cost,
        }
    }

    /// The unconstrained optimum (the LQ solution), for tests and comparisons.
    pub fn unconstrained(&self, s0: &[f64], refs: &[f64]) -> Vec<f64> {
        self.lq.plan(s0, refs).0.as_slice().to_vec()
    }

    /// The QP a generic solver would see, in the bounded variables W:
    /// min 1/2 W' P W + q' W  s.t. A W <= b. For comparisons with other solvers.
    pub fn qp_data(&self, s0: &[f64], refs: &[f64]) -> Option<QpData> {
        let qp = self.qp.as_ref()?;
        let g = &qp.gs * DVector::from_column_slice(s0) + &qp.gr * DVector::from_column_slice(refs);
        let (p, a, b) = qp_matrices(&self.hess, self.bound.as_ref(), self.h);
        Some((p, g.as_slice().to_vec(), a, b))
    }

    /// The bounded quantity c = M V + phim s0 of a plan (None without bounds).
    pub fn bounded_quantity(&self, s0: &[f64], v: &[f64]) -> Option<Vec<f64>> {
        let b = self.bound.as_ref()?;
        let v = DVector::from_column_slice(v);
        let states = self.rollout(&DVector::from_column_slice(s0), &v);
        Some(b.quantity(&v, &states).collect())
    }
}

impl Bound {
    /// c_k = tau v_k + s_{k+1}[state] of a plan with predicted `states` (= M V + phim s0).
    fn quantity<'a>(
        &'a self,
        v: &'a DVector<f64>,
        states: &'a [[f64; 3]],
    ) -> impl Iterator<Item = f64> + 'a {
        v.iter()
            .zip(states)
            .map(|(&vk, s)| self.spec.tau * vk + self.spec.state.map_or(0.0, |j| s[j]))
    }
}

/// Stacked predictions s_1..s_h = phi_s s0 + gam_s V.
fn prediction(a: &DMatrix<f64>, b: &DVector<f64>, h: usize) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = a.nrows();
    let mut phi = DMatrix::zeros(h * n, n);
    let mut gam = DMatrix::zeros(h * n, h);
    let mut ak = a.clone();
    for k in 0..h {
        phi.view_mut((k * n, 0), (n, n)).copy_from(&ak);
        ak = a * ak;
    }
    for k in 0..h {
        // s_{k+1} = sum_{i<=k} A^(k-i) B v_i
        let mut col = b.clone();
        for i in (0..=k).rev() {
            gam.view_mut((k * n, i), (n, 1)).copy_from(&col);
            col = a * col;
        }
    }
    (phi, gam)
}

/// c_k = tau v_k + s_{k+1}[j], k = 0..h-1: c = m V + phim s0. The state at the end of the
/// interval, because feedforward linearization evaluates (z_{k+1}, v_k).
fn bound_matrices(
    spec: BoundSpec,
    n: usize,
    h: usize,
    phi_s: &DMatrix<f64>,
    gam_s: &DMatrix<f64>,
) -> Result<Bound, SetupError> {
    let mut m = DMatrix::identity(h, h) * spec.tau;
    let mut phim = DMatrix::zeros(h, n);
    if let Some(j) = spec.state {
        for k in 0..h {
            let row = k * n + j;
            for c in 0..h {
                m[(k, c)] += gam_s[(row, c)];
            }
            for c in 0..n {
                phim[(k, c)] = phi_s[(row, c)];
            }
        }
    }
    let minv = m.try_inverse().ok_or(SetupError::Singular("bound map"))?;
    Ok(Bound { spec, minv, phim })
}

/// P, A, b of the QP in W (A W <= b; no rows when unbounded).
fn qp_matrices(
    hess: &DMatrix<f64>,
    bound: Option<&Bound>,
    h: usize,
) -> (DMatrix<f64>, DMatrix<f64>, Vec<f64>) {
    match bound {
        Some(b) => {
            let p = b.minv.transpose() * hess * &b.minv;
            let mut a = DMatrix::zeros(2 * h, h);
            for k in 0..h {
                a[(k, k)] = 1.0;
                a[(h + k, k)] = -1.0;
            }
            (p, a, vec![b.spec.max; 2 * h])
        }
        None => (hess.clone(), DMatrix::zeros(0, h), Vec::new()),
    }
}

fn build_qp(
    hess: &DMatrix<f64>,
    phi_y: &DMatrix<f64>,
    gam_y: &DMatrix<f64>,
    q: f64,
    bound: Option<&Bound>,
) -> Result<Qp, SetupError> {
    let h = hess.nrows();
    // Gradient in V: g = gam' q (phi s0 - r).
    let gvs = gam_y.transpose() * phi_y * q;
    let gvr = -(gam_y.transpose() * q);
    let (gs, gr) = match bound {
        // V = minv (W - phim s0): q_W = minv' (g - H minv phim s0).
        Some(b) => (
            b.minv.transpose() * (&gvs - hess * &b.minv * &b.phim),
            b.minv.transpose() * &gvr,
        ),
        None => (gvs, gvr),
    };
    let (p, a, b) = qp_matrices(hess, bound, h);
    let a_csc = dense_csc(&a);
    let cones = if b.is_empty() {
        vec![]
    } else {
        vec![SupportedConeT::NonnegativeConeT(b.len())]
    };
    let q0 = vec![0.0; h];
    let solver = new_solver(&p, &q0, &a_csc, &b, &cones)?;
    Ok(Qp {
        solver,
        gs,
        gr,
        q: q0,
        p,
        active: vec![0; h],
    })
}

/// Which bound an interior-point solution sits on. The tolerance only shapes the guess for the
/// next tick; a wrong guess fails the exact KKT check and Clarabel runs.
fn active_sign(w: f64, max: f64) -> i8 {
    if w >= max * (1.0 - 1e-5) {
        1
    } else if w <= -max * (1.0 - 1e-5) {
        -1
    } else {
        0
    }
}

/// Solves min 1/2 w'Pw + q'w with w_i = sign_i * max on a guessed active set, then runs a
/// few primal-dual active-set updates (free components outside the box join the active set at
/// the bound they cross; active ones whose gradient points inwards leave it) until the KKT
/// conditions of the box QP |w| <= max hold. Returns w only when they hold: then it is the
/// exact optimum. Otherwise `None`, and the caller asks Clarabel.
fn kkt_box_check(
    p: &DMatrix<f64>,
    q: &DVector<f64>,
    max: f64,
    guess: &mut [i8],
) -> Option<DVector<f64>> {
    const UPDATES: usize = 6;
    for _ in 0..=UPDATES {
        let w = equality_solution(p, q, max, guess)?;
        let grad = p * &w + q;
        let tol = 1e-9 * (1.0 + max);
        let scale = 1e-9 * (1.0 + q.amax());
        let mut changed = false;
        for i in 0..guess.len() {
            let next = match guess[i] {
                0 if w[i] > max + tol => 1,
                0 if w[i] < -max - tol => -1,
                1 if grad[i] > scale => 0,
                -1 if grad[i] < -scale => 0,
                g => g,
            };
            changed |= next != guess[i];
            guess[i] = next;
        }
        if !changed {
            return Some(w);
        }
    }
    None
}

/// The minimizer with the active components fixed at their bounds.
fn equality_solution(
    p: &DMatrix<f64>,
    q: &DVector<f64>,
    max: f64,
    guess: &[i8],
) -> Option<DVector<f64>> {
    let free: Vec<usize> = (0..guess.len()).filter(|&i| guess[i] == 0).collect();
    let mut w = DVector::from_iterator(guess.len(), guess.iter().map(|&g| f64::from(g) * max));
    if !free.is_empty() {
        let pff = p.select_rows(&free).select_columns(&free);
        let rhs = -(q + p * &w).select_rows(&free);
        let wf = pff.cholesky()?.solve(&rhs);
        for (k, &i) in free.iter().enumerate() {
            w[i] = wf[k];
        }
    }
    Some(w)
}

/// Sparse copy of a dense matrix keeping only nonzeros (the bound matrix is +-I).
fn dense_csc(a: &DMatrix<f64>) -> CscMatrix<f64> {
    let (m, n) = a.shape();
    let (mut colptr, mut rowval, mut nzval) = (vec![0], Vec::new(), Vec::new());
    for j in 0..n {
        for i in 0..m {
            if a[(i, j)] != 0.0 {
                rowval.push(i);
                nzval.push(a[(i, j)]);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(m, n, colptr, rowval, nzval)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The per-tick unconstrained optimum, rollout and bound quantity are the condensed
    /// optimum, the stacked prediction phi_s s0 + gam_s V and the M V + phim s0 the QP is
    /// built from, at the paper's horizon and at 100 x 0.01 s.
    #[test]
    fn the_per_tick_recursions_are_the_condensed_problem() {
        for (h, dt) in [(20, 0.1), (100, 0.01)] {
            for order in 1..=3 {
                let spec = BoundSpec {
                    tau: 0.3,
                    state: (order > 1).then_some(order - 1),
                    max: 1.0,
                };
                let axis = AxisMpc::new(order, h, dt, 10.0, 0.1, Some(spec), false).unwrap();
                let s0 = DVector::from_fn(order, |i, _| 0.7 - 0.4 * i as f64);
                let v = DVector::from_fn(h, |k, _| (0.37 * k as f64).sin() * 3.0);
                let (phi_s, gam_s) = prediction(&axis.a, &axis.b, h);
                let stacked = &phi_s * &s0 + &gam_s * &v;
                let rolled = axis.rollout(&s0, &v);
                for k in 0..h {
                    for i in 0..order {
                        let (x, y) = (rolled[k][i], stacked[k * order + i]);
                        assert!((x - y).abs() <= 1e-12 * (1.0 + y.abs()), "{x} vs {y}");
                    }
                }
                // The unconstrained optimum is the condensed one: -H^-1 gam_y' q (phi_y s0 - r).
                let rows: Vec<usize> = (0..h).map(|k| k * order).collect();
                let (phi_y, gam_y) = (phi_s.select_rows(&rows), gam_s.select_rows(&rows));
                let refs = DVector::from_fn(h, |k, _| (0.21 * k as f64).cos() * 2.0);
                let grad = gam_y.transpose() * (&phi_y * &s0 - &refs) * 10.0;
                let condensed = -axis.hess.clone().cholesky().unwrap().solve(&grad);
                let (riccati, _) = axis.lq.plan(s0.as_slice(), refs.as_slice());
                let scale = condensed.amax();
                for (x, y) in riccati.iter().zip(condensed.iter()) {
                    assert!(
                        (x - y).abs() <= 1e-8 * scale,
                        "h {h} order {order}: {x} vs {y}"
                    );
                }
                let b = bound_matrices(spec, order, h, &phi_s, &gam_s).unwrap();
                let m = b.minv.clone().try_inverse().unwrap();
                let want = &m * &v + &b.phim * &s0;
                for (x, y) in b.quantity(&v, &rolled).zip(want.iter()) {
                    assert!((x - y).abs() <= 1e-9 * (1.0 + y.abs()), "{x} vs {y}");
                }
            }
        }
    }
}
