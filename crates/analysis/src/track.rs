//! The tracking error of eq. 32: a flown [`Track`] against a desired position function.
//!
//! ```text
//! E(T_c, T_d) = sqrt( 1/N * sum_t || P_c,t - P_d,t ||^2 )
//! ```
//!
//! `P_c,t` is the flown position, linearly interpolated in time between true-state samples,
//! and `P_d,t` the desired one, both taken at the same instants `t`.

/// Two times closer than this are the same instant, s: stamps are whole nanoseconds, and
/// converting them to seconds may round either way.
const TIME_EPS_S: f64 = 1e-9;

/// A flown path: positions at non-decreasing times, linearly interpolated between them.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Track {
    t_s: Vec<f64>,
    pos_m: Vec<[f64; 3]>,
}

impl Track {
    /// A track from `(time, position)` samples in any order (sorted by time, stably).
    pub fn new(mut samples: Vec<(f64, [f64; 3])>) -> Self {
        samples.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (t_s, pos_m) = samples.into_iter().unzip();
        Self { t_s, pos_m }
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    /// True when there is no sample.
    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }

    /// Times of the first and the last sample, s.
    pub fn span(&self) -> Option<(f64, f64)> {
        Some((*self.t_s.first()?, *self.t_s.last()?))
    }

    /// The samples, in time order.
    pub fn samples(&self) -> impl Iterator<Item = (f64, [f64; 3])> + '_ {
        self.t_s.iter().copied().zip(self.pos_m.iter().copied())
    }

    /// Position at `t`, linearly interpolated; `None` outside [first, last].
    pub fn at(&self, t: f64) -> Option<[f64; 3]> {
        let i = self.t_s.partition_point(|&s| s <= t);
        if i == 0 {
            return None;
        }
        if i == self.t_s.len() {
            let last = i - 1;
            return (t - self.t_s[last] <= TIME_EPS_S).then_some(self.pos_m[last]);
        }
        let (t0, t1) = (self.t_s[i - 1], self.t_s[i]);
        let w = (t - t0) / (t1 - t0);
        let (p0, p1) = (self.pos_m[i - 1], self.pos_m[i]);
        Some(std::array::from_fn(|a| p0[a] + w * (p1[a] - p0[a])))
    }
}

/// Error statistics over a set of instants.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ErrorStats {
    /// Root mean square of the Euclidean error (eq. 32), m; 0 when `count` is 0.
    pub rms_m: f64,
    /// Largest Euclidean error, m.
    pub max_m: f64,
    /// Number of instants, N of eq. 32.
    pub count: usize,
}

impl ErrorStats {
    /// Statistics of these errors (Euclidean norms, m).
    pub fn of(errors: impl IntoIterator<Item = f64>) -> Self {
        let (mut sum_sq, mut max_m, mut count) = (0.0, 0.0f64, 0usize);
        for e in errors {
            sum_sq += e * e;
            max_m = max_m.max(e);
            count += 1;
        }
        let rms_m = if count == 0 {
            0.0
        } else {
            (sum_sq / count as f64).sqrt()
        };
        Self {
            rms_m,
            max_m,
            count,
        }
    }
}

/// Euclidean distance of two positions.
pub fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    a.iter()
        .zip(&b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

/// The instants `k / hz` (k = 0, 1, ...) inside [start, end], clamped into it against
/// rounding. Empty when `hz` is not positive or the interval is empty.
pub fn sample_times(hz: f64, start: f64, end: f64) -> Vec<f64> {
    if !(hz > 0.0 && hz.is_finite() && end >= start) {
        return Vec::new();
    }
    let rel = 1e-9;
    let first = (start * hz - rel).ceil().max(0.0) as u64;
    let last = (end * hz + rel).floor();
    if last < first as f64 {
        return Vec::new();
    }
    (first..=last as u64)
        .map(|k| (k as f64 / hz).clamp(start, end))
        .collect()
}

/// Errors of the track against `desired` at the given instants (interpolated; instants
/// outside the track are skipped).
pub fn errors_at<'a>(
    track: &'a Track,
    desired: &'a impl Fn(f64) -> [f64; 3],
    times: &'a [f64],
) -> impl Iterator<Item = (f64, f64)> + 'a {
    times
        .iter()
        .filter_map(move |&t| Some((t, distance(track.at(t)?, desired(t)))))
}

/// Errors of the track's own samples inside [start, end] (to within a nanosecond) against
/// `desired`.
pub fn errors_of_samples<'a>(
    track: &'a Track,
    desired: &'a impl Fn(f64) -> [f64; 3],
    start: f64,
    end: f64,
) -> impl Iterator<Item = f64> + 'a {
    track
        .samples()
        .filter(move |&(t, _)| t >= start - TIME_EPS_S && t <= end + TIME_EPS_S)
        .map(move |(t, p)| distance(p, desired(t)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(t: f64) -> [f64; 3] {
        [t, 2.0 * t, 1.0 - t]
    }

    #[test]
    fn interpolation_is_exact_on_straight_lines_and_none_outside() {
        let track = Track::new(
            (0..=10)
                .rev()
                .map(|k| (k as f64 * 0.1, line(k as f64 * 0.1)))
                .collect(),
        );
        for t in [0.0, 0.05, 0.33, 0.999, 1.0] {
            let p = track.at(t).expect("inside");
            assert!(distance(p, line(t)) < 1e-12, "t = {t}");
        }
        assert_eq!(track.at(-0.01), None);
        assert_eq!(track.at(1.01), None);
    }

    #[test]
    fn sample_times_count_matches_the_rate() {
        assert_eq!(sample_times(7.0, 0.0, 30.0).len(), 211);
        assert_eq!(sample_times(7.0, 0.0, 0.0), vec![0.0]);
        let t = sample_times(10.0, 0.25, 1.0);
        assert_eq!(t.len(), 8);
        assert!((t[0] - 0.3).abs() < 1e-12 && t[7] == 1.0);
        assert!(sample_times(0.0, 0.0, 1.0).is_empty());
    }

    #[test]
    fn rms_of_a_constant_offset_is_the_offset() {
        let s = ErrorStats::of([0.5; 9]);
        assert!((s.rms_m - 0.5).abs() < 1e-15 && s.max_m == 0.5 && s.count == 9);
        assert_eq!(ErrorStats::of([]).rms_m, 0.0);
    }
}
