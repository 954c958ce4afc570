//! Mean/std normalization, fitted on the training split and stored with the model.

use serde::{Deserialize, Serialize};

/// Standard deviations below this are taken as 1 (constant columns stay at 0).
pub const MIN_STD: f32 = 1e-6;

/// Per-column mean and standard deviation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Norm {
    /// Column means.
    pub mean: Vec<f32>,
    /// Column standard deviations (>= [`MIN_STD`], or 1 for constant columns).
    pub std: Vec<f32>,
}

impl Norm {
    /// Fits on rows of equal length (computed in f64).
    pub fn fit<'a>(rows: impl Iterator<Item = &'a [f32]> + Clone, dim: usize) -> Self {
        let n = rows.clone().count().max(1) as f64;
        let mut mean = vec![0f64; dim];
        for r in rows.clone() {
            for (m, v) in mean.iter_mut().zip(r) {
                *m += f64::from(*v) / n;
            }
        }
        let mut var = vec![0f64; dim];
        for r in rows {
            for ((s, v), m) in var.iter_mut().zip(r).zip(&mean) {
                *s += (f64::from(*v) - m).powi(2) / n;
            }
        }
        let std = var
            .iter()
            .map(|v| {
                let s = v.sqrt() as f32;
                if s < MIN_STD {
                    1.0
                } else {
                    s
                }
            })
            .collect();
        Self {
            mean: mean.iter().map(|m| *m as f32).collect(),
            std,
        }
    }

    /// `(x - mean) / std`, in place.
    pub fn apply(&self, x: &mut [f32]) {
        for ((v, m), s) in x.iter_mut().zip(&self.mean).zip(&self.std) {
            *v = (*v - m) / s;
        }
    }

    /// `x * std + mean`, in place.
    pub fn invert(&self, x: &mut [f32]) {
        for ((v, m), s) in x.iter_mut().zip(&self.mean).zip(&self.std) {
            *v = *v * s + m;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalizes_and_inverts_constant_columns_safely() {
        let rows = [vec![1.0f32, 0.0], vec![3.0, 0.0]];
        let n = Norm::fit(rows.iter().map(|r| r.as_slice()), 2);
        assert_eq!(n.mean, vec![2.0, 0.0]);
        assert_eq!(n.std, vec![1.0, 1.0]);
        let mut x = [3.0f32, 0.0];
        n.apply(&mut x);
        assert_eq!(x, [1.0, 0.0]);
        n.invert(&mut x);
        assert_eq!(x, [3.0, 0.0]);
    }
}
