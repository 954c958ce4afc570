//! Reference trajectories: files, options, sampling, feasibility checks.
//!
//! A [`TrajectorySpec`] (a `config/trajectories/*.toml` file) lists waypoints and segment
//! times; [`Trajectory::generate`] expands it into the flown waypoint sequence (loops, reverse,
//! time scale) and fits minimum-snap polynomials through it (see [`crate::minsnap`]).
//! [`check`] runs the inverse input map along the result and compares the demanded commands
//! with the vehicle limits; [`time_scale_for_limits`] slows a trajectory down until it passes.

use crate::flatness::{inverse_input_map, FlatInput, FlatState};
use crate::minsnap::{self, MinSnapError, PolySegment, CONT_ORDER};
use crate::params::{load_toml, parse_toml, ConfigError, Limits, ModelParams};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Most segments a generated trajectory may have (loops x segments per loop).
pub const MAX_SEGMENTS: usize = 5000;
/// Sample period [`check`] uses when given a non-positive or non-finite `dt`, s.
pub const DEFAULT_CHECK_DT_S: f64 = 0.01;
/// Most samples [`check`] takes; a smaller `dt` is raised to `duration / MAX_CHECK_SAMPLES`.
pub const MAX_CHECK_SAMPLES: f64 = 1e7;
/// Sample period of the checks inside [`time_scale_for_limits`], s.
pub const LIMIT_CHECK_DT_S: f64 = 0.01;
/// [`time_scale_for_limits`] stops bisecting when the bracket is this narrow.
pub const TIME_SCALE_TOL: f64 = 1e-3;
/// Largest time scale [`time_scale_for_limits`] tries.
pub const MAX_TIME_SCALE: f64 = 100.0;

/// A trajectory file (`config/trajectories/*.toml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrajectorySpec {
    /// Short name.
    pub name: String,
    /// What it is for and why it is shaped so.
    #[serde(default)]
    pub description: String,
    /// The last waypoint connects back to the first.
    pub closed: bool,
    /// Default number of loops (closed trajectories only).
    #[serde(default = "one")]
    pub loops: u32,
    /// Waypoints, m.
    pub waypoints_m: Vec<[f64; 3]>,
    /// Yaw at each waypoint, rad (default all 0).
    #[serde(default)]
    pub yaw_rad: Vec<f64>,
    /// Time of each segment, s: one per waypoint when closed, one fewer when open.
    pub segment_times_s: Vec<f64>,
}

fn one() -> u32 {
    1
}

/// How to fly a spec.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrajectoryOptions {
    /// Loops (closed only); overrides the file's default when set.
    pub loops: Option<u32>,
    /// Fly the waypoints in reverse order.
    pub reverse: bool,
    /// Multiply every segment time by this (> 1 is slower).
    pub time_scale: f64,
}

impl Default for TrajectoryOptions {
    fn default() -> Self {
        Self {
            loops: None,
            reverse: false,
            time_scale: 1.0,
        }
    }
}

/// A sample of the reference: position and derivatives, yaw and yaw rate.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RefSample {
    /// Position.
    pub pos: [f64; 3],
    /// Velocity.
    pub vel: [f64; 3],
    /// Acceleration.
    pub acc: [f64; 3],
    /// Jerk.
    pub jerk: [f64; 3],
    /// Yaw.
    pub yaw: f64,
    /// Yaw rate.
    pub yaw_rate: f64,
}

/// Why a trajectory could not be built.
#[derive(Debug, thiserror::Error)]
pub enum TrajectoryError {
    /// File problem.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// Spec inconsistent.
    #[error("trajectory {name}: {why}")]
    BadSpec {
        /// Trajectory name.
        name: String,
        /// What is wrong.
        why: String,
    },
    /// The QP could not be solved.
    #[error("trajectory {name}: minimum-snap QP failed: {why}")]
    Solve {
        /// Trajectory name.
        name: String,
        /// Solver status.
        why: String,
    },
}

/// A generated trajectory: minimum-snap polynomials for x, y, z and yaw through the flown
/// waypoint sequence, starting and ending at rest.
#[derive(Debug, Clone)]
pub struct Trajectory {
    name: String,
    /// Start time of each segment, s (first is 0).
    starts: Vec<f64>,
    /// Per segment, the polynomials of x, y, z, yaw.
    segments: Vec<[PolySegment; 4]>,
    /// Flown waypoints (x, y, z, yaw), one more than segments.
    knots: Vec<[f64; 4]>,
}

fn bad(spec: &TrajectorySpec, why: String) -> TrajectoryError {
    TrajectoryError::BadSpec {
        name: spec.name.clone(),
        why,
    }
}

impl TrajectorySpec {
    /// Loads and validates a spec.
    pub fn load(path: &Path) -> Result<Self, TrajectoryError> {
        let spec: Self = load_toml(path)?;
        spec.validate()?;
        Ok(spec)
    }

    /// Parses and validates a spec from TOML text; `origin` names the source in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Self, TrajectoryError> {
        let spec: Self = parse_toml(text, origin)?;
        spec.validate()?;
        Ok(spec)
    }

    /// Number of segments in one pass over the waypoints.
    pub fn segments_per_loop(&self) -> usize {
        let n = self.waypoints_m.len();
        if self.closed {
            n
        } else {
            n.saturating_sub(1)
        }
    }

    /// Checks counts, lengths and values; each error names what is wrong.
    pub fn validate(&self) -> Result<(), TrajectoryError> {
        self.validate_counts()?;
        self.validate_values()
    }

    fn validate_counts(&self) -> Result<(), TrajectoryError> {
        let n = self.waypoints_m.len();
        if n < 2 {
            return Err(bad(self, format!("needs at least 2 waypoints, found {n}")));
        }
        let want = self.segments_per_loop();
        if self.segment_times_s.len() != want {
            let rule = if self.closed {
                "a closed trajectory needs one per waypoint"
            } else {
                "an open trajectory needs one fewer than the waypoints"
            };
            let got = self.segment_times_s.len();
            return Err(bad(
                self,
                format!("segment_times_s has {got} entries, {rule} ({want})"),
            ));
        }
        let yaws = self.yaw_rad.len();
        if yaws != 0 && yaws != n {
            return Err(bad(
                self,
                format!("yaw_rad has {yaws} entries: give none or one per waypoint ({n})"),
            ));
        }
        if self.loops == 0 {
            return Err(bad(self, "loops must be at least 1".into()));
        }
        if !self.closed && self.loops != 1 {
            return Err(bad(
                self,
                format!(
                    "loops = {} but only closed trajectories can loop",
                    self.loops
                ),
            ));
        }
        Ok(())
    }

    fn validate_values(&self) -> Result<(), TrajectoryError> {
        if let Some((i, t)) = self
            .segment_times_s
            .iter()
            .enumerate()
            .find(|(_, t)| !(t.is_finite() && **t > 0.0))
        {
            return Err(bad(
                self,
                format!("segment_times_s[{i}] = {t}: must be positive and finite"),
            ));
        }
        if let Some((i, w)) = self
            .waypoints_m
            .iter()
            .enumerate()
            .find(|(_, w)| !w.iter().all(|c| c.is_finite()))
        {
            return Err(bad(
                self,
                format!("waypoints_m[{i}] = {w:?}: coordinates must be finite"),
            ));
        }
        if let Some((i, y)) = self
            .yaw_rad
            .iter()
            .enumerate()
            .find(|(_, y)| !y.is_finite())
        {
            return Err(bad(self, format!("yaw_rad[{i}] = {y}: must be finite")));
        }
        Ok(())
    }

    /// Waypoint `i` with its yaw.
    fn knot(&self, i: usize) -> [f64; 4] {
        let [x, y, z] = self.waypoints_m[i];
        [x, y, z, self.yaw_rad.get(i).copied().unwrap_or(0.0)]
    }
}

/// The flown sequence: waypoints in order and the time of each segment between them.
struct FlightPlan {
    knots: Vec<[f64; 4]>,
    durations: Vec<f64>,
}

/// Expands a validated spec: loops, direction, time scale.
///
/// Forward, segment `a -> b` takes `segment_times_s[a]`; reversed, it is the original segment
/// `b -> a` flown backwards and takes `segment_times_s[b]`. A closed loop flown in reverse
/// starts at the same waypoint and goes round the other way.
fn flight_plan(
    spec: &TrajectorySpec,
    opts: &TrajectoryOptions,
) -> Result<FlightPlan, TrajectoryError> {
    let loops = opts.loops.unwrap_or(spec.loops) as usize;
    check_options(spec, opts, loops)?;
    let n = spec.waypoints_m.len();
    let order: Vec<usize> = match (spec.closed, opts.reverse) {
        (true, false) => (0..loops * n).map(|i| i % n).chain([0]).collect(),
        (true, true) => (0..loops * n).map(|i| (n - i % n) % n).chain([0]).collect(),
        (false, false) => (0..n).collect(),
        (false, true) => (0..n).rev().collect(),
    };
    let durations = order
        .windows(2)
        .map(|w| spec.segment_times_s[if opts.reverse { w[1] } else { w[0] }] * opts.time_scale)
        .collect();
    let knots = order.iter().map(|&i| spec.knot(i)).collect();
    Ok(FlightPlan { knots, durations })
}

fn check_options(
    spec: &TrajectorySpec,
    opts: &TrajectoryOptions,
    loops: usize,
) -> Result<(), TrajectoryError> {
    let s = opts.time_scale;
    if !(s.is_finite() && s > 0.0) {
        return Err(bad(
            spec,
            format!("time_scale = {s}: must be positive and finite"),
        ));
    }
    if loops == 0 {
        return Err(bad(spec, "loops must be at least 1".into()));
    }
    if !spec.closed && loops != 1 {
        return Err(bad(
            spec,
            format!("loops = {loops} but only closed trajectories can loop"),
        ));
    }
    let segments = loops.saturating_mul(spec.segments_per_loop());
    if segments > MAX_SEGMENTS {
        return Err(bad(
            spec,
            format!("{segments} segments, more than the {MAX_SEGMENTS} allowed"),
        ));
    }
    Ok(())
}

impl Trajectory {
    /// Generates the minimum-snap trajectory; starts and ends at rest.
    pub fn generate(
        spec: &TrajectorySpec,
        opts: &TrajectoryOptions,
    ) -> Result<Self, TrajectoryError> {
        spec.validate()?;
        let plan = flight_plan(spec, opts)?;
        let axes: Vec<Vec<f64>> = (0..4)
            .map(|a| plan.knots.iter().map(|k| k[a]).collect())
            .collect();
        let coefs = minsnap::solve_axes(&axes, &plan.durations).map_err(|e| match e {
            MinSnapError::BadInput(why) => TrajectoryError::BadSpec {
                name: spec.name.clone(),
                why,
            },
            MinSnapError::Solver(why) => TrajectoryError::Solve {
                name: spec.name.clone(),
                why,
            },
        })?;
        let segments = plan
            .durations
            .iter()
            .enumerate()
            .map(|(j, &t)| std::array::from_fn(|a| PolySegment::new(&coefs[a][j], t)))
            .collect();
        Ok(Self::from_parts(spec.name.clone(), segments, plan.knots))
    }

    fn from_parts(name: String, segments: Vec<[PolySegment; 4]>, knots: Vec<[f64; 4]>) -> Self {
        let starts = segments
            .iter()
            .scan(0.0, |t, s: &[PolySegment; 4]| {
                let start = *t;
                *t += s[0].duration();
                Some(start)
            })
            .collect();
        Self {
            name,
            starts,
            segments,
            knots,
        }
    }

    /// The same path flown `s` times slower (exact: the minimum-snap solution in normalized
    /// time does not depend on a common scale of the segment times). A non-positive or
    /// non-finite `s` returns the trajectory unchanged.
    pub fn time_scaled(&self, s: f64) -> Self {
        if !(s.is_finite() && s > 0.0) {
            return self.clone();
        }
        let segments = self
            .segments
            .iter()
            .map(|seg| std::array::from_fn(|a| seg[a].time_scaled(s)))
            .collect();
        Self::from_parts(self.name.clone(), segments, self.knots.clone())
    }

    /// Name of the spec it came from.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Number of polynomial segments.
    pub fn segment_count(&self) -> usize {
        self.segments.len()
    }

    /// Flown waypoints (x, y, z, yaw) in order, one more than the segments.
    pub fn knots(&self) -> &[[f64; 4]] {
        &self.knots
    }

    /// Times at which the waypoints of [`Self::knots`] are passed, s.
    pub fn knot_times_s(&self) -> Vec<f64> {
        self.starts
            .iter()
            .copied()
            .chain([self.duration_s()])
            .collect()
    }

    /// Total duration, s.
    pub fn duration_s(&self) -> f64 {
        match (self.starts.last(), self.segments.last()) {
            (Some(s), Some(seg)) => s + seg[0].duration(),
            _ => 0.0,
        }
    }

    /// Segment index and normalized time at `t` (clamped to [0, duration]).
    fn locate(&self, t: f64) -> (usize, f64) {
        let t = t.clamp(0.0, self.duration_s());
        let j = self.starts.partition_point(|&s| s <= t).saturating_sub(1);
        let seg = &self.segments[j][0];
        (j, ((t - self.starts[j]) / seg.duration()).clamp(0.0, 1.0))
    }

    /// Derivative `order` (0..=4) of (x, y, z, yaw) at time `t` (clamped).
    pub fn derivative(&self, t: f64, order: usize) -> [f64; 4] {
        let (j, tau) = self.locate(t);
        self.eval(j, tau, order)
    }

    fn eval(&self, j: usize, tau: f64, order: usize) -> [f64; 4] {
        std::array::from_fn(|a| self.segments[j][a].eval(order.min(CONT_ORDER + 1), tau))
    }

    /// Sample at time t (clamped to [0, duration]).
    pub fn sample(&self, t: f64) -> RefSample {
        let (j, tau) = self.locate(t);
        let d: [[f64; 4]; 4] = std::array::from_fn(|k| self.eval(j, tau, k));
        let xyz = |k: usize| [d[k][0], d[k][1], d[k][2]];
        RefSample {
            pos: xyz(0),
            vel: xyz(1),
            acc: xyz(2),
            jerk: xyz(3),
            yaw: d[0][3],
            yaw_rate: d[1][3],
        }
    }
}

/// What the inverse map demands along a trajectory, against the limits.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CheckReport {
    /// Largest |roll or pitch command|, rad, and when.
    pub max_tilt_rad: (f64, f64),
    /// Largest |vertical speed command|, m/s, and when.
    pub max_vz_mps: (f64, f64),
    /// Largest |yaw rate command|, rad/s, and when.
    pub max_yaw_rate_radps: (f64, f64),
    /// Fraction of samples where any limit is exceeded.
    pub violating_fraction: f64,
    /// True when no sample exceeds a limit.
    pub feasible: bool,
}

impl CheckReport {
    /// Peak demands as fractions of the limits: [tilt, vertical speed, yaw rate].
    pub fn peak_fractions(&self, limits: &Limits) -> [f64; 3] {
        [
            self.max_tilt_rad.0 / limits.max_tilt_rad,
            self.max_vz_mps.0 / limits.max_vz_mps,
            self.max_yaw_rate_radps.0 / limits.max_yaw_rate_radps,
        ]
    }
}

/// Keeps the largest value and when it occurred.
fn keep_max(slot: &mut (f64, f64), value: f64, t: f64) {
    if value > slot.0 {
        *slot = (value, t);
    }
}

/// Samples the trajectory every `dt` and runs the inverse map (corrected eq. 19).
///
/// Samples are at `0, dt, 2 dt, ...` plus the final time. A non-positive or non-finite `dt`
/// is replaced by [`DEFAULT_CHECK_DT_S`], and at most [`MAX_CHECK_SAMPLES`] are taken.
/// A limit is exceeded when a demand is strictly larger than it.
pub fn check(traj: &Trajectory, model: &ModelParams, limits: &Limits, dt: f64) -> CheckReport {
    let duration = traj.duration_s();
    let dt = if dt.is_finite() && dt > 0.0 {
        dt.max(duration / MAX_CHECK_SAMPLES)
    } else {
        DEFAULT_CHECK_DT_S
    };
    let steps = (duration / dt).floor() as usize;
    let times = (0..=steps)
        .map(|k| k as f64 * dt)
        .chain((steps as f64 * dt < duration).then_some(duration));
    let mut r = CheckReport {
        max_tilt_rad: (0.0, 0.0),
        max_vz_mps: (0.0, 0.0),
        max_yaw_rate_radps: (0.0, 0.0),
        violating_fraction: 0.0,
        feasible: true,
    };
    let (mut samples, mut violating) = (0usize, 0usize);
    for t in times {
        let [tilt, vz, yaw_rate] = demands(&traj.sample(t), model);
        keep_max(&mut r.max_tilt_rad, tilt, t);
        keep_max(&mut r.max_vz_mps, vz, t);
        keep_max(&mut r.max_yaw_rate_radps, yaw_rate, t);
        samples += 1;
        // Written so that a NaN demand counts as a violation.
        let within = tilt <= limits.max_tilt_rad
            && vz <= limits.max_vz_mps
            && yaw_rate <= limits.max_yaw_rate_radps;
        violating += usize::from(!within);
    }
    r.violating_fraction = violating as f64 / samples as f64;
    r.feasible = violating == 0;
    r
}

/// |tilt|, |vertical speed| and |yaw rate| commands the inverse map demands at a sample.
fn demands(s: &RefSample, model: &ModelParams) -> [f64; 3] {
    let z = FlatState {
        x: s.pos[0],
        xd: s.vel[0],
        xdd: s.acc[0],
        y: s.pos[1],
        yd: s.vel[1],
        ydd: s.acc[1],
        z: s.pos[2],
        zd: s.vel[2],
        psi: s.yaw,
    };
    let v = FlatInput {
        xddd: s.jerk[0],
        yddd: s.jerk[1],
        zdd: s.acc[2],
        psid: s.yaw_rate,
    };
    let u = inverse_input_map(&z, &v, model);
    [
        u.phi_cmd.abs().max(u.theta_cmd.abs()),
        u.zd_cmd.abs(),
        u.psid_cmd.abs(),
    ]
}

/// The smallest time scale `>= 1` at which [`check`] (every [`LIMIT_CHECK_DT_S`]) passes with
/// every limit multiplied by `margin` (e.g. 0.9 keeps 10 % in reserve): the paper's future work
/// "input limits in the trajectory generator".
///
/// `opts.time_scale` is ignored: the result replaces it. The trajectory is solved once and
/// slowed down exactly ([`Trajectory::time_scaled`]); the scale is found by doubling, then
/// bisection until the bracket is narrower than [`TIME_SCALE_TOL`]; the returned value is the
/// feasible end of the bracket. Errors when `margin` is not positive and finite, or when even
/// [`MAX_TIME_SCALE`] does not pass.
pub fn time_scale_for_limits(
    spec: &TrajectorySpec,
    opts: &TrajectoryOptions,
    model: &ModelParams,
    limits: &Limits,
    margin: f64,
) -> Result<f64, TrajectoryError> {
    if !(margin.is_finite() && margin > 0.0) {
        return Err(bad(
            spec,
            format!("margin = {margin}: must be positive and finite"),
        ));
    }
    let base = Trajectory::generate(
        spec,
        &TrajectoryOptions {
            time_scale: 1.0,
            ..*opts
        },
    )?;
    let scaled = Limits {
        max_tilt_rad: limits.max_tilt_rad * margin,
        max_vz_mps: limits.max_vz_mps * margin,
        max_yaw_rate_radps: limits.max_yaw_rate_radps * margin,
    };
    let passes = |s: f64| check(&base.time_scaled(s), model, &scaled, LIMIT_CHECK_DT_S).feasible;
    if passes(1.0) {
        return Ok(1.0);
    }
    let (mut lo, mut hi) = (1.0, 2.0);
    while !passes(hi) {
        if hi >= MAX_TIME_SCALE {
            return Err(bad(
                spec,
                format!("infeasible under the limits even at time scale {MAX_TIME_SCALE}"),
            ));
        }
        (lo, hi) = (hi, (2.0 * hi).min(MAX_TIME_SCALE));
    }
    while hi - lo > TIME_SCALE_TOL {
        let mid = 0.5 * (lo + hi);
        if passes(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Ok(hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Check model (placeholder until identification runs) and vehicle limits.
    const MODEL: ModelParams = ModelParams {
        tau_z: 0.5,
        tau_phi: 0.3,
        tau_theta: 0.3,
    };
    const LIMITS: Limits = Limits {
        max_tilt_rad: 0.35,
        max_vz_mps: 1.0,
        max_yaw_rate_radps: 1.75,
    };

    fn square(closed: bool) -> TrajectorySpec {
        let waypoints_m = vec![
            [0.0, 0.0, 1.5],
            [2.0, 0.0, 1.5],
            [2.0, 2.0, 2.0],
            [0.0, 2.0, 1.0],
        ];
        let segment_times_s = if closed {
            vec![2.0, 3.0, 2.5, 4.0]
        } else {
            vec![2.0, 3.0, 2.5]
        };
        TrajectorySpec {
            name: "square".into(),
            description: String::new(),
            closed,
            loops: 1,
            waypoints_m,
            yaw_rad: vec![0.0, 0.5, -0.3, 1.0],
            segment_times_s,
        }
    }

    fn generate(spec: &TrajectorySpec, loops: Option<u32>, reverse: bool) -> Trajectory {
        Trajectory::generate(
            spec,
            &TrajectoryOptions {
                loops,
                reverse,
                time_scale: 1.0,
            },
        )
        .unwrap()
    }

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol * (1.0 + b.abs())
    }

    fn committed(name: &str) -> TrajectorySpec {
        let path = format!(
            "{}/../../config/trajectories/{name}.toml",
            env!("CARGO_MANIFEST_DIR")
        );
        TrajectorySpec::load(Path::new(&path)).unwrap()
    }

    fn why(spec: &TrajectorySpec) -> String {
        match spec.validate() {
            Err(TrajectoryError::BadSpec { why, .. }) => why,
            other => panic!("expected BadSpec, got {other:?}"),
        }
    }

    #[test]
    fn passes_the_waypoints_at_the_knot_times() {
        for closed in [true, false] {
            let spec = square(closed);
            let traj = generate(&spec, None, false);
            let times = traj.knot_times_s();
            assert_eq!(times.len(), traj.knots().len());
            for (t, k) in times.iter().zip(traj.knots()) {
                let d = traj.derivative(*t, 0);
                for a in 0..4 {
                    assert!(
                        close(d[a], k[a], 1e-8),
                        "t = {t}, axis {a}: {} vs {}",
                        d[a],
                        k[a]
                    );
                }
            }
            let total: f64 = spec.segment_times_s.iter().sum();
            assert!(close(traj.duration_s(), total, 1e-12));
        }
    }

    #[test]
    fn derivatives_1_to_4_are_continuous_at_every_junction() {
        let traj = generate(&square(true), Some(3), false);
        for j in 0..traj.segment_count() - 1 {
            for k in 1..=CONT_ORDER {
                let (left, right) = (traj.eval(j, 1.0, k), traj.eval(j + 1, 0.0, k));
                let scale = traj
                    .eval(j, 0.5, k)
                    .iter()
                    .fold(1.0f64, |m, v| m.max(v.abs()));
                for a in 0..4 {
                    assert!(
                        (left[a] - right[a]).abs() < 1e-6 * scale,
                        "junction {j}, d{k}, axis {a}: {} vs {}",
                        left[a],
                        right[a]
                    );
                }
            }
        }
    }

    #[test]
    fn starts_and_ends_at_rest() {
        for (closed, reverse) in [(true, false), (true, true), (false, false), (false, true)] {
            let traj = generate(&square(closed), None, reverse);
            for t in [0.0, traj.duration_s()] {
                for k in 1..=CONT_ORDER {
                    let d = traj.derivative(t, k);
                    assert!(d.iter().all(|v| v.abs() < 1e-7), "t = {t}, d{k} = {d:?}");
                }
            }
            let s = traj.sample(0.0);
            assert!(s
                .vel
                .iter()
                .chain(&s.acc)
                .chain(&s.jerk)
                .all(|v| v.abs() < 1e-7));
        }
    }

    #[test]
    fn closed_loop_flown_n_times() {
        let spec = square(true);
        let traj = generate(&spec, Some(4), false);
        assert_eq!(traj.segment_count(), 4 * 4);
        assert!(close(traj.duration_s(), 4.0 * 11.5, 1e-12));
        let times = traj.knot_times_s();
        for (i, k) in traj.knots().iter().enumerate() {
            let w = spec.waypoints_m[i % 4];
            let p = traj.sample(times[i]).pos;
            assert_eq!(&k[..3], &w[..], "knot {i}");
            assert!(
                (0..3).all(|a| close(p[a], w[a], 1e-8)),
                "knot {i}: {p:?} vs {w:?}"
            );
        }
        assert_eq!(traj.knots().len(), 17);
        // The file's default loops apply when the options leave it unset.
        let spec3 = TrajectorySpec { loops: 3, ..spec };
        assert_eq!(generate(&spec3, None, false).segment_count(), 12);
    }

    #[test]
    fn reverse_closed_keeps_the_start_and_turns_the_other_way() {
        let spec = square(true);
        let traj = generate(&spec, Some(2), true);
        let order: Vec<[f64; 3]> = traj.knots().iter().map(|k| [k[0], k[1], k[2]]).collect();
        let w = &spec.waypoints_m;
        let expect = [w[0], w[3], w[2], w[1], w[0], w[3], w[2], w[1], w[0]];
        assert_eq!(order, expect);
        // Segment w0 -> w3 is the original w3 -> w0 (4 s), w1 -> w0 the original w0 -> w1 (2 s).
        let times = traj.knot_times_s();
        assert!(
            close(times[1], 4.0, 1e-12) && close(times[4] - times[3], 2.0, 1e-12),
            "{times:?}"
        );
    }

    /// Minimum snap is time-reversal symmetric: reversed = forward flown backwards in time.
    #[test]
    fn reverse_is_the_forward_trajectory_backwards_in_time() {
        for (closed, loops) in [(true, Some(2)), (false, None)] {
            let spec = square(closed);
            let (fwd, rev) = (generate(&spec, loops, false), generate(&spec, loops, true));
            let d = fwd.duration_s();
            assert!(close(rev.duration_s(), d, 1e-12));
            for i in 0..=50 {
                let t = d * i as f64 / 50.0;
                let (a, b) = (rev.sample(t), fwd.sample(d - t));
                for k in 0..3 {
                    assert!(
                        close(a.pos[k], b.pos[k], 1e-6),
                        "closed {closed} t {t}: {a:?} vs {b:?}"
                    );
                    assert!(
                        close(a.vel[k], -b.vel[k], 1e-6),
                        "closed {closed} t {t}: {a:?} vs {b:?}"
                    );
                    assert!(
                        close(a.acc[k], b.acc[k], 1e-6),
                        "closed {closed} t {t}: {a:?} vs {b:?}"
                    );
                }
                assert!(close(a.yaw, b.yaw, 1e-6) && close(a.yaw_rate, -b.yaw_rate, 1e-6));
            }
        }
    }

    #[test]
    fn time_scale_stretches_time() {
        let spec = square(true);
        let base = generate(&spec, None, false);
        let slow = Trajectory::generate(
            &spec,
            &TrajectoryOptions {
                time_scale: 2.0,
                ..Default::default()
            },
        )
        .unwrap();
        assert!(close(slow.duration_s(), 2.0 * base.duration_s(), 1e-12));
        let rescaled = base.time_scaled(2.0);
        assert_eq!(base.time_scaled(-1.0).duration_s(), base.duration_s());
        for t in [0.3, 4.1, 9.9, 17.0] {
            let (a, b, c) = (
                slow.sample(2.0 * t),
                base.sample(t),
                rescaled.sample(2.0 * t),
            );
            for k in 0..3 {
                assert!(close(a.pos[k], b.pos[k], 1e-7) && close(2.0 * a.vel[k], b.vel[k], 1e-7));
                assert!(close(8.0 * a.jerk[k], b.jerk[k], 1e-6));
                assert!(close(c.acc[k], a.acc[k], 1e-6));
            }
        }
    }

    #[test]
    fn sampling_is_clamped_and_consistent_with_derivative() {
        let traj = generate(&square(false), None, false);
        let end = traj.duration_s();
        assert_eq!(traj.sample(-5.0), traj.sample(0.0));
        assert_eq!(traj.sample(end + 5.0), traj.sample(end));
        assert!(close(traj.sample(end).pos[1], 2.0, 1e-8));
        let s = traj.sample(3.3);
        assert_eq!(s.jerk[2], traj.derivative(3.3, 3)[2]);
        assert_eq!(s.yaw_rate, traj.derivative(3.3, 1)[3]);
        // Velocity is the derivative of position (central difference).
        let h = 1e-5;
        let fd = (traj.sample(3.3 + h).pos[0] - traj.sample(3.3 - h).pos[0]) / (2.0 * h);
        assert!(close(fd, s.vel[0], 1e-6), "{fd} vs {}", s.vel[0]);
    }

    #[test]
    fn bad_specs_are_named() {
        let ok = square(true);
        assert!(ok.validate().is_ok() && square(false).validate().is_ok());
        let one = TrajectorySpec {
            waypoints_m: vec![[0.0; 3]],
            segment_times_s: vec![1.0],
            yaw_rad: vec![],
            ..ok.clone()
        };
        assert!(why(&one).contains("at least 2 waypoints"), "{}", why(&one));
        let closed_short = TrajectorySpec {
            segment_times_s: vec![1.0; 3],
            ..ok.clone()
        };
        assert!(
            why(&closed_short).contains("closed trajectory needs one per waypoint"),
            "{}",
            why(&closed_short)
        );
        let open_long = TrajectorySpec {
            segment_times_s: vec![1.0; 4],
            ..square(false)
        };
        assert!(
            why(&open_long).contains("one fewer than the waypoints"),
            "{}",
            why(&open_long)
        );
        let yaw = TrajectorySpec {
            yaw_rad: vec![0.0; 3],
            ..ok.clone()
        };
        assert!(why(&yaw).contains("yaw_rad has 3 entries"), "{}", why(&yaw));
        for t in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let times = TrajectorySpec {
                segment_times_s: vec![1.0, 1.0, t, 1.0],
                ..ok.clone()
            };
            assert!(
                why(&times).contains("segment_times_s[2]"),
                "{}",
                why(&times)
            );
        }
        let mut nan = ok.clone();
        nan.waypoints_m[1][2] = f64::NAN;
        assert!(why(&nan).contains("waypoints_m[1]"), "{}", why(&nan));
        let mut nan_yaw = ok.clone();
        nan_yaw.yaw_rad[3] = f64::INFINITY;
        assert!(why(&nan_yaw).contains("yaw_rad[3]"), "{}", why(&nan_yaw));
        let zero = TrajectorySpec {
            loops: 0,
            ..ok.clone()
        };
        assert!(
            why(&zero).contains("loops must be at least 1"),
            "{}",
            why(&zero)
        );
        let open_loops = TrajectorySpec {
            loops: 2,
            ..square(false)
        };
        assert!(
            why(&open_loops).contains("only closed trajectories can loop"),
            "{}",
            why(&open_loops)
        );
    }

    #[test]
    fn bad_options_are_errors() {
        let gen = |spec: &TrajectorySpec, loops, time_scale| {
            Trajectory::generate(
                spec,
                &TrajectoryOptions {
                    loops,
                    reverse: false,
                    time_scale,
                },
            )
        };
        for s in [0.0, -1.0, f64::NAN] {
            assert!(matches!(
                gen(&square(true), None, s),
                Err(TrajectoryError::BadSpec { .. })
            ));
        }
        assert!(matches!(
            gen(&square(true), Some(0), 1.0),
            Err(TrajectoryError::BadSpec { .. })
        ));
        assert!(matches!(
            gen(&square(false), Some(2), 1.0),
            Err(TrajectoryError::BadSpec { .. })
        ));
        assert!(matches!(
            gen(&square(true), Some(5000), 1.0),
            Err(TrajectoryError::BadSpec { .. })
        ));
        let bad = TrajectorySpec {
            loops: 0,
            ..square(true)
        };
        assert!(matches!(
            gen(&bad, None, 1.0),
            Err(TrajectoryError::BadSpec { .. })
        ));
    }

    #[test]
    fn file_errors_are_config_errors() {
        let missing = TrajectorySpec::load(Path::new("/nonexistent/trajectory.toml"));
        assert!(matches!(
            missing,
            Err(TrajectoryError::Config(ConfigError::Io { .. }))
        ));
        let text = "name = 'x'\nclosed = true\nwaypoints_m = [[0, 0, 1], [1, 0, 1]]\nsegment_times_s = [1, 1]\nspeed = 3\n";
        let unknown = TrajectorySpec::parse(text, "inline");
        assert!(
            matches!(
                unknown,
                Err(TrajectoryError::Config(ConfigError::Parse { .. }))
            ),
            "{unknown:?}"
        );
        let good = TrajectorySpec::parse(&text.replace("speed = 3\n", ""), "inline").unwrap();
        assert_eq!((good.loops, good.yaw_rad.len()), (1, 0));
        let bad = TrajectorySpec::parse(&text.replace("speed = 3\n", "loops = 0\n"), "inline");
        assert!(
            matches!(bad, Err(TrajectoryError::BadSpec { .. })),
            "{bad:?}"
        );
    }

    /// A pure yaw turn: no tilt, no climb, and the yaw-rate demand is the sampled yaw rate.
    #[test]
    fn check_of_a_yaw_turn() {
        let spec = TrajectorySpec {
            waypoints_m: vec![[1.0, 2.0, 1.5], [1.0, 2.0, 1.5]],
            yaw_rad: vec![0.0, 3.0],
            segment_times_s: vec![2.0],
            closed: false,
            ..square(false)
        };
        let traj = generate(&spec, None, false);
        let report = check(&traj, &MODEL, &LIMITS, 0.001);
        assert!(
            report.max_tilt_rad.0 < 1e-9 && report.max_vz_mps.0 < 1e-9,
            "{report:?}"
        );
        // Smoothstep of order 4: peak rate 315/128 * 3 / 2 at mid-time.
        let peak = 315.0 / 128.0 * 3.0 / 2.0;
        assert!(
            close(report.max_yaw_rate_radps.0, peak, 1e-6)
                && close(report.max_yaw_rate_radps.1, 1.0, 1e-9)
        );
        assert!(
            !report.feasible && report.violating_fraction > 0.0 && report.violating_fraction < 1.0
        );
        let relaxed = Limits {
            max_yaw_rate_radps: 4.0,
            ..LIMITS
        };
        let ok = check(&traj, &MODEL, &relaxed, 0.0);
        assert!(ok.feasible && ok.violating_fraction == 0.0, "{ok:?}");
    }

    /// A straight climb: vz demand is tau_z zdd + zd, checked against a dense scan.
    #[test]
    fn check_of_a_climb() {
        let spec = TrajectorySpec {
            waypoints_m: vec![[0.0, 0.0, 1.0], [0.0, 0.0, 2.0]],
            yaw_rad: vec![],
            segment_times_s: vec![2.0],
            ..square(false)
        };
        let traj = generate(&spec, None, false);
        let report = check(&traj, &MODEL, &LIMITS, 0.01);
        let scan = (0..=20_000)
            .map(|i| traj.sample(i as f64 * 1e-4))
            .map(|s| (MODEL.tau_z * s.acc[2] + s.vel[2]).abs())
            .fold(0.0, f64::max);
        assert!(
            (report.max_vz_mps.0 - scan).abs() < 1e-3 * scan,
            "{report:?} vs {scan}"
        );
        assert!(report.max_tilt_rad.0 < 1e-9);
    }

    fn report(name: &str, reverse: bool) -> CheckReport {
        check(
            &generate(&committed(name), None, reverse),
            &MODEL,
            &LIMITS,
            0.01,
        )
    }

    /// Peak tilt demand in the middle loop of three: the steady state, without the start from
    /// rest and the stop.
    fn steady_tilt(spec: &TrajectorySpec) -> f64 {
        let traj = generate(spec, Some(3), false);
        let d = traj.duration_s();
        (0..=(d * 100.0) as usize)
            .map(|i| i as f64 * 0.01)
            .filter(|t| (d / 3.0..=2.0 * d / 3.0).contains(t))
            .map(|t| demands(&traj.sample(t), &MODEL)[0])
            .fold(0.0, f64::max)
    }

    /// A row of the table in docs/trajectories.md.
    fn table_row(spec: &TrajectorySpec, reverse: bool, r: &CheckReport, steady: f64) -> String {
        let [tilt, vz, yaw] = r.peak_fractions(&LIMITS).map(|f| 100.0 * f);
        let per_loop = generate(spec, Some(1), false).duration_s();
        format!(
            "| {}{} | {} x {per_loop:.1} s | {:.3} rad, {tilt:.0} % | {:.2} m/s, {vz:.0} % | \
             {:.2} rad/s, {yaw:.0} % | {:.0} % | {:.0} % |",
            spec.name,
            if reverse { " reversed" } else { "" },
            spec.loops,
            r.max_tilt_rad.0,
            r.max_vz_mps.0,
            r.max_yaw_rate_radps.0,
            100.0 * r.violating_fraction,
            100.0 * steady / LIMITS.max_tilt_rad,
        )
    }

    #[test]
    fn committed_test_1_is_feasible_and_test_3_is_not() {
        let r1 = report("test-1", false);
        assert!(r1.feasible && r1.violating_fraction == 0.0, "{r1:?}");
        let r3 = report("test-3", false);
        assert!(
            !r3.feasible && r3.max_tilt_rad.0 > LIMITS.max_tilt_rad,
            "{r3:?}"
        );
        assert!(r3.violating_fraction > 0.2, "{r3:?}");
        // Not only the start and stop: a steady loop of test-3 is over the limit too.
        assert!(steady_tilt(&committed("test-3")) > LIMITS.max_tilt_rad);
    }

    /// The committed files keep to their design bands (docs/trajectories.md), flown as the
    /// file says (test files 1 loop, training files 10), both directions. Run with
    /// `--nocapture` to print the table rows.
    #[test]
    fn committed_trajectories_keep_their_bands() {
        let bands = [
            ("test-1", 0.30, 0.45),
            ("test-2", 0.70, 0.95),
            ("test-3", 1.30, 1.80),
            ("train-1", 0.0, 0.45),
            ("train-2", 0.0, 0.45),
            ("train-3", 0.0, 0.45),
        ];
        let t1 = report("test-1", false).max_tilt_rad.0;
        for (name, lo, hi) in bands {
            let spec = committed(name);
            assert_eq!(spec.name, name);
            let per_loop = generate(&spec, Some(1), false).duration_s();
            assert!(
                (15.0..=40.0).contains(&per_loop),
                "{name}: {per_loop} s per loop"
            );
            let steady = steady_tilt(&spec);
            assert_eq!(
                steady > LIMITS.max_tilt_rad,
                name == "test-3",
                "{name}: steady {steady}"
            );
            for reverse in [false, true] {
                let r = report(name, reverse);
                println!("{}", table_row(&spec, reverse, &r, steady));
                let tilt = r.peak_fractions(&LIMITS)[0];
                assert!(
                    (lo..=hi).contains(&tilt),
                    "{name}: tilt {tilt:.3} of the limit, band {lo}-{hi}"
                );
                assert_eq!(r.feasible, name != "test-3", "{name}: {r:?}");
                if name.starts_with("train") {
                    assert!(
                        r.max_tilt_rad.0 <= t1,
                        "{name} is more aggressive than test-1"
                    );
                }
            }
        }
    }

    /// The generalization set of the training-seed study (docs/trajectories.md): every file
    /// passes the check as flown (rows for the table with `-- --nocapture`).
    #[test]
    fn the_generalization_set_is_feasible() {
        for k in 1..=9 {
            let name = format!("unseen-{k}");
            let spec = committed(&name);
            assert_eq!(spec.name, name);
            let r = report(&name, false);
            let [tilt, vz, yaw] = r.peak_fractions(&LIMITS).map(|f| 100.0 * f);
            println!(
                "| {name} | {} | {} | {:.1} s | {:.3} rad, {tilt:.0} % | {:.2} m/s, {vz:.0} % | {:.2} rad/s, {yaw:.0} % |",
                if spec.closed { "closed" } else { "open" },
                spec.waypoints_m.len(),
                generate(&spec, None, false).duration_s(),
                r.max_tilt_rad.0,
                r.max_vz_mps.0,
                r.max_yaw_rate_radps.0,
            );
            assert!(r.feasible, "{name}: {r:?}");
        }
    }

    #[test]
    fn time_scale_for_limits_makes_test_3_feasible() {
        let spec = committed("test-3");
        let opts = TrajectoryOptions {
            loops: Some(1),
            ..Default::default()
        };
        let margin = 0.9;
        let s = time_scale_for_limits(&spec, &opts, &MODEL, &LIMITS, margin).unwrap();
        assert!(s > 1.0 && s < MAX_TIME_SCALE, "{s}");
        let fly = |s: f64| {
            Trajectory::generate(
                &spec,
                &TrajectoryOptions {
                    time_scale: s,
                    ..opts
                },
            )
            .unwrap()
        };
        let r = check(&fly(s), &MODEL, &LIMITS, 0.01);
        assert!(
            r.feasible && r.max_tilt_rad.0 <= margin * LIMITS.max_tilt_rad + 1e-9,
            "{r:?}"
        );
        // Minimal: a little faster no longer keeps the margin.
        let tight = Limits {
            max_tilt_rad: margin * LIMITS.max_tilt_rad,
            max_vz_mps: margin * LIMITS.max_vz_mps,
            max_yaw_rate_radps: margin * LIMITS.max_yaw_rate_radps,
        };
        let faster = check(
            &fly(s - 3.0 * TIME_SCALE_TOL),
            &MODEL,
            &tight,
            LIMIT_CHECK_DT_S,
        );
        assert!(!faster.feasible, "{faster:?}");
        // Already feasible: 1; nonsense margin: error.
        assert_eq!(
            time_scale_for_limits(&committed("test-1"), &opts, &MODEL, &LIMITS, 1.0).unwrap(),
            1.0
        );
        assert!(time_scale_for_limits(&spec, &opts, &MODEL, &LIMITS, 0.0).is_err());
    }
}
