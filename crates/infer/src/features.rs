//! The network's input and label vectors, shared by the dataset and the shaper.
//!
//! Input (12 floats): the current flat state `z_t` then the next one `z_{t+1}`, each as
//! `[x, xd, xdd, y, yd, ydd]`, with positions relative to the current position (so the first
//! and fourth entries are always 0: kept so that the vector is the paper's `z_t,offset`,
//! `z_{t+1},offset` literally; normalization leaves constant columns at 0).
//! Label (6 floats): `[x, y]` of the reference flat outputs `sigma_{t+1..t+N}`, N = 3,
//! relative to the current position.

/// Reference points predicted per input pair (the paper's N).
pub const N_AHEAD: usize = 3;
/// Length of an input vector.
pub const INPUT_DIM: usize = 12;
/// Length of an output vector (x, y per predicted point).
pub const OUTPUT_DIM: usize = 2 * N_AHEAD;

/// The x and y parts of a flat state: position, velocity, acceleration.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FlatXY {
    /// x, y, m.
    pub pos: [f64; 2],
    /// xd, yd, m/s.
    pub vel: [f64; 2],
    /// xdd, ydd, m/s^2.
    pub acc: [f64; 2],
}

impl FlatXY {
    /// From 3-vectors (z ignored).
    pub fn from_xyz(pos: [f64; 3], vel: [f64; 3], acc: [f64; 3]) -> Self {
        Self {
            pos: [pos[0], pos[1]],
            vel: [vel[0], vel[1]],
            acc: [acc[0], acc[1]],
        }
    }
}

/// The input vector of the pair (`cur`, `next`), positions relative to `cur`.
pub fn input_vector(cur: &FlatXY, next: &FlatXY) -> [f32; INPUT_DIM] {
    let mut out = [0f32; INPUT_DIM];
    for (half, s) in [cur, next].into_iter().enumerate() {
        for axis in 0..2 {
            let o = half * 6 + axis * 3;
            out[o] = (s.pos[axis] - cur.pos[axis]) as f32;
            out[o + 1] = s.vel[axis] as f32;
            out[o + 2] = s.acc[axis] as f32;
        }
    }
    out
}

/// The label vector: reference positions `refs` relative to `origin`.
pub fn label_vector(origin: [f64; 2], refs: &[[f64; 2]; N_AHEAD]) -> [f32; OUTPUT_DIM] {
    let mut out = [0f32; OUTPUT_DIM];
    for (k, r) in refs.iter().enumerate() {
        out[2 * k] = (r[0] - origin[0]) as f32;
        out[2 * k + 1] = (r[1] - origin[1]) as f32;
    }
    out
}

/// Absolute positions from an output vector relative to `origin`.
pub fn absolute_outputs(origin: [f64; 2], out: &[f32]) -> [[f64; 2]; N_AHEAD] {
    let mut abs = [[0.0; 2]; N_AHEAD];
    for (k, a) in abs.iter_mut().enumerate() {
        *a = [
            origin[0] + f64::from(out[2 * k]),
            origin[1] + f64::from(out[2 * k + 1]),
        ];
    }
    abs
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inputs_are_relative_to_the_current_position() {
        let cur = FlatXY {
            pos: [5.0, -2.0],
            vel: [1.0, 2.0],
            acc: [0.1, 0.2],
        };
        let next = FlatXY {
            pos: [5.5, -1.0],
            vel: [3.0, 4.0],
            acc: [0.3, 0.4],
        };
        let v = input_vector(&cur, &next);
        assert_eq!(
            v,
            [0.0, 1.0, 0.1, 0.0, 2.0, 0.2, 0.5, 3.0, 0.3, 1.0, 4.0, 0.4]
        );
        let l = label_vector(cur.pos, &[[5.0, -2.0], [6.0, -2.0], [5.0, 0.0]]);
        assert_eq!(l, [0.0, 0.0, 1.0, 0.0, 0.0, 2.0]);
        let back = absolute_outputs(cur.pos, &l);
        assert_eq!(back, [[5.0, -2.0], [6.0, -2.0], [5.0, 0.0]]);
    }
}
