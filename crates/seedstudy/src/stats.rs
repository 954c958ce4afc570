//! Inference over a handful of runs: a t-based interval for a mean, the paired t-test, the
//! exact Wilcoxon signed-rank test (as a check that does not assume normality) and Holm's
//! adjustment for a family of tests. Student's t comes from `statrs`.

use serde::Serialize;
use statrs::distribution::{ContinuousCDF, StudentsT};

/// Confidence level of every interval.
pub const LEVEL: f64 = 0.95;

/// Mean, sample standard deviation and the t-based [`LEVEL`] interval of the mean.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MeanCi {
    /// Values.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (n - 1); 0 for one value.
    pub sd: f64,
    /// Lower end of the interval (the mean for one value: no interval).
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
}

impl MeanCi {
    /// `None` when empty or when a value is not finite.
    pub fn of(values: &[f64]) -> Option<Self> {
        let n = values.len();
        if n == 0 || values.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let mean = values.iter().sum::<f64>() / n as f64;
        let sd = if n > 1 {
            (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        } else {
            0.0
        };
        let half = if n > 1 {
            t_quantile(n - 1, 0.5 + LEVEL / 2.0) * sd / (n as f64).sqrt()
        } else {
            0.0
        };
        Some(Self {
            n,
            mean,
            sd,
            lo: mean - half,
            hi: mean + half,
        })
    }

    /// The interval excludes zero: below it (-1), above it (+1), or contains it (0).
    pub fn sign(&self) -> i8 {
        if self.n < 2 || (self.lo <= 0.0 && self.hi >= 0.0) {
            0
        } else if self.hi < 0.0 {
            -1
        } else {
            1
        }
    }
}

/// Quantile `p` of Student's t with `df` degrees of freedom.
pub fn t_quantile(df: usize, p: f64) -> f64 {
    students_t(df).inverse_cdf(p)
}

fn students_t(df: usize) -> StudentsT {
    StudentsT::new(0.0, 1.0, df as f64).expect("df >= 1 is a valid Student's t")
}

/// The paired t-test of `a - b` (the same index is the same unit: here a training seed).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Paired {
    /// The differences a - b: mean, sd and interval of their mean.
    pub diff: MeanCi,
    /// t statistic, mean / (sd / sqrt n).
    pub t: f64,
    /// Degrees of freedom, n - 1.
    pub df: usize,
    /// Two-sided p-value of "the mean difference is 0".
    pub p: f64,
}

impl Paired {
    /// `None` unless `a` and `b` have the same length of at least 2 and are finite.
    pub fn of(a: &[f64], b: &[f64]) -> Option<Self> {
        if a.len() != b.len() || a.len() < 2 {
            return None;
        }
        let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
        let diff = MeanCi::of(&d)?;
        let n = d.len();
        let se = diff.sd / (n as f64).sqrt();
        let (t, p) = if se > 0.0 {
            let t = diff.mean / se;
            (t, 2.0 * students_t(n - 1).sf(t.abs()))
        } else if diff.mean == 0.0 {
            (0.0, 1.0) // every difference 0
        } else {
            (f64::INFINITY.copysign(diff.mean), 0.0) // every difference the same, not 0
        };
        Some(Self {
            diff,
            t,
            df: n - 1,
            p,
        })
    }
}

/// The exact Wilcoxon signed-rank test of "the differences are symmetric about 0".
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Wilcoxon {
    /// Non-zero differences ranked (zeros are dropped, Wilcoxon's convention).
    pub n: usize,
    /// Sum of the ranks of the positive differences (R's `V`).
    pub w_plus: f64,
    /// Two-sided exact p-value (ties: average ranks, the exact conditional distribution).
    pub p: f64,
}

impl Wilcoxon {
    /// `None` when a difference is not finite.
    pub fn of(diffs: &[f64]) -> Option<Self> {
        if diffs.iter().any(|d| !d.is_finite()) {
            return None;
        }
        let mut d: Vec<f64> = diffs.iter().copied().filter(|&x| x != 0.0).collect();
        d.sort_by(|x, y| x.abs().total_cmp(&y.abs()));
        let n = d.len();
        if n == 0 {
            return Some(Self {
                n,
                w_plus: 0.0,
                p: 1.0,
            });
        }
        let twice = doubled_ranks(&d);
        let w2: usize = d
            .iter()
            .zip(&twice)
            .filter(|(x, _)| **x > 0.0)
            .map(|(_, r)| r)
            .sum();
        let counts = subset_sum_counts(&twice);
        let total: f64 = counts.iter().sum();
        let below: f64 = counts[..=w2].iter().sum();
        let above: f64 = counts[w2..].iter().sum();
        Some(Self {
            n,
            w_plus: w2 as f64 / 2.0,
            p: (2.0 * below.min(above) / total).min(1.0),
        })
    }
}

/// Twice the average rank of each |value| (values sorted by |value|): integers even with ties.
fn doubled_ranks(sorted: &[f64]) -> Vec<usize> {
    let mut out = vec![0; sorted.len()];
    let mut i = 0;
    while i < sorted.len() {
        let mut j = i;
        while j + 1 < sorted.len() && sorted[j + 1].abs() == sorted[i].abs() {
            j += 1;
        }
        // ranks i+1..=j+1 share their mean (i + j + 2) / 2; doubled: i + j + 2
        out[i..=j].fill(i + j + 2);
        i = j + 1;
    }
    out
}

/// `counts[s]`: how many of the 2^n sign patterns give the positive ranks the sum s.
fn subset_sum_counts(weights: &[usize]) -> Vec<f64> {
    let total: usize = weights.iter().sum();
    let mut counts = vec![0.0; total + 1];
    counts[0] = 1.0;
    for &w in weights {
        for s in (w..=total).rev() {
            counts[s] += counts[s - w];
        }
    }
    counts
}

/// Holm's step-down adjustment of a family of p-values (same order as given).
pub fn holm(p: &[f64]) -> Vec<f64> {
    let m = p.len();
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&a, &b| p[a].total_cmp(&p[b]));
    let mut out = vec![0.0; m];
    let mut running: f64 = 0.0;
    for (rank, &i) in order.iter().enumerate() {
        running = running.max(((m - rank) as f64 * p[i]).min(1.0));
        out[i] = running;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn the_interval_of_one_to_five_is_the_hand_computed_one() {
        // mean 3, sd sqrt(2.5), t(0.975, 4) = 2.776445: half width 2.776445 * 1.581139 / sqrt 5
        let c = MeanCi::of(&[1.0, 2.0, 3.0, 4.0, 5.0]).unwrap();
        assert_eq!((c.n, c.mean), (5, 3.0));
        assert!(close(c.sd, 2.5f64.sqrt(), 1e-12), "{c:?}");
        assert!(
            close(c.lo, 1.036757, 1e-6) && close(c.hi, 4.963243, 1e-6),
            "{c:?}"
        );
        assert!(close(t_quantile(9, 0.975), 2.262157, 1e-6));
        assert_eq!(c.sign(), 1);
        assert_eq!(MeanCi::of(&[-1.0, 1.0]).unwrap().sign(), 0);
        assert_eq!(
            MeanCi::of(&[7.0]).unwrap().sign(),
            0,
            "one value: no interval"
        );
        assert!(MeanCi::of(&[]).is_none() && MeanCi::of(&[1.0, f64::NAN]).is_none());
    }

    /// R: `with(sleep, t.test(extra[group == 1], extra[group == 2], paired = TRUE))`
    /// (Student's sleep data):
    /// t = -4.0621, df = 9, p-value = 0.002833, 95 % CI -2.4598858 -0.7001142, mean -1.58.
    #[test]
    fn the_paired_test_matches_r_on_the_sleep_data() {
        let g1 = [0.7, -1.6, -0.2, -1.2, -0.1, 3.4, 3.7, 0.8, 0.0, 2.0];
        let g2 = [1.9, 0.8, 1.1, 0.1, -0.1, 4.4, 5.5, 1.6, 4.6, 3.4];
        let p = Paired::of(&g1, &g2).unwrap();
        assert!(close(p.diff.mean, -1.58, 1e-12), "{p:?}");
        assert!(close(p.t, -4.0621, 1e-4) && p.df == 9, "{p:?}");
        assert!(close(p.p, 0.002833, 1e-6), "{p:?}");
        assert!(close(p.diff.lo, -2.4598858, 1e-6), "{p:?}");
        assert!(close(p.diff.hi, -0.7001142, 1e-6), "{p:?}");
        assert_eq!(p.diff.sign(), -1);
        assert!(Paired::of(&g1, &g2[..9]).is_none());
        let same = Paired::of(&[1.0, 2.0], &[1.0, 2.0]).unwrap();
        assert_eq!((same.t, same.p), (0.0, 1.0));
    }

    /// R: `wilcox.test(x, y, paired = TRUE)` on the example of its help page (Hollander and
    /// Wolfe's depression scores): V = 40, p-value = 0.03906.
    #[test]
    #[allow(clippy::approx_constant)] // 3.14 is a score of the data set, not pi
    fn the_signed_rank_test_matches_r_and_a_hand_count() {
        let x = [1.83, 0.50, 1.62, 2.48, 1.68, 1.88, 1.55, 3.06, 1.30];
        let y = [0.878, 0.647, 0.598, 2.05, 1.06, 1.29, 1.06, 3.14, 1.29];
        let d: Vec<f64> = x.iter().zip(&y).map(|(a, b)| a - b).collect();
        let w = Wilcoxon::of(&d).unwrap();
        assert_eq!((w.n, w.w_plus), (9, 40.0));
        // 10 of the 512 sign patterns give W+ >= 40: p = 2 * 10 / 512
        assert!(close(w.p, 0.0390625, 1e-9), "{w:?}");
        // By hand: ranks 1..5, only rank 2 negative, W+ = 13; of the 32 sign patterns 3 give
        // W+ >= 13, so p = 2 * 3 / 32.
        let w = Wilcoxon::of(&[0.5, -1.0, 1.5, 2.0, 2.5]).unwrap();
        assert_eq!(w.w_plus, 13.0);
        assert!(close(w.p, 0.1875, 1e-12), "{w:?}");
        // Zeros dropped, ties share their ranks: |d| = 1, 1, 2 -> ranks 1.5, 1.5, 3.
        let w = Wilcoxon::of(&[0.0, 1.0, -1.0, 2.0]).unwrap();
        assert_eq!((w.n, w.w_plus), (3, 4.5));
        // W+ >= 4.5 in 3 of the 8 sign patterns ({1.5, 3} twice, {1.5, 1.5, 3}): p = 2 * 3 / 8
        assert!(close(w.p, 0.75, 1e-12), "{w:?}");
        assert_eq!(Wilcoxon::of(&[0.0, 0.0]).unwrap().p, 1.0);
    }

    /// R: `p.adjust(c(0.01, 0.04, 0.03), "holm")` = 0.03 0.06 0.06.
    #[test]
    fn holm_matches_r() {
        let h = holm(&[0.01, 0.04, 0.03]);
        for (a, b) in h.iter().zip([0.03, 0.06, 0.06]) {
            assert!(close(*a, b, 1e-12), "{h:?}");
        }
        assert_eq!(holm(&[0.6, 0.9]), vec![1.0, 1.0]);
    }
}
