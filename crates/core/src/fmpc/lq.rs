//! The unconstrained optimum of one axis by a Riccati recursion: the minimizer the condensed
//! gain (V = Ks s0 + Kr r, with an h x h Kr) gives, in O(h) per tick and without an h x h
//! matrix to bring through the cache every tick.

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

/// Finite-horizon LQ tracking of one integrator chain (order n <= 3, padded with zeros to 3):
/// min 1/2 q sum_k (s_{k+1}[0] - r_k)^2 + 1/2 r sum_k v_k^2 with s_{k+1} = a s_k + b v_k.
/// Dynamic programming gives v_k = -K_k s_k - f_k' p_{k+1}: the gains K_k, f_k and the
/// closed-loop maps are fixed; only the affine term p_k, carried back from the references,
/// is computed per tick.
pub(crate) struct LqTracker {
    q: f64,
    a: Matrix3<f64>,
    b: Vector3<f64>,
    /// Per step k = 0..h-1: K_k (v_k = -K_k . s_k - ...), f_k = b / g_k, and (a - b K_k)'.
    steps: Vec<Step>,
}

struct Step {
    gain: Vector3<f64>,
    feedforward: Vector3<f64>,
    back: Matrix3<f64>,
}

impl LqTracker {
    /// The recursion for chain step (`a`, `b`) over `h` steps; None if a step's input weight
    /// r + b' P b is not positive (it is for every r > 0).
    pub(crate) fn new(
        a: &DMatrix<f64>,
        b: &DVector<f64>,
        h: usize,
        q: f64,
        r: f64,
    ) -> Option<Self> {
        let n = a.nrows();
        let a3 = Matrix3::from_fn(|i, j| if i < n && j < n { a[(i, j)] } else { 0.0 });
        let b3 = Vector3::from_fn(|i, _| if i < n { b[i] } else { 0.0 });
        let output = Matrix3::from_fn(|i, j| if (i, j) == (0, 0) { q } else { 0.0 });
        // P_h = q C'C; then back: K_k from P_{k+1}, and P_k = a'P a - a'P b b'P a / g + q C'C
        // (no output cost at k = 0: the cost starts at s_1).
        let mut p = output;
        let mut steps = Vec::with_capacity(h);
        for k in (0..h).rev() {
            let pb = p * b3;
            let g = r + b3.dot(&pb);
            if !(g > 0.0 && g.is_finite()) {
                return None;
            }
            let gain = a3.transpose() * pb / g;
            let next = a3.transpose() * p * a3 - gain * pb.transpose() * a3;
            p = if k > 0 { next + output } else { next };
            steps.push(Step {
                gain,
                feedforward: b3 / g,
                back: a3.transpose() - gain * b3.transpose(),
            });
        }
        steps.reverse();
        Some(Self {
            q,
            a: a3,
            b: b3,
            steps,
        })
    }

    /// The optimal v_0 .. v_{h-1} from `s0` for references r_0 .. r_{h-1} (r_k for s_{k+1}),
    /// with the states s_1 .. s_h they lead to (the forward pass computes both).
    pub(crate) fn plan(&self, s0: &[f64], refs: &[f64]) -> (DVector<f64>, Vec<[f64; 3]>) {
        let h = self.steps.len();
        // p_{k+1} for k = 0..h-1: p_h = -q C' r_{h-1}, p_k = (a - b K_k)' p_{k+1} - q C' r_{k-1}.
        let mut ahead = vec![Vector3::zeros(); h];
        let mut p = Vector3::zeros();
        for k in (0..h).rev() {
            p.x -= self.q * refs[k];
            ahead[k] = p;
            p = self.steps[k].back * p;
        }
        let mut s = Vector3::from_fn(|i, _| s0.get(i).copied().unwrap_or(0.0));
        let mut states = Vec::with_capacity(h);
        let v = DVector::from_iterator(
            h,
            self.steps.iter().zip(&ahead).map(|(step, p)| {
                let v = -step.gain.dot(&s) - step.feedforward.dot(p);
                s = self.a * s + self.b * v;
                states.push([s.x, s.y, s.z]);
                v
            }),
        );
        (v, states)
    }
}
