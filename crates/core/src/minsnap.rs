//! Minimum-snap polynomials (paper Section 5.1, eqs. 29-31), one axis at a time.
//!
//! An axis crosses `M` segments. Segment `j` lasts `T_j` and is a 9th-degree polynomial in
//! normalized time `tau = t / T_j` in `[0, 1]` (eq. 29):
//!
//! ```text
//! x_j(t) = sum_{i=0}^{9} p_{j,i} tau^i
//! d^k x_j / dt^k = T_j^-k sum_{i>=k} i!/(i-k)! p_{j,i} tau^(i-k)
//! ```
//!
//! The cost (eq. 30) is the integral of the squared snap over all segments. With
//! `c_i = i!/(i-4)!` and `dt = T_j dtau`,
//!
//! ```text
//! int_0^T_j (d^4 x_j / dt^4)^2 dt = p_j^T Q_j p_j,
//! Q_j[i][l] = T_j^-7 c_i c_l / (i + l - 7)  for i, l >= 4, else 0
//! ```
//!
//! The equality constraints (eq. 31) are: each segment starts and ends at its waypoints,
//! derivatives 1..=4 are continuous at every interior waypoint, and derivatives 1..=4 are zero
//! at the first and last waypoint (rest to rest). The solution is unique: the constraints fix
//! the coefficients p_0..p_3 that the cost does not see.
//!
//! # Solving
//!
//! The QP `min 1/2 y^T P y  s.t.  A y = b` (zero cone) is solved with Clarabel after two exact
//! changes of variables. On the monomial coefficients the KKT system is too ill-conditioned
//! (`Q_j` is Hilbert-like, and the blocks scale as `T_j^-7`) for Clarabel's regularized
//! factorization: it stalls at a dual residual of about 1e-5 with status `AlmostSolved`.
//!
//! 1. The variables become the real-time endpoint derivatives of each segment,
//!    `g_j = [x, dx, .., d4x](start), [x, dx, .., d4x](end)`, with `p_j = B_j g_j`,
//!    `B_j = D^-1 diag(T_j^k)` and `D` the map from coefficients to `tau`-derivatives at both
//!    ends ([`endpoint_matrix`]). Every constraint row then has one or two entries equal to
//!    +-1 and the cost blocks are `B_j^T Q_j B_j`.
//! 2. Jacobi scaling `g = S y` gives `P` a unit diagonal (the spread of `T_j^-7` across
//!    segments exceeds what Clarabel's bounded equilibration can absorb).
//!
//! The segment times are first divided by their geometric mean, which leaves the normalized
//! coefficients unchanged (a common time scale only scales the cost). `P` (block diagonal)
//! and `A` (block bidiagonal, 6M + 4 rows of at most two entries) are sparse, depend only on
//! the segment times and are shared by all axes. The tests check the result against a dense
//! KKT solve on the monomial coefficients.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus,
    SupportedConeT::ZeroConeT,
};
use nalgebra::{SMatrix, SVector};

/// Polynomial degree of every segment.
pub const DEGREE: usize = 9;
/// Coefficients per segment.
pub const N_COEFS: usize = DEGREE + 1;
/// Highest derivative kept continuous (and zero at both ends): the snap.
pub const CONT_ORDER: usize = 4;
/// Clarabel's feasibility and duality-gap tolerances (its defaults are 1e-8).
pub const SOLVER_TOL: f64 = 1e-12;
/// Largest accepted constraint residual after a solve, relative to `1 + max |waypoint|`.
pub const RESIDUAL_TOL: f64 = 1e-9;

/// Coefficients `p_{j,0..=9}` of one segment, in normalized time.
pub type Coefs = [f64; N_COEFS];
/// A 10 x 10 matrix.
pub type Mat10 = SMatrix<f64, N_COEFS, N_COEFS>;

/// Why a minimum-snap problem could not be solved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MinSnapError {
    /// Inconsistent or non-finite input.
    #[error("bad input: {0}")]
    BadInput(String),
    /// The solver failed or returned an inaccurate solution.
    #[error("{0}")]
    Solver(String),
}

/// `i! / (i - k)!` (zero when `k > i`).
pub fn falling_factorial(i: usize, k: usize) -> f64 {
    if k > i {
        return 0.0;
    }
    ((i - k + 1)..=i).map(|f| f as f64).product()
}

/// `Q_j` of eq. 30 for a segment of duration `t`: `p^T Q p` is the segment's snap cost.
pub fn snap_cost_matrix(t: f64) -> Mat10 {
    Mat10::from_fn(|i, l| {
        if i < CONT_ORDER || l < CONT_ORDER {
            return 0.0;
        }
        let c = falling_factorial(i, CONT_ORDER) * falling_factorial(l, CONT_ORDER);
        t.powi(-7) * c / (i + l + 1 - 2 * CONT_ORDER) as f64
    })
}

/// Row `r` with `r . p = d^k x / dtau^k` at `tau`.
pub fn tau_derivative_row(k: usize, tau: f64) -> Coefs {
    let mut r = [0.0; N_COEFS];
    for (i, e) in r.iter_mut().enumerate().skip(k) {
        *e = falling_factorial(i, k) * tau.powi((i - k) as i32);
    }
    r
}

/// `D`: row `5 e + k` maps the coefficients to `d^k x / dtau^k` at `tau = e` (e = 0 start,
/// 1 end; k = 0..=4).
pub fn endpoint_matrix() -> Mat10 {
    let per_end = CONT_ORDER + 1;
    Mat10::from_fn(|r, i| tau_derivative_row(r % per_end, (r / per_end) as f64)[i])
}

/// `B_j = D^-1 diag(T^k)`: monomial coefficients from real-time endpoint derivatives.
fn segment_basis(d_inv: &Mat10, t: f64) -> Mat10 {
    let per_end = CONT_ORDER + 1;
    let scale = SVector::<f64, N_COEFS>::from_fn(|r, _| t.powi((r % per_end) as i32));
    d_inv * Mat10::from_diagonal(&scale)
}

/// Index of derivative `k` at end `e` of segment `j` among the QP variables.
fn var(j: usize, e: usize, k: usize) -> usize {
    j * N_COEFS + e * (CONT_ORDER + 1) + k
}

/// Sparse matrix under construction, as triplets.
#[derive(Default)]
struct Triplets {
    rows: Vec<usize>,
    cols: Vec<usize>,
    vals: Vec<f64>,
    nrows: usize,
}

impl Triplets {
    /// Appends one row with the given (column, value) entries.
    fn push_row(&mut self, entries: &[(usize, f64)]) {
        for &(col, v) in entries {
            self.rows.push(self.nrows);
            self.cols.push(col);
            self.vals.push(v);
        }
        self.nrows += 1;
    }

    fn into_csc(self, nrows: usize, ncols: usize) -> CscMatrix<f64> {
        CscMatrix::new_from_triplets(nrows, ncols, self.rows, self.cols, self.vals)
    }
}

/// Upper triangle of the block-diagonal cost (eq. 30) in endpoint variables,
/// blocks `B_j^T Q_j B_j`.
fn cost_matrix(durations: &[f64], bases: &[Mat10]) -> CscMatrix<f64> {
    let mut p = Triplets::default();
    for (j, (&t, b)) in durations.iter().zip(bases).enumerate() {
        let block = b.transpose() * snap_cost_matrix(t) * b;
        for l in 0..N_COEFS {
            for i in 0..=l {
                p.rows.push(j * N_COEFS + i);
                p.cols.push(j * N_COEFS + l);
                p.vals.push(block[(i, l)]);
            }
        }
    }
    let n = durations.len() * N_COEFS;
    p.into_csc(n, n)
}

/// Jacobi scaling: substitutes `g = S y` with `S = diag(P_ii^-1/2)` (1 where `P_ii = 0`), so
/// that `S P S` has a unit diagonal; returns `S`. Clarabel's own equilibration is bounded to
/// `[1e-4, 1e4]`, too narrow for the spread of `T_j^-7`.
fn jacobi_scale(p: &mut CscMatrix<f64>, a: &mut CscMatrix<f64>) -> Vec<f64> {
    let mut s = vec![1.0; p.n];
    for (c, sc) in s.iter_mut().enumerate() {
        let diag = (p.colptr[c]..p.colptr[c + 1]).find(|&idx| p.rowval[idx] == c);
        if let Some(d) = diag.map(|idx| p.nzval[idx]).filter(|d| *d > 0.0) {
            *sc = 1.0 / d.sqrt();
        }
    }
    for c in 0..p.n {
        for idx in p.colptr[c]..p.colptr[c + 1] {
            p.nzval[idx] *= s[p.rowval[idx]] * s[c];
        }
        for idx in a.colptr[c]..a.colptr[c + 1] {
            a.nzval[idx] *= s[c];
        }
    }
    s
}

/// Constraint matrix `A` of eq. 31 in endpoint variables for `m` segments (rows ordered as in
/// [`constraint_rhs`]): each segment's start and end position; derivatives 1..=4 at the
/// start and at the end; continuity of derivatives 1..=4 at each interior waypoint.
fn constraint_matrix(m: usize) -> CscMatrix<f64> {
    let mut a = Triplets::default();
    for j in 0..m {
        a.push_row(&[(var(j, 0, 0), 1.0)]);
        a.push_row(&[(var(j, 1, 0), 1.0)]);
    }
    for k in 1..=CONT_ORDER {
        a.push_row(&[(var(0, 0, k), 1.0)]);
        a.push_row(&[(var(m - 1, 1, k), 1.0)]);
    }
    for j in 0..m.saturating_sub(1) {
        for k in 1..=CONT_ORDER {
            a.push_row(&[(var(j, 1, k), 1.0), (var(j + 1, 0, k), -1.0)]);
        }
    }
    let rows = a.nrows;
    a.into_csc(rows, m * N_COEFS)
}

/// Right-hand side `b` of eq. 31 for waypoint values `values` (one more than segments): the
/// positions, then zeros.
pub fn constraint_rhs(values: &[f64]) -> Vec<f64> {
    let m = values.len().saturating_sub(1);
    let mut b = vec![0.0; 6 * m + 4];
    for j in 0..m {
        b[2 * j] = values[j];
        b[2 * j + 1] = values[j + 1];
    }
    b
}

/// Solver settings: quiet, tolerances [`SOLVER_TOL`], presolve off (required to update `b`).
fn settings() -> Result<DefaultSettings<f64>, MinSnapError> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(SOLVER_TOL)
        .tol_gap_rel(SOLVER_TOL)
        .tol_feas(SOLVER_TOL)
        .max_iter(100)
        .presolve_enable(false)
        .build()
        .map_err(|e| MinSnapError::Solver(format!("settings: {e}")))
}

fn check_input(axes: &[Vec<f64>], durations: &[f64]) -> Result<(), MinSnapError> {
    if durations.is_empty() {
        return Err(MinSnapError::BadInput("no segments".into()));
    }
    if let Some(t) = durations.iter().find(|t| !(t.is_finite() && **t > 0.0)) {
        return Err(MinSnapError::BadInput(format!(
            "segment time {t} is not positive and finite"
        )));
    }
    for values in axes {
        if values.len() != durations.len() + 1 {
            let why = format!(
                "{} waypoint values for {} segments",
                values.len(),
                durations.len()
            );
            return Err(MinSnapError::BadInput(why));
        }
        if let Some(v) = values.iter().find(|v| !v.is_finite()) {
            return Err(MinSnapError::BadInput(format!(
                "waypoint value {v} is not finite"
            )));
        }
    }
    Ok(())
}

/// Largest `|A x - b|`.
fn residual(a: &CscMatrix<f64>, x: &[f64], b: &[f64]) -> f64 {
    let mut r: Vec<f64> = b.iter().map(|v| -v).collect();
    for (col, xc) in x.iter().enumerate() {
        for idx in a.colptr[col]..a.colptr[col + 1] {
            r[a.rowval[idx]] += a.nzval[idx] * xc;
        }
    }
    r.iter().fold(0.0, |m, v| m.max(v.abs()))
}

/// One Clarabel instance for the given `P` and `A`, re-solved for each axis's `b`: only `b`
/// changes between axes, so setup, equilibration and the symbolic factorization are shared.
struct AxisSolver {
    solver: DefaultSolver<f64>,
    a: CscMatrix<f64>,
}

impl AxisSolver {
    fn new(p: &CscMatrix<f64>, a: CscMatrix<f64>) -> Result<Self, MinSnapError> {
        let (q, b) = (vec![0.0; a.n], vec![0.0; a.m]);
        let solver = DefaultSolver::new(p, &q, &a, &b, &[ZeroConeT(a.m)], settings()?)
            .map_err(|e| MinSnapError::Solver(format!("setup: {e}")))?;
        Ok(Self { solver, a })
    }

    /// Solves for right-hand side `b`; checks the status and the constraint residual.
    fn solve(&mut self, b: Vec<f64>) -> Result<Vec<f64>, MinSnapError> {
        self.solver
            .update_b(&b)
            .map_err(|e| MinSnapError::Solver(format!("update: {e}")))?;
        self.solver.solve();
        let status = self.solver.solution.status;
        if status != SolverStatus::Solved {
            return Err(MinSnapError::Solver(format!("solver status {status:?}")));
        }
        let x = self.solver.solution.x.clone();
        let scale = 1.0 + b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let r = residual(&self.a, &x, &b);
        if r.is_nan() || r > RESIDUAL_TOL * scale {
            return Err(MinSnapError::Solver(format!(
                "constraint residual {r:.3e} too large"
            )));
        }
        Ok(x)
    }
}

/// Solves several axes over the same segment times: `axes[a]` holds axis `a`'s waypoint values
/// (one more than `durations`). Returns per axis the coefficients of every segment.
pub fn solve_axes(axes: &[Vec<f64>], durations: &[f64]) -> Result<Vec<Vec<Coefs>>, MinSnapError> {
    check_input(axes, durations)?;
    let d_inv = endpoint_matrix()
        .try_inverse()
        .ok_or_else(|| MinSnapError::Solver("endpoint matrix is singular".into()))?;
    let mean_log = durations.iter().map(|t| t.ln()).sum::<f64>() / durations.len() as f64;
    let unit: Vec<f64> = durations.iter().map(|t| t / mean_log.exp()).collect();
    let bases: Vec<Mat10> = unit.iter().map(|&t| segment_basis(&d_inv, t)).collect();
    let mut p = cost_matrix(&unit, &bases);
    let mut a = constraint_matrix(unit.len());
    let scale = jacobi_scale(&mut p, &mut a);
    let mut solver = AxisSolver::new(&p, a)?;
    axes.iter()
        .map(|values| {
            let y = solver.solve(constraint_rhs(values))?;
            let g: Vec<f64> = y.iter().zip(&scale).map(|(y, s)| y * s).collect();
            Ok(g.chunks_exact(N_COEFS)
                .zip(&bases)
                .map(|(gj, b)| to_monomial(b, gj))
                .collect())
        })
        .collect()
}

/// Monomial coefficients `p = B g` from one segment's endpoint derivatives.
fn to_monomial(basis: &Mat10, g: &[f64]) -> Coefs {
    (basis * SVector::<f64, N_COEFS>::from_column_slice(g)).into()
}

/// Solves one axis: waypoint values (one more than `durations`) to segment coefficients.
pub fn solve(values: &[f64], durations: &[f64]) -> Result<Vec<Coefs>, MinSnapError> {
    let mut axes = solve_axes(&[values.to_vec()], durations)?;
    axes.pop()
        .ok_or_else(|| MinSnapError::Solver("no solution".into()))
}

/// One segment of one axis, ready for cheap evaluation: for each derivative order `k` in
/// 0..=4, the coefficients of `d^k x / dt^k` in powers of `tau`, already scaled by `T^-k`.
#[derive(Debug, Clone, PartialEq)]
pub struct PolySegment {
    duration: f64,
    derivs: [Coefs; CONT_ORDER + 1],
}

impl PolySegment {
    /// From normalized-time coefficients (eq. 29) and the segment duration.
    pub fn new(coefs: &Coefs, duration: f64) -> Self {
        let mut derivs = [[0.0; N_COEFS]; CONT_ORDER + 1];
        for (k, d) in derivs.iter_mut().enumerate() {
            let scale = duration.powi(-(k as i32));
            for i in k..N_COEFS {
                d[i - k] = coefs[i] * falling_factorial(i, k) * scale;
            }
        }
        Self { duration, derivs }
    }

    /// Duration, s.
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// The `order`-th time derivative (0..=4; higher orders give 0) at normalized time `tau`,
    /// by Horner's rule.
    pub fn eval(&self, order: usize, tau: f64) -> f64 {
        match self.derivs.get(order) {
            Some(c) => c[..N_COEFS - order]
                .iter()
                .rev()
                .fold(0.0, |acc, ci| acc * tau + ci),
            None => 0.0,
        }
    }

    /// The same path flown `s` times slower: duration `s T`, derivative `k` scaled by `s^-k`.
    pub fn time_scaled(&self, s: f64) -> Self {
        let mut out = self.clone();
        out.duration *= s;
        for (k, d) in out.derivs.iter_mut().enumerate() {
            let f = s.powi(-(k as i32));
            d.iter_mut().for_each(|c| *c *= f);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    /// Moderate cases (segment-time ratios up to 6) and an extreme one (ratio 13, last).
    const CASES: [(&[f64], &[f64]); 5] = [
        (&[0.0, 1.0, -0.5, 2.0], &[1.0, 2.0, 1.5]),
        (&[1.5, 1.5, 2.5, 1.0, 1.5], &[0.5, 3.0, 1.0, 2.0]),
        (&[0.0, 3.0, 3.0, 0.0, 0.0, 1.0], &[2.0, 2.0, 2.0, 2.0, 4.0]),
        (&[10.0, -20.0, 5.0], &[20.0, 35.0]),
        (&[0.0, 2.0, -1.0, 0.5, 3.0], &[0.3, 4.0, 1.0, 2.5]),
    ];

    fn dense(a: &CscMatrix<f64>, symmetric: bool) -> DMatrix<f64> {
        let mut d = DMatrix::zeros(a.m, a.n);
        for c in 0..a.n {
            for idx in a.colptr[c]..a.colptr[c + 1] {
                let r = a.rowval[idx];
                d[(r, c)] += a.nzval[idx];
                if symmetric && r != c {
                    d[(c, r)] += a.nzval[idx];
                }
            }
        }
        d
    }

    /// Solves [H A^T; A 0] [x; l] = [0; b] by LU; returns x.
    fn kkt_solve(h: &DMatrix<f64>, a: &DMatrix<f64>, b: Vec<f64>) -> Vec<f64> {
        let (n, m) = (a.ncols(), a.nrows());
        let mut kkt = DMatrix::zeros(n + m, n + m);
        kkt.view_mut((0, 0), (n, n)).copy_from(h);
        kkt.view_mut((n, 0), (m, n)).copy_from(a);
        kkt.view_mut((0, n), (n, m)).copy_from(&a.transpose());
        let mut rhs = DVector::zeros(n + m);
        rhs.rows_mut(n, m).copy_from(&DVector::from_vec(b));
        let sol = kkt.lu().solve(&rhs).expect("KKT matrix is nonsingular");
        sol.rows(0, n).iter().copied().collect()
    }

    /// Dense LU on exactly the problem given to Clarabel (endpoint variables, Jacobi scaled).
    fn solve_dense_endpoint(values: &[f64], durations: &[f64]) -> Vec<Coefs> {
        let d_inv = endpoint_matrix().try_inverse().unwrap();
        let bases: Vec<Mat10> = durations
            .iter()
            .map(|&t| segment_basis(&d_inv, t))
            .collect();
        let mut p = cost_matrix(durations, &bases);
        let mut a = constraint_matrix(durations.len());
        let s = jacobi_scale(&mut p, &mut a);
        let y = kkt_solve(&dense(&p, true), &dense(&a, false), constraint_rhs(values));
        let g: Vec<f64> = y.iter().zip(&s).map(|(y, s)| y * s).collect();
        g.chunks_exact(N_COEFS)
            .zip(&bases)
            .map(|(gj, b)| to_monomial(b, gj))
            .collect()
    }

    /// Naive reference on the monomial coefficients: eq. 30 and 31 written directly.
    fn solve_dense_monomial(values: &[f64], durations: &[f64]) -> Vec<Coefs> {
        let n = durations.len() * N_COEFS;
        let mut h = DMatrix::zeros(n, n);
        for (j, &t) in durations.iter().enumerate() {
            h.view_mut((j * N_COEFS, j * N_COEFS), (N_COEFS, N_COEFS))
                .copy_from(&snap_cost_matrix(t));
        }
        let x = kkt_solve(&h, &monomial_constraints(durations), constraint_rhs(values));
        x.chunks_exact(N_COEFS)
            .map(|c| c.try_into().unwrap())
            .collect()
    }

    /// Eq. 31 on the monomial coefficients in real-time derivatives, rows in the order of
    /// [`constraint_rhs`].
    fn monomial_constraints(durations: &[f64]) -> DMatrix<f64> {
        let m = durations.len();
        let row = |parts: &[(usize, usize, f64, f64)]| {
            let mut r = vec![0.0; m * N_COEFS];
            for &(j, k, tau, sign) in parts {
                let d = tau_derivative_row(k, tau);
                for i in 0..N_COEFS {
                    r[j * N_COEFS + i] += sign * d[i] / durations[j].powi(k as i32);
                }
            }
            r
        };
        let mut rows = Vec::new();
        for j in 0..m {
            rows.push(row(&[(j, 0, 0.0, 1.0)]));
            rows.push(row(&[(j, 0, 1.0, 1.0)]));
        }
        for k in 1..=CONT_ORDER {
            rows.push(row(&[(0, k, 0.0, 1.0)]));
            rows.push(row(&[(m - 1, k, 1.0, 1.0)]));
        }
        for j in 0..m - 1 {
            for k in 1..=CONT_ORDER {
                rows.push(row(&[(j, k, 1.0, 1.0), (j + 1, k, 0.0, -1.0)]));
            }
        }
        DMatrix::from_fn(rows.len(), m * N_COEFS, |r, c| rows[r][c])
    }

    /// Largest relative difference of derivatives 0..=4 at 11 points per segment.
    fn max_difference(a: &[Coefs], b: &[Coefs], durations: &[f64]) -> f64 {
        let mut worst = 0.0f64;
        for (j, &t) in durations.iter().enumerate() {
            let (sa, sb) = (PolySegment::new(&a[j], t), PolySegment::new(&b[j], t));
            for k in 0..=CONT_ORDER {
                for step in 0..=10 {
                    let (x, y) = (
                        sa.eval(k, step as f64 / 10.0),
                        sb.eval(k, step as f64 / 10.0),
                    );
                    worst = worst.max((x - y).abs() / (1.0 + y.abs()));
                }
            }
        }
        worst
    }

    fn snap_cost(c: &[Coefs], durations: &[f64]) -> f64 {
        let quad = |c: &Coefs, t: f64| {
            let v = SVector::<f64, N_COEFS>::from(*c);
            (v.transpose() * snap_cost_matrix(t) * v)[(0, 0)]
        };
        c.iter().zip(durations).map(|(c, &t)| quad(c, t)).sum()
    }

    fn segments(c: &[Coefs], durations: &[f64]) -> Vec<PolySegment> {
        c.iter()
            .zip(durations)
            .map(|(c, &t)| PolySegment::new(c, t))
            .collect()
    }

    /// Continuity of derivatives 1..=4 at every junction, relative to the derivative's size.
    fn assert_continuous(segs: &[PolySegment], tol: f64) {
        for k in 1..=CONT_ORDER {
            let size = segs
                .iter()
                .map(|s| s.eval(k, 0.5).abs())
                .fold(1.0, f64::max);
            for (j, w) in segs.windows(2).enumerate() {
                let (l, r) = (w[0].eval(k, 1.0), w[1].eval(k, 0.0));
                assert!((l - r).abs() < tol * size, "junction {j}, d{k}: {l} vs {r}");
            }
        }
    }

    #[test]
    fn falling_factorials() {
        assert_eq!(falling_factorial(9, 4), 3024.0);
        assert_eq!(falling_factorial(4, 4), 24.0);
        assert_eq!(falling_factorial(3, 4), 0.0);
        assert_eq!(falling_factorial(5, 0), 1.0);
    }

    /// p^T Q p against Simpson quadrature of the squared snap in real time.
    #[test]
    fn cost_matrix_is_integral_of_squared_snap() {
        let c: Coefs = [0.3, -1.0, 2.0, 0.5, -0.7, 1.1, -0.4, 0.9, -1.3, 0.6];
        for t in [0.4, 1.0, 2.7] {
            let quad = snap_cost(&[c], &[t]);
            let seg = PolySegment::new(&c, t);
            let n = 2000;
            let h = 1.0 / n as f64;
            let weight = |s: usize| match s {
                0 => 1.0,
                s if s == n => 1.0,
                s if s % 2 == 1 => 4.0,
                _ => 2.0,
            };
            let sum: f64 = (0..=n)
                .map(|s| weight(s) * seg.eval(4, s as f64 * h).powi(2))
                .sum();
            let simpson = sum * h / 3.0 * t;
            assert!(
                (quad - simpson).abs() < 1e-9 * simpson,
                "T = {t}: {quad} vs {simpson}"
            );
        }
    }

    /// Rest-to-rest single segment from 0 to 1: the unique answer is the order-4 smoothstep
    /// 126 t^5 - 420 t^6 + 540 t^7 - 315 t^8 + 70 t^9.
    #[test]
    fn single_segment_is_smoothstep() {
        let c = solve(&[0.0, 1.0], &[2.0]).unwrap();
        let expect = [0.0, 0.0, 0.0, 0.0, 0.0, 126.0, -420.0, 540.0, -315.0, 70.0];
        for (got, want) in c[0].iter().zip(expect) {
            assert!((got - want).abs() < 1e-9 * 540.0, "{:?}", c[0]);
        }
    }

    /// Clarabel against a dense LU of the same KKT system: the solver is accurate.
    #[test]
    fn clarabel_agrees_with_dense_kkt() {
        for (i, (values, durations)) in CASES.iter().enumerate() {
            let mean = durations.iter().map(|t| t.ln()).sum::<f64>() / durations.len() as f64;
            let unit: Vec<f64> = durations.iter().map(|t| t / mean.exp()).collect();
            let reference = solve_dense_endpoint(values, &unit);
            let diff = max_difference(&solve(values, durations).unwrap(), &reference, &unit);
            assert!(diff < 1e-8, "case {i}: {diff:.2e}");
        }
    }

    /// Against the naive dense monomial KKT: the formulation is eq. 29-31. The monomial KKT
    /// is itself ill-conditioned (errors of a few 1e-6 for the extreme case), so the extreme
    /// case is compared by cost: Clarabel's must not be higher.
    #[test]
    fn matches_the_naive_monomial_kkt() {
        for (i, (values, durations)) in CASES.iter().enumerate() {
            let (ours, naive) = (
                solve(values, durations).unwrap(),
                solve_dense_monomial(values, durations),
            );
            let (c_ours, c_naive) = (snap_cost(&ours, durations), snap_cost(&naive, durations));
            assert!(
                c_ours <= c_naive * (1.0 + 1e-10),
                "case {i}: cost {c_ours} vs {c_naive}"
            );
            if i + 1 < CASES.len() {
                let diff = max_difference(&ours, &naive, durations);
                assert!(diff < 1e-6, "case {i}: {diff:.2e}");
            }
        }
    }

    #[test]
    fn constraints_hold_and_derivatives_are_continuous() {
        for (values, durations) in CASES {
            let c = solve(values, durations).unwrap();
            let segs = segments(&c, durations);
            for (j, s) in segs.iter().enumerate() {
                assert!((c[j][0] - values[j]).abs() < 1e-9 * (1.0 + values[j].abs()));
                assert!(
                    (s.eval(0, 1.0) - values[j + 1]).abs() < 1e-9 * (1.0 + values[j + 1].abs())
                );
            }
            let last = segs.len() - 1;
            for k in 1..=CONT_ORDER {
                assert!(segs[0].eval(k, 0.0).abs() < 1e-9, "start d{k}");
                assert!(segs[last].eval(k, 1.0).abs() < 1e-9, "end d{k}");
            }
            assert_continuous(&segs, 1e-9);
        }
    }

    /// Slowing down by s leaves the normalized solution unchanged.
    #[test]
    fn time_scaling_matches_a_fresh_solve() {
        let (values, durations) = CASES[1];
        let base = solve(values, durations).unwrap();
        let slow: Vec<f64> = durations.iter().map(|t| 1.7 * t).collect();
        let fresh = solve(values, &slow).unwrap();
        for j in 0..durations.len() {
            let scaled = PolySegment::new(&base[j], durations[j]).time_scaled(1.7);
            let direct = PolySegment::new(&fresh[j], slow[j]);
            assert_eq!(scaled.duration(), direct.duration());
            for k in 0..=CONT_ORDER {
                let (a, b) = (scaled.eval(k, 0.37), direct.eval(k, 0.37));
                assert!(
                    (a - b).abs() < 1e-8 * (1.0 + b.abs()),
                    "seg {j} d{k}: {a} vs {b}"
                );
            }
        }
    }

    #[test]
    fn bad_input_is_an_error_not_a_panic() {
        let bad = |values: &[f64], durations: &[f64]| {
            matches!(solve(values, durations), Err(MinSnapError::BadInput(_)))
        };
        assert!(bad(&[0.0], &[]));
        assert!(bad(&[0.0, 1.0], &[0.0]));
        assert!(bad(&[0.0, 1.0], &[f64::NAN]));
        assert!(bad(&[0.0, f64::INFINITY], &[1.0]));
        assert!(bad(&[0.0, 1.0, 2.0], &[1.0]));
    }

    /// 160 segments (20 loops x 8): solves, and stays continuous.
    #[test]
    fn long_problem_solves() {
        let m = 160;
        let values: Vec<f64> = (0..=m).map(|i| (i as f64 * 0.7).sin() * 2.0).collect();
        let durations: Vec<f64> = (0..m).map(|i| 1.5 + 0.5 * (i as f64 * 1.3).cos()).collect();
        let c = solve(&values, &durations).unwrap();
        assert_eq!(c.len(), m);
        assert_continuous(&segments(&c, &durations), 1e-9);
    }
}
